//! DDS interface of the simulated 3-DOF arm (seed 001, §3; the `arm` crate's [`ArmSim`]):
//! `/arm/joint_velocity_cmd` in; `/arm/joint_states`, `/arm/contact` and the transient-local
//! `/arm/target` out; its share of `/sim/reset`. Topic names are relative (namespaced,
//! remappable), as the base's.
//!
//! The arm steps at [`ARM_TICK_NS`] of sim time (100 Hz = the policy's action period over its
//! substeps, so a run matches training and `q_trainer evaluate` step for step), driven from
//! the sim's physics loop by [`ArmIo::tick`]. The tick's rules are [`arm::ticker`]'s (the
//! in-process node loop runs the same): per arm tick
//! 1. the commands that arrived are put in force (a NaN/inf or a wrong-length command is
//!    refused with a warning and the previous one stays); with `arm_lockstep` the sim first
//!    waits (wall clock, `lockstep_timeout_s`) for the command answering the last
//!    `/arm/joint_states`, so the DDS loop is closed at any `real_time_factor`;
//! 2. a command older than `arm_command_timeout_s` of sim time stops the arm;
//! 3. a `/sim/reset` received since the last tick resets the arm instead of stepping it
//!    (arm upright, object re-placed, `/arm/target` re-published); otherwise the arm steps;
//! 4. `/arm/contact`, then `/arm/joint_states`, both stamped with the tick's sim time.

use std::time::Duration;

use arm::ticker::ArmTicker;
use arm::{ArmParams, ArmSim};
use msgs::{Float64MultiArray, JointState, PointStamped, StringMsg, Time};
use node_runtime::futures::{FutureExt, select};
use node_runtime::{
    Logger, NodeRuntime, NodeRuntimeCore, Pub, Shutdown, Sub, WireError, qos, smol,
};
use sim::{Due, LockstepQueue};

/// Arm step [ns of sim time]: `action_period_s / substeps` of the arm crate's episode
/// (0.05 s / 5); another step would make the executed policy act on other states than it
/// learned on.
pub const ARM_TICK_NS: i64 = 10_000_000;

/// The `arm_params_file` default; when that file is missing the built-in defaults (the
/// same values) are used, as `q_trainer` does.
pub const DEFAULT_ARM_PARAMS_FILE: &str = "params/arm.yaml";

/// The sim's arm settings (the `arm_*` keys of `params/sim.yaml`).
#[derive(Clone, Debug, PartialEq)]
pub struct ArmNodeConfig {
    /// Arm parameters file (ROS 2 params, section `arm`); `""` = built-in defaults.
    pub params_file: String,
    /// Wait for the answer to each `/arm/joint_states` before stepping the arm.
    pub lockstep: bool,
    /// Longest wall-clock wait for that answer; then one warning and the arm steps on.
    pub lockstep_timeout: Duration,
    /// A command older than this [s of sim time] stops the arm; 0 = never.
    pub command_timeout_s: f64,
}

/// Why the sim's arm cannot start (one line, naming the key or the file).
#[derive(Debug, thiserror::Error)]
pub enum ArmStartError {
    #[error("parameter 'arm_params_file': {0}")]
    ParamsFile(arm::ArmError),
    #[error("arm: {0}")]
    Arm(arm::ArmError),
    #[error(transparent)]
    Wire(#[from] WireError),
}

/// Loads the arm parameters named by `params_file` (see [`ArmNodeConfig::params_file`]),
/// for the node to stop with if they are bad.
pub fn load_arm_params(params_file: &str) -> Result<ArmParams, ArmStartError> {
    let path = std::path::Path::new(params_file);
    if params_file.is_empty() || (params_file == DEFAULT_ARM_PARAMS_FILE && !path.exists()) {
        return Ok(ArmParams::default());
    }
    ArmParams::from_file(path).map_err(ArmStartError::ParamsFile)
}

/// The arm parameters when `arm_enabled`, loaded at start so that a bad file stops the
/// node like any bad parameter (`None` when the arm is off).
pub fn load(p: &sim::Params) -> Result<Option<ArmParams>, ArmStartError> {
    if !p.arm_enabled {
        return Ok(None);
    }
    load_arm_params(&p.arm_params_file).map(Some)
}

/// The arm of the sim's parameters (`arm_enabled`, `arm_params_file`, `arm_lockstep`,
/// `arm_command_timeout_s`, and `lockstep_timeout_s` for the wait) with `params` from
/// [`load`], created at `now`; `None` when `arm_enabled` is false.
pub fn start(
    node: &mut NodeRuntime<sim::Params>,
    params: Option<ArmParams>,
    now: Time,
) -> Result<Option<ArmIo>, ArmStartError> {
    let p = node.params();
    let Some(params) = params else {
        return Ok(None);
    };
    let config = ArmNodeConfig {
        params_file: p.arm_params_file.clone(),
        lockstep: p.arm_lockstep,
        lockstep_timeout: Duration::from_secs_f64(p.lockstep_timeout_s),
        command_timeout_s: p.arm_command_timeout_s,
    };
    let arm = ArmIo::new(node, params, config, now)?;
    node.logger().info(arm.describe());
    Ok(Some(arm))
}

/// Publishers, subscription and state of the arm.
pub struct ArmIo {
    arm: ArmTicker,
    config: ArmNodeConfig,
    cmd: Sub<Float64MultiArray>,
    joint_states: Pub<JointState>,
    target: Pub<PointStamped>,
    contact: Pub<StringMsg>,
    log: Logger,
    answers: LockstepQueue<Float64MultiArray>,
    refused_in_a_row: u32,
    missed_in_a_row: u32,
    ever_answered: bool,
}

impl ArmIo {
    /// Creates the arm (object placements from the params' `object_seed`) and its endpoints,
    /// and publishes the first `/arm/target` at `now`.
    pub fn new(
        node: &mut NodeRuntimeCore,
        params: ArmParams,
        config: ArmNodeConfig,
        now: Time,
    ) -> Result<ArmIo, ArmStartError> {
        let seed = params.object_seed;
        let sim = ArmSim::new(params, seed).map_err(ArmStartError::Arm)?;
        let arm = ArmTicker::new(sim, ARM_TICK_NS, config.command_timeout_s, now.to_nanos());
        let io = ArmIo {
            cmd: node.subscription("arm/joint_velocity_cmd", qos::reliable(10))?,
            joint_states: node.publisher("arm/joint_states", qos::reliable(10))?,
            target: node.publisher("arm/target", qos::transient_local(1))?,
            contact: node.publisher("arm/contact", qos::reliable(10))?,
            log: node.logger().clone(),
            answers: LockstepQueue::new(0),
            refused_in_a_row: 0,
            missed_in_a_row: 0,
            ever_answered: false,
            arm,
            config,
        };
        io.target.publish(io.arm.sim().target_msg(now))?;
        Ok(io)
    }

    /// One line for the sim's start-up log.
    pub fn describe(&self) -> String {
        let p = self.arm.sim().params();
        format!(
            "arm ({}): reach {:.2} m, object {} (seed {}), {} Hz{}, command timeout {} s",
            if self.config.params_file.is_empty() {
                "built-in parameters"
            } else {
                self.config.params_file.as_str()
            },
            p.reach_m(),
            if p.object_randomise {
                format!(
                    "random at {:.2}..{:.2} m",
                    p.object_distance_min_m, p.object_distance_max_m
                )
            } else {
                format!("fixed at {:.2} m", p.object_distance_m)
            },
            p.object_seed,
            1_000_000_000 / ARM_TICK_NS,
            if self.config.lockstep {
                ", lockstep with the executor"
            } else {
                ""
            },
            self.config.command_timeout_s
        )
    }

    /// `/sim/reset` was called: the arm is reset at its next tick (so no `/arm/joint_states`
    /// of the old episode carries a stamp of the new one): upright, the object re-placed
    /// (`object_randomise`) or back at its place.
    pub fn request_reset(&mut self) {
        self.arm.request_reset();
    }

    /// Called after every physics step with the sim time: runs every arm tick now due.
    pub async fn tick(&mut self, now: Time, shutdown: &Shutdown) -> Result<(), WireError> {
        while let Some(stamp) = self.arm.due(now.to_nanos()) {
            self.take_commands(stamp)?;
            if self.config.lockstep {
                self.wait_for_answer(stamp, shutdown).await?;
            }
            let t = self.arm.finish(stamp);
            if let Some(age_s) = t.stopped_after_s {
                self.log.warn(format!(
                    "no /arm/joint_velocity_cmd for {age_s:.3} s (arm_command_timeout_s {}): arm stopped",
                    self.config.command_timeout_s
                ));
            }
            if let Some(target) = t.target {
                self.target.publish(target)?;
                let o = self.arm.sim().object().centroid_m();
                self.log.info(format!(
                    "arm reset at sim time {:.3} s: object at ({:.3}, {:.3}) m",
                    stamp.to_secs_f64(),
                    o.x,
                    o.y
                ));
            }
            self.contact.publish(t.contact)?;
            if self.config.lockstep {
                self.answers.publishing();
            }
            self.joint_states.publish(t.joint_states)?;
        }
        Ok(())
    }

    /// Takes every waiting command: queued for lockstep, else put in force in order.
    fn take_commands(&mut self, stamp: Time) -> Result<(), WireError> {
        while let Some(m) = self.cmd.try_recv()? {
            if self.config.lockstep {
                self.answers.receive(m);
            } else {
                self.apply(&m, stamp);
            }
        }
        Ok(())
    }

    /// Applies the due answers, waiting for each up to the lockstep timeout.
    async fn wait_for_answer(&mut self, stamp: Time, shutdown: &Shutdown) -> Result<(), WireError> {
        loop {
            match self.answers.next_due() {
                Due::Ready => return Ok(()),
                Due::Apply(m) => {
                    self.apply(&m, stamp);
                    if !self.ever_answered || self.missed_in_a_row > 0 {
                        self.log.info(format!(
                            "arm lockstep: executor answering at sim time {:.3} s",
                            stamp.to_secs_f64()
                        ));
                    }
                    self.ever_answered = true;
                    self.missed_in_a_row = 0;
                }
                Due::Wait => {
                    let timeout = self.config.lockstep_timeout;
                    let next = select! {
                        m = self.cmd.recv().fuse() => Some(m?),
                        _ = FutureExt::fuse(smol::Timer::after(timeout)) => None,
                        () = shutdown.wait().fuse() => return Ok(()),
                    };
                    match next {
                        Some(m) => self.answers.receive(m),
                        None => {
                            self.answers.give_up();
                            self.missed(stamp, timeout);
                            return Ok(());
                        }
                    }
                }
            }
        }
    }

    fn missed(&mut self, stamp: Time, timeout: Duration) {
        self.missed_in_a_row += 1;
        if self.missed_in_a_row > 1 {
            return;
        }
        let (t, at) = (timeout.as_secs_f64(), stamp.to_secs_f64());
        if self.ever_answered {
            self.log.warn(format!(
                "arm lockstep: no /arm/joint_velocity_cmd within {t:.3} s (wall) at sim time {at:.3} s: stepping on without it"
            ));
        } else {
            self.log.info(format!(
                "arm lockstep: waiting up to {t:.3} s (wall) per arm tick for a /arm/joint_velocity_cmd (no executor yet)"
            ));
        }
    }

    /// Puts one command in force, or refuses it (non-finite or not 3 values) with one
    /// warning per streak; the previous command then stays.
    fn apply(&mut self, msg: &Float64MultiArray, stamp: Time) {
        match self.arm.apply(msg, stamp) {
            Ok(()) => self.refused_in_a_row = 0,
            Err(e) => {
                if self.refused_in_a_row == 0 {
                    self.log.warn(e.to_string());
                }
                self.refused_in_a_row += 1;
            }
        }
    }
}
