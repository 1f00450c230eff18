//! The live view: the recording's channels served over the Foxglove WebSocket protocol
//! (subprotocol `foxglove.websocket.v1`), so Foxglove or Lichtblick can connect while the run
//! goes on. The subset a viewer needs: `serverInfo` and `advertise` on connecting, `subscribe`
//! and `unsubscribe` from the client, and binary `messageData` (opcode 1, subscription id, log
//! time, payload) for every message of a subscribed channel.
//!
//! It never blocks the run: each client has a bounded queue that the encoder only tries to
//! fill; a client too slow to empty it loses those messages, and they are counted. Each client
//! has a thread that writes its queue and reads its requests, with short socket timeouts so
//! that neither waits for the other.

use std::collections::BTreeMap;
use std::io::ErrorKind;
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::Duration;

use base64::Engine;
use serde_json::{Value, json};
use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::{Message, WebSocket};

use crate::channels::Channel;

/// The WebSocket subprotocol of the Foxglove WebSocket protocol.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// Messages queued per client; beyond it the client's newest messages are dropped and counted.
const CLIENT_QUEUE: usize = 4096;
/// How long a client's thread waits on its socket before it looks at its queue again.
const POLL: Duration = Duration::from_millis(10);
/// `messageData`'s opcode.
const MESSAGE_DATA: u8 = 1;

/// Why the live view could not start.
#[derive(Debug, thiserror::Error)]
#[error("live view on {addr}: {source}")]
pub struct LiveError {
    /// The address asked for.
    pub addr: SocketAddr,
    /// Why.
    pub source: std::io::Error,
}

/// One connected client, as the encoder sees it.
#[derive(Debug)]
struct Client {
    queue: SyncSender<Vec<u8>>,
    /// Channel → the client's subscription id.
    subscriptions: Mutex<BTreeMap<Channel, u32>>,
    open: AtomicBool,
}

/// What every thread of the live view shares.
#[derive(Debug, Default)]
struct Shared {
    clients: Mutex<Vec<Arc<Client>>>,
    connected: AtomicU32,
    sent: AtomicU64,
    dropped: AtomicU64,
    stop: AtomicBool,
}

/// The running live view.
#[derive(Debug)]
pub struct LiveView {
    addr: SocketAddr,
    shared: Arc<Shared>,
    accept: Option<JoinHandle<()>>,
}

impl LiveView {
    /// Listens on `addr` (port 0: any free port).
    pub fn start(addr: SocketAddr) -> Result<Self, LiveError> {
        let err = |source| LiveError { addr, source };
        let listener = TcpListener::bind(addr).map_err(err)?;
        let bound = listener.local_addr().map_err(err)?;
        let shared = Arc::new(Shared::default());
        let accept = {
            let shared = shared.clone();
            std::thread::Builder::new()
                .name("live-accept".into())
                .spawn(move || accept_loop(listener, shared))
                .map_err(err)?
        };
        Ok(Self {
            addr: bound,
            shared,
            accept: Some(accept),
        })
    }

    /// The port it listens on.
    pub fn port(&self) -> u16 {
        self.addr.port()
    }

    /// Clients that connected so far.
    pub fn clients(&self) -> u32 {
        self.shared.connected.load(Ordering::Relaxed)
    }

    /// Messages queued for a client so far.
    pub fn sent(&self) -> u64 {
        self.shared.sent.load(Ordering::Relaxed)
    }

    /// Messages a slow client lost so far.
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }

    /// Offers one message, logged at `log_ns`, to every client subscribed to `channel`. Never
    /// waits: a full queue drops it for that client (counted).
    pub fn send(&self, channel: Channel, log_ns: u64, data: &[u8]) {
        let mut clients = self
            .shared
            .clients
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        clients.retain(|c| c.open.load(Ordering::Relaxed));
        for client in clients.iter() {
            let Some(&id) = client
                .subscriptions
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .get(&channel)
            else {
                continue;
            };
            let mut frame = Vec::with_capacity(13 + data.len());
            frame.push(MESSAGE_DATA);
            frame.extend_from_slice(&id.to_le_bytes());
            frame.extend_from_slice(&log_ns.to_le_bytes());
            frame.extend_from_slice(data);
            match client.queue.try_send(frame) {
                Ok(()) => self.shared.sent.fetch_add(1, Ordering::Relaxed),
                Err(TrySendError::Full(_)) => self.shared.dropped.fetch_add(1, Ordering::Relaxed),
                Err(TrySendError::Disconnected(_)) => {
                    client.open.store(false, Ordering::Relaxed);
                    0
                }
            };
        }
    }

    /// Stops listening and disconnects every client.
    pub fn stop(mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        // Wake the accept loop with a connection of our own.
        let _ = TcpStream::connect(self.addr);
        if let Some(accept) = self.accept.take() {
            let _ = accept.join();
        }
    }
}

fn accept_loop(listener: TcpListener, shared: Arc<Shared>) {
    let mut threads = Vec::new();
    for stream in listener.incoming() {
        if shared.stop.load(Ordering::Relaxed) {
            break;
        }
        let Ok(stream) = stream else { continue };
        let shared = shared.clone();
        if let Ok(t) = std::thread::Builder::new()
            .name("live-client".into())
            .spawn(move || serve(stream, shared))
        {
            threads.push(t);
        }
    }
    for t in threads {
        let _ = t.join();
    }
}

/// Accepts only clients that offer the protocol's subprotocol, and names it in the answer.
#[allow(clippy::result_large_err)] // tungstenite's callback type
fn negotiate(request: &Request, mut response: Response) -> Result<Response, ErrorResponse> {
    let offered = request
        .headers()
        .get_all("sec-websocket-protocol")
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .any(|p| p.trim() == SUBPROTOCOL);
    if !offered {
        let mut refusal = ErrorResponse::new(Some(format!("expected subprotocol {SUBPROTOCOL}")));
        *refusal.status_mut() = tungstenite::http::StatusCode::BAD_REQUEST;
        return Err(refusal);
    }
    response.headers_mut().insert(
        "sec-websocket-protocol",
        tungstenite::http::HeaderValue::from_static(SUBPROTOCOL),
    );
    Ok(response)
}

/// One client: handshake, `serverInfo`, `advertise`, then its queue out and its requests in.
fn serve(stream: TcpStream, shared: Arc<Shared>) {
    if shared.stop.load(Ordering::Relaxed) {
        return;
    }
    let peer = stream.peer_addr().ok();
    let Ok(mut ws) = tungstenite::accept_hdr(stream, negotiate) else {
        tracing::info!(?peer, "live view: handshake refused");
        return;
    };
    let (queue, outgoing) = mpsc::sync_channel(CLIENT_QUEUE);
    let client = Arc::new(Client {
        queue,
        subscriptions: Mutex::new(BTreeMap::new()),
        open: AtomicBool::new(true),
    });
    shared.connected.fetch_add(1, Ordering::Relaxed);
    tracing::info!(?peer, "live view: client connected");
    let hello = [server_info(), advertise()];
    let greeted = hello
        .into_iter()
        .all(|m| ws.send(Message::text(m.to_string())).is_ok());
    // Registered only now: no message data before the advertisement.
    shared
        .clients
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .push(client.clone());
    if greeted {
        let _ = ws.get_ref().set_read_timeout(Some(POLL));
        let _ = ws.get_ref().set_write_timeout(Some(POLL));
        run_client(&mut ws, &client, &outgoing, &shared);
    }
    client.open.store(false, Ordering::Relaxed);
    let _ = ws.close(None);
    let _ = ws.flush();
    tracing::info!(?peer, "live view: client gone");
}

fn run_client(
    ws: &mut WebSocket<TcpStream>,
    client: &Client,
    outgoing: &Receiver<Vec<u8>>,
    shared: &Shared,
) {
    while !shared.stop.load(Ordering::Relaxed) {
        match ws.read() {
            Ok(Message::Text(text)) => request(client, &text),
            Ok(Message::Close(_)) => return,
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
            Err(_) => return,
        }
        // Write what is queued; a socket that takes no more keeps the rest queued.
        while let Ok(frame) = outgoing.try_recv() {
            match ws.write(Message::binary(frame)) {
                Ok(()) => {}
                Err(tungstenite::Error::Io(e))
                    if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) =>
                {
                    break;
                }
                Err(_) => return,
            }
        }
        match ws.flush() {
            Ok(()) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
            Err(_) => return,
        }
    }
}

/// `subscribe` and `unsubscribe`; anything else is ignored.
fn request(client: &Client, text: &str) {
    let Ok(v) = serde_json::from_str::<Value>(text) else {
        return;
    };
    let mut subs = client
        .subscriptions
        .lock()
        .unwrap_or_else(PoisonError::into_inner);
    match v["op"].as_str() {
        Some("subscribe") => {
            for s in v["subscriptions"].as_array().into_iter().flatten() {
                let (Some(id), Some(channel)) = (s["id"].as_u64(), s["channelId"].as_u64()) else {
                    continue;
                };
                if let Some(c) = Channel::ALL.get(channel as usize) {
                    subs.insert(*c, id as u32);
                    tracing::info!(topic = c.topic(), "live view: subscribed");
                }
            }
        }
        Some("unsubscribe") => {
            let ids: Vec<u64> = v["subscriptionIds"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(Value::as_u64)
                .collect();
            subs.retain(|_, id| !ids.contains(&(*id as u64)));
        }
        _ => {}
    }
}

fn server_info() -> Value {
    json!({
        "op": "serverInfo",
        "name": "swarm recorder",
        "capabilities": [],
        "supportedEncodings": [],
        "metadata": {},
        "sessionId": format!("swarm-{}", std::process::id()),
    })
}

/// Every channel, with its index in [`Channel::ALL`] as its id. A protobuf schema goes as
/// base64, a JSON Schema as its text.
fn advertise() -> Value {
    let channels: Vec<Value> = Channel::ALL
        .iter()
        .enumerate()
        .map(|(id, c)| {
            let schema = c.schema();
            let text = match schema.encoding {
                "protobuf" => base64::engine::general_purpose::STANDARD.encode(&schema.data),
                _ => String::from_utf8_lossy(&schema.data).into_owned(),
            };
            json!({
                "id": id,
                "topic": c.topic(),
                "encoding": c.message_encoding(),
                "schemaName": schema.name,
                "schema": text,
                "schemaEncoding": schema.encoding,
            })
        })
        .collect();
    json!({"op": "advertise", "channels": channels})
}
