//! The sim node's arm without DDS: the tick schedule on sim time, the command rules and the
//! reset order, so that the sim node (`sim::node_core`) and the in-process node
//! loop ([`crate::nodeloop`]) run the same code. Per tick (stamp t, every `tick_ns`):
//! 1. the commands that came are put in force with [`ArmTicker::apply`] (a NaN/inf or a
//!    wrong-length command is refused and the previous one stays);
//! 2. [`ArmTicker::finish`]: a command older than `command_timeout_s` of sim time stops the
//!    arm ([`ArmSim::stop`], as diff_drive_controller's `cmd_vel_timeout`); a reset asked for
//!    since the last tick resets the arm instead of stepping it (arm upright, object
//!    re-placed, a new `/arm/target`), so no `/arm/joint_states` of the old episode carries a
//!    stamp of the new one; otherwise the arm steps one tick;
//! 3. the tick's messages, in publishing order: the target (after a reset), `/arm/contact`,
//!    `/arm/joint_states`, stamped t.

use msgs::{Float64MultiArray, JointState, PointStamped, StringMsg, Time};

use crate::sim::{ArmSim, velocities_from_msg};

/// Why a `/arm/joint_velocity_cmd` is refused (the previous command stays).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CommandRefused {
    #[error("{0}: refused, the previous command stays")]
    Malformed(String),
    #[error(
        "/arm/joint_velocity_cmd {0:?} rad/s is not finite: refused, the previous command stays"
    )]
    NotFinite([f64; 3]),
}

/// What one tick gave.
#[derive(Clone, Debug)]
pub struct Tick {
    pub stamp: Time,
    /// A stale command stopped the arm: the command's age [s of sim time].
    pub stopped_after_s: Option<f64>,
    /// The arm was reset (and not stepped); the new target is [`Self::target`].
    pub reset: bool,
    pub target: Option<PointStamped>,
    pub contact: StringMsg,
    pub joint_states: JointState,
}

/// The arm, its tick schedule and its command state.
#[derive(Clone, Debug)]
pub struct ArmTicker {
    sim: ArmSim,
    tick_ns: i64,
    /// A command older than this [s of sim time] stops the arm; 0 = never.
    command_timeout_s: f64,
    next_tick_ns: i64,
    reset_pending: bool,
    /// Sim time of the last command put in force [ns].
    last_cmd_ns: i64,
}

impl ArmTicker {
    /// `sim` ticking every `tick_ns` of sim time from `now_ns` on (the first tick one
    /// period later), stopped by a command older than `command_timeout_s` (0 = never).
    pub fn new(sim: ArmSim, tick_ns: i64, command_timeout_s: f64, now_ns: i64) -> ArmTicker {
        let tick_ns = tick_ns.max(1);
        ArmTicker {
            sim,
            tick_ns,
            command_timeout_s,
            next_tick_ns: now_ns + tick_ns,
            reset_pending: false,
            last_cmd_ns: now_ns,
        }
    }

    /// The arm.
    pub fn sim(&self) -> &ArmSim {
        &self.sim
    }

    /// The stamp of the next tick if it is due at sim time `now_ns` (its commands are then
    /// applied, and [`Self::finish`] ends it).
    pub fn due(&self, now_ns: i64) -> Option<Time> {
        (now_ns >= self.next_tick_ns).then(|| Time::from_nanos(self.next_tick_ns))
    }

    /// `/sim/reset`: the arm is reset at its next tick instead of stepping.
    pub fn request_reset(&mut self) {
        self.reset_pending = true;
    }

    /// Puts a command in force at the tick stamped `stamp`, or refuses it.
    pub fn apply(&mut self, msg: &Float64MultiArray, stamp: Time) -> Result<(), CommandRefused> {
        let v = velocities_from_msg(msg).map_err(|e| CommandRefused::Malformed(e.to_string()))?;
        if !v.iter().all(|x| x.is_finite()) {
            return Err(CommandRefused::NotFinite(v));
        }
        self.sim.set_velocity_command(v);
        self.last_cmd_ns = stamp.to_nanos();
        Ok(())
    }

    /// Ends the tick stamped `stamp` ([`Self::due`]): stale stop, then reset or step.
    pub fn finish(&mut self, stamp: Time) -> Tick {
        self.next_tick_ns = stamp.to_nanos() + self.tick_ns;
        let age_s = (stamp.to_nanos() - self.last_cmd_ns) as f64 * 1e-9;
        let stale = self.command_timeout_s > 0.0
            && age_s > self.command_timeout_s
            && self.sim.velocity_command_radps() != [0.0; 3];
        if stale {
            self.sim.stop();
        }
        let reset = std::mem::take(&mut self.reset_pending);
        let target = if reset {
            self.sim.reset();
            self.last_cmd_ns = stamp.to_nanos();
            Some(self.sim.target_msg(stamp))
        } else {
            self.sim.step(self.tick_ns as f64 * 1e-9);
            None
        };
        Tick {
            stamp,
            stopped_after_s: stale.then_some(age_s),
            reset,
            target,
            contact: self.sim.contact_msg(),
            joint_states: self.sim.joint_state_msg(stamp),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ArmParams;

    const TICK_NS: i64 = 10_000_000;

    fn ticker(timeout_s: f64) -> ArmTicker {
        let sim = ArmSim::new(ArmParams::default(), 1).expect("default arm");
        ArmTicker::new(sim, TICK_NS, timeout_s, 0)
    }

    fn cmd(v: &[f64]) -> Float64MultiArray {
        Float64MultiArray {
            data: v.to_vec(),
            ..Float64MultiArray::default()
        }
    }

    /// Runs the ticks due up to `t_ns`; returns them.
    fn run_to(t: &mut ArmTicker, t_ns: i64) -> Vec<Tick> {
        let mut out = Vec::new();
        while let Some(stamp) = t.due(t_ns) {
            out.push(t.finish(stamp));
        }
        out
    }

    #[test]
    fn ticks_come_every_period_of_sim_time_stamped_with_it() {
        let mut t = ticker(0.0);
        assert!(
            t.due(TICK_NS - 1).is_none(),
            "the first tick is one period in"
        );
        let ticks = run_to(&mut t, 35_000_000);
        let stamps: Vec<i64> = ticks.iter().map(|k| k.stamp.to_nanos()).collect();
        assert_eq!(stamps, vec![10_000_000, 20_000_000, 30_000_000]);
        assert!(ticks.iter().all(|k| k.joint_states.header.stamp == k.stamp));
        assert!(t.due(35_000_000).is_none());
    }

    #[test]
    fn a_refused_command_leaves_the_previous_one_in_force() {
        let mut t = ticker(0.0);
        let at = Time::from_nanos(TICK_NS);
        t.apply(&cmd(&[0.1, 0.0, 0.0]), at).expect("a good command");
        assert!(matches!(
            t.apply(&cmd(&[f64::NAN, 0.0, 0.0]), at),
            Err(CommandRefused::NotFinite(_))
        ));
        assert!(matches!(
            t.apply(&cmd(&[0.1, 0.0]), at),
            Err(CommandRefused::Malformed(_))
        ));
        assert_eq!(t.sim().velocity_command_radps(), [0.1, 0.0, 0.0]);
    }

    #[test]
    fn a_stale_command_stops_the_arm_once() {
        let mut t = ticker(0.05);
        t.apply(&cmd(&[0.2, 0.0, 0.0]), Time::from_nanos(0))
            .expect("a good command");
        let ticks = run_to(&mut t, 100_000_000);
        let stops: Vec<(i64, f64)> = ticks
            .iter()
            .filter_map(|k| k.stopped_after_s.map(|a| (k.stamp.to_nanos(), a)))
            .collect();
        // Older than 0.05 s first at the 60 ms tick; stopped, the arm stays stopped.
        assert_eq!(stops.len(), 1, "{stops:?}");
        assert_eq!(stops[0].0, 60_000_000);
        assert!((stops[0].1 - 0.06).abs() < 1e-9);
        assert_eq!(t.sim().velocity_command_radps(), [0.0; 3]);
    }

    #[test]
    fn a_reset_replaces_the_next_step_and_sends_a_new_target() {
        let mut t = ticker(0.0);
        t.apply(&cmd(&[0.5, 0.5, 0.5]), Time::from_nanos(0))
            .expect("a good command");
        run_to(&mut t, 50_000_000);
        let moved = t.sim().joint_state_msg(Time::default()).position;
        t.request_reset();
        let k = t.finish(t.due(60_000_000).expect("due"));
        assert!(k.reset && k.target.is_some());
        assert_eq!(k.target.as_ref().map(|p| p.header.stamp), Some(k.stamp));
        let upright = ArmSim::new(ArmParams::default(), 1)
            .expect("default arm")
            .joint_state_msg(Time::default())
            .position;
        assert_ne!(moved, upright, "the command moved the arm");
        assert_eq!(k.joint_states.position, upright, "reset, not stepped");
        // The next tick steps again, with no target.
        let k = t.finish(t.due(70_000_000).expect("due"));
        assert!(!k.reset && k.target.is_none());
    }
}
