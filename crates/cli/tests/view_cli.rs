//! `sidestep view` serves its page and answers over a WebSocket, as the
//! page does (tests/browser drives the page itself in Chromium).

#![allow(clippy::unwrap_used)]

use serde_json::{Value, json};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use tungstenite::Message;

/// The server on a free port; killed when dropped.
struct Server(Child, String);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn start(args: &[&str]) -> Server {
    let mut child = Command::new(env!("CARGO_BIN_EXE_sidestep"))
        .args(["view", "--port", "0"])
        .args(args)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let addr = line
        .split("http://")
        .nth(1)
        .and_then(|s| s.split('/').next())
        .unwrap_or_else(|| panic!("no address in {line:?}"))
        .to_owned();
    assert!(addr.starts_with("127.0.0.1:"), "bound to localhost: {addr}");
    Server(child, addr)
}

fn get(addr: &str, path: &str) -> String {
    let mut s = TcpStream::connect(addr).unwrap();
    write!(s, "GET {path} HTTP/1.0\r\nHost: {addr}\r\n\r\n").unwrap();
    let mut out = String::new();
    s.read_to_string(&mut out).unwrap();
    out
}

fn ask(ws: &mut tungstenite::WebSocket<impl Read + Write>, request: &Value) -> Value {
    ws.send(Message::text(request.to_string())).unwrap();
    loop {
        if let Message::Text(t) = ws.read().unwrap() {
            return serde_json::from_str(t.as_str()).unwrap();
        }
    }
}

#[test]
fn view_serves_the_page_and_plans_over_a_websocket() {
    let server = start(&[]);
    let page = get(&server.1, "/");
    assert!(
        page.starts_with("HTTP/1.0 200") || page.starts_with("HTTP/1.1 200"),
        "{page}"
    );
    assert!(page.contains("<title>sidestep view</title>"));
    assert!(
        page.contains("class FieldView"),
        "the drawing script is embedded"
    );
    assert!(
        !page.contains("src=\"http") && !page.contains("href=\"http"),
        "nothing from a network"
    );
    assert!(get(&server.1, "/nothing").contains(" 404 "));

    let (mut ws, _) = tungstenite::connect(format!("ws://{}/ws", server.1)).unwrap();
    // The page's own scene, taken from the page.
    let data = page
        .split("const D = ")
        .nth(1)
        .unwrap()
        .split(";\n")
        .next()
        .unwrap();
    let data: Value = serde_json::from_str(data).unwrap();
    let scene = &data["scene"];
    assert!(
        data["backends"]
            .as_array()
            .unwrap()
            .contains(&json!("dense"))
    );
    let a = ask(
        &mut ws,
        &json!({"type": "plan", "id": 1, "scene": scene, "backend": "dense"}),
    );
    assert_eq!(
        (a["id"].clone(), a["ok"].clone()),
        (json!(1), json!(true)),
        "{a}"
    );
    let path = a["plan"]["path"].clone();
    assert!(path.as_array().unwrap().len() >= 3);
    assert_eq!(a["mpc"]["horizon"].as_array().unwrap().len(), 11);
    // Move obstacle 1 off the way: another path.
    let mut moved = scene.clone();
    moved["obstacles"][1]["y"] = json!(-3.5);
    let b = ask(&mut ws, &json!({"type": "plan", "id": 2, "scene": moved}));
    assert_ne!(b["plan"]["path"], path);
    // A bad scene is answered, naming the field; the socket lives on.
    let mut bad = scene.clone();
    bad["start"]["theta"] = json!("north");
    let c = ask(&mut ws, &json!({"type": "plan", "id": 3, "scene": bad}));
    assert_eq!(c["ok"], false);
    assert!(c["error"].as_str().unwrap().contains("start.theta"), "{c}");
    let d = ask(&mut ws, &json!({"type": "plan", "id": 4, "scene": scene}));
    assert_eq!(d["plan"]["path"], path);

    // Play on a second socket: frames stream in order, the robot moves;
    // closing the socket stops it and the server keeps answering.
    let (mut play, _) = tungstenite::connect(format!("ws://{}/ws", server.1)).unwrap();
    play.send(Message::text(
        json!({"type": "play", "scene": scene, "opponents": "static", "seed": 3}).to_string(),
    ))
    .unwrap();
    let mut frames = Vec::new();
    while frames.len() < 5 {
        if let Message::Text(t) = play.read().unwrap() {
            let f: Value = serde_json::from_str(t.as_str()).unwrap();
            assert_eq!(f["type"], "frame", "{f}");
            frames.push(f);
        }
    }
    let t: Vec<f64> = frames.iter().map(|f| f["t"].as_f64().unwrap()).collect();
    assert!(
        t.windows(2).all(|w| (w[1] - w[0] - 0.04).abs() < 1e-9),
        "every second 50 Hz tick: {t:?}"
    );
    assert_eq!(frames[0]["robot"], json!([-5.5, -1.0, 0.0]));
    assert_eq!(frames[4]["horizon"].as_array().unwrap().len(), 11);
    assert_eq!(frames[4]["opponents"].as_array().unwrap().len(), 5);
    drop(play);
    let e = ask(&mut ws, &json!({"type": "plan", "id": 5, "scene": scene}));
    assert_eq!(e["id"], 5);
}

#[test]
fn view_refuses_a_bad_scenario_file_naming_the_field() {
    let bad = std::env::temp_dir().join(format!("sidestep-view-{}.json", std::process::id()));
    std::fs::write(
        &bad,
        r#"{"start": {"x": 0, "y": 0}, "goal": {"x": 1, "y": 0}, "obstacles": [{"x": 0, "y": 1, "radius": -2}]}"#,
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_sidestep"))
        .args(["view", "--port", "0", "--scenario", bad.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("obstacles[0].radius"));
}
