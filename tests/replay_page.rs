//! `replay.html` in a real browser: Debian's Chromium, headless, driven over the DevTools
//! protocol. The page opens at the tick of `#t=N`, playing advances the tick, the scrub bar and
//! a new `#t=` move it, robots move between frames, and the canvas is drawn on.
//! The test installs Chromium (Debian's package) where it is missing, so that `cargo test
//! --workspace` alone passes on a fresh machine.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::collections::VecDeque;
use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use base64::Engine;
use common::{orchestrator, scenario};
use serde_json::{Value, json};
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

const CHROMIUM: &str = "/usr/bin/chromium";
const LIMIT: Duration = Duration::from_secs(120);

/// A DevTools protocol session with one page.
struct Cdp {
    ws: WebSocket<MaybeTlsStream<TcpStream>>,
    next_id: u64,
    session: Option<String>,
    events: VecDeque<Value>,
}

impl Cdp {
    fn call(&mut self, method: &str, params: Value) -> Value {
        self.next_id += 1;
        let id = self.next_id;
        let mut msg = json!({"id": id, "method": method, "params": params});
        if let Some(s) = &self.session {
            msg["sessionId"] = json!(s);
        }
        self.ws.send(Message::text(msg.to_string())).unwrap();
        loop {
            let v = self.read();
            if v["id"] == id {
                assert!(v.get("error").is_none(), "{method}: {v}");
                return v["result"].clone();
            }
            self.events.push_back(v);
        }
    }

    fn read(&mut self) -> Value {
        loop {
            if let Message::Text(t) = self.ws.read().expect("DevTools answers") {
                return serde_json::from_str(&t).unwrap();
            }
        }
    }

    fn wait_event(&mut self, method: &str) -> Value {
        if let Some(i) = self.events.iter().position(|e| e["method"] == method) {
            return self.events.remove(i).unwrap();
        }
        loop {
            let v = self.read();
            if v["method"] == method {
                return v;
            }
        }
    }

    /// Evaluates `expression` in the page (awaiting a promise) and returns its value.
    fn eval(&mut self, expression: &str) -> Value {
        let r = self.call(
            "Runtime.evaluate",
            json!({"expression": expression, "awaitPromise": true, "returnByValue": true}),
        );
        assert!(r.get("exceptionDetails").is_none(), "{expression}: {r}");
        r["result"]["value"].clone()
    }
}

/// Kills the browser and reaps it when the test ends, also when it fails.
struct Browser(Child);

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Installs Debian's `chromium` with apt-get if `CHROMIUM` is missing (through `sudo` unless
/// this is root); an error names the step that failed.
fn ensure_chromium() -> Result<(), String> {
    common::ensure_debian_package(CHROMIUM, "chromium")
}

#[test]
fn the_replay_page_plays_scrubs_and_opens_at_the_tick_of_its_url() {
    if let Err(why) = ensure_chromium() {
        panic!("{CHROMIUM} is missing and could not be installed: {why}");
    }
    let small = scenario("small.toml");
    let run = orchestrator(
        &[
            "run",
            "--scenario",
            small.to_str().unwrap(),
            "--robots",
            "20",
            "--ticks",
            "40",
            "--quiet",
        ],
        LIMIT,
    );
    assert!(run.status().success(), "{}", run.stderr());
    let page = run.out().join("replay.html");
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(
        !html.contains("http://") && !html.contains("https://"),
        "self-contained"
    );

    let profile = tempfile::tempdir().unwrap();
    let mut child = Command::new(CHROMIUM)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--remote-debugging-port=0",
            "--window-size=1200,1000",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        // Chromium puts its singleton socket in $TMPDIR: in the profile, so nothing is left.
        .env("TMPDIR", profile.path())
        .arg("about:blank")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start chromium");
    let stderr = child.stderr.take().unwrap();
    let _browser = Browser(child);
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if let Some(at) = line.find("ws://") {
                let _ = tx.send(line[at..].trim().to_string());
            }
        }
    });
    let url = rx.recv_timeout(LIMIT).expect("DevTools listening");
    let (mut ws, _) = tungstenite::connect(url.as_str()).expect("connect to DevTools");
    if let MaybeTlsStream::Plain(s) = ws.get_mut() {
        s.set_read_timeout(Some(LIMIT)).unwrap();
    }
    let mut cdp = Cdp {
        ws,
        next_id: 0,
        session: None,
        events: VecDeque::new(),
    };
    let target = cdp.call("Target.createTarget", json!({"url": "about:blank"}));
    let attached = cdp.call(
        "Target.attachToTarget",
        json!({"targetId": target["targetId"], "flatten": true}),
    );
    cdp.session = Some(attached["sessionId"].as_str().unwrap().to_string());
    cdp.call("Page.enable", json!({}));
    let file_url = format!("file://{}#t=17", page.display());
    cdp.call("Page.navigate", json!({"url": file_url}));
    cdp.wait_event("Page.loadEventFired");

    // Opens at the tick of #t=N.
    assert_eq!(
        cdp.eval("document.getElementById('tick').textContent"),
        "17"
    );
    assert_eq!(cdp.eval("document.getElementById('scrub').value"), "17");
    assert_eq!(
        cdp.eval("document.getElementById('last').textContent"),
        "40"
    );
    // Drawn: most of the arena's pixels are the floor, but not all.
    let drawn = cdp.eval(
        "(() => { const c = document.getElementById('arena'); \
          const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data; \
          let n = 0; for (let i = 0; i < d.length; i += 4) { if (d[i + 3] > 0) n++; } return n; })()",
    );
    assert!(drawn.as_u64().unwrap() > 500, "{drawn} pixels drawn");
    // Robots move between the first and the last frame.
    assert_eq!(
        cdp.eval("JSON.stringify(RUN.frames[0].robots) !== JSON.stringify(RUN.frames[RUN.frames.length - 1].robots)"),
        true
    );
    // Playing advances the tick (waited for by a MutationObserver in the page, no sleep).
    let advanced = cdp.eval(
        "new Promise((resolve) => { const el = document.getElementById('tick'); const before = el.textContent; \
          const obs = new MutationObserver(() => { if (el.textContent !== before) { obs.disconnect(); resolve([before, el.textContent]); } }); \
          obs.observe(el, {childList: true, characterData: true, subtree: true}); \
          document.getElementById('play').click(); })",
    );
    assert_eq!(advanced[0], "17");
    let after: u64 = advanced[1].as_str().unwrap().parse().unwrap();
    assert!(after > 17, "{advanced}");
    assert!(
        cdp.eval("document.getElementById('play').textContent")
            .as_str()
            .unwrap()
            .contains("pause")
    );
    // Pause, then the scrub bar and a new #t= move it.
    cdp.eval("document.getElementById('play').click()");
    assert_eq!(
        cdp.eval("(() => { const s = document.getElementById('scrub'); s.value = '30'; s.dispatchEvent(new Event('input')); return document.getElementById('tick').textContent; })()"),
        "30"
    );
    assert_eq!(
        cdp.eval("new Promise((resolve) => { addEventListener('hashchange', () => resolve(document.getElementById('tick').textContent), {once: true}); location.hash = '#t=5'; })"),
        "5"
    );
    // A picture of it, next to the run's other outputs.
    let shot = cdp.call("Page.captureScreenshot", json!({"format": "png"}));
    let png = base64::engine::general_purpose::STANDARD
        .decode(shot["data"].as_str().unwrap())
        .unwrap();
    assert_eq!(&png[..4], b"\x89PNG");
    std::fs::write(run.out().join("replay-page.png"), png).unwrap();
    if let Ok(keep) = std::env::var("SWARM_KEEP_SCREENSHOT") {
        std::fs::copy(run.out().join("replay-page.png"), keep).unwrap();
    }
    run.assert_nothing_left();
}
