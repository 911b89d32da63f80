//! `velocity_controller` node: `/cmd_vel` (Twist) + `/odom` twist → `/motor_cmd`
//! `[e_am, e_ad]`. With `control_trigger: odom` each `/odom` is answered by one `/motor_cmd`
//! (what the sim's lockstep waits for); with `timer`, at `control_rate_hz` on the node
//! clock; with `lockstep`, each `/odom` stamped t is answered once the `/cmd_vel_stamped`
//! stamped t (policy_executor's lockstep) has come, on that command ([`CmdLockstep`]).
//! Gains follow `ros2 param set` (bumpless); all logic is in the crate's core.

use std::mem::{Discriminant, discriminant};
use std::time::{Duration, Instant};

use msgs::{Float64MultiArray, Odometry, Time, Twist, TwistStamped};
use node_runtime::futures::{FutureExt, future, select};
use node_runtime::{Logger, NodeRuntime, Pub, WireError, qos, smol};
use velocity_controller::lockstep::CmdLockstep;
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
    let refused_cmd = node_runtime::Streak::new(cmd_vel.topic().to_owned());
    let mut next_tick = clock.now();
    let mut lock = CmdLockstep::default();
    let mut told_plain = false;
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
                    lock.on_command(&t);
                    answer_due(&mut lock, &mut ctrl, &mut errors, &log, &motor_cmd)?;
                }
            }
            () = give_up.fuse() => {
                if let Some(stamp) = lock.give_up() {
                    log.warn(format!(
                        "lockstep: no /cmd_vel_stamped for the /odom of {:.3} s within {:.1} s (wall): answering on the last command until one comes",
                        stamp.to_secs_f64(),
                        wait_for.as_secs_f64()
                    ));
                }
                answer_due(&mut lock, &mut ctrl, &mut errors, &log, &motor_cmd)?;
            }
            m = cmd_vel.recv().fuse() => {
                let t = m?;
                if lockstep {
                    if !told_plain {
                        log.info(format!(
                            "{} not used: control_trigger lockstep takes commands on cmd_vel_stamped only",
                            cmd_vel.topic()
                        ));
                        told_plain = true;
                    }
                    continue;
                }
                match ctrl.set_command(t.linear.x, t.angular.z, secs(clock.now())) {
                    // A refused command is logged once per streak (at most once per 10 s,
                    // with the count when good commands come again): a flood of bad ones
                    // (100 000 from rclpy in 3 s, 1 in 7 NaN) was 13 000 WARN lines.
                    Err(e) => {
                        refused_cmd.fault(Some(&log), || e.to_string());
                    }
                    Ok(()) => refused_cmd.ok(Some(&log)),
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
                    if let Some(again) = lock.on_odom(o.header.stamp, tw.linear.x, tw.angular.z, Instant::now()) {
                        motor_cmd.publish(again)?;
                    }
                    answer_due(&mut lock, &mut ctrl, &mut errors, &log, &motor_cmd)?;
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

/// Publishes the answers [`CmdLockstep`] has due and logs what went wrong on the way.
fn answer_due(
    lock: &mut CmdLockstep,
    ctrl: &mut VelocityController,
    errors: &mut ErrorLog,
    log: &Logger,
    motor_cmd: &Pub<Float64MultiArray>,
) -> Result<(), WireError> {
    for a in lock.answer_due(ctrl) {
        for e in &a.refused {
            log.warn(format!("cmd_vel_stamped: {e}"));
        }
        errors.outcome(log, a.step_error.as_ref());
        motor_cmd.publish(a.motor_cmd)?;
    }
    Ok(())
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
            log.warn(e);
            self.last = Some(discriminant(e));
        }
    }
}
