//! Shared by the recorder integration tests: the binary, the rclpy peer, bag helpers.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

pub use pioneer_tests::{peer_python, peer_script};

/// `target/<profile>/recorder`, built by README's test command with the other nodes.
pub fn recorder_bin() -> PathBuf {
    pioneer_tests::bin("recorder")
}

/// A recorder process on its own domain.
pub fn recorder(domain: u16, args: &[&str]) -> Command {
    let mut c = Command::new(recorder_bin());
    c.args(args).env("ROS_DOMAIN_ID", domain.to_string());
    c
}

pub fn python(domain: u16, script: &str, args: &[String]) -> Command {
    let mut c = Command::new(peer_python());
    c.arg(peer_script(script))
        .args(args)
        .env("ROS_DOMAIN_ID", domain.to_string());
    c
}

/// Sends SIGINT (as Ctrl-C would) and waits for the process, failing after `timeout`.
pub fn interrupt_and_wait(child: Child, timeout: Duration) -> Output {
    signal_and_wait(child, "-INT", timeout)
}

/// Sends `signal` (`-INT`, `-TERM`) and waits for the process, failing after `timeout`.
pub fn signal_and_wait(mut child: Child, signal: &str, timeout: Duration) -> Output {
    let pid = child.id().to_string();
    let status = Command::new("kill")
        .args([signal, &pid])
        .status()
        .expect("kill runs");
    assert!(status.success(), "kill {signal} {pid}");
    wait_with_timeout(&mut child, timeout);
    child.wait_with_output().expect("child output")
}

pub fn wait_with_timeout(child: &mut Child, timeout: Duration) {
    let end = Instant::now() + timeout;
    loop {
        if let Ok(Some(_)) = child.try_wait() {
            return;
        }
        if Instant::now() > end {
            let _ = child.kill();
            panic!("process {} did not finish within {timeout:?}", child.id());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

pub fn spawn_piped(mut c: Command) -> Child {
    c.stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn")
}

pub fn run_ok(mut c: Command) -> String {
    let out = c.output().expect("run");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{:?} failed: {}\nstdout: {stdout}\nstderr: {}",
        c,
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

/// Waits until `path` exists.
pub fn wait_for_file(path: &Path, timeout: Duration) {
    let end = Instant::now() + timeout;
    while !path.exists() {
        assert!(Instant::now() < end, "{} did not appear", path.display());
        std::thread::sleep(Duration::from_millis(20));
    }
}
