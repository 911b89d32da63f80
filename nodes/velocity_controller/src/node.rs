//! The `velocity_controller` node as a [`NodeCore`]: `/cmd_vel` (or, in lockstep,
//! `/cmd_vel_stamped`) and `/odom` → `/motor_cmd`, gains from `ros2 param set`. Which
//! input is answered when follows `control_trigger`: each `/odom` (`odom`), a timer on the
//! node clock (`timer`: the core's [`Wake::At`]), or each `/odom` once its stamped command
//! has come (`lockstep`, [`CmdLockstep`], with a wall-clock limit on the wait: the core's
//! [`Wake::Wall`]). The DDS binary (`main.rs`) runs it in the runtime's one loop.

use std::mem::{Discriminant, discriminant};
use std::time::{Duration, Instant};

use msgs::{Float64MultiArray, Odometry, Time, Twist, TwistStamped};
use pioneer_node::{Log, NodeCore, Streak, Wake};

use crate::lockstep::CmdLockstep;
use crate::{ControlTrigger, ControllerError, MotorCommand, Params, VelocityController};

/// What comes into the velocity controller.
#[derive(Clone, Debug)]
pub enum Input {
    /// A `/cmd_vel` (not used in lockstep).
    CmdVel(Twist),
    /// A `/cmd_vel_stamped` (used in lockstep only).
    CmdStamped(TwistStamped),
    /// An `/odom`: its twist is the measurement (boxed: its two covariances make it the
    /// largest input by far).
    Odom(Box<Odometry>),
    /// New parameters (`ros2 param set`, validated): new gains go to the running
    /// controller (bumpless); any other change restarts it at rest.
    Params(Params),
}

/// What goes out of the velocity controller.
#[derive(Clone, Debug, PartialEq)]
pub enum Output {
    /// `/motor_cmd` `[e_am, e_ad]` [V].
    MotorCmd(Float64MultiArray),
    /// A log line.
    Log(Log),
}

/// The velocity controller node's core.
pub struct VelNode {
    params: Params,
    ctrl: VelocityController,
    lock: CmdLockstep,
    /// The timer's next deadline on the node clock (`control_trigger: timer`).
    next_tick: Time,
    /// Refused `/cmd_vel`s, reported once per streak: a flood of bad ones (100 000 from
    /// rclpy in 3 s, 1 in 7 NaN) was 13 000 WARN lines.
    refused_cmd: Streak,
    /// The kind of the last control-step error logged: one line per kind until a step
    /// succeeds again (a dead odometry would otherwise print one line per period).
    last_error: Option<Discriminant<ControllerError>>,
    /// Whether the user was told that `/cmd_vel` is not used in lockstep.
    told_plain: bool,
    /// The resolved `/cmd_vel`, for the log lines.
    cmd_vel_topic: String,
}

impl VelNode {
    /// A controller at rest with validated `params`; `cmd_vel_topic` names the command
    /// topic in the refusal lines.
    pub fn new(params: Params, cmd_vel_topic: &str) -> Result<VelNode, ControllerError> {
        Ok(VelNode {
            ctrl: VelocityController::new(params.clone())?,
            params,
            lock: CmdLockstep::default(),
            next_tick: Time::from_nanos(0),
            refused_cmd: Streak::new(cmd_vel_topic.to_owned()),
            last_error: None,
            told_plain: false,
            cmd_vel_topic: cmd_vel_topic.to_owned(),
        })
    }

    /// The parameters in use.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The controller.
    pub fn controller(&self) -> &VelocityController {
        &self.ctrl
    }

    fn trigger(&self) -> ControlTrigger {
        self.params.control_trigger
    }

    fn wait_for_command(&self) -> Duration {
        Duration::from_secs_f64(self.params.cmd_wait_timeout_s)
    }

    /// A control step's outcome: an error is logged once per kind until a step succeeds.
    fn outcome(&mut self, e: Option<&ControllerError>, out: &mut Vec<Output>) {
        match e {
            Some(e) => self.error(e, out),
            None => self.last_error = None,
        }
    }

    fn error(&mut self, e: &ControllerError, out: &mut Vec<Output>) {
        if self.last_error != Some(discriminant(e)) {
            out.push(Output::Log(Log::Warn(e.to_string())));
            self.last_error = Some(discriminant(e));
        }
    }

    /// The `/motor_cmd`s lockstep has due, and what went wrong on the way.
    fn answer_due(&mut self, out: &mut Vec<Output>) {
        for a in self.lock.answer_due(&mut self.ctrl) {
            for e in &a.refused {
                out.push(Output::Log(Log::Warn(format!("cmd_vel_stamped: {e}"))));
            }
            self.outcome(a.step_error.as_ref(), out);
            out.push(Output::MotorCmd(a.motor_cmd));
        }
    }

    fn on_cmd_vel(&mut self, t: &Twist, now: Time, out: &mut Vec<Output>) {
        if self.trigger() == ControlTrigger::Lockstep {
            if !self.told_plain {
                out.push(Output::Log(Log::Info(format!(
                    "{} not used: control_trigger lockstep takes commands on cmd_vel_stamped only",
                    self.cmd_vel_topic
                ))));
                self.told_plain = true;
            }
            return;
        }
        let line = match self
            .ctrl
            .set_command(t.linear.x, t.angular.z, now.to_secs_f64())
        {
            Err(e) => self.refused_cmd.fault(|| e.to_string()).map(Log::Warn),
            Ok(()) => self.refused_cmd.ok().map(Log::Info),
        };
        out.extend(line.map(Output::Log));
    }

    fn on_odom(&mut self, o: &Odometry, out: &mut Vec<Output>) {
        let tw = &o.twist.twist;
        let stamp = o.header.stamp;
        match self.trigger() {
            ControlTrigger::Timer => {
                let r = self
                    .ctrl
                    .set_measurement(tw.linear.x, tw.angular.z, stamp.to_secs_f64());
                if let Err(e) = r {
                    self.error(&e, out);
                }
            }
            ControlTrigger::Lockstep => {
                let again = self
                    .lock
                    .on_odom(stamp, tw.linear.x, tw.angular.z, Instant::now());
                out.extend(again.map(Output::MotorCmd));
                self.answer_due(out);
            }
            ControlTrigger::Odom => {
                let (m, e) = self
                    .ctrl
                    .on_odom(tw.linear.x, tw.angular.z, stamp.to_secs_f64());
                self.outcome(e.as_ref(), out);
                out.push(Output::MotorCmd(m.to_msg()));
            }
        }
    }

    /// New gains alone go to the running controller (bumpless); any other changed key
    /// restarts it.
    fn on_params(&mut self, new: Params, out: &mut Vec<Output>) -> Result<(), ControllerError> {
        let gains = new.gains();
        let only_gains = Params {
            kp_linear: gains.kp_linear,
            ki_linear: gains.ki_linear,
            kp_angular: gains.kp_angular,
            ki_angular: gains.ki_angular,
            ..self.params.clone()
        } == new;
        if only_gains {
            self.ctrl.set_gains(gains)?;
            out.push(Output::Log(Log::Info(format!(
                "gains updated: kp {} / {}, ki {} / {}",
                gains.kp_linear, gains.kp_angular, gains.ki_linear, gains.ki_angular
            ))));
        } else {
            self.ctrl = VelocityController::new(new.clone())?;
            out.push(Output::Log(Log::Warn(
                "parameters changed at run time: controller restarted at rest".into(),
            )));
        }
        self.params = new;
        Ok(())
    }
}

pioneer_node::log_variant!(Output);

impl NodeCore for VelNode {
    type Input = Input;
    type Output = Output;
    type Error = ControllerError;

    fn start(&mut self, now: Time) -> Result<Vec<Output>, ControllerError> {
        self.next_tick = now;
        Ok(Vec::new())
    }

    fn on(&mut self, input: Input, now: Time) -> Result<Vec<Output>, ControllerError> {
        let mut out = Vec::new();
        match input {
            Input::CmdStamped(t) => {
                if self.trigger() == ControlTrigger::Lockstep {
                    self.lock.on_command(&t);
                    self.answer_due(&mut out);
                }
            }
            Input::CmdVel(t) => self.on_cmd_vel(&t, now, &mut out),
            Input::Odom(o) => self.on_odom(&o, &mut out),
            Input::Params(p) => self.on_params(p, &mut out)?,
        }
        Ok(out)
    }

    /// The timer's tick (`timer`), or the limit on the wait for the oldest `/odom`'s
    /// stamped command (`lockstep`; also after a switch away from it at run time, so the
    /// `/odom`s still waiting are answered).
    fn wake(&self) -> Option<Wake> {
        match self.trigger() {
            ControlTrigger::Timer => Some(Wake::At(self.next_tick)),
            ControlTrigger::Lockstep | ControlTrigger::Odom => {
                self.lock.deadline(self.wait_for_command()).map(Wake::Wall)
            }
        }
    }

    fn on_wake(&mut self, now: Time) -> Result<Vec<Output>, ControllerError> {
        let mut out = Vec::new();
        match self.trigger() {
            ControlTrigger::Timer => {
                self.next_tick = next_deadline(self.next_tick, now, self.params.control_rate_hz);
                let (m, e) = self.ctrl.on_timer(now.to_secs_f64());
                self.outcome(e.as_ref(), &mut out);
                out.push(Output::MotorCmd(m.to_msg()));
            }
            ControlTrigger::Lockstep | ControlTrigger::Odom => {
                if let Some(stamp) = self.lock.give_up() {
                    out.push(Output::Log(Log::Warn(format!(
                        "lockstep: no /cmd_vel_stamped for the /odom of {:.3} s within {:.1} s (wall): answering on the last command until one comes",
                        stamp.to_secs_f64(),
                        self.wait_for_command().as_secs_f64()
                    ))));
                }
                self.answer_due(&mut out);
            }
        }
        Ok(out)
    }

    /// The motors are left unpowered rather than at the last voltage.
    fn stop(&mut self, _now: Time) -> Vec<Output> {
        vec![Output::MotorCmd(MotorCommand::ZERO.to_msg())]
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::Header;

    fn node(trigger: ControlTrigger) -> VelNode {
        let p = Params {
            control_trigger: trigger,
            ..Params::default()
        };
        VelNode::new(p, "/cmd_vel").unwrap()
    }

    fn odom(t_s: f64, v: f64) -> Odometry {
        let mut o = Odometry {
            header: Header::new(Time::from_secs_f64(t_s), "odom"),
            ..Default::default()
        };
        o.twist.twist.linear.x = v;
        o
    }

    fn stamped(t_s: f64, v: f64) -> TwistStamped {
        TwistStamped {
            header: Header::new(Time::from_secs_f64(t_s), "base_link"),
            twist: Twist::planar(v, 0.0),
        }
    }

    fn motor(out: &[Output]) -> Vec<&Float64MultiArray> {
        out.iter()
            .filter_map(|o| match o {
                Output::MotorCmd(m) => Some(m),
                _ => None,
            })
            .collect()
    }

    fn warnings(out: &[Output]) -> usize {
        out.iter()
            .filter(|o| matches!(o, Output::Log(Log::Warn(_))))
            .count()
    }

    #[test]
    fn with_trigger_odom_each_odom_is_answered_on_the_last_command() {
        let mut n = node(ControlTrigger::Odom);
        assert_eq!(n.wake(), None);
        let t = Time::from_secs_f64(1.0);
        assert!(
            n.on(Input::CmdVel(Twist::planar(0.3, 0.0)), t)
                .unwrap()
                .is_empty()
        );
        let out = n.on(Input::Odom(Box::new(odom(1.0, 0.0))), t).unwrap();
        let m = motor(&out);
        assert_eq!(m.len(), 1);
        assert!(m[0].data[0] > 0.0, "{:?}", m[0].data);
    }

    #[test]
    fn in_lockstep_an_odom_waits_for_its_stamped_command_then_is_answered_once() {
        let mut n = node(ControlTrigger::Lockstep);
        let t = Time::from_secs_f64(2.0);
        // /cmd_vel is not used in lockstep: said once.
        let plain = n.on(Input::CmdVel(Twist::planar(0.3, 0.0)), t).unwrap();
        assert!(
            matches!(&plain[..], [Output::Log(Log::Info(s))] if s.starts_with("/cmd_vel not used"))
        );
        assert!(
            n.on(Input::CmdVel(Twist::planar(0.3, 0.0)), t)
                .unwrap()
                .is_empty()
        );
        assert!(motor(&n.on(Input::Odom(Box::new(odom(2.0, 0.0))), t).unwrap()).is_empty());
        let out = n.on(Input::CmdStamped(stamped(2.0, 0.3)), t).unwrap();
        let m = motor(&out);
        assert_eq!(m.len(), 1);
        assert_eq!(crate::answered_stamp(m[0]), Some(t));
        // The same period sent again gets the same answer again.
        let again = n.on(Input::Odom(Box::new(odom(2.0, 0.0))), t).unwrap();
        assert_eq!(motor(&again), m);
        // The next /odom waits, with a wall-clock limit.
        assert!(motor(&n.on(Input::Odom(Box::new(odom(2.1, 0.0))), t).unwrap()).is_empty());
        assert!(matches!(n.wake(), Some(Wake::Wall(_))));
        let given_up = n.on_wake(t).unwrap();
        assert_eq!(motor(&given_up).len(), 1);
        assert_eq!(warnings(&given_up), 1);
    }

    #[test]
    fn odoms_waiting_when_lockstep_is_switched_off_at_run_time_are_still_answered() {
        let mut n = node(ControlTrigger::Lockstep);
        let t = Time::from_secs_f64(1.0);
        n.on(Input::CmdStamped(stamped(1.0, 0.2)), t).unwrap();
        n.on(Input::Odom(Box::new(odom(1.0, 0.0))), t).unwrap();
        assert!(motor(&n.on(Input::Odom(Box::new(odom(1.1, 0.0))), t).unwrap()).is_empty());
        let p = Params {
            control_trigger: ControlTrigger::Odom,
            ..n.params().clone()
        };
        n.on(Input::Params(p), t).unwrap();
        assert!(matches!(n.wake(), Some(Wake::Wall(_))));
        assert_eq!(motor(&n.on_wake(t).unwrap()).len(), 1);
        assert_eq!(n.wake(), None);
    }

    #[test]
    fn a_flood_of_bad_commands_is_one_warning_and_the_good_one_after_says_so() {
        let mut n = node(ControlTrigger::Odom);
        let t = Time::from_secs_f64(1.0);
        let bad: Vec<Output> = (0..1000)
            .flat_map(|_| {
                n.on(Input::CmdVel(Twist::planar(f64::NAN, 0.0)), t)
                    .unwrap()
            })
            .collect();
        assert_eq!(warnings(&bad), 1);
        let good = n.on(Input::CmdVel(Twist::planar(0.2, 0.0)), t).unwrap();
        assert!(
            matches!(&good[..], [Output::Log(Log::Info(s))] if s.contains("good again after 1000"))
        );
    }

    #[test]
    fn the_timer_ticks_at_the_rate_on_the_node_clock_and_stop_unpowers_the_motors() {
        let mut n = node(ControlTrigger::Timer);
        let t0 = Time::from_secs_f64(5.0);
        n.start(t0).unwrap();
        assert_eq!(n.wake(), Some(Wake::At(t0)));
        // No /odom yet: a stale measurement, 0 V, warned once.
        let first = n.on_wake(t0).unwrap();
        assert_eq!(motor(&first).len(), 1);
        assert_eq!(warnings(&first), 1);
        let period_ns = (1e9 / n.params().control_rate_hz) as i64;
        assert_eq!(
            n.wake(),
            Some(Wake::At(Time::from_nanos(t0.to_nanos() + period_ns)))
        );
        assert_eq!(warnings(&n.on_wake(t0).unwrap()), 0);
        let stop = n.stop(t0);
        assert_eq!(motor(&stop)[0].data[..2], [0.0, 0.0]);
    }

    #[test]
    fn new_gains_alone_are_bumpless_and_another_change_restarts() {
        let mut n = node(ControlTrigger::Odom);
        let t = Time::from_secs_f64(1.0);
        let gains = Params {
            kp_linear: n.params().kp_linear * 2.0,
            ..n.params().clone()
        };
        let out = n.on(Input::Params(gains.clone()), t).unwrap();
        assert!(matches!(&out[..], [Output::Log(Log::Info(s))] if s.starts_with("gains updated")));
        assert_eq!(n.controller().gains().kp_linear, gains.kp_linear);
        let other = Params {
            control_rate_hz: n.params().control_rate_hz + 1.0,
            ..gains
        };
        let out = n.on(Input::Params(other), t).unwrap();
        assert_eq!(warnings(&out), 1);
    }
}
