//! Test harness for the cross-node tests: where the binaries and the rclpy peer are,
//! processes that are stopped (SIGINT, then SIGKILL) when a test ends however it ends, and
//! running peer scripts with a per-test `ROS_DOMAIN_ID`.
//!
//! Binaries are taken from the target directory of the profile the tests were built with
//! (`cargo build --release --workspace` before `cargo test --release`, as README's test
//! command does). The peer venv comes from `tests/peer/setup_venv.sh`.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

pub mod domains;

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("target"))
}

/// Path of one of our node binaries; panics with the command to build it if it is missing.
pub fn bin(name: &str) -> PathBuf {
    let profile = if cfg!(debug_assertions) {
        "debug"
    } else {
        "release"
    };
    let path = target_dir().join(profile).join(name);
    assert!(
        path.exists(),
        "{} is missing: build the nodes first (`cargo build {}--workspace`, as README's test command does)",
        path.display(),
        if profile == "release" {
            "--release "
        } else {
            ""
        }
    );
    path
}

/// The peer venv's python: `$PIONEER_PEER_PY`, or `target/peer-venv/bin/python`.
pub fn peer_python() -> PathBuf {
    let path = std::env::var_os("PIONEER_PEER_PY")
        .map(PathBuf::from)
        .unwrap_or_else(|| target_dir().join("peer-venv/bin/python"));
    assert!(
        path.exists(),
        "the rclpy peer is missing at {}: run tests/peer/setup_venv.sh (README's test command does)",
        path.display()
    );
    path
}

/// A peer script under `tests/peer/`.
pub fn peer_script(name: &str) -> PathBuf {
    root().join("tests/peer").join(name)
}

/// A child process that is stopped when dropped: SIGINT first (a clean shutdown), SIGKILL
/// if it has not exited after 5 s. Its stderr is kept for the test's failure messages.
pub struct Proc {
    child: Option<Child>,
    label: String,
    stderr_path: PathBuf,
    _dir: tempfile::TempDir,
}

impl Proc {
    /// Spawns `program args` with `ROS_DOMAIN_ID=domain` (and `env`), stdout discarded
    /// unless `capture_stdout`, stderr to a temp file.
    pub fn spawn(
        label: &str,
        program: &Path,
        args: &[&str],
        domain: u16,
        env: &[(&str, &str)],
    ) -> Proc {
        let dir = tempfile::tempdir().expect("temp dir");
        let stderr_path = dir.path().join("stderr.txt");
        let stderr = std::fs::File::create(&stderr_path).expect("stderr file");
        let mut cmd = Command::new(program);
        cmd.args(args)
            .env("ROS_DOMAIN_ID", domain.to_string())
            .env("PYTHONUNBUFFERED", "1")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(stderr);
        for (k, v) in env {
            cmd.env(k, v);
        }
        let child = cmd
            .spawn()
            .unwrap_or_else(|e| panic!("spawn {}: {e}", program.display()));
        Proc {
            child: Some(child),
            label: label.to_owned(),
            stderr_path,
            _dir: dir,
        }
    }

    /// Spawns one of our nodes by binary name.
    pub fn node(name: &str, args: &[&str], domain: u16) -> Proc {
        Proc::spawn(name, &bin(name), args, domain, &[])
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.as_ref().map(Child::id).unwrap_or(0)
    }

    /// What the process has written to stderr so far.
    pub fn stderr(&self) -> String {
        std::fs::read_to_string(&self.stderr_path).unwrap_or_default()
    }

    /// Waits up to 20 s for `text` in the process's stderr; panics with what it said if not.
    pub fn wait_for_stderr(&self, text: &str) {
        let end = Instant::now() + Duration::from_secs(20);
        while !self.stderr().contains(text) {
            assert!(
                Instant::now() < end,
                "no '{text}' from {}:\n{}",
                self.label,
                self.stderr()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Whether it is still running.
    pub fn is_running(&mut self) -> bool {
        matches!(self.child.as_mut().map(Child::try_wait), Some(Ok(None)))
    }

    /// Sends `signal` (e.g. `"INT"`, `"TERM"`, `"KILL"`).
    pub fn signal(&self, signal: &str) {
        let _ = Command::new("kill")
            .args([&format!("-{signal}"), &self.pid().to_string()])
            .status();
    }

    /// Waits up to `timeout` for the process to exit by itself.
    pub fn wait_timeout(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let end = Instant::now() + timeout;
        let child = self.child.as_mut()?;
        loop {
            if let Ok(Some(status)) = child.try_wait() {
                return Some(status);
            }
            if Instant::now() >= end {
                return None;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// SIGINT, then waits up to 5 s (SIGKILL after that). Returns the exit status and
    /// whether it exited by itself in time.
    pub fn stop(&mut self) -> (Option<ExitStatus>, bool) {
        if !self.is_running() {
            return (
                self.child
                    .as_mut()
                    .and_then(|c| c.try_wait().ok().flatten()),
                true,
            );
        }
        self.signal("INT");
        if let Some(status) = self.wait_timeout(Duration::from_secs(5)) {
            return (Some(status), true);
        }
        self.signal("KILL");
        (self.wait_timeout(Duration::from_secs(5)), false)
    }

    /// A label for messages.
    pub fn label(&self) -> &str {
        &self.label
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.stop();
    }
}

/// What a finished process printed.
#[derive(Debug)]
pub struct Output {
    /// Exit status (None: killed at the timeout).
    pub status: Option<ExitStatus>,
    /// Standard output.
    pub stdout: String,
    /// Standard error.
    pub stderr: String,
}

impl Output {
    /// Whether it exited 0.
    pub fn success(&self) -> bool {
        self.status.is_some_and(|s| s.success())
    }

    /// The last stdout line parsed as JSON (the peer scripts' result line).
    pub fn json(&self) -> serde_json::Value {
        let line = self
            .stdout
            .lines()
            .rev()
            .find(|l| l.trim_start().starts_with('{'));
        line.and_then(|l| serde_json::from_str(l).ok())
            .unwrap_or_else(|| {
                panic!(
                    "no JSON result line in stdout:\n{}\nstderr:\n{}",
                    self.stdout, self.stderr
                )
            })
    }
}

/// Runs `program args` to completion (killed after `timeout`), capturing stdout and stderr.
pub fn run(
    program: &Path,
    args: &[&str],
    domain: u16,
    env: &[(&str, &str)],
    timeout: Duration,
) -> Output {
    let mut cmd = Command::new(program);
    cmd.args(args)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("PYTHONUNBUFFERED", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    for (k, v) in env {
        cmd.env(k, v);
    }
    let mut child = cmd
        .spawn()
        .unwrap_or_else(|e| panic!("spawn {}: {e}", program.display()));
    let mut out = child.stdout.take().expect("stdout");
    let mut err = child.stderr.take().expect("stderr");
    let out_t = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = out.read_to_string(&mut s);
        s
    });
    let err_t = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = err.read_to_string(&mut s);
        s
    });
    let end = Instant::now() + timeout;
    let status = loop {
        if let Ok(Some(s)) = child.try_wait() {
            break Some(s);
        }
        if Instant::now() >= end {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    Output {
        status,
        stdout: out_t.join().unwrap_or_default(),
        stderr: err_t.join().unwrap_or_default(),
    }
}

/// Runs a peer script `tests/peer/NAME` with the venv python.
pub fn run_peer(name: &str, args: &[&str], domain: u16, timeout: Duration) -> Output {
    let script = peer_script(name);
    let script = script.to_string_lossy().into_owned();
    let mut all = vec![script.as_str()];
    all.extend_from_slice(args);
    run(&peer_python(), &all, domain, &[], timeout)
}

/// Asserts a peer run passed, printing everything it said (and a node's log) if not.
pub fn assert_peer_ok(out: &Output, node: Option<&Proc>) {
    assert!(
        out.success(),
        "peer script failed ({:?})\n--- stdout\n{}\n--- stderr\n{}\n--- node {} stderr\n{}",
        out.status,
        out.stdout,
        out.stderr,
        node.map(Proc::label).unwrap_or("-"),
        node.map(Proc::stderr).unwrap_or_default()
    );
}
