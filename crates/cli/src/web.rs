//! The web pages' assets (embedded in the binary: nothing is loaded from a
//! network) and their assembly.

use serde_json::Value;

/// The field drawing shared by demo.html and the `view` page.
pub const FIELD_JS: &str = include_str!("web/field.js");

/// `template` with the shared script in place of `/*FIELD_JS*/` and `data`
/// (as JSON) in place of `/*DATA*/`. `</` is escaped in the data so that no
/// string in it can close the page's script.
pub fn page(template: &str, data: &Value) -> String {
    let json = data.to_string().replace("</", "<\\/");
    template
        .replacen("/*FIELD_JS*/", FIELD_JS, 1)
        .replacen("/*DATA*/", &json, 1)
}
