//! For unit tests that need a second process: this test binary, running one ignored test as
//! that process.

use std::io::BufRead;
use std::process::{Child, Command, Stdio};

/// Starts this test binary running only the ignored test `name`, with `config`'s prefix as a
/// further name filter (it matches no test; it marks the process as the run's, as a child of a
/// run carries it, so the run's guard kills it if the test fails), and `env`. Returns once the
/// process printed `ready` (a read, not a sleep); it then runs until killed or its stdin closes.
pub(crate) fn child(
    name: &str,
    config: &crate::config::BusConfig,
    env: &[(&str, String)],
) -> Child {
    let mut child = Command::new(std::env::current_exe().expect("the test binary"))
        .args([
            "--exact",
            name,
            "--ignored",
            "--nocapture",
            "--test-threads=1",
        ])
        .arg(&config.prefix)
        .envs(env.iter().map(|(k, v)| (k, v)))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("start the test binary");
    let out = std::io::BufReader::new(child.stdout.take().expect("piped stdout"));
    for line in out.lines() {
        if line.expect("the child's output").contains("ready") {
            break;
        }
    }
    child
}

/// The end of a [`child`] process's test: says `ready`, then waits until it is killed or its
/// parent goes (stdin closes).
pub(crate) fn ready_then_wait() {
    println!("ready");
    let mut line = String::new();
    let _ = std::io::stdin().read_line(&mut line);
}
