//! `recorder record|info|play|reindex`: rosbag2 (Jazzy) MCAP bags from and to DDS.

mod play_dds;
mod record_dds;

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use anyhow::Context as _;
use clap::{Parser, Subcommand};
use node_runtime::NodeRuntime;
use pioneer_params::FlagRefusal;
use recorder::info::BagInfo;
use recorder::node_params::{RecordFlags, RecorderParams};
use recorder::play::Remaps;
use recorder::reader::{self, BagReader};
use recorder::{BagWriter, WriterOptions};

#[derive(Parser)]
#[command(
    name = "recorder",
    version,
    about = "Record, inspect and play rosbag2 MCAP bags"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Record topics into a new bag directory (like `ros2 bag record`).
    Record(RecordArgs),
    /// Describe a bag (like `ros2 bag info`); an interrupted bag is described, with a note.
    Info {
        /// Bag directory (or one .mcap file).
        bag: PathBuf,
    },
    /// Publish a bag's messages (like `ros2 bag play`).
    Play(PlayArgs),
    /// Rebuild metadata.yaml from the storage files, recovering files cut off by a crash.
    Reindex {
        /// Bag directory.
        bag: PathBuf,
    },
}

#[derive(clap::Args)]
struct RecordArgs {
    /// Output bag directory (must not exist).
    #[arg(short = 'o', long = "output")]
    output: PathBuf,
    /// Record every topic in the graph, including topics that appear later.
    #[arg(short = 'a', long = "all")]
    all: bool,
    /// Topics to record (when not -a).
    topics: Vec<String>,
    /// Do not record topics matching this regular expression.
    #[arg(short = 'e', long = "exclude")]
    exclude: Option<String>,
    /// The tunables, each also a parameter of the same name (`params/recorder.yaml`).
    #[command(flatten)]
    flags: RecordFlags,
}

#[derive(clap::Args)]
struct PlayArgs {
    /// Bag directory (or one .mcap file).
    bag: PathBuf,
    /// Playback rate: 2 plays twice as fast.
    #[arg(short = 'r', long, default_value_t = 1.0)]
    rate: f64,
    /// Start again at the end, until interrupted.
    #[arg(short = 'l', long = "loop")]
    looped: bool,
    /// Publish /clock from bag time at this rate [Hz] (default 40 when given without a value).
    #[arg(long, num_args = 0..=1, default_missing_value = "40")]
    clock: Option<f64>,
    /// Topic remaps `from:=to`.
    #[arg(short = 'm', long = "remap", num_args = 1..)]
    remap: Vec<String>,
    /// Wait this long before the first message, so subscribers can match [s].
    #[arg(long, default_value_t = 0.0)]
    delay: f64,
    /// First wait up to this long until every played topic has a subscriber [s].
    #[arg(long)]
    wait_for_subscribers: Option<f64>,
}

fn seconds(name: &str, s: f64) -> anyhow::Result<Duration> {
    Duration::try_from_secs_f64(s)
        .map_err(|_| anyhow::anyhow!("--{name} {s}: expected seconds ≥ 0"))
}

/// The node's shutdown (SIGINT/SIGTERM, from the runtime) as the flag the loops poll.
fn stop_flag(shutdown: &node_runtime::Shutdown) -> anyhow::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let (flag, shutdown) = (Arc::clone(&stop), shutdown.clone());
    std::thread::Builder::new()
        .name("stop".into())
        .spawn(move || {
            node_runtime::smol::block_on(shutdown.wait());
            flag.store(true, std::sync::atomic::Ordering::SeqCst);
        })
        .context("starting the stop thread")?;
    Ok(stop)
}

/// Starts the `recorder` DDS node: `--ros-args` (params file, `-p`, `-r` remaps,
/// `__ns`, `__node`), ROS_DOMAIN_ID, parameter services, SIGINT/SIGTERM.
fn start_node() -> NodeRuntime<RecorderParams> {
    NodeRuntime::<RecorderParams>::from_env("recorder")
}

fn run_record(args: RecordArgs) -> anyhow::Result<()> {
    if !args.all && args.topics.is_empty() {
        anyhow::bail!("give topics to record, or -a for all");
    }
    let exclude = args
        .exclude
        .as_deref()
        .map(regex::Regex::new)
        .transpose()
        .context("--exclude")?;
    // A flag is checked against the parameters before the DDS participant exists: a refusal
    // is the one line of the run (a participant started and dropped within the same half
    // second had rustdds warn "Did not find a local writer GUID" beside it).
    if let Ok((.., params)) =
        node_runtime::configure::<RecorderParams>("recorder", std::env::args().collect())
    {
        args.flags.over(&params)?;
    }
    let node = start_node();
    let p = args.flags.over(&node.params())?;
    // Every value below passed `validate`: sizes ≥ 0 and periods finite and > 0.
    let positive = |v: i64| v.unsigned_abs();
    let options = WriterOptions {
        compression: p.compression,
        chunk_size_bytes: positive(p.chunk_size),
        max_file_size_bytes: (p.max_bag_size > 0).then_some(positive(p.max_bag_size)),
        max_file_duration_ns: (p.max_bag_duration > 0.0)
            .then(|| seconds("max-bag-duration", p.max_bag_duration))
            .transpose()?
            .map(|d| d.as_nanos() as u64),
    };
    let selection = record_dds::TopicSelection {
        all: args.all,
        topics: args
            .topics
            .iter()
            .map(|t| format!("/{}", t.trim_start_matches('/')))
            .collect(),
        exclude,
    };
    let timing = record_dds::RecordTiming {
        discovery_period: seconds("discovery-period", p.discovery_period)?,
        flush_period: seconds("flush-period", p.flush_period)?,
        cache_samples: i32::try_from(p.cache_samples).unwrap_or(i32::MAX),
        cache_bytes: positive(p.max_cache_size),
    };
    let stop = stop_flag(node.shutdown())?;
    let bag = BagWriter::create(&args.output, options)?;
    log::info!("recording to {}", args.output.display());
    let meta = record_dds::record(node.context(), &selection, bag, &stop, timing)?;
    log::info!(
        "bag closed: {} messages in {} file(s)",
        meta.message_count,
        meta.files.len()
    );
    Ok(())
}

fn run_play(args: PlayArgs) -> anyhow::Result<()> {
    let bag = BagReader::open(&args.bag)?;
    let node = start_node();
    // `--remap from:=to` and the ROS way, `--ros-args -r from:=to`: each recorded topic is
    // resolved through the node's remap rules too.
    let mut rules = args.remap.clone();
    let topics: std::collections::BTreeSet<String> = bag
        .scan()
        .context("reading the bag")?
        .iter()
        .flat_map(|s| s.channels.values().map(|c| c.topic.clone()))
        .chain(std::iter::once("/clock".to_owned()))
        .collect();
    for topic in topics {
        let resolved = node.resolve(&topic).map_err(anyhow::Error::msg)?;
        if resolved != topic && !rules.iter().any(|r| r.starts_with(&format!("{topic}:="))) {
            rules.push(format!("{topic}:={resolved}"));
        }
    }
    let remaps = Remaps::parse(&rules)?;
    let options = play_dds::PlayOptions {
        rate: args.rate,
        looped: args.looped,
        clock_hz: args.clock,
        remaps,
        delay: seconds("delay", args.delay)?,
        wait_for_subscribers: args
            .wait_for_subscribers
            .map(|s| seconds("wait-for-subscribers", s))
            .transpose()?,
    };
    let stop = stop_flag(node.shutdown())?;
    play_dds::play(node.context(), &bag, &options, &stop)?;
    Ok(())
}

/// Log lines on stderr (until the node runtime provides logging): ours at info, the DDS
/// stack's at warn, less two warnings that say nothing is wrong (see [`benign`]).
struct StderrLogger;

/// Warnings of the DDS stack that a clean run gives every time:
/// - ros2-client's `ROS_DISTRO is not set`: these binaries need no ROS install and are built
///   for Jazzy (the bag metadata says `ros_distro: jazzy`), so an unset `ROS_DISTRO` is the
///   normal case; a ROS_DISTRO that is set and differs is still reported;
/// - rustdds's `…send…: Message size = N` for a datagram above 1500 bytes: rustdds sends
///   those itself where the path MTU allows it (loopback: 65 536), and nothing is lost;
/// - rustdds's `send_message_to_readers: No locators for RtpsReaderProxy …` under
///   `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`: a participant limited to loopback matches
///   readers that advertise only the host's other interfaces (they cannot be reached from
///   loopback, which is the point of the setting), and rustdds says so on every send,
///   about 30 times a second on an idle domain;
/// - under the same setting, on a host whose loopback has no MULTICAST flag (the default):
///   rustdds's `No multicast joins succeeded …` (there is no interface in range to join
///   on; discovery goes to the loopback unicast ports, as Jazzy's LOCALHOST does) and, at
///   exit, its ERROR `leave_multicast_group: … AddrNotAvailable` for the group it never
///   joined.
fn benign(r: &log::Record) -> bool {
    let localhost = matches!(
        node_runtime::discovery_range_from_env(),
        Ok(node_runtime::DiscoveryRange::Localhost)
    );
    if r.level() == log::Level::Error {
        return localhost
            && r.target() == "rustdds::network::udp_listener"
            && r.args().to_string().contains("leave_multicast_group")
            && r.args().to_string().contains("AddrNotAvailable");
    }
    if r.level() != log::Level::Warn {
        return false;
    }
    match r.target() {
        "rustdds::network::udp_listener" => {
            localhost
                && r.args()
                    .to_string()
                    .starts_with("No multicast joins succeeded")
        }
        "ros2_client::distributions" => std::env::var_os("ROS_DISTRO").is_none(),
        "rustdds::network::udp_sender" => r.args().to_string().contains("Message size = "),
        "rustdds::rtps::writer" => r
            .args()
            .to_string()
            .starts_with("send_message_to_readers: No locators for"),
        _ => false,
    }
}

impl log::Log for StderrLogger {
    fn enabled(&self, m: &log::Metadata) -> bool {
        let ours = m.target().starts_with("recorder");
        m.level()
            <= if ours {
                log::Level::Info
            } else {
                log::Level::Warn
            }
    }
    fn log(&self, r: &log::Record) {
        if self.enabled(r.metadata()) && !benign(r) {
            eprintln!("[{}] [recorder]: {}", r.level(), r.args());
        }
    }
    fn flush(&self) {}
}

static LOGGER: StderrLogger = StderrLogger;

fn main() {
    if log::set_logger(&LOGGER).is_ok() {
        log::set_max_level(log::LevelFilter::Info);
    }
    // One line naming what failed, and a non-zero exit.
    // ROS arguments (`--ros-args …`) are the node runtime's; clap sees the rest.
    let own = match node_runtime::args::RosArgs::parse(std::env::args()) {
        Ok(a) => a.own,
        Err(e) => {
            eprintln!("recorder: error: {e}");
            std::process::exit(2);
        }
    };
    if let Err(e) = run(Cli::parse_from(own)) {
        eprintln!("recorder: error: {e:#}");
        // A refused flag is a usage error, as clap's and a refused parameter's: 2.
        std::process::exit(if e.is::<FlagRefusal>() { 2 } else { 1 });
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Record(args) => run_record(args),
        Command::Info { bag } => {
            let info = BagInfo::of(&bag)?;
            print!("{}", info.render());
            Ok(())
        }
        Command::Play(args) => run_play(args),
        Command::Reindex { bag } => {
            let report = reader::reindex(&bag)?;
            for (path, why) in &report.recovered {
                println!("recovered {}: {why}", path.display());
            }
            println!(
                "wrote {}/metadata.yaml: {} messages in {} file(s)",
                bag.display(),
                report.metadata.message_count,
                report.metadata.files.len()
            );
            Ok(())
        }
    }
}
