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

/// `params/NODE.yaml` of the workspace, as a command-line argument.
pub fn params_file(node: &str) -> String {
    root()
        .join("params")
        .join(format!("{node}.yaml"))
        .display()
        .to_string()
}

/// The sim with its arm (`params/arm.yaml`), in `arm_lockstep` or not, at real-time factor
/// `rtf`.
pub fn arm_sim(domain: u16, lockstep: bool, rtf: &str) -> Proc {
    let arm_file = format!("arm_params_file:={}", params_file("arm"));
    let lockstep = format!("arm_lockstep:={lockstep}");
    let rtf = format!("real_time_factor:={rtf}");
    let sim_params = params_file("sim");
    Proc::node(
        "sim",
        &[
            "--ros-args",
            "--params-file",
            &sim_params,
            "-p",
            "arm_enabled:=true",
            "-p",
            &arm_file,
            "-p",
            &lockstep,
            "-p",
            &rtf,
        ],
        domain,
    )
}

/// Runs `policy_executor` in arm mode for `episodes` episodes of `policy` with `goal`, to
/// completion or `timeout`; returns its output.
pub fn arm_executor(
    policy: &Path,
    goal: &str,
    episodes: u32,
    domain: u16,
    timeout: Duration,
) -> Output {
    let exec_params = params_file("policy_executor");
    let policy_files = format!("policy_files:=[{}]", policy.display());
    let goal = format!("arm_goal:={goal}");
    let episodes = format!("arm_episodes:={episodes}");
    let arm_file = format!("arm_params_file:={}", params_file("arm"));
    run(
        &bin("policy_executor"),
        &[
            "--ros-args",
            "--params-file",
            &exec_params,
            "-p",
            "task:=arm",
            "-p",
            &policy_files,
            "-p",
            &goal,
            "-p",
            &episodes,
            "-p",
            &arm_file,
        ],
        domain,
        &[],
        timeout,
    )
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

/// Starts the navigation loop's five nodes as `run` gives them (`pioneer_graph::nav`, the
/// one description of the set that executor_eval and its in-process runner use too), the
/// sim on `map`, on `domain`, in the set's start order. In lockstep the sim starts 2 s after
/// the others, as in executor_eval's runs: its first period then finds every subscription
/// matched.
pub fn start_loop(run: &pioneer_graph::nav::NavRun, map: Option<&Path>, domain: u16) -> Vec<Proc> {
    let mut set = Vec::new();
    for n in run.loop_nodes(map) {
        if n.node == "sim" && run.in_lockstep() {
            std::thread::sleep(Duration::from_secs(2));
        }
        let args: Vec<&str> = n.argv.iter().map(String::as_str).collect();
        set.push(Proc::node(n.node, &args, domain));
    }
    set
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

    /// Renames the process in messages (e.g. `robot1/sim` for one of several sims).
    pub fn set_label(&mut self, label: &str) {
        label.clone_into(&mut self.label);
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

/// Stops a `recorder record` process and asserts it exited cleanly (status 0 after SIGINT).
pub fn stop_recorder(recorder: &mut Proc) {
    let (status, clean) = recorder.stop();
    assert!(
        clean && status.is_some_and(|s| s.success()),
        "recorder: {}",
        recorder.stderr()
    );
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

/// A network namespace of the test's own with only loopback (up, multicast on), removed when
/// dropped. Its only path is loopback (MTU 65536), so DDS samples up to 64 kB go out as one
/// datagram; processes started with [`NetNs::spawn`] or [`NetNs::run`] live in it.
pub struct NetNs {
    name: String,
}

impl NetNs {
    /// Makes namespace `pioneer_<tag>_<pid>`; panics with `ip`'s message if that fails
    /// (the tests run as root, as CI does).
    pub fn new(tag: &str) -> NetNs {
        let ns = NetNs::bare(&format!("pioneer_{tag}_{}", std::process::id()));
        ip(&["-n", &ns.name, "link", "set", "lo", "multicast", "on"]);
        ip(&["-n", &ns.name, "route", "add", "224.0.0.0/4", "dev", "lo"]);
        ns
    }

    /// Namespace `name` (made anew) with loopback up and nothing else.
    fn bare(name: &str) -> NetNs {
        let _ = Command::new("ip").args(["netns", "del", name]).output();
        ip(&["netns", "add", name]);
        ip(&["-n", name, "link", "set", "lo", "up"]);
        NetNs {
            name: name.to_owned(),
        }
    }

    fn wrapped<'a>(&'a self, program: &'a Path, args: &[&'a str]) -> Vec<&'a str> {
        let mut all = vec!["netns", "exec", self.name.as_str()];
        all.push(program.to_str().expect("utf-8 path"));
        all.extend_from_slice(args);
        all
    }

    /// [`Proc::spawn`] inside the namespace (`ip netns exec` execs the program, so the
    /// process is the program itself and signals reach it).
    pub fn spawn(&self, label: &str, program: &Path, args: &[&str], domain: u16) -> Proc {
        Proc::spawn(
            label,
            Path::new("ip"),
            &self.wrapped(program, args),
            domain,
            &[],
        )
    }

    /// [`run_peer`] inside the namespace.
    pub fn run_peer(&self, name: &str, args: &[&str], domain: u16, timeout: Duration) -> Output {
        let python = peer_python();
        let script = peer_script(name);
        let script = script.to_string_lossy().into_owned();
        let mut all = vec![script.as_str()];
        all.extend_from_slice(args);
        run(
            Path::new("ip"),
            &self.wrapped(&python, &all),
            domain,
            &[],
            timeout,
        )
    }
}

impl Drop for NetNs {
    fn drop(&mut self) {
        let _ = Command::new("ip")
            .args(["netns", "del", &self.name])
            .output();
    }
}

/// Runs `ip ARGS`; panics with its message if it fails (the tests run as root, as CI does).
fn ip(args: &[&str]) {
    let o = Command::new("ip")
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("ip {args:?}: {e}"));
    assert!(
        o.status.success(),
        "ip {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Two hosts joined by one Ethernet link: network namespaces "robot" (10.77.0.1) and "base"
/// (10.77.0.2) of the test's own, each with loopback and one end of a veth pair (MTU 1500,
/// multicast routed onto it, so DDS discovery crosses it as between two machines on a
/// switch). [`Link::drop_udp`] makes the link lossy with nftables (`numgen random`, as
/// `tc netem` is not available here), in both directions. Removed when dropped.
pub struct Link {
    robot: NetNs,
    base: NetNs,
}

/// The nftables table the link's drop rules live in (one per namespace).
const NFT_TABLE: &str = "pioneer_link";

impl Link {
    /// Makes the two namespaces (`pioneer_<tag>r_<pid>`, `pioneer_<tag>b_<pid>`) and the link.
    pub fn new(tag: &str) -> Link {
        let make = |side: &str| NetNs::bare(&format!("pioneer_{tag}{side}_{}", std::process::id()));
        let (robot, base) = (make("r"), make("b"));
        // Created inside the namespaces, so the names never meet another test's.
        ip(&[
            "-n",
            &robot.name,
            "link",
            "add",
            "link0",
            "type",
            "veth",
            "peer",
            "name",
            "link0",
            "netns",
            &base.name,
        ]);
        for (ns, addr) in [(&robot, "10.77.0.1/24"), (&base, "10.77.0.2/24")] {
            ip(&["-n", &ns.name, "addr", "add", addr, "dev", "link0"]);
            ip(&[
                "-n",
                &ns.name,
                "link",
                "set",
                "link0",
                "up",
                "multicast",
                "on",
            ]);
            ip(&[
                "-n",
                &ns.name,
                "route",
                "add",
                "224.0.0.0/4",
                "dev",
                "link0",
            ]);
        }
        Link { robot, base }
    }

    /// The robot's side.
    pub fn robot(&self) -> &NetNs {
        &self.robot
    }

    /// The base station's side.
    pub fn base(&self) -> &NetNs {
        &self.base
    }

    /// Drops `percent` % of the UDP datagrams that arrive over the link, on both sides
    /// (0 restores a perfect link, 100 cuts it). Each call replaces the previous rule.
    pub fn drop_udp(&self, percent: u32) {
        for ns in [&self.robot, &self.base] {
            let _ = nft(&ns.name, &["delete", "table", "inet", NFT_TABLE]);
            if percent == 0 {
                continue;
            }
            nft(&ns.name, &["add", "table", "inet", NFT_TABLE]).expect("nft table");
            nft(
                &ns.name,
                &[
                    "add", "chain", "inet", NFT_TABLE, "input", "{", "type", "filter", "hook",
                    "input", "priority", "0", ";", "}",
                ],
            )
            .expect("nft chain");
            let rule = if percent >= 100 {
                vec![
                    "iifname", "link0", "meta", "l4proto", "udp", "counter", "drop",
                ]
            } else {
                vec![
                    "iifname", "link0", "meta", "l4proto", "udp", "numgen", "random", "mod", "100",
                    "<", "PERCENT", "counter", "drop",
                ]
            };
            let pct = percent.to_string();
            let rule: Vec<&str> = rule
                .into_iter()
                .map(|w| if w == "PERCENT" { pct.as_str() } else { w })
                .collect();
            let mut args = vec!["add", "rule", "inet", NFT_TABLE, "input"];
            args.extend(rule);
            nft(&ns.name, &args).expect("nft rule");
        }
    }

    /// UDP datagrams dropped so far by [`Link::drop_udp`]'s current rules, both sides.
    pub fn dropped_packets(&self) -> u64 {
        [&self.robot, &self.base]
            .iter()
            .filter_map(|ns| nft(&ns.name, &["list", "table", "inet", NFT_TABLE]).ok())
            .map(|listing| {
                listing
                    .split_whitespace()
                    .skip_while(|w| *w != "packets")
                    .nth(1)
                    .and_then(|n| n.parse::<u64>().ok())
                    .unwrap_or(0)
            })
            .sum()
    }
}

/// `nft ARGS` inside namespace `ns`: its stdout, or what it said on failure.
fn nft(ns: &str, args: &[&str]) -> Result<String, String> {
    let o = Command::new("ip")
        .args(["netns", "exec", ns, "nft"])
        .args(args)
        .output()
        .map_err(|e| format!("nft: {e} (install Debian's nftables; tests/run_all.sh does)"))?;
    if o.status.success() {
        Ok(String::from_utf8_lossy(&o.stdout).into_owned())
    } else {
        Err(String::from_utf8_lossy(&o.stderr).into_owned())
    }
}

/// Trains a task-1 policy for the default 10 × 10 grid into `dir/task1.policy` (a few
/// seconds) and returns its path.
pub fn train_task1(dir: &Path) -> PathBuf {
    let out = dir.join("task1.policy");
    let o = run(
        &bin("q_trainer"),
        &[
            "train",
            "--task",
            "task1",
            "--grid",
            "10",
            "--out",
            out.to_str().unwrap_or_default(),
        ],
        0,
        &[],
        Duration::from_secs(120),
    );
    assert!(o.success(), "q_trainer: {}", o.stderr);
    out
}

/// Every process's stderr, each under a `--- label` line: what a failed node-set test shows.
pub fn stderr_of<'a>(procs: impl IntoIterator<Item = &'a Proc>) -> String {
    procs
        .into_iter()
        .map(|p| format!("--- {}\n{}", p.label(), p.stderr()))
        .collect()
}

/// The message count of `topic` in `recorder info`'s output, `None` when the bag has no such
/// topic. The layout is `ros2 bag info`'s: names padded to the longest
/// (`Topic: /cmd_vel   | Type: … | Count: 80 | …`).
pub fn bag_info_count(info: &str, topic: &str) -> Option<u64> {
    let line = info.lines().find(|l| {
        l.split("Topic: ")
            .nth(1)
            .and_then(|rest| rest.split_whitespace().next())
            == Some(topic)
    })?;
    line.split("Count: ")
        .nth(1)
        .and_then(|r| r.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|c| c.parse().ok())
}
