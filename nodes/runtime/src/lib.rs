//! What every pioneer-rl node binary shares: the ROS 2 command line (`--ros-args`),
//! parameters (files, `-p`, typed and validated, served to `ros2 param`), name resolution
//! (namespaces, remaps), the QoS presets of DESIGN.md, the node clock (`use_sim_time` from a
//! rosgraph_msgs/msg/Clock `/clock`), logging to stderr and `/rosout`, and shutdown on
//! SIGINT/SIGTERM that leaves the DDS graph.
//!
//! ros2-client reads neither `ROS_DOMAIN_ID` nor `--ros-args`; this crate does.

pub mod args;
pub mod clock;
mod core_loop;
pub mod cpu;
mod faults;
pub mod files;
mod latched;
pub mod log;
pub mod names;
mod node;
mod param_services;
pub mod params;
pub mod qos;
pub mod security;
pub mod shutdown;
mod type_description;

pub use clock::Clock;
pub use core_loop::{CoreLoop, DRAIN_MAX, LoopError, emit_log};
pub use log::Logger;
pub use node::{
    DiscoveryRange, InitError, NodeRuntime, NodeRuntimeCore, Pending, Pub, ServiceClient,
    ServiceServer, Sub, Wire, WireError, configure, context_from_env, discovery_range_from,
    discovery_range_from_env, domain_id_from_env, logger_name, new_context, new_secured_context,
};
pub use params::{Invalid, NodeParams, ParamValue, Refusal, check_positive, check_range};
pub use pioneer_node::{
    Log, NodeCore, Output, RequestId, Streak, TestWall, Wake, WallClock, system_wall_clock,
};
pub use pioneer_params::{declare_params, node_params};
pub use shutdown::{Shutdown, SignalHooks};

pub use futures;
pub use ros2_client;
pub use smol;
