//! Opening the run's Zenoh session: who listens, who connects, and who is let in.
//!
//! The orchestrator listens on one endpoint; host agents connect to it as Zenoh clients. Every
//! other way Zenoh finds peers (UDP multicast scouting, gossip) is off, so a run talks to the
//! endpoint it was given and to nothing else. Admission is Zenoh's user/password
//! authentication: the user is the host's name and the password the run's secret, read from a
//! file on both sides. The handshake proves the password by an HMAC over a nonce, so the secret
//! never crosses the link; a peer without it (or with a name the run does not expect) gets no
//! session at all.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Duration;

use zenoh::Wait;

use crate::BridgeError;

/// Link lease: a peer silent this long is gone (Zenoh's default is 10 s). Keep-alives go out
/// four times per lease, so an idle but healthy link never expires.
pub const LEASE: Duration = Duration::from_millis(1000);

/// A host's name: what `--remote NAME:COUNT` and `host --name NAME` say. It is a Zenoh user
/// name and part of key expressions, hence the narrow alphabet.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct HostName(String);

impl HostName {
    /// The longest name.
    pub const MAX_LEN: usize = 32;

    /// Checks `name`: 1 to 32 ASCII letters, digits, `-` or `_`.
    pub fn new(name: &str) -> Result<Self, BridgeError> {
        let ok = !name.is_empty()
            && name.len() <= Self::MAX_LEN
            && name
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_');
        if ok {
            Ok(Self(name.to_string()))
        } else {
            Err(BridgeError::Name(format!(
                "host name `{name}` must be 1 to {} ASCII letters, digits, `-` or `_`",
                Self::MAX_LEN
            )))
        }
    }

    /// The name.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl std::fmt::Display for HostName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// The run's shared secret. Never printed: `Debug` shows its length only.
#[derive(Clone)]
pub struct Secret(String);

impl std::fmt::Debug for Secret {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Secret({} bytes)", self.0.len())
    }
}

/// The largest secret file read (the secret itself is its first line, at most 1024 bytes).
const SECRET_FILE_CAP: u64 = 64 * 1024;

impl Secret {
    /// Reads the secret from `path`: its first line, trimmed; it must not be empty. The file is
    /// read with a cap, so `/dev/zero` or a FIFO given by mistake is refused, not read forever.
    pub fn read(path: &Path) -> Result<Self, BridgeError> {
        let bad = |reason: String| BridgeError::Secret {
            path: path.to_path_buf(),
            reason,
        };
        let text =
            bus::user_files::read_text(path, SECRET_FILE_CAP).map_err(|e| bad(e.to_string()))?;
        let line = text.lines().next().unwrap_or("").trim();
        if line.is_empty() {
            return Err(bad("the file's first line is empty".into()));
        }
        if line.len() > 1024 {
            return Err(bad("longer than 1024 bytes".into()));
        }
        Ok(Self(line.to_string()))
    }
}

/// Checks that `endpoint` is a Zenoh TCP endpoint (`tcp/HOST:PORT`, the one transport this
/// build has), so a typo is refused before any session is opened.
pub fn check_endpoint(endpoint: &str) -> Result<(), BridgeError> {
    let bad = |reason: String| BridgeError::Endpoint {
        endpoint: endpoint.to_string(),
        reason,
    };
    // Zenoh's own message names its source file; ours says what to write instead.
    let parsed: zenoh::config::EndPoint = endpoint
        .parse()
        .map_err(|_| bad("not PROTOCOL/ADDRESS; expected tcp/HOST:PORT".into()))?;
    let protocol = parsed.protocol();
    if protocol.as_str() != "tcp" {
        return Err(bad(format!(
            "protocol `{protocol}` is not built in; expected tcp/HOST:PORT"
        )));
    }
    if !parsed.address().as_str().contains(':') {
        return Err(bad("no port; expected tcp/HOST:PORT".into()));
    }
    Ok(())
}

/// The settings every session of a run shares.
fn base(mode: &str) -> Result<zenoh::Config, BridgeError> {
    let mut c = zenoh::Config::default();
    set(&mut c, "mode", &json(mode))?;
    // No discovery: the endpoint given is the only address a run talks to.
    set(&mut c, "scouting/multicast/enabled", "false")?;
    set(&mut c, "scouting/gossip/enabled", "false")?;
    set(&mut c, "timestamping/enabled", "false")?;
    set(
        &mut c,
        "transport/link/tx/lease",
        &LEASE.as_millis().to_string(),
    )?;
    set(&mut c, "transport/link/tx/keep_alive", "4")?;
    Ok(c)
}

/// The orchestrator's session: listens on `endpoint` and admits the `hosts` who know `secret`.
/// Zenoh reads the user/password list from a file; it is written to a private temp directory,
/// read during the open, and removed before this returns.
pub fn open_hub(
    endpoint: &str,
    secret: &Secret,
    hosts: &[HostName],
) -> Result<zenoh::Session, BridgeError> {
    let mut c = base("peer")?;
    let endpoint_json = json(endpoint);
    set(&mut c, "listen/endpoints", &format!("[{endpoint_json}]"))?;
    set(&mut c, "listen/exit_on_failure", "true")?;
    set(&mut c, "listen/timeout_ms", "0")?;
    set(&mut c, "connect/endpoints", "[]")?;
    let dir = tempfile::Builder::new()
        .prefix("swarm-auth-")
        .tempdir()
        .map_err(|e| BridgeError::Io(format!("create a private directory: {e}")))?;
    let dictionary = write_dictionary(dir.path(), secret, hosts)?;
    set(
        &mut c,
        "transport/auth/usrpwd/dictionary_file",
        &json(&dictionary.display().to_string()),
    )?;
    let session = zenoh::open(c).wait().map_err(|e| BridgeError::Listen {
        endpoint: endpoint.to_string(),
        reason: e.to_string(),
    })?;
    drop(dir);
    Ok(session)
}

fn write_dictionary(
    dir: &Path,
    secret: &Secret,
    hosts: &[HostName],
) -> Result<PathBuf, BridgeError> {
    use std::os::unix::fs::OpenOptionsExt;
    let path = dir.join("users");
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(&path)
        .map_err(|e| BridgeError::Io(format!("write {}: {e}", path.display())))?;
    for host in hosts {
        writeln!(file, "{}:{}", host, secret.0)
            .map_err(|e| BridgeError::Io(format!("write {}: {e}", path.display())))?;
    }
    Ok(path)
}

/// A host agent's session: connects to `endpoint` as `name`, proving `secret`; gives up after
/// `timeout` if the orchestrator is not there or refuses it.
pub fn open_host(
    endpoint: &str,
    name: &HostName,
    secret: &Secret,
    timeout: Duration,
) -> Result<zenoh::Session, BridgeError> {
    let mut c = base("client")?;
    set(
        &mut c,
        "connect/endpoints",
        &format!("[{}]", json(endpoint)),
    )?;
    set(&mut c, "connect/exit_on_failure", "true")?;
    set(
        &mut c,
        "connect/timeout_ms",
        &timeout.as_millis().to_string(),
    )?;
    set(&mut c, "listen/endpoints", "[]")?;
    set(&mut c, "transport/auth/usrpwd/user", &json(name.as_str()))?;
    set(&mut c, "transport/auth/usrpwd/password", &json(&secret.0))?;
    zenoh::open(c).wait().map_err(|e| BridgeError::Connect {
        endpoint: endpoint.to_string(),
        reason: e.to_string(),
    })
}

/// A session without authentication that listens on or connects to one endpoint, for the
/// bus benchmark (which measures the transport, not the handshake). No scouting either.
pub fn open_plain(
    listen: Option<&str>,
    connect: Option<&str>,
) -> Result<zenoh::Session, BridgeError> {
    let mut c = base(if listen.is_some() { "peer" } else { "client" })?;
    let list = |e: Option<&str>| e.map_or_else(|| "[]".to_string(), |e| format!("[{}]", json(e)));
    set(&mut c, "listen/endpoints", &list(listen))?;
    set(&mut c, "connect/endpoints", &list(connect))?;
    let endpoint = listen.or(connect).unwrap_or_default().to_string();
    zenoh::open(c).wait().map_err(|e| BridgeError::Connect {
        endpoint,
        reason: e.to_string(),
    })
}

fn json(text: &str) -> String {
    // A JSON string literal; the texts here are names, endpoints, paths and the secret.
    let mut out = String::with_capacity(text.len() + 2);
    out.push('"');
    for ch in text.chars() {
        match ch {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if c.is_control() => out.push_str(&format!("\\u{:04x}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn set(c: &mut zenoh::Config, key: &str, value: &str) -> Result<(), BridgeError> {
    c.insert_json5(key, value)
        .map_err(|e| BridgeError::Config(format!("zenoh setting `{key}`: {e}")))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn host_names_are_checked() {
        assert!(HostName::new("rack-2_b").is_ok());
        for bad in ["", "a/b", "a:b", "a*", "é", &"x".repeat(33)] {
            assert!(HostName::new(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn secrets_come_from_the_first_line_and_are_never_shown() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s");
        std::fs::write(&path, "  hunter2 \nsecond line\n").unwrap();
        let s = Secret::read(&path).unwrap();
        assert_eq!(s.0, "hunter2");
        assert!(!format!("{s:?}").contains("hunter2"));
        std::fs::write(&path, "\n").unwrap();
        let err = Secret::read(&path).unwrap_err().to_string();
        assert!(err.contains(&path.display().to_string()), "{err}");
        assert!(Secret::read(&dir.path().join("missing")).is_err());
    }

    #[test]
    fn settings_are_valid_json() {
        assert_eq!(json("a\"b\\c"), r#""a\"b\\c""#);
        base("peer").unwrap();
        base("client").unwrap();
    }
}
