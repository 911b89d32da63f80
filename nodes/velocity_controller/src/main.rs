//! `velocity_controller` node: `/cmd_vel` (Twist) + `/odom` twist → `/motor_cmd`
//! `[e_am, e_ad]`. With `control_trigger: odom` each `/odom` is answered by one `/motor_cmd`
//! (what the sim's lockstep waits for); with `timer`, at `control_rate_hz` on the node
//! clock; with `lockstep`, each `/odom` stamped t is answered once the `/cmd_vel_stamped`
//! stamped t (policy_executor's lockstep) has come, on that command ([`CmdLockstep`]).
//! Gains follow `ros2 param set` (bumpless); all logic is in the crate's core.

use std::collections::VecDeque;
use std::mem::{Discriminant, discriminant};
use std::time::{Duration, Instant};

use msgs::{Float64MultiArray, Odometry, Time, Twist, TwistStamped};
use node_runtime::futures::{FutureExt, future, select};
use node_runtime::{Logger, NodeRuntime, WireError, qos, smol};
use velocity_controller::{
    ControlTrigger, ControllerError, MotorCommand, Params, VelocityController,
};

fn main() {
    let mut node = NodeRuntime::<Params>::from_env("velocity_controller");
    if let Err(e) = smol::block_on(run(&mut node)) {
        node.logger().error(&e);
        std::process::exit(1);
    }
}

async fn run(node: &mut NodeRuntime<Params>) -> Result<(), String> {
    let mut params = node.params();
    let mut ctrl = VelocityController::new(params.clone()).map_err(|e| e.to_string())?;
    let cmd_vel = node.subscription::<Twist>("cmd_vel", qos::reliable(10))?;
    let odom = node.subscription::<Odometry>("odom", qos::reliable(10))?;
    let cmd_stamped = node.subscription::<TwistStamped>("cmd_vel_stamped", qos::reliable(10))?;
    let motor_cmd = node.publisher::<Float64MultiArray>("motor_cmd", qos::reliable(10))?;
    let (clock, log, shutdown) = (
        node.clock().clone(),
        node.logger().clone(),
        node.shutdown().clone(),
    );
    let updates = node.param_updates();
    let mut errors = ErrorLog::default();
    let mut next_tick = clock.now();
    let mut lock = CmdLockstep::default();
    log.info(format!(
        "started: {} + {} -> {} (trigger {:?}, kp {} / {}, ki {} / {})",
        cmd_vel.topic(),
        odom.topic(),
        motor_cmd.topic(),
        params.control_trigger,
        params.kp_linear,
        params.kp_angular,
        params.ki_linear,
        params.ki_angular
    ));
    loop {
        let timer_mode = params.control_trigger == ControlTrigger::Timer;
        let lockstep = params.control_trigger == ControlTrigger::Lockstep;
        let tick = async {
            if timer_mode {
                clock.wait_until(next_tick).await;
            } else {
                future::pending::<()>().await;
            }
        };
        let wait_for = Duration::from_secs_f64(params.cmd_wait_timeout_s);
        let deadline = lock.deadline(wait_for);
        let give_up = async move {
            match deadline {
                Some(at) => {
                    smol::Timer::at(at).await;
                }
                None => future::pending::<()>().await,
            }
        };
        select! {
            m = cmd_stamped.recv().fuse() => {
                let t = m?;
                if lockstep {
                    lock.on_command(t);
                    lock.answer_due(&mut ctrl, &mut errors, &log, |m| motor_cmd.publish(m))?;
                }
            }
            () = give_up.fuse() => {
                lock.give_up(&log, wait_for);
                lock.answer_due(&mut ctrl, &mut errors, &log, |m| motor_cmd.publish(m))?;
            }
            m = cmd_vel.recv().fuse() => {
                let t = m?;
                if lockstep {
                    lock.note_plain_cmd_vel(&log, cmd_vel.topic());
                    continue;
                }
                if let Err(e) = ctrl.set_command(t.linear.x, t.angular.z, secs(clock.now())) {
                    // Every refused command is its own bad input: one line each.
                    log.warn(format!("{}: {e}", cmd_vel.topic()));
                }
            }
            m = odom.recv().fuse() => {
                let o = m?;
                let tw = &o.twist.twist;
                let stamp_s = secs(o.header.stamp);
                if timer_mode {
                    if let Err(e) = ctrl.set_measurement(tw.linear.x, tw.angular.z, stamp_s) {
                        errors.log(&log, &e);
                    }
                } else if lockstep {
                    if lock.on_odom(o.header.stamp, tw.linear.x, tw.angular.z)
                        && let Some(m) = &lock.last_answer
                    {
                        motor_cmd.publish(m.clone())?;
                    }
                    lock.answer_due(&mut ctrl, &mut errors, &log, |m| motor_cmd.publish(m))?;
                } else {
                    let (m, e) = ctrl.on_odom(tw.linear.x, tw.angular.z, stamp_s);
                    errors.outcome(&log, e.as_ref());
                    motor_cmd.publish(m.to_msg())?;
                }
            }
            () = tick.fuse() => {
                let now = clock.now();
                next_tick = next_deadline(next_tick, now, params.control_rate_hz);
                let (m, e) = ctrl.on_timer(secs(now));
                errors.outcome(&log, e.as_ref());
                motor_cmd.publish(m.to_msg())?;
            }
            p = updates.recv().fuse() => {
                let Ok(p) = p else { continue };
                apply_update(&mut ctrl, &params, &p, &log)?;
                params = p;
            }
            () = shutdown.wait().fuse() => break,
        }
    }
    // Leave the motors unpowered rather than at the last voltage.
    motor_cmd.publish(MotorCommand::ZERO.to_msg())?;
    log.info("shutting down");
    Ok(())
}

/// `control_trigger: lockstep`: `/odom`s waiting for the command stamped for them, and
/// stamped commands waiting for their `/odom`. An `/odom` stamped t is answered once a
/// command stamped t or later has come; the commands stamped up to t are applied first, in
/// stamp order, each at its own stamp. Both queues are ordered by stamp whatever order DDS
/// delivers the two topics in, so the answers are a function of sim time only.
#[derive(Default)]
struct CmdLockstep {
    /// (stamp, measured v, measured ω, wall time it came).
    odoms: VecDeque<(Time, f64, f64, Instant)>,
    /// (stamp, v, ω) of the stamped commands not applied yet.
    cmds: VecDeque<(Time, f64, f64)>,
    /// Newest command stamp seen, and the newest `/odom` stamp seen.
    cmd_stamp: Option<Time>,
    odom_stamp: Option<Time>,
    /// After a wait given up on: answer at once until a stamped command comes again.
    passing: bool,
    ever_commanded: bool,
    /// The last `/odom` stamp answered and its answer (stamped with the period it answers,
    /// so a repeat is known as one: [`MotorCommand::to_msg_answering`]).
    answered: Option<Time>,
    last_answer: Option<Float64MultiArray>,
    told_plain: bool,
}

impl CmdLockstep {
    /// An `/odom`; true if it is the period answered last, sent again (the sim's start
    /// hold, for a node that joined late): then the same answer goes out again.
    fn on_odom(&mut self, stamp: Time, v: f64, w: f64) -> bool {
        if self.odom_stamp.is_some_and(|s| stamp <= s) {
            return self.answered == Some(stamp);
        }
        self.odom_stamp = Some(stamp);
        self.odoms.push_back((stamp, v, w, Instant::now()));
        false
    }

    fn on_command(&mut self, t: TwistStamped) {
        let stamp = t.header.stamp;
        if self.cmd_stamp.is_some_and(|s| stamp <= s) {
            return; // sent again: applied already
        }
        self.cmd_stamp = Some(stamp);
        self.cmds
            .push_back((stamp, t.twist.linear.x, t.twist.angular.z));
        self.passing = false;
        self.ever_commanded = true;
    }

    /// When the oldest waiting `/odom` is given up on (never before the first command ever:
    /// until the commander is there the sim's start hold or its own timeout decides).
    fn deadline(&self, wait: Duration) -> Option<Instant> {
        if !self.ever_commanded || self.passing {
            return None;
        }
        self.odoms.front().map(|o| o.3 + wait)
    }

    fn give_up(&mut self, log: &Logger, wait: Duration) {
        if let Some(&(stamp, ..)) = self.odoms.front() {
            log.warn(format!(
                "lockstep: no /cmd_vel_stamped for the /odom of {:.3} s within {:.1} s (wall): answering on the last command until one comes",
                stamp.to_secs_f64(),
                wait.as_secs_f64()
            ));
        }
        self.passing = true;
    }

    fn note_plain_cmd_vel(&mut self, log: &Logger, topic: &str) {
        if !self.told_plain {
            log.info(format!(
                "{topic} not used: control_trigger lockstep takes commands on cmd_vel_stamped only"
            ));
            self.told_plain = true;
        }
    }

    /// Answers every `/odom` whose command has come (all of them while passing).
    fn answer_due(
        &mut self,
        ctrl: &mut VelocityController,
        errors: &mut ErrorLog,
        log: &Logger,
        publish: impl Fn(Float64MultiArray) -> Result<(), WireError>,
    ) -> Result<(), WireError> {
        while let Some(&(stamp, v, w, _)) = self.odoms.front() {
            if !self.passing && self.cmd_stamp.is_none_or(|c| c < stamp) {
                break;
            }
            self.odoms.pop_front();
            while let Some(&(cs, cv, cw)) = self.cmds.front() {
                if cs > stamp {
                    break;
                }
                self.cmds.pop_front();
                if let Err(e) = ctrl.set_command(cv, cw, secs(cs)) {
                    log.warn(format!("cmd_vel_stamped: {e}"));
                }
            }
            let (m, e) = ctrl.on_odom(v, w, secs(stamp));
            errors.outcome(log, e.as_ref());
            let answer = m.to_msg_answering(stamp);
            publish(answer.clone())?;
            self.answered = Some(stamp);
            self.last_answer = Some(answer);
        }
        Ok(())
    }
}

fn secs(t: Time) -> f64 {
    t.to_secs_f64()
}

/// The next timer deadline: one period on, or one period from now if far behind.
fn next_deadline(prev: Time, now: Time, rate_hz: f64) -> Time {
    let period_ns = (1e9 / rate_hz) as i64;
    let next = prev.to_nanos() + period_ns;
    Time::from_nanos(if next <= now.to_nanos() {
        now.to_nanos() + period_ns
    } else {
        next
    })
}

/// New gains go to the running controller (bumpless); any other changed key restarts it.
fn apply_update(
    ctrl: &mut VelocityController,
    old: &Params,
    new: &Params,
    log: &Logger,
) -> Result<(), String> {
    let gains = new.gains();
    let only_gains = Params {
        kp_linear: gains.kp_linear,
        ki_linear: gains.ki_linear,
        kp_angular: gains.kp_angular,
        ki_angular: gains.ki_angular,
        ..old.clone()
    } == *new;
    if only_gains {
        ctrl.set_gains(gains).map_err(|e| e.to_string())?;
        log.info(format!(
            "gains updated: kp {} / {}, ki {} / {}",
            gains.kp_linear, gains.kp_angular, gains.ki_linear, gains.ki_angular
        ));
    } else {
        *ctrl = VelocityController::new(new.clone()).map_err(|e| e.to_string())?;
        log.warn("parameters changed at run time: controller restarted at rest");
    }
    Ok(())
}

/// Logs a control-step error once per kind until a step succeeds again (a dead odometry
/// would otherwise print one line per control period).
#[derive(Default)]
struct ErrorLog {
    last: Option<Discriminant<ControllerError>>,
}

impl ErrorLog {
    fn outcome(&mut self, log: &Logger, e: Option<&ControllerError>) {
        match e {
            Some(e) => self.log(log, e),
            None => self.last = None,
        }
    }

    fn log(&mut self, log: &Logger, e: &ControllerError) {
        if self.last != Some(discriminant(e)) {
            log.warn(e.to_string());
            self.last = Some(discriminant(e));
        }
    }
}
