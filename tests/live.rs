//! The live view with a real client of the Foxglove WebSocket protocol: a run on the realtime
//! clock serves `--live 127.0.0.1:0`; the client connects with the `foxglove.websocket.v1`
//! subprotocol, reads `serverInfo` and `advertise`, subscribes to `/world` and receives scene
//! messages while the run goes on; then the run is interrupted and leaves nothing.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use bus::liveness::{RunGuard, RunScope};
use common::{ORCHESTRATOR, scenario};
use foxglove::Decode;
use foxglove::messages::SceneUpdate;
use serde_json::{Value, json};
use tungstenite::client::IntoClientRequest;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

const LIMIT: Duration = Duration::from_secs(180);

fn next(ws: &mut WebSocket<MaybeTlsStream<TcpStream>>) -> Message {
    loop {
        match ws.read().expect("a message from the live view") {
            Message::Ping(_) | Message::Pong(_) => continue,
            m => return m,
        }
    }
}

#[test]
fn a_foxglove_client_subscribes_to_the_world_and_receives_scenes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let small = scenario("small.toml");
    let mut child = Command::new(ORCHESTRATOR)
        .args([
            "run",
            "--scenario",
            small.to_str().unwrap(),
            "--robots",
            "20",
        ])
        // Long enough never to end by itself: the test interrupts it.
        .args([
            "--ticks",
            "100000",
            "--clock",
            "realtime",
            "--live",
            "127.0.0.1:0",
            "--quiet",
        ])
        .arg("--out")
        .arg(&out)
        .env("TMPDIR", dir.path())
        .env("RUST_LOG", "orchestrator=info,warn")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    let guard = RunGuard::new(RunScope::owner(pid, dir.path()));
    // The orchestrator logs the live view's address once the recorder is up.
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if let Some(at) = line.find("ws://") {
                let url: String = line[at..]
                    .chars()
                    .take_while(|c| !c.is_whitespace() && *c != '\u{1b}')
                    .collect();
                let _ = tx.send(url);
            }
        }
    });
    let url = rx.recv_timeout(LIMIT).expect("the live view's address");

    let mut request = url.as_str().into_client_request().unwrap();
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        "foxglove.websocket.v1".parse().unwrap(),
    );
    let (mut ws, response) = tungstenite::connect(request).expect("connect to the live view");
    assert_eq!(
        response.headers()["sec-websocket-protocol"],
        "foxglove.websocket.v1"
    );
    if let MaybeTlsStream::Plain(s) = ws.get_mut() {
        s.set_read_timeout(Some(LIMIT)).unwrap();
    }
    // serverInfo, then the channels.
    let mut world = None;
    let mut server_info = false;
    while world.is_none() {
        if let Message::Text(text) = next(&mut ws) {
            let v: Value = serde_json::from_str(&text).unwrap();
            match v["op"].as_str() {
                Some("serverInfo") => server_info = true,
                Some("advertise") => {
                    for c in v["channels"].as_array().unwrap() {
                        if c["topic"] == "/world" {
                            assert_eq!(c["encoding"], "protobuf");
                            assert_eq!(c["schemaName"], "foxglove.SceneUpdate");
                            world = c["id"].as_u64();
                        }
                        if c["topic"] == "/bus/report" {
                            assert_eq!(c["encoding"], "json");
                            assert_eq!(c["schemaEncoding"], "jsonschema");
                        }
                    }
                }
                _ => {}
            }
        }
    }
    assert!(server_info, "serverInfo comes first");
    let subscribe = json!({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": world}]});
    ws.send(Message::text(subscribe.to_string())).unwrap();
    // Message data: opcode 1, subscription id, log time, the SceneUpdate.
    let mut scenes = 0;
    let mut last_time = None;
    while scenes < 3 {
        if let Message::Binary(data) = next(&mut ws) {
            assert_eq!(data[0], 1, "messageData");
            assert_eq!(u32::from_le_bytes(data[1..5].try_into().unwrap()), 7);
            let log_time = u64::from_le_bytes(data[5..13].try_into().unwrap());
            assert_eq!(log_time % 500_000_000, 0, "simulated time: tick × dt");
            assert!(last_time.is_none_or(|t| log_time > t));
            last_time = Some(log_time);
            let scene = SceneUpdate::decode(&data[13..]).unwrap();
            let robots = scene
                .entities
                .iter()
                .filter(|e| e.id.starts_with("robot/"))
                .count();
            assert_eq!(robots, 20);
            scenes += 1;
        }
    }
    drop(ws);
    // SAFETY: interrupting the orchestrator this test started.
    unsafe { libc::kill(pid as i32, libc::SIGINT) };
    let (done_tx, done_rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = done_tx.send(child.wait());
    });
    let status = done_rx.recv_timeout(LIMIT).expect("the run ends").unwrap();
    assert!(!status.success(), "an interrupted run says so");
    let report: orchestrator::report::Report =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert!(report.interrupted);
    let live = report.live.expect("live summary");
    assert!(live.clients >= 1, "{live:?}");
    assert!(live.sent > 0);
    assert!(report.recording.is_none(), "watched, not recorded");
    let left = bus::liveness::leftovers(RunScope::owner(pid, dir.path())).unwrap();
    assert!(left.processes.is_empty() && left.shm_files.is_empty() && left.roots.is_empty());
    drop(guard);
}
