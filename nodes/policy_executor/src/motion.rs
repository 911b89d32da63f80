//! The outer-loop motion controller of seed 002 §3.3.1: from the desired (next cell
//! centre) and current pose to the desired forward and rotational velocities (v_d, ω_d)
//! that the inner PI loop (`velocity_controller`, §3.3.2) tracks. As the report's test
//! code does it (`turn_to`, then `move_to_next`, Figure 4.6): first turn on the spot to
//! the heading of the next cell, then drive to its centre, steering on the bearing to it.

use crate::sensing::{Pose2, wrap_rad};

/// Gains and limits of the controller.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionConfig {
    pub max_linear_mps: f64,
    pub max_angular_radps: f64,
    /// ω_d = k · heading error [1/s].
    pub heading_gain_per_s: f64,
    /// `turn_to` is done inside this heading error [rad].
    pub heading_tolerance_rad: f64,
    /// `move_to_next` is done inside this distance [m].
    pub position_tolerance_m: f64,
    /// Braking rate towards a centre where the robot stops [m/s²]; below the inner
    /// loop's ramp, so it can follow.
    pub deceleration_mps2: f64,
}

impl MotionConfig {
    /// Heading error [rad] beyond which `move_to_next` stops and turns again.
    pub const RETURN_TO_TURN_RAD: f64 = 0.6;
    /// Within this distance [m] of the target the steering is frozen (the bearing to a
    /// point one passes beside swings wildly).
    pub const NO_STEER_WITHIN_M: f64 = 0.06;
    /// Slowest forward speed while moving [m/s], so the robot does not creep forever.
    pub const MIN_LINEAR_MPS: f64 = 0.03;
    /// Braking ends this far before the centre [m] (what the lagging robot still rolls).
    pub const BRAKE_LEAD_M: f64 = 0.015;
    /// Slowing down by clearance never takes the top speed below this fraction of
    /// `max_linear_mps` (a robot in a corridor one cell wide still gets through).
    pub const CLEARANCE_SPEED_FLOOR: f64 = 0.4;
}

/// Which half of the report's motion primitive is running.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MotionPhase {
    /// `turn_to`: on the spot.
    Turn,
    /// `move_to_next`.
    Move,
}

/// One controller output.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionStep {
    pub v_mps: f64,
    pub w_radps: f64,
    /// The target centre has been reached (within the tolerance, or passed).
    pub arrived: bool,
    pub phase: MotionPhase,
}

/// Drives to one target point; keeps the phase between calls.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionController {
    pub config: MotionConfig,
    /// Where the current leg started [m] (the target's predecessor).
    from_m: (f64, f64),
    target_m: (f64, f64),
    /// Whether to brake to a stop at the target (false: the next leg goes straight on).
    stop_at_target: bool,
    phase: MotionPhase,
    /// Slow down by clearance ([`MotionController::set_slow_clearance_m`]): below this much
    /// free space ahead [m] the top speed scales down; 0 = off.
    slow_clearance_m: f64,
    /// Free space ahead [m], as last measured ([`MotionController::set_clearance_m`]).
    clearance_m: f64,
}

impl MotionController {
    pub fn new(config: MotionConfig) -> MotionController {
        MotionController {
            config,
            from_m: (0.0, 0.0),
            target_m: (0.0, 0.0),
            stop_at_target: true,
            phase: MotionPhase::Turn,
            slow_clearance_m: 0.0,
            clearance_m: f64::INFINITY,
        }
    }

    /// Slow down by clearance: with free space ahead c below `slow_m`, `move_to_next`'s top
    /// speed is `max_linear_mps · max(c / slow_m, CLEARANCE_SPEED_FLOOR)`, so the robot
    /// comes up to an obstacle slowly enough that a pose error shows in the sonar before it
    /// is a contact. `slow_m` = 0 turns it off (the top speed is `max_linear_mps`).
    pub fn set_slow_clearance_m(&mut self, slow_m: f64) {
        self.slow_clearance_m = slow_m.max(0.0);
    }

    /// The free space ahead [m] (the executor: its nearest front sonar range); `inf` = none
    /// seen.
    pub fn set_clearance_m(&mut self, clearance_m: f64) {
        self.clearance_m = if clearance_m.is_nan() {
            f64::INFINITY
        } else {
            clearance_m.max(0.0)
        };
    }

    /// `max_linear_mps` scaled by the clearance ahead (see [`Self::set_slow_clearance_m`]).
    pub fn top_speed_mps(&self) -> f64 {
        let max = self.config.max_linear_mps;
        if self.slow_clearance_m <= 0.0 || self.clearance_m >= self.slow_clearance_m {
            return max;
        }
        max * (self.clearance_m / self.slow_clearance_m).max(MotionConfig::CLEARANCE_SPEED_FLOOR)
    }

    /// Starts a leg from the current pose to `target_m`. A leg that goes on in the
    /// direction already faced skips `turn_to`.
    pub fn start_leg(&mut self, pose: Pose2, target_m: (f64, f64), stop_at_target: bool) {
        self.from_m = (pose.x_m, pose.y_m);
        self.target_m = target_m;
        self.stop_at_target = stop_at_target;
        let err = self.heading_error(pose);
        self.phase = if err.abs() <= 4.0 * self.config.heading_tolerance_rad {
            MotionPhase::Move
        } else {
            MotionPhase::Turn
        };
    }

    pub fn target_m(&self) -> (f64, f64) {
        self.target_m
    }

    pub fn phase(&self) -> MotionPhase {
        self.phase
    }

    /// Whether the leg brakes at its target.
    pub fn stops_at_target(&self) -> bool {
        self.stop_at_target
    }

    /// Bearing of the target from the pose minus the heading, in (−π, π].
    fn heading_error(&self, pose: Pose2) -> f64 {
        let (dx, dy) = (self.target_m.0 - pose.x_m, self.target_m.1 - pose.y_m);
        if dx.hypot(dy) < 1e-9 {
            return 0.0;
        }
        wrap_rad(dy.atan2(dx) - pose.yaw_rad)
    }

    /// Distance still to go along the leg's direction [m] (negative once passed).
    fn along_m(&self, pose: Pose2) -> f64 {
        let (lx, ly) = (
            self.target_m.0 - self.from_m.0,
            self.target_m.1 - self.from_m.1,
        );
        let len = lx.hypot(ly);
        let (px, py) = (self.target_m.0 - pose.x_m, self.target_m.1 - pose.y_m);
        if len < 1e-9 {
            return px.hypot(py);
        }
        (px * lx + py * ly) / len
    }

    /// One control step (§3.3.1: x_d, y_d from the target, x, y, θ from odometry).
    pub fn step(&mut self, pose: Pose2) -> MotionStep {
        let c = self.config;
        let dist = (self.target_m.0 - pose.x_m).hypot(self.target_m.1 - pose.y_m);
        let along = self.along_m(pose);
        let out = |v: f64, w: f64, arrived: bool, phase| MotionStep {
            v_mps: v,
            w_radps: w,
            arrived,
            phase,
        };
        if dist <= c.position_tolerance_m || (self.phase == MotionPhase::Move && along <= 0.0) {
            return out(0.0, 0.0, true, self.phase);
        }
        let err = self.heading_error(pose);
        let w = (c.heading_gain_per_s * err).clamp(-c.max_angular_radps, c.max_angular_radps);
        match self.phase {
            MotionPhase::Turn => {
                if err.abs() <= c.heading_tolerance_rad {
                    self.phase = MotionPhase::Move;
                    return self.step(pose);
                }
                out(0.0, w, false, MotionPhase::Turn)
            }
            MotionPhase::Move => {
                if err.abs() > MotionConfig::RETURN_TO_TURN_RAD && dist > 0.1 {
                    self.phase = MotionPhase::Turn;
                    return out(0.0, w, false, MotionPhase::Turn);
                }
                // The inner PI loop lags its reference by ~0.2 s: braking aims
                // `BRAKE_LEAD_M` short so the robot comes to rest on the centre.
                let brake = if self.stop_at_target {
                    (2.0 * c.deceleration_mps2 * (along - MotionConfig::BRAKE_LEAD_M).max(0.0))
                        .sqrt()
                } else {
                    f64::INFINITY
                };
                let v = self
                    .top_speed_mps()
                    .min(brake)
                    .max(MotionConfig::MIN_LINEAR_MPS)
                    * err.cos().max(0.0);
                let w = if dist < MotionConfig::NO_STEER_WITHIN_M {
                    0.0
                } else {
                    w
                };
                out(v, w, false, MotionPhase::Move)
            }
        }
    }
}
