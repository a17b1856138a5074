//! A tiny SVG writer for field pictures: metres in, pixels out, y up.

use sidestep::geometry::{Path, Point2};
use std::fmt::Write as _;

/// An SVG document over a rectangle of the field.
pub struct Svg {
    body: String,
    x0: f64,
    y1: f64,
    scale: f64,
    width: f64,
    height: f64,
}

impl Svg {
    /// A canvas showing `[x_min, x_max] × [y_min, y_max]` (m) with a margin,
    /// `scale` pixels per metre, and `extra_height` pixels below for legends.
    pub fn new(
        x_min: f64,
        x_max: f64,
        y_min: f64,
        y_max: f64,
        scale: f64,
        extra_height: f64,
    ) -> Self {
        let margin = 0.5;
        let (x0, x1, y0, y1) = (
            x_min - margin,
            x_max + margin,
            y_min - margin,
            y_max + margin,
        );
        Self {
            body: String::new(),
            x0,
            y1,
            scale,
            width: (x1 - x0) * scale,
            height: (y1 - y0) * scale + extra_height,
        }
    }

    /// Pixel coordinates of a field point.
    pub fn px(&self, p: Point2<f64>) -> (f64, f64) {
        ((p.x - self.x0) * self.scale, (self.y1 - p.y) * self.scale)
    }

    /// Height of the field part, in pixels.
    pub fn field_height(&self) -> f64 {
        self.height
    }

    /// Width in pixels.
    pub fn width_px(&self) -> f64 {
        self.width
    }

    /// Raw SVG markup.
    pub fn raw(&mut self, s: &str) {
        self.body.push_str(s);
        self.body.push('\n');
    }

    /// A polyline or polygon through field points.
    pub fn poly(&mut self, pts: &[Point2<f64>], closed: bool, style: &str) {
        let tag = if closed { "polygon" } else { "polyline" };
        let mut s = format!("<{tag} points=\"");
        for p in pts {
            let (x, y) = self.px(*p);
            let _ = write!(s, "{x:.2},{y:.2} ");
        }
        let _ = write!(s, "\" {style}/>");
        self.raw(&s);
    }

    /// A planned path: a polyline, or an SVG path with its arcs (SPEC §2.6)
    /// drawn as circular arcs.
    pub fn path(&mut self, path: &Path, style: &str) {
        if path.arcs.is_empty() {
            self.poly(&path.points, false, style);
            return;
        }
        let mut d = String::new();
        for (i, p) in path.points.iter().enumerate() {
            let (x, y) = self.px(*p);
            match i
                .checked_sub(1)
                .and_then(|j| path.arc_of(j).map(|a| (j, a)))
            {
                None if i == 0 => {
                    let _ = write!(d, "M{x:.2},{y:.2}");
                }
                None => {
                    let _ = write!(d, " L{x:.2},{y:.2}");
                }
                Some((j, arc)) => {
                    let sweep = arc.sweep(path.points[j], *p);
                    let r = arc.radius * self.scale;
                    // y points down on screen: counter-clockwise in the
                    // field is SVG's positive (clockwise) sweep.
                    let (large, flag) = (u8::from(sweep > std::f64::consts::PI), u8::from(arc.ccw));
                    let _ = write!(d, " A{r:.2},{r:.2} 0 {large} {flag} {x:.2},{y:.2}");
                }
            }
        }
        let s = format!("<path d=\"{d}\" {style}/>");
        self.raw(&s);
    }

    /// A circle of radius `r` metres.
    pub fn circle(&mut self, c: Point2<f64>, r: f64, style: &str) {
        let (x, y) = self.px(c);
        let s = format!(
            "<circle cx=\"{x:.2}\" cy=\"{y:.2}\" r=\"{:.2}\" {style}/>",
            r * self.scale
        );
        self.raw(&s);
    }

    /// A segment between field points.
    pub fn line(&mut self, a: Point2<f64>, b: Point2<f64>, style: &str) {
        let ((x1, y1), (x2, y2)) = (self.px(a), self.px(b));
        let s =
            format!("<line x1=\"{x1:.2}\" y1=\"{y1:.2}\" x2=\"{x2:.2}\" y2=\"{y2:.2}\" {style}/>");
        self.raw(&s);
    }

    /// Text at pixel coordinates.
    pub fn text_px(&mut self, x: f64, y: f64, text: &str, style: &str) {
        // 13 px unless the style sets a size (an attribute may not repeat).
        let size = if style.contains("font-size") {
            ""
        } else {
            " font-size=\"13\""
        };
        let s = format!(
            "<text x=\"{x:.1}\" y=\"{y:.1}\" font-family=\"sans-serif\"{size} {style}>{}</text>",
            escape(text)
        );
        self.raw(&s);
    }

    /// A legend row: a swatch line and its label, at row `i` below the field.
    pub fn legend(&mut self, i: usize, field_px: f64, color: &str, dash: &str, label: &str) {
        let (x, y) = (
            10.0 + (i % 4) as f64 * 190.0,
            field_px + 18.0 + (i / 4) as f64 * 20.0,
        );
        let s = format!(
            "<line x1=\"{x}\" y1=\"{y}\" x2=\"{}\" y2=\"{y}\" stroke=\"{color}\" stroke-width=\"3\" stroke-dasharray=\"{dash}\"/>",
            x + 24.0
        );
        self.raw(&s);
        self.text_px(x + 30.0, y + 4.0, label, "");
    }

    /// The finished document.
    pub fn finish(&self) -> String {
        format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w:.0}\" height=\"{h:.0}\" viewBox=\"0 0 {w:.0} {h:.0}\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n{}</svg>\n",
            self.body,
            w = self.width,
            h = self.height
        )
    }
}

/// XML-escapes text.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// Round tick values (1, 2 or 5 × 10^k apart) covering `[lo, hi]` with
/// about `n` ticks (the page's `niceTicks`, web/field.js).
pub fn nice_ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let span = (hi - lo).max(1e-12);
    let raw = span / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|f| f * mag)
        .find(|&s| s >= raw * (1.0 - 1e-12))
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = ((hi + 1e-9 * span) / step).floor() as i64;
    // Rounded to 12 significant digits so that 0.1 × 3 prints as 0.3.
    (first..=last)
        .map(|k| format!("{:.12e}", k as f64 * step).parse().unwrap_or(0.0))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::nice_ticks;

    #[test]
    fn nice_ticks_by_hand() {
        assert_eq!(
            nice_ticks(0.0, 10.0, 5),
            vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]
        );
        assert_eq!(nice_ticks(0.0, 0.0145, 3), vec![0.0, 0.005, 0.01]);
        assert_eq!(nice_ticks(0.0, 0.3, 3), vec![0.0, 0.1, 0.2, 0.3]);
        assert_eq!(nice_ticks(0.0, 180.0, 3), vec![0.0, 100.0]);
        assert_eq!(nice_ticks(-1.0, 1.0, 2), vec![-1.0, 0.0, 1.0]);
    }
}
