//! The four-node physical loop through DDS at `real_time_factor = 0` with lockstep:
//! simulated seconds per wall second at a 100 Hz control rate
//! (`cargo bench -p sim --bench dds_loop`; needs `cargo build --release` of the four nodes).
//!
//! Starts `sim`, `sonar`, `odometry` and `velocity_controller` from `target/release` with
//! their params files (the three with `use_sim_time:=true`, as the launch set runs them),
//! sends one `/cmd_vel` (0.3 m/s, 0.3 rad/s: a 1 m circle; the controller's timeout off),
//! and reads the figure from the sim's own log: its lines carry wall-clock stamps and the
//! sim time of the first controller answer and of the shutdown. Also prints each node's
//! CPU share. Runs strict lockstep (delay 0) and pipelined (delay 1) in three set-ups:
//! 1. as started by hand: default discovery, the nodes free to run on any CPU;
//! 2. `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` (Jazzy's localhost-only discovery): the
//!    participants advertise loopback only, so rustdds no longer sends each ACKNACK twice
//!    (to the interface address and to loopback);
//! 3. as 2, with all four nodes pinned to one CPU (`taskset -c N`, as a user would start
//!    the launch script). The lockstep loop is a chain of wake-ups (sim → odometry →
//!    controller → sim, each through a DDS participant thread); on a virtual machine whose
//!    idle vCPUs halt, every wake-up that crosses to the other core costs tens of
//!    microseconds, so one core runs the chain faster than two.
//!
//! `ROS_DOMAIN_ID` (default 49) and `DDS_LOOP_SECONDS` (wall seconds per run, default 15)
//! can be set in the environment.
//!
//! With `DDS_LOOP_VIZ=1` it measures the cost of watching instead (issue 16): each of the
//! LOCALHOST set-ups (delay 0) runs alternately without and with the `viz` bridge and one
//! Foxglove client subscribed to every channel (`tests/peer/viz_subscribe_all.py` in the
//! peer venv), `DDS_LOOP_VIZ_PAIRS` pairs (default 3), and prints the added wall time per
//! simulated second between the medians.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::anyhow;
use msgs::Twist;
use node_runtime::DiscoveryRange;
use node_runtime::qos;
use node_runtime::ros2_client::{MessageTypeName, Name, NodeName, NodeOptions};

const NODES: [&str; 4] = ["sim", "sonar", "odometry", "velocity_controller"];
const DEFAULT_DOMAIN: u16 = 49;
const DEFAULT_SECONDS: u64 = 15;
const CLK_TCK: f64 = 100.0;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn binary(name: &str) -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("target"));
    let path = target.join("release").join(name);
    assert!(
        path.exists(),
        "{} is missing: cargo build --release -p sim -p sonar -p odometry -p velocity_controller",
        path.display()
    );
    path
}

/// How the four nodes are started.
#[derive(Clone, Copy)]
struct Setup {
    range: DiscoveryRange,
    /// A CPU for `taskset -c`, or `None` to leave the nodes unpinned.
    pin: Option<u32>,
    /// Also run the viz bridge on this port with one client subscribed to everything
    /// (both unpinned: they are not part of the loop).
    viz_port: Option<u16>,
    /// With `viz_port`: also the Foxglove client (without it the bridge's DDS readers take
    /// every sample and nothing goes out on the WebSocket).
    viz_client: bool,
}

impl Setup {
    fn range_name(&self) -> &'static str {
        match self.range {
            DiscoveryRange::Subnet => "SUBNET",
            DiscoveryRange::Localhost => "LOCALHOST",
        }
    }

    fn describe(&self) -> String {
        let pin = match self.pin {
            Some(cpu) => format!("pinned to CPU {cpu}"),
            None => "unpinned".to_string(),
        };
        let viz = match (self.viz_port, self.viz_client) {
            (Some(_), true) => ", with viz + 1 client subscribed to everything",
            (Some(_), false) => ", with viz and no client",
            (None, _) => "",
        };
        format!("discovery {}, {pin}{viz}", self.range_name())
    }
}

struct Run {
    children: Vec<Child>,
    sim_log: PathBuf,
    _dir: tempfile::TempDir,
}

impl Run {
    fn start(domain: u16, delay_periods: u32, setup: Setup) -> Run {
        let dir = tempfile::tempdir().expect("temp dir");
        let sim_log = dir.path().join("sim.log");
        let mut children = Vec::new();
        for name in NODES {
            let params = root().join(format!("params/{name}.yaml"));
            let mut args: Vec<String> = vec![
                "--ros-args".into(),
                "--params-file".into(),
                params.to_string_lossy().into_owned(),
            ];
            let extra: Vec<String> = match name {
                "sim" => vec![
                    "real_time_factor:=0.0".into(),
                    "lockstep:=true".into(),
                    format!("lockstep_delay_periods:={delay_periods}"),
                ],
                "velocity_controller" => {
                    vec!["use_sim_time:=true".into(), "cmd_vel_timeout_s:=0.0".into()]
                }
                _ => vec!["use_sim_time:=true".into()],
            };
            for e in extra {
                args.extend(["-p".into(), e]);
            }
            let log = std::fs::File::create(dir.path().join(format!("{name}.log"))).expect("log");
            let mut command = match setup.pin {
                Some(cpu) => {
                    let mut c = Command::new("taskset");
                    c.arg("-c").arg(cpu.to_string()).arg(binary(name));
                    c
                }
                None => Command::new(binary(name)),
            };
            command.args(&args);
            children.push(spawn_on_domain(&mut command, domain, setup, log));
        }
        if let Some(port) = setup.viz_port {
            children.extend(start_viz(domain, port, setup, dir.path()));
        }
        Run {
            children,
            sim_log,
            _dir: dir,
        }
    }

    fn sim_log(&self) -> String {
        std::fs::read_to_string(&self.sim_log).unwrap_or_default()
    }

    fn cpu_ticks(&self) -> Vec<f64> {
        self.children
            .iter()
            .map(|c| {
                let stat =
                    std::fs::read_to_string(format!("/proc/{}/stat", c.id())).unwrap_or_default();
                // Fields after the ")" of the command name: utime and stime are 14 and 15.
                let rest = stat.rsplit(')').next().unwrap_or("");
                let f: Vec<&str> = rest.split_whitespace().collect();
                let get = |i: usize| f.get(i).and_then(|s| s.parse::<f64>().ok()).unwrap_or(0.0);
                get(11) + get(12)
            })
            .collect()
    }

    /// SIGINT to the sim first (so its last line is written while the loop still runs),
    /// then to the others; SIGKILL whatever has not exited after 5 s.
    fn stop(&mut self) {
        for mut c in self.children.drain(..) {
            let _ = Command::new("kill")
                .args(["-INT", &c.id().to_string()])
                .status();
            let end = Instant::now() + Duration::from_secs(5);
            while Instant::now() < end && !matches!(c.try_wait(), Ok(Some(_))) {
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

impl Drop for Run {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Starts `command` on `domain` with the set-up's discovery range, stderr to `log`.
fn spawn_on_domain(command: &mut Command, domain: u16, setup: Setup, log: std::fs::File) -> Child {
    command
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", setup.range_name())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(log)
        .spawn()
        .unwrap_or_else(|e| panic!("spawn {:?}: {e}", command.get_program()))
}

/// The viz bridge on `port` (with its params file, on sim time) and one client subscribed
/// to every channel.
fn start_viz(domain: u16, port: u16, setup: Setup, dir: &Path) -> Vec<Child> {
    // (without a client when `setup.viz_client` is false)
    let params = root().join("params/viz.yaml");
    let log = std::fs::File::create(dir.join("viz.log")).expect("log");
    let mut command = Command::new(binary("viz"));
    command
        .args(["--ros-args", "--params-file"])
        .arg(&params)
        .args(["-p", "use_sim_time:=true", "-p", &format!("port:={port}")]);
    let viz = spawn_on_domain(&mut command, domain, setup, log);
    if !setup.viz_client {
        return vec![viz];
    }
    let python = root().join("target/peer-venv/bin/python");
    assert!(
        python.exists(),
        "{} is missing: run tests/peer/setup_venv.sh",
        python.display()
    );
    let client = Command::new(python)
        .arg(root().join("tests/peer/viz_subscribe_all.py"))
        .arg(port.to_string())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("spawn the Foxglove client");
    vec![viz, client]
}

/// `(wall stamp [s], sim time [s])` of the sim's log line containing `marker`.
fn log_point(log: &str, marker: &str) -> Option<(f64, f64)> {
    let line = log.lines().find(|l| l.contains(marker))?;
    let wall: f64 = line.split(['[', ']']).nth(3)?.parse().ok()?;
    let sim: f64 = line
        .split("sim time ")
        .nth(1)?
        .split_whitespace()
        .next()?
        .parse()
        .ok()?;
    Some((wall, sim))
}

fn drive(domain: u16, range: DiscoveryRange) -> anyhow::Result<()> {
    let ctx = node_runtime::new_context(domain, range)?;
    let name = NodeName::new("/", "dds_loop_bench").map_err(|e| anyhow!("{e:?}"))?;
    let mut node = ctx
        .new_node(name, NodeOptions::new().enable_rosout(false))
        .map_err(|e| anyhow!("{e:?}"))?;
    let topic = node
        .create_topic(
            &Name::new("/", "cmd_vel").map_err(|e| anyhow!("{e:?}"))?,
            MessageTypeName::new("geometry_msgs", "Twist"),
            &qos::reliable(10),
        )
        .map_err(|e| anyhow!("{e:?}"))?;
    let publisher = node
        .create_publisher::<Twist>(&topic, Some(qos::reliable(10)))
        .map_err(|e| anyhow!("{e:?}"))?;
    // Reliable, but discovery takes a moment: repeat for a second (the timeout is off, so
    // the last one stays in force).
    for _ in 0..20 {
        publisher
            .publish(Twist::planar(0.3, 0.3))
            .map_err(|e| anyhow!("{e:?}"))?;
        std::thread::sleep(Duration::from_millis(50));
    }
    Ok(())
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Simulated seconds per wall second of one run.
fn measure(domain: u16, seconds: u64, delay_periods: u32, setup: Setup) -> f64 {
    let mut run = Run::start(domain, delay_periods, setup);
    let end = Instant::now() + Duration::from_secs(60);
    while !run.sim_log().contains("velocity controller answered") {
        assert!(
            Instant::now() < end,
            "the loop never closed:\n{}",
            run.sim_log()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    if let Err(e) = drive(domain, setup.range) {
        eprintln!("dds_loop: could not send /cmd_vel ({e}); measuring the robot at rest");
    }
    let cpu0 = run.cpu_ticks();
    std::thread::sleep(Duration::from_secs(seconds));
    let cpu1 = run.cpu_ticks();
    run.stop();
    let log = run.sim_log();
    let (Some(a), Some(b)) = (
        log_point(&log, "velocity controller answered"),
        log_point(&log, "stopped at sim time"),
    ) else {
        panic!("sim log lacks its start or end line:\n{log}");
    };
    let rate = (b.1 - a.1) / (b.0 - a.0);
    let cpu: Vec<String> = NODES
        .iter()
        .chain(&["viz", "client"])
        .zip(cpu0.iter().zip(&cpu1))
        .map(|(n, (t0, t1))| format!("{n} {:.0} %", (t1 - t0) / CLK_TCK / seconds as f64 * 100.0))
        .collect();
    println!(
        "four-node DDS loop, {}, rtf 0, lockstep delay {delay_periods}, 100 Hz control: {:.1} sim s in {:.1} wall s = {rate:.1}x real time ({:.0} control periods/s); CPU: {}",
        setup.describe(),
        b.1 - a.1,
        b.0 - a.0,
        rate * 100.0,
        cpu.join(", ")
    );
    rate
}

fn main() {
    let domain = std::env::var("ROS_DOMAIN_ID")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(DEFAULT_DOMAIN);
    let seconds = std::env::var("DDS_LOOP_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(DEFAULT_SECONDS);
    // `cargo bench` passes `--bench`; nothing else is read from the command line.
    let cpu = node_runtime::cpu::first_allowed_cpu();
    if cpu.is_none() {
        eprintln!("dds_loop: cannot read this process's CPU list; the pinned runs are skipped");
    }
    let plain = |range, pin| Setup {
        range,
        pin,
        viz_port: None,
        viz_client: false,
    };
    if std::env::var("DDS_LOOP_VIZ").is_ok_and(|v| v == "1") {
        let mut setups = vec![plain(DiscoveryRange::Localhost, None)];
        setups.extend(cpu.map(|c| plain(DiscoveryRange::Localhost, Some(c))));
        // Alternating pairs, medians: on a shared machine the loop's own speed drifts
        // between runs by more than the bridge costs.
        let pairs: usize = std::env::var("DDS_LOOP_VIZ_PAIRS")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(3);
        for setup in setups {
            let watched = Setup {
                viz_port: Some(18_765),
                viz_client: true,
                ..setup
            };
            // The bridge's DDS readers alone: it takes every sample, no client gets any.
            let bridged = Setup {
                viz_client: false,
                ..watched
            };
            let (mut without, mut with, mut readers) = (Vec::new(), Vec::new(), Vec::new());
            for _ in 0..pairs.max(1) {
                without.push(measure(domain, seconds, 0, setup));
                readers.push(measure(domain, seconds, 0, bridged));
                with.push(measure(domain, seconds, 0, watched));
            }
            let (a, r, b) = (
                median(&mut without),
                median(&mut readers),
                median(&mut with),
            );
            // Wall time per simulated second grows by without / with − 1.
            println!(
                "viz overhead, {}: median of {} runs each {a:.1}x → {r:.1}x (bridge, no client: {:+.1} % wall time) → {b:.1}x real time (one client subscribed to all: {:+.1} % wall time)",
                setup.describe(),
                without.len(),
                (a / r - 1.0) * 100.0,
                (a / b - 1.0) * 100.0
            );
        }
        return;
    }
    let mut setups = vec![
        plain(DiscoveryRange::Subnet, None),
        plain(DiscoveryRange::Localhost, None),
    ];
    if let Some(cpu) = cpu {
        setups.push(plain(DiscoveryRange::Localhost, Some(cpu)));
    }
    for setup in setups {
        for delay in [0, 1] {
            measure(domain, seconds, delay, setup);
        }
    }
}
