//! `control_trigger: lockstep` without DDS: which `/odom` is answered when, and on which
//! command. The node's core ([`crate::node::VelNode`], which the DDS node and the
//! in-process runner (`pioneer_graph`) both run) feeds it, so a period is answered the same way in and out of process.
//!
//! An `/odom` stamped t is answered once a `/cmd_vel_stamped` stamped t or later has come;
//! the commands stamped up to t are applied first, in stamp order, each at its own stamp.
//! Both queues are ordered by stamp whatever order DDS delivers the two topics in, so the
//! answers are a function of sim time only.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use msgs::{Float64MultiArray, Time, TwistStamped};

use crate::{ControllerError, VelocityController};

/// The `/odom`s waiting for their command and the stamped commands waiting for their
/// `/odom`.
#[derive(Default)]
pub struct CmdLockstep {
    /// (stamp, measured v [m/s], measured ω [rad/s], wall time it came).
    odoms: VecDeque<(Time, f64, f64, Instant)>,
    /// (stamp, v [m/s], ω [rad/s]) of the stamped commands not applied yet.
    cmds: VecDeque<(Time, f64, f64)>,
    /// Newest command stamp seen, and the newest `/odom` stamp seen.
    cmd_stamp: Option<Time>,
    odom_stamp: Option<Time>,
    /// After a wait given up on: answer at once until a stamped command comes again.
    passing: bool,
    ever_commanded: bool,
    /// The last `/odom` stamp answered and its answer (stamped with the period it answers,
    /// so a repeat is known as one: [`crate::MotorCommand::to_msg_answering`]).
    answered: Option<Time>,
    last_answer: Option<Float64MultiArray>,
}

/// One `/odom` answered by [`CmdLockstep::answer_due`].
#[derive(Debug)]
pub struct Answer {
    /// The `/motor_cmd` to publish, stamped with the period it answers.
    pub motor_cmd: Float64MultiArray,
    /// Commands refused on the way (not finite, …), each its own bad input.
    pub refused: Vec<ControllerError>,
    /// The control step's own error, if any (the command is then zero volts).
    pub step_error: Option<ControllerError>,
}

impl CmdLockstep {
    /// An `/odom` stamped `stamp` with its measured twist. `Some(answer)` if it is the
    /// period answered last, sent again (the sim's start hold, for a node that joined
    /// late): that same answer goes out again.
    pub fn on_odom(
        &mut self,
        stamp: Time,
        v_mps: f64,
        w_radps: f64,
        now: Instant,
    ) -> Option<Float64MultiArray> {
        if self.odom_stamp.is_some_and(|s| stamp <= s) {
            return if self.answered == Some(stamp) {
                self.last_answer.clone()
            } else {
                None
            };
        }
        self.odom_stamp = Some(stamp);
        self.odoms.push_back((stamp, v_mps, w_radps, now));
        None
    }

    /// A `/cmd_vel_stamped`; one stamped at or before the newest seen is a repeat, dropped.
    pub fn on_command(&mut self, t: &TwistStamped) {
        let stamp = t.header.stamp;
        if self.cmd_stamp.is_some_and(|s| stamp <= s) {
            return;
        }
        self.cmd_stamp = Some(stamp);
        self.cmds
            .push_back((stamp, t.twist.linear.x, t.twist.angular.z));
        self.passing = false;
        self.ever_commanded = true;
    }

    /// When the oldest waiting `/odom` is given up on, `wait` (wall) after it came; never
    /// before the first command ever (until the commander is there the sim's start hold or
    /// its own timeout decides).
    pub fn deadline(&self, wait: Duration) -> Option<Instant> {
        if !self.ever_commanded || self.passing {
            return None;
        }
        self.odoms.front().map(|o| o.3 + wait)
    }

    /// The wait for the oldest `/odom`'s command is given up on: from now on every `/odom`
    /// is answered at once, on the last command, until a stamped command comes again.
    /// Returns the stamp given up on.
    pub fn give_up(&mut self) -> Option<Time> {
        self.passing = true;
        self.odoms.front().map(|o| o.0)
    }

    /// Answers every `/odom` whose command has come (all of them while passing), oldest
    /// first.
    pub fn answer_due(&mut self, ctrl: &mut VelocityController) -> Vec<Answer> {
        let mut out = Vec::new();
        while let Some(&(stamp, v, w, _)) = self.odoms.front() {
            if !self.passing && self.cmd_stamp.is_none_or(|c| c < stamp) {
                break;
            }
            self.odoms.pop_front();
            let mut refused = Vec::new();
            while let Some(&(cs, cv, cw)) = self.cmds.front() {
                if cs > stamp {
                    break;
                }
                self.cmds.pop_front();
                if let Err(e) = ctrl.set_command(cv, cw, cs.to_secs_f64()) {
                    refused.push(e);
                }
            }
            let (m, step_error) = ctrl.on_odom(v, w, stamp.to_secs_f64());
            let motor_cmd = m.to_msg_answering(stamp);
            self.answered = Some(stamp);
            self.last_answer = Some(motor_cmd.clone());
            out.push(Answer {
                motor_cmd,
                refused,
                step_error,
            });
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Params;
    use msgs::{Header, Twist};

    fn cmd(stamp_ns: i64, v: f64) -> TwistStamped {
        TwistStamped {
            header: Header::new(Time::from_nanos(stamp_ns), "base_link"),
            twist: Twist::planar(v, 0.0),
        }
    }

    fn ctrl() -> VelocityController {
        VelocityController::new(Params::default()).expect("defaults are valid")
    }

    #[test]
    fn an_odom_is_answered_only_once_its_command_has_come_whatever_the_arrival_order() {
        let (mut a, mut b) = (CmdLockstep::default(), CmdLockstep::default());
        let (mut ca, mut cb) = (ctrl(), ctrl());
        let now = Instant::now();
        let t = Time::from_nanos(10_000_000);
        // a: the /odom first, then its command.
        assert!(a.on_odom(t, 0.0, 0.0, now).is_none());
        assert!(a.answer_due(&mut ca).is_empty(), "no command yet");
        a.on_command(&cmd(10_000_000, 0.3));
        let ra = a.answer_due(&mut ca);
        // b: the command first.
        b.on_command(&cmd(10_000_000, 0.3));
        assert!(b.answer_due(&mut cb).is_empty(), "no /odom yet");
        b.on_odom(t, 0.0, 0.0, now);
        let rb = b.answer_due(&mut cb);
        assert_eq!(ra.len(), 1);
        assert_eq!(rb.len(), 1);
        assert_eq!(ra[0].motor_cmd, rb[0].motor_cmd);
        assert!(
            ra[0].motor_cmd.data[0] > 0.0,
            "driving forwards: {:?}",
            ra[0]
        );
        assert_eq!(crate::answered_stamp(&ra[0].motor_cmd), Some(t));
    }

    #[test]
    fn a_repeated_odom_gets_the_same_answer_again_and_a_repeated_command_is_dropped() {
        let mut l = CmdLockstep::default();
        let mut c = ctrl();
        let now = Instant::now();
        let t = Time::from_nanos(10_000_000);
        l.on_odom(t, 0.0, 0.0, now);
        l.on_command(&cmd(10_000_000, 0.3));
        let first = l.answer_due(&mut c).remove(0).motor_cmd;
        assert_eq!(l.on_odom(t, 0.0, 0.0, now), Some(first));
        l.on_command(&cmd(10_000_000, -0.3));
        assert!(
            l.answer_due(&mut c).is_empty(),
            "a repeat is not a new period"
        );
    }

    #[test]
    fn after_giving_up_every_odom_is_answered_at_once_until_a_command_comes() {
        let mut l = CmdLockstep::default();
        let mut c = ctrl();
        let now = Instant::now();
        assert_eq!(
            l.deadline(Duration::from_secs(1)),
            None,
            "no command ever yet"
        );
        l.on_command(&cmd(10_000_000, 0.1));
        l.on_odom(Time::from_nanos(10_000_000), 0.0, 0.0, now);
        assert_eq!(l.answer_due(&mut c).len(), 1);
        l.on_odom(Time::from_nanos(20_000_000), 0.0, 0.0, now);
        assert_eq!(
            l.deadline(Duration::from_secs(1)),
            Some(now + Duration::from_secs(1))
        );
        assert_eq!(l.give_up(), Some(Time::from_nanos(20_000_000)));
        assert_eq!(
            l.answer_due(&mut c).len(),
            1,
            "answered on the last command"
        );
        l.on_odom(Time::from_nanos(30_000_000), 0.0, 0.0, now);
        assert_eq!(l.answer_due(&mut c).len(), 1, "still passing");
        l.on_command(&cmd(40_000_000, 0.1));
        l.on_odom(Time::from_nanos(50_000_000), 0.0, 0.0, now);
        assert_eq!(
            l.answer_due(&mut c).len(),
            0,
            "a command came: waiting again"
        );
    }
}
