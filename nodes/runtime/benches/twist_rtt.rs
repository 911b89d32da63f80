//! Twist round trip through DDS: our node ↔ our node, our node ↔ rclpy (both ways) and
//! rclpy ↔ rclpy, measured in the same run (`cargo bench -p node_runtime --bench twist_rtt`;
//! needs the rclpy peer venv, `tests/peer/setup_venv.sh`).
//!
//! A pinger publishes a geometry_msgs/Twist on `cmd_vel` (linear.x = sequence number), an
//! echo node republishes it on `cmd_vel_echo`, and the pinger sends the next one when it is
//! back: one message in flight, reliable keep-last-10 (DESIGN.md's `/cmd_vel` QoS). Each
//! side is its own process, written as a user of its library writes it: ours on
//! `node_runtime` (this file, re-run as `twist_rtt ping|echo`), rclpy's with subscription
//! callbacks (`tests/peer/twist_rtt.py`). After a warm-up the pinger times `COUNT` round
//! trips and reports p50, p99, mean and max.
//!
//! Three set-ups: default discovery, `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` (both ends),
//! and LOCALHOST with both processes pinned to one CPU (`taskset -c N`): on this virtual
//! machine a wake-up that crosses to the other core costs tens of microseconds (see
//! `nodes/sim/benches/dds_loop.rs`), and a round trip is a chain of such wake-ups.
//!
//! Environment: `TWIST_RTT_COUNT` (timed round trips per pair, default 5000),
//! `TWIST_RTT_WARMUP` (default 500), `TWIST_RTT_DOMAIN` (first of the 12 domains used,
//! default 200), `PIONEER_PEER_PY` (the venv python, default `target/peer-venv/bin/python`).

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail};
use msgs::Twist;
use node_runtime::futures::{FutureExt, StreamExt, select};
use node_runtime::{Invalid, NodeParams, NodeRuntime, qos, smol};
use serde::{Deserialize, Serialize};

/// A round trip not back within this long counts as lost and is sent again.
const LOST_AFTER: Duration = Duration::from_secs(1);
/// Give up if the peer has not answered at all within this long.
const DISCOVERY: Duration = Duration::from_secs(30);

/// The bench nodes have no parameters of their own.
#[derive(Serialize, Deserialize, Clone, Debug, Default)]
#[serde(deny_unknown_fields)]
struct NoParams {}

impl NodeParams for NoParams {
    fn validate(&self) -> Result<(), Invalid> {
        Ok(())
    }
}

/// Republishes every Twist from `cmd_vel` on `cmd_vel_echo` until SIGINT.
fn echo() -> anyhow::Result<()> {
    let mut node = NodeRuntime::<NoParams>::from_env("twist_rtt_echo");
    let sub = node.subscription::<Twist>("cmd_vel", qos::reliable(10))?;
    let publisher = node.publisher::<Twist>("cmd_vel_echo", qos::reliable(10))?;
    let shutdown = node.shutdown().clone();
    smol::block_on(async {
        let mut twists = Box::pin(sub.stream());
        loop {
            select! {
                m = twists.select_next_some() => publisher.publish(m?)?,
                () = shutdown.wait().fuse() => return Ok(()),
            }
        }
    })
}

/// Round-trip figures in microseconds.
#[derive(Debug, Serialize, Deserialize)]
struct Figures {
    n: usize,
    lost: usize,
    p50_us: f64,
    p99_us: f64,
    mean_us: f64,
    max_us: f64,
    /// From the ping process's start to the first echo back [ms]: participant, discovery
    /// (and, secured, authentication and key exchange with the echo's participant).
    startup_ms: f64,
}

impl Figures {
    fn from_rtts(mut us: Vec<f64>, lost: usize, startup_ms: f64) -> Figures {
        us.sort_by(f64::total_cmp);
        let at = |q: f64| us[((q * us.len() as f64) as usize).min(us.len() - 1)];
        Figures {
            n: us.len(),
            lost,
            p50_us: at(0.50),
            p99_us: at(0.99),
            mean_us: us.iter().sum::<f64>() / us.len() as f64,
            max_us: us[us.len() - 1],
            startup_ms,
        }
    }
}

/// Times `count` round trips after `warmup`; prints the figures as one JSON line.
fn ping(count: usize, warmup: usize, process_start: Instant) -> anyhow::Result<()> {
    let mut node = NodeRuntime::<NoParams>::from_env("twist_rtt_ping");
    let sub = node.subscription::<Twist>("cmd_vel_echo", qos::reliable(10))?;
    let publisher = node.publisher::<Twist>("cmd_vel", qos::reliable(10))?;
    let send = |seq: usize| publisher.publish(Twist::planar(seq as f64, 0.0));
    let (rtts, lost, startup) = smol::block_on(async {
        // Made once: a stream registers with the DDS reader once, not per message.
        let mut echoes = Box::pin(sub.stream());
        // Discovery: probe with sequence 0 until it comes back.
        let started = Instant::now();
        'probe: loop {
            send(0)?;
            let mut wait = FutureExt::fuse(smol::Timer::after(Duration::from_millis(100)));
            loop {
                select! {
                    m = echoes.select_next_some() => if m?.linear.x == 0.0 { break 'probe },
                    _ = wait => break,
                }
            }
            if started.elapsed() > DISCOVERY {
                bail!("no answer on cmd_vel_echo");
            }
        }
        let startup = process_start.elapsed();
        let (mut rtts, mut lost) = (Vec::with_capacity(count), 0);
        for seq in 1..=warmup + count {
            let mut sent = Instant::now();
            send(seq)?;
            loop {
                let mut wait = FutureExt::fuse(smol::Timer::after(LOST_AFTER));
                select! {
                    m = echoes.select_next_some() => {
                        let back = Instant::now();
                        if m?.linear.x == seq as f64 {
                            if seq > warmup {
                                rtts.push((back - sent).as_secs_f64() * 1e6);
                            }
                            break;
                        }
                    }
                    _ = wait => {
                        lost += 1;
                        sent = Instant::now();
                        send(seq)?;
                    }
                }
            }
        }
        anyhow::Ok((rtts, lost, startup))
    })?;
    let figures = Figures::from_rtts(rtts, lost, startup.as_secs_f64() * 1e3);
    println!("{}", serde_json::to_string(&figures)?);
    Ok(())
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn peer_python() -> PathBuf {
    std::env::var_os("PIONEER_PEER_PY")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("target/peer-venv/bin/python"))
}

#[derive(Clone, Copy, PartialEq)]
enum Side {
    Ours,
    Rclpy,
}

impl Side {
    fn name(self) -> &'static str {
        match self {
            Side::Ours => "ours",
            Side::Rclpy => "rclpy",
        }
    }

    /// The command for this side's `ping COUNT WARMUP` or `echo`.
    fn command(self, args: &[String], setup: Setup, domain: u16) -> Command {
        let (program, mut all) = match self {
            Side::Ours => (
                std::env::current_exe().unwrap_or_else(|_| PathBuf::from("twist_rtt")),
                Vec::new(),
            ),
            Side::Rclpy => (
                peer_python(),
                vec![
                    root()
                        .join("tests/peer/twist_rtt.py")
                        .to_string_lossy()
                        .into_owned(),
                ],
            ),
        };
        all.extend_from_slice(args);
        let mut cmd = match setup.pin {
            Some(cpu) => {
                let mut c = Command::new("taskset");
                c.arg("-c").arg(cpu.to_string()).arg(program);
                c
            }
            None => Command::new(program),
        };
        cmd.args(all)
            .env("ROS_DOMAIN_ID", domain.to_string())
            .env_remove("ROS_LOCALHOST_ONLY")
            .stdin(Stdio::null());
        if setup.localhost {
            cmd.env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST");
        } else {
            cmd.env_remove("ROS_AUTOMATIC_DISCOVERY_RANGE");
        }
        cmd
    }
}

#[derive(Clone, Copy)]
struct Setup {
    localhost: bool,
    pin: Option<u32>,
}

impl Setup {
    fn describe(self) -> String {
        let range = if self.localhost {
            "LOCALHOST"
        } else {
            "default discovery"
        };
        match self.pin {
            Some(cpu) => format!("{range}, both on CPU {cpu}"),
            None => format!("{range}, unpinned"),
        }
    }
}

/// An echo process, stopped with SIGINT (then SIGKILL) when dropped.
struct EchoProc(Child);

impl Drop for EchoProc {
    fn drop(&mut self) {
        let _ = Command::new("kill")
            .args(["-INT", &self.0.id().to_string()])
            .status();
        let end = Instant::now() + Duration::from_secs(5);
        while Instant::now() < end {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn measure(
    ping_side: Side,
    echo_side: Side,
    setup: Setup,
    domain: u16,
    count: usize,
    warmup: usize,
) -> anyhow::Result<Figures> {
    let echo = echo_side
        .command(&["echo".to_owned()], setup, domain)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|e| anyhow!("echo ({}): {e}", echo_side.name()))?;
    let _echo = EchoProc(echo);
    let out = ping_side
        .command(
            &["ping".to_owned(), count.to_string(), warmup.to_string()],
            setup,
            domain,
        )
        .stderr(Stdio::piped())
        .output()
        .map_err(|e| anyhow!("ping ({}): {e}", ping_side.name()))?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout
        .lines()
        .rev()
        .find(|l| l.starts_with('{'))
        .ok_or_else(|| {
            anyhow!(
                "ping ({}) printed no figures ({}): {}",
                ping_side.name(),
                out.status,
                String::from_utf8_lossy(&out.stderr)
            )
        })?;
    serde_json::from_str(line).map_err(|e| anyhow!("ping output {line}: {e}"))
}

fn env_or<T: std::str::FromStr>(key: &str, default: T) -> T {
    std::env::var(key)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn orchestrate() {
    let count = env_or("TWIST_RTT_COUNT", 5000usize);
    let warmup = env_or("TWIST_RTT_WARMUP", 500usize);
    let mut domain = env_or("TWIST_RTT_DOMAIN", 200u16);
    let py = peer_python();
    assert!(
        py.exists(),
        "the rclpy peer is missing at {}: run tests/peer/setup_venv.sh (or set PIONEER_PEER_PY)",
        py.display()
    );
    let mut setups = vec![
        Setup {
            localhost: false,
            pin: None,
        },
        Setup {
            localhost: true,
            pin: None,
        },
    ];
    if let Some(cpu) = node_runtime::cpu::first_allowed_cpu() {
        setups.push(Setup {
            localhost: true,
            pin: Some(cpu),
        });
    }
    // Under ROS_SECURITY_ENABLE=true (inherited by both ends, security.rs) only ours ↔ ours:
    // the pip Fast DDS has no DDS Security, so rclpy cannot join a secured domain.
    let secured = std::env::var("ROS_SECURITY_ENABLE").as_deref() == Ok("true");
    let all_pairs = [
        (Side::Ours, Side::Ours),
        (Side::Ours, Side::Rclpy),
        (Side::Rclpy, Side::Ours),
        (Side::Rclpy, Side::Rclpy),
    ];
    let pairs = if secured {
        &all_pairs[..1]
    } else {
        &all_pairs[..]
    };
    println!(
        "Twist round trip, {count} timed after {warmup} warm-up, one in flight, reliable keep-last-10{}",
        if secured {
            " (secured: ROS_SECURITY_ENABLE=true)"
        } else {
            ""
        }
    );
    println!(
        "| set-up | ping → echo | p50 [µs] | p99 [µs] | mean [µs] | max [µs] | resent | start-up [ms] |\n| --- | --- | --- | --- | --- | --- | --- | --- |"
    );
    for setup in setups {
        for &(ping_side, echo_side) in pairs {
            let pair = format!("{} → {}", ping_side.name(), echo_side.name());
            match measure(ping_side, echo_side, setup, domain, count, warmup) {
                Ok(f) => println!(
                    "| {} | {pair} | {:.0} | {:.0} | {:.0} | {:.0} | {} | {:.0} |",
                    setup.describe(),
                    f.p50_us,
                    f.p99_us,
                    f.mean_us,
                    f.max_us,
                    f.lost,
                    f.startup_ms
                ),
                Err(e) => println!("| {} | {pair} | failed: {e} |", setup.describe()),
            }
            domain += 1;
        }
    }
}

fn main() {
    let process_start = Instant::now();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("echo") => echo(),
        Some("ping") => {
            let n = |i: usize| args.get(i).and_then(|a| a.parse::<usize>().ok());
            match (n(1), n(2)) {
                (Some(count), Some(warmup)) if count > 0 => ping(count, warmup, process_start),
                _ => Err(anyhow!("usage: twist_rtt ping COUNT WARMUP")),
            }
        }
        // `cargo bench` passes `--bench` (and any filter): run the whole table.
        _ => {
            orchestrate();
            Ok(())
        }
    };
    if let Err(e) = result {
        eprintln!("twist_rtt: error: {e}");
        std::process::exit(1);
    }
}
