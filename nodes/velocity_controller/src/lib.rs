//! Inner-loop velocity controller of seed 002, section 3.3.2: PI on the velocity errors
//! (eq. 3.19–3.22) → mean and differential motor voltages [e_am, e_ad]. No DDS here.
//!
//! The node is [`node::VelNode`] (the node contract, `pioneer_node::NodeCore`); it calls
//! [`VelocityController::set_command`] per `/cmd_vel` message,
//! [`VelocityController::set_measurement`] per `/odom` message (its twist and stamp),
//! [`VelocityController::update_from_latest`] at `control_rate_hz` and publishes
//! [`MotorCommand::to_msg`] for `/motor_cmd` (or [`MotorCommand::ZERO`] on an error, after
//! logging it), and [`VelocityController::set_gains`] when a gain parameter is set at run
//! time. [`VelocityController::update`] is the PI step itself, with the measurement given.
//!
//! Voltage convention (shared with `sim`): e_am = (e_r + e_l)/2 is the mean of the wheel
//! voltages, e_ad = e_r − e_l their difference (positive turns counter-clockwise, as
//! T = L (F_R − F_L)/2 in eq. 3.14 says).

pub mod lockstep;
pub mod node;
mod params;

pub use params::{ControlTrigger, DESCRIPTIONS, Gains, ParamError, Params};

use msgs::Float64MultiArray;

/// Errors of the controller core. Each is handled where it is returned; none changes the
/// controller's state.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerError {
    /// A `/cmd_vel` with NaN or ±inf: refused; the last valid command stays in force (its
    /// age keeps counting, so `cmd_vel_timeout_s` still brakes if no valid one follows).
    #[error("cmd_vel ({v_mps}, {w_radps}) is not finite: ignored, keeping the last valid command")]
    NonFiniteCommand {
        /// Linear part [m/s].
        v_mps: f64,
        /// Angular part [rad/s].
        w_radps: f64,
    },
    /// A measured twist with NaN or ±inf: no output computed; publish [`MotorCommand::ZERO`].
    #[error("measured twist ({v_mps}, {w_radps}) is not finite: braking with 0 V")]
    NonFiniteMeasurement {
        /// Linear part [m/s].
        v_mps: f64,
        /// Angular part [rad/s].
        w_radps: f64,
    },
    /// No `/odom` yet, or the last one is older than `odom_timeout_s`: output 0 V, the
    /// integrators are emptied (so the return of odometry gives no kick).
    #[error("no odometry for {age_s} s (odom_timeout_s {timeout_s}): braking with 0 V")]
    StaleMeasurement {
        /// Age of the newest measurement [s] (inf if none yet).
        age_s: f64,
        /// The limit [s].
        timeout_s: f64,
    },
    /// `dt` is not a positive finite number of seconds.
    #[error("control step {dt_s} s is not > 0")]
    BadTimeStep {
        /// The offending step [s].
        dt_s: f64,
    },
    /// A parameter or gain is out of range.
    #[error(transparent)]
    Param(#[from] ParamError),
}

/// Motor voltages for `/motor_cmd`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorCommand {
    /// Mean voltage e_am [V].
    pub e_am_v: f64,
    /// Differential voltage e_ad = e_r − e_l [V].
    pub e_ad_v: f64,
    /// True if the output clamp cut the PI output this step.
    pub saturated: bool,
}

impl MotorCommand {
    /// 0 V on both wheels.
    pub const ZERO: MotorCommand = MotorCommand {
        e_am_v: 0.0,
        e_ad_v: 0.0,
        saturated: false,
    };

    /// std_msgs/Float64MultiArray `[e_am, e_ad]` as DESIGN.md specifies for `/motor_cmd`.
    pub fn to_msg(&self) -> Float64MultiArray {
        Float64MultiArray::vector("e_am_e_ad_volts", vec![self.e_am_v, self.e_ad_v])
    }

    /// The lockstep answer to the `/odom` stamped `stamp`: [`MotorCommand::to_msg`] with a
    /// second layout dimension of size 1 labelled `answers_ns=<stamp, ns>` (the data stays
    /// `[e_am, e_ad]`), so the sim can tell the answer to a period from the same answer
    /// sent again ([`answered_stamp`]).
    pub fn to_msg_answering(&self, stamp: msgs::Time) -> Float64MultiArray {
        let mut m = self.to_msg();
        m.layout.dim.push(msgs::MultiArrayDimension {
            label: format!("{ANSWER_STAMP_PREFIX}{}", stamp.to_nanos()),
            size: 1,
            stride: 1,
        });
        m
    }
}

/// Prefix of the label of a lockstep `/motor_cmd`'s second layout dimension
/// ([`MotorCommand::to_msg_answering`]).
pub const ANSWER_STAMP_PREFIX: &str = "answers_ns=";

/// The `/odom` stamp a lockstep `/motor_cmd` answers; `None` for a command without one
/// (timer or odom trigger, another publisher).
pub fn answered_stamp(m: &Float64MultiArray) -> Option<msgs::Time> {
    m.layout.dim.iter().find_map(|d| {
        d.label
            .strip_prefix(ANSWER_STAMP_PREFIX)
            .and_then(|ns| ns.parse::<i64>().ok())
            .map(msgs::Time::from_nanos)
    })
}

/// Limits the per-wheel voltages to ±`battery_v`, giving the differential channel priority
/// (so the robot keeps steering when the linear demand saturates). Returns
/// (e_am, e_ad, linear clipped, angular clipped).
pub fn clamp_to_battery(e_am_v: f64, e_ad_v: f64, battery_v: f64) -> (f64, f64, bool, bool) {
    // Wheel voltages e_r = e_am + e_ad/2, e_l = e_am − e_ad/2 stay within ±V_b iff
    // |e_ad| ≤ 2 V_b and |e_am| ≤ V_b − |e_ad|/2.
    let ad = e_ad_v.clamp(-2.0 * battery_v, 2.0 * battery_v);
    let am_limit = battery_v - ad.abs() / 2.0;
    let am = e_am_v.clamp(-am_limit, am_limit);
    (am, ad, am != e_am_v, ad != e_ad_v)
}

/// The PI velocity controller with command conditioning.
#[derive(Clone, Debug)]
pub struct VelocityController {
    params: Params,
    gains: Gains,
    /// Last valid command (after velocity limits) [m/s, rad/s].
    target: (f64, f64),
    /// Time of the last valid command [s] (node clock).
    target_stamp_s: Option<f64>,
    /// Acceleration-limited reference the PI tracks [m/s, rad/s].
    reference: (f64, f64),
    /// ∫ e_v dt [m] and ∫ e_ω dt [rad].
    integral: (f64, f64),
    /// Latest measured twist [m/s, rad/s] and its stamp [s].
    measurement: Option<(f64, f64, f64)>,
    /// Time of the last control step [s] (for dt of the wrapper's steps).
    last_step_s: Option<f64>,
}

impl VelocityController {
    /// A controller at rest with validated `params`.
    pub fn new(params: Params) -> Result<Self, ControllerError> {
        params.validate()?;
        Ok(VelocityController {
            gains: params.gains(),
            params,
            target: (0.0, 0.0),
            target_stamp_s: None,
            reference: (0.0, 0.0),
            integral: (0.0, 0.0),
            measurement: None,
            last_step_s: None,
        })
    }

    /// The parameters in use (gains as at start; see [`Self::gains`]).
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The gains in use.
    pub fn gains(&self) -> Gains {
        self.gains
    }

    /// The reference currently tracked (after velocity, acceleration and timeout handling).
    pub fn reference(&self) -> (f64, f64) {
        self.reference
    }

    /// Back to rest: no command, zero reference, empty integrators.
    pub fn reset(&mut self) {
        self.target = (0.0, 0.0);
        self.target_stamp_s = None;
        self.reference = (0.0, 0.0);
        self.integral = (0.0, 0.0);
        self.measurement = None;
        self.last_step_s = None;
    }

    /// The wrapper's step for `control_trigger: odom`: takes the `/odom` twist stamped
    /// `stamp_s` and answers it with exactly one command (the sim's lockstep waits for it).
    /// dt is the gap to the previous step's stamp, or 1 / `control_rate_hz` on the first
    /// step and when the stamps do not advance (a sim reset). On an error the command is
    /// [`MotorCommand::ZERO`] and the error is returned for the wrapper to log.
    pub fn on_odom(
        &mut self,
        v_mps: f64,
        w_radps: f64,
        stamp_s: f64,
    ) -> (MotorCommand, Option<ControllerError>) {
        if let Err(e) = self.set_measurement(v_mps, w_radps, stamp_s) {
            return (MotorCommand::ZERO, Some(e));
        }
        self.step_at(stamp_s)
    }

    /// The wrapper's step for `control_trigger: timer` at node time `now_s`, on the latest
    /// measurement; dt as in [`Self::on_odom`].
    pub fn on_timer(&mut self, now_s: f64) -> (MotorCommand, Option<ControllerError>) {
        self.step_at(now_s)
    }

    fn step_at(&mut self, now_s: f64) -> (MotorCommand, Option<ControllerError>) {
        let nominal = 1.0 / self.params.control_rate_hz;
        let dt_s = match self.last_step_s.replace(now_s) {
            Some(prev) if now_s > prev && (now_s - prev).is_finite() => now_s - prev,
            _ => nominal,
        };
        match self.update_from_latest(now_s, dt_s) {
            Ok(m) => (m, None),
            Err(e) => (MotorCommand::ZERO, Some(e)),
        }
    }

    /// The measured twist of an `/odom` message stamped `stamp_s`. NaN/inf is refused and
    /// the previous measurement kept (it then ages out through `odom_timeout_s`).
    pub fn set_measurement(
        &mut self,
        v_mps: f64,
        w_radps: f64,
        stamp_s: f64,
    ) -> Result<(), ControllerError> {
        if !(v_mps.is_finite() && w_radps.is_finite() && stamp_s.is_finite()) {
            return Err(ControllerError::NonFiniteMeasurement { v_mps, w_radps });
        }
        self.measurement = Some((v_mps, w_radps, stamp_s));
        Ok(())
    }

    /// One control step at `now_s` with the latest measurement: [`Self::update`], unless
    /// the measurement is missing or older than `odom_timeout_s` (0 = never stale), which
    /// empties the integrators and returns [`ControllerError::StaleMeasurement`].
    pub fn update_from_latest(
        &mut self,
        now_s: f64,
        dt_s: f64,
    ) -> Result<MotorCommand, ControllerError> {
        let timeout_s = self.params.odom_timeout_s;
        let (v, w, stamp_s) = self.measurement.unwrap_or((0.0, 0.0, f64::NEG_INFINITY));
        let age_s = now_s - stamp_s;
        if self.measurement.is_none() || (timeout_s > 0.0 && age_s > timeout_s) {
            self.integral = (0.0, 0.0);
            return Err(ControllerError::StaleMeasurement { age_s, timeout_s });
        }
        self.update(now_s, v, w, dt_s)
    }

    /// New gains at run time. Invalid gains are refused and the old ones kept. The integral
    /// *voltage* K_I·∫e is preserved across the change (bumpless transfer); a K_I set to 0
    /// empties its integrator.
    pub fn set_gains(&mut self, gains: Gains) -> Result<(), ControllerError> {
        gains.validate()?;
        let rescale = |integral: f64, ki_old: f64, ki_new: f64| {
            if ki_new == 0.0 {
                0.0
            } else if ki_old == 0.0 {
                integral
            } else {
                integral * ki_old / ki_new
            }
        };
        self.integral = (
            rescale(self.integral.0, self.gains.ki_linear, gains.ki_linear),
            rescale(self.integral.1, self.gains.ki_angular, gains.ki_angular),
        );
        self.gains = gains;
        Ok(())
    }

    /// A `/cmd_vel` (linear.x [m/s], angular.z [rad/s]) received at `now_s`. Clamped to the
    /// velocity limits. NaN/inf is refused: the last valid command is kept, and its stamp is
    /// *not* refreshed, so a stream of bad commands ends in the timeout brake.
    pub fn set_command(
        &mut self,
        v_mps: f64,
        w_radps: f64,
        now_s: f64,
    ) -> Result<(), ControllerError> {
        if !(v_mps.is_finite() && w_radps.is_finite()) {
            return Err(ControllerError::NonFiniteCommand { v_mps, w_radps });
        }
        let p = &self.params;
        self.target = (
            v_mps.clamp(-p.max_linear_velocity_mps, p.max_linear_velocity_mps),
            w_radps.clamp(-p.max_angular_velocity_radps, p.max_angular_velocity_radps),
        );
        self.target_stamp_s = Some(now_s);
        Ok(())
    }

    /// True if the last command is older than `cmd_vel_timeout_s` (never when 0).
    pub fn is_stale(&self, now_s: f64) -> bool {
        let timeout = self.params.cmd_vel_timeout_s;
        match self.target_stamp_s {
            Some(t) => timeout > 0.0 && now_s - t > timeout,
            None => false,
        }
    }

    /// One control step of `dt_s` at `now_s` with the measured twist (from `/odom`).
    pub fn update(
        &mut self,
        now_s: f64,
        measured_v_mps: f64,
        measured_w_radps: f64,
        dt_s: f64,
    ) -> Result<MotorCommand, ControllerError> {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(ControllerError::BadTimeStep { dt_s });
        }
        if !(measured_v_mps.is_finite() && measured_w_radps.is_finite()) {
            return Err(ControllerError::NonFiniteMeasurement {
                v_mps: measured_v_mps,
                w_radps: measured_w_radps,
            });
        }
        // A stale command brakes to zero (through the acceleration ramp).
        let stale = self.is_stale(now_s);
        let target = if stale { (0.0, 0.0) } else { self.target };
        let p = &self.params;
        self.reference = (
            ramp(
                self.reference.0,
                target.0,
                p.max_linear_acceleration_mps2,
                dt_s,
            ),
            ramp(
                self.reference.1,
                target.1,
                p.max_angular_acceleration_radps2,
                dt_s,
            ),
        );
        // A stale command, once braked to a zero reference, leaves the motors unpowered and
        // the integrators empty: a robot held against an obstacle would otherwise keep the
        // wound-up integral on its motors (as volts) for as long as nobody commands it.
        if stale && self.reference == (0.0, 0.0) {
            self.integral = (0.0, 0.0);
            return Ok(MotorCommand::ZERO);
        }
        // seed 002, eq. 3.19–3.20: e_v = v − v_d, e_ω = ω − ω_d.
        let e_v = measured_v_mps - self.reference.0;
        let e_w = measured_w_radps - self.reference.1;
        let g = self.gains;
        let candidate = (self.integral.0 + e_v * dt_s, self.integral.1 + e_w * dt_s);
        // seed 002, eq. 3.21–3.22: e_am = −K_P1 e_v − K_I1 ∫e_v, e_ad = −K_P2 e_ω − K_I2 ∫e_ω.
        let am = -g.kp_linear * e_v - g.ki_linear * candidate.0;
        let ad = -g.kp_angular * e_w - g.ki_angular * candidate.1;
        let (am_out, ad_out, am_clip, ad_clip) = clamp_to_battery(am, ad, p.battery_voltage_v);
        // Anti-windup by conditional integration: while a channel is clipped, its integrator
        // only moves if that moves the output back towards the allowed range.
        let keep = |clipped: bool, unclamped: f64, clamped: f64, step: f64, ki: f64| {
            // d(output)/d(integral) = −ki; integrating `step` changes the output by −ki·step.
            !clipped || (unclamped - clamped) * (-ki * step) < 0.0
        };
        if keep(am_clip, am, am_out, e_v * dt_s, g.ki_linear) {
            self.integral.0 = candidate.0;
        }
        if keep(ad_clip, ad, ad_out, e_w * dt_s, g.ki_angular) {
            self.integral.1 = candidate.1;
        }
        Ok(MotorCommand {
            e_am_v: am_out,
            e_ad_v: ad_out,
            saturated: am_clip || ad_clip,
        })
    }
}

/// Moves `from` towards `to` by at most `max_rate · dt` (unlimited when `max_rate` is 0).
fn ramp(from: f64, to: f64, max_rate: f64, dt_s: f64) -> f64 {
    if max_rate == 0.0 {
        return to;
    }
    let step = max_rate * dt_s;
    let d = to - from;
    if d.abs() <= step {
        to
    } else {
        from + step.copysign(d)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unlimited() -> Params {
        Params {
            max_linear_acceleration_mps2: 0.0,
            max_angular_acceleration_radps2: 0.0,
            ..Params::default()
        }
    }

    #[test]
    fn first_step_output_is_kp_times_error_plus_ki_times_its_integral() {
        // v_d = 0.5, v = 0, dt = 0.01: e_v = −0.5, ∫ = −0.005 →
        // e_am = −20 · (−0.5) − 100 · (−0.005) = 10 + 0.5 = 10.5 V; e_ad = 0.
        let mut c = VelocityController::new(unlimited()).expect("valid");
        c.set_command(0.5, 0.0, 0.0).expect("finite");
        let m = c.update(0.01, 0.0, 0.0, 0.01).expect("ok");
        assert!((m.e_am_v - 10.5).abs() < 1e-12, "{m:?}");
        assert_eq!(m.e_ad_v, 0.0);
        assert!(!m.saturated);
    }

    #[test]
    fn positive_turn_error_gives_positive_differential_voltage() {
        // ω_d = 0.5, ω = 0: e_ω = −0.5 → e_ad = 10 · 0.5 + 50 · 0.005 = 5.25 V (right wheel
        // faster: counter-clockwise).
        let mut c = VelocityController::new(unlimited()).expect("valid");
        c.set_command(0.0, 0.5, 0.0).expect("finite");
        let m = c.update(0.01, 0.0, 0.0, 0.01).expect("ok");
        assert!((m.e_ad_v - 5.25).abs() < 1e-12, "{m:?}");
    }

    #[test]
    fn output_never_puts_more_than_battery_voltage_on_a_wheel() {
        // Full forward and full turn demand: e_ad gets priority (≤ 24 V), e_am what is left.
        let (am, ad, am_clip, ad_clip) = clamp_to_battery(30.0, 10.0, 12.0);
        assert_eq!((am, ad), (7.0, 10.0)); // e_r = 12, e_l = 2
        assert!(am_clip && !ad_clip);
        let (am, ad, _, ad_clip) = clamp_to_battery(0.0, -40.0, 12.0);
        assert_eq!((am, ad), (0.0, -24.0)); // e_r = −12, e_l = +12
        assert!(ad_clip);
    }

    #[test]
    fn integrator_does_not_wind_up_while_saturated() {
        // A robot held still (measured 0) under a 1.2 m/s command saturates at 12 V. After
        // 10 s, letting go must not leave a huge integral: with conditional integration
        // ∫e_v stays where the output first clipped, |K_I1 ∫| ≤ 12 V + K_P1 · 1.2 = 36 V.
        let mut c = VelocityController::new(unlimited()).expect("valid");
        c.set_command(1.2, 0.0, 0.0).expect("finite");
        for k in 1..=1000 {
            c.set_command(1.2, 0.0, k as f64 * 0.01).expect("finite");
            let m = c.update(k as f64 * 0.01, 0.0, 0.0, 0.01).expect("ok");
            assert!(m.e_am_v <= 12.0);
        }
        assert!(
            c.integral.0.abs() * 100.0 <= 36.0,
            "integral {}",
            c.integral.0
        );
        // Measured at the target now: output drops below saturation at once.
        let m = c.update(10.01, 1.2, 0.0, 0.01).expect("ok");
        assert!(m.e_am_v < 12.0, "{m:?}");
    }

    #[test]
    fn commands_are_clamped_to_velocity_limits() {
        let mut c = VelocityController::new(unlimited()).expect("valid");
        c.set_command(5.0, -50.0, 0.0).expect("finite");
        c.update(0.01, 0.0, 0.0, 0.01).expect("ok");
        let (v, w) = c.reference();
        assert_eq!(v, 1.2);
        assert!((w + 300f64.to_radians()).abs() < 1e-12);
    }

    #[test]
    fn acceleration_limit_ramps_the_reference() {
        // 1.5 m/s² at 100 Hz: 0.015 m/s per step, so 0.5 m/s takes 34 steps (33.3 rounded up).
        let mut c = VelocityController::new(Params::default()).expect("valid");
        c.set_command(0.5, 0.0, 0.0).expect("finite");
        c.update(0.01, 0.0, 0.0, 0.01).expect("ok");
        assert!((c.reference().0 - 0.015).abs() < 1e-12);
        for k in 2..=33 {
            c.update(k as f64 * 0.01, 0.0, 0.0, 0.01).expect("ok");
        }
        assert!(c.reference().0 < 0.5);
        c.update(0.34, 0.0, 0.0, 0.01).expect("ok");
        assert_eq!(c.reference().0, 0.5);
    }

    #[test]
    fn stale_command_brakes_to_zero() {
        let mut c = VelocityController::new(unlimited()).expect("valid");
        c.set_command(0.5, 0.3, 0.0).expect("finite");
        c.update(0.5, 0.0, 0.0, 0.01).expect("ok");
        assert_eq!(c.reference(), (0.5, 0.3)); // age 0.5 s is not > 0.5 s
        c.update(0.51, 0.0, 0.0, 0.01).expect("ok");
        assert_eq!(c.reference(), (0.0, 0.0));
        assert!(c.is_stale(0.51));
    }

    #[test]
    fn a_stale_command_against_an_obstacle_ends_in_zero_volts_not_a_wound_up_integral() {
        // Blocked robot: command 0.3 m/s, measured 0 for 2 s, so ∫e_v = −0.6 m and the
        // linear output is −kp·e_v − ki·∫e_v = 20·0.3 + 100·0.6 = 66 V, clipped to the
        // battery. Then no command for longer than cmd_vel_timeout_s (0.5 s).
        let mut c = VelocityController::new(unlimited()).expect("valid");
        for k in 1..=200 {
            let t = 0.01 * f64::from(k);
            c.set_command(0.3, 0.0, t).expect("finite");
            c.update(t, 0.0, 0.0, 0.01).expect("ok");
        }
        assert!(
            c.integral.0 < 0.0,
            "the blocked robot wound the integral up"
        );
        // The last command was at 2.0 s. Stale (age > 0.5 s): the reference is zero (no
        // ramp here) and so are the volts, however long the robot stays blocked.
        for k in 1..=1000 {
            let t = 2.0 + 0.01 * f64::from(k);
            let m = c.update(t, 0.0, 0.0, 0.01).expect("ok");
            if t > 2.5 + 1e-9 {
                assert_eq!((m.e_am_v, m.e_ad_v), (0.0, 0.0), "at {t} s");
            }
        }
        assert_eq!(c.integral, (0.0, 0.0));
        // A fresh command drives again from an empty integrator.
        c.set_command(0.3, 0.0, 12.1).expect("finite");
        let m = c.update(12.11, 0.0, 0.0, 0.01).expect("ok");
        assert!(m.e_am_v > 0.0);
    }

    #[test]
    fn a_stale_command_still_brakes_a_moving_robot_through_the_ramp() {
        // With an acceleration limit the reference ramps down first: while it is not yet
        // zero the PI loop brakes the robot (negative volts at +0.3 m/s measured).
        let mut c = VelocityController::new(Params {
            max_linear_acceleration_mps2: 0.5,
            ..unlimited()
        })
        .expect("valid");
        for k in 1..=100 {
            let t = 0.01 * f64::from(k);
            c.set_command(0.3, 0.0, t).expect("finite");
            c.update(t, 0.3, 0.0, 0.01).expect("ok");
        }
        // Stale from 1.5 s on; one step later the reference is 0.3 − 0.5 · 0.01 m/s.
        let m = c.update(1.52, 0.3, 0.0, 0.01).expect("ok");
        assert!(
            c.reference().0 > 0.0 && m.e_am_v < 0.0,
            "{:?} {m:?}",
            c.reference()
        );
    }

    #[test]
    fn zero_cmd_vel_timeout_disables_timeout() {
        let mut c = VelocityController::new(Params {
            cmd_vel_timeout_s: 0.0,
            ..unlimited()
        })
        .expect("valid");
        c.set_command(0.5, 0.0, 0.0).expect("finite");
        c.update(1000.0, 0.0, 0.0, 0.01).expect("ok");
        assert_eq!(c.reference(), (0.5, 0.0));
    }

    #[test]
    fn nan_command_is_refused_and_the_last_valid_one_kept_until_it_times_out() {
        let mut c = VelocityController::new(unlimited()).expect("valid");
        c.set_command(0.4, 0.0, 0.0).expect("finite");
        assert!(matches!(
            c.set_command(f64::NAN, 0.0, 0.3),
            Err(ControllerError::NonFiniteCommand { .. })
        ));
        assert!(c.set_command(0.0, f64::INFINITY, 0.3).is_err());
        c.update(0.4, 0.0, 0.0, 0.01).expect("ok");
        assert_eq!(c.reference(), (0.4, 0.0));
        // The refused commands did not refresh the stamp: at 0.6 s the 0.4 m/s is stale.
        c.update(0.6, 0.0, 0.0, 0.01).expect("ok");
        assert_eq!(c.reference(), (0.0, 0.0));
    }

    #[test]
    fn nan_measurement_and_bad_dt_are_errors_that_change_nothing() {
        let mut c = VelocityController::new(unlimited()).expect("valid");
        c.set_command(0.4, 0.0, 0.0).expect("finite");
        assert!(matches!(
            c.update(0.01, f64::NAN, 0.0, 0.01),
            Err(ControllerError::NonFiniteMeasurement { .. })
        ));
        assert_eq!(
            c.update(0.01, 0.0, 0.0, 0.0),
            Err(ControllerError::BadTimeStep { dt_s: 0.0 })
        );
        assert_eq!(c.integral, (0.0, 0.0));
        assert_eq!(c.reference(), (0.0, 0.0));
    }

    #[test]
    fn set_gains_validates_and_transfers_bumplessly() {
        let mut c = VelocityController::new(unlimited()).expect("valid");
        c.set_command(0.5, 0.0, 0.0).expect("finite");
        c.update(0.01, 0.0, 0.0, 0.01).expect("ok");
        // ∫e_v = −0.005 with K_I1 = 100 → integral voltage 0.5 V.
        let mut g = c.gains();
        g.ki_linear = 200.0;
        c.set_gains(g).expect("valid");
        assert!((c.integral.0 * 200.0 + 0.5).abs() < 1e-12);
        g.kp_linear = -1.0;
        let e = c.set_gains(g).expect_err("negative gain");
        assert!(e.to_string().contains("kp_linear"));
        assert_eq!(c.gains().kp_linear, 20.0);
    }

    #[test]
    fn stale_odometry_brakes_and_empties_the_integrators() {
        let mut c = VelocityController::new(unlimited()).expect("valid");
        c.set_command(0.5, 0.0, 0.0).expect("finite");
        // No /odom yet: refuse to drive blind.
        assert!(matches!(
            c.update_from_latest(0.0, 0.01),
            Err(ControllerError::StaleMeasurement { .. })
        ));
        c.set_measurement(0.0, 0.0, 0.0).expect("finite");
        let m = c.update_from_latest(0.01, 0.01).expect("fresh");
        assert!((m.e_am_v - 10.5).abs() < 1e-12); // as in the first-step test
        // 0.5 s old is still fresh, 0.51 s is not.
        c.set_command(0.5, 0.0, 0.5).expect("finite");
        assert!(c.update_from_latest(0.5, 0.01).is_ok());
        assert_eq!(
            c.update_from_latest(0.51, 0.01),
            Err(ControllerError::StaleMeasurement {
                age_s: 0.51,
                timeout_s: 0.5
            })
        );
        assert_eq!(c.integral, (0.0, 0.0));
        assert!(c.set_measurement(f64::NAN, 0.0, 1.0).is_err());
    }

    #[test]
    fn each_odom_is_answered_once_with_dt_from_the_stamps() {
        // As the first-step test, but driven by /odom stamps: the first step uses the
        // nominal 1/100 s, so e_am = 10.5 V; the second /odom 0.02 s later integrates
        // 0.02 s of e_v = −0.5: ∫ = −0.015 → e_am = 10 + 1.5 = 11.5 V.
        let mut c = VelocityController::new(unlimited()).expect("valid");
        c.set_command(0.5, 0.0, 0.0).expect("finite");
        let (m, e) = c.on_odom(0.0, 0.0, 0.01);
        assert!(
            e.is_none() && (m.e_am_v - 10.5).abs() < 1e-12,
            "{m:?} {e:?}"
        );
        let (m, _) = c.on_odom(0.0, 0.0, 0.03);
        assert!((m.e_am_v - 11.5).abs() < 1e-12, "{m:?}");
        // A NaN twist is still answered: with 0 V, and the error to log.
        let (m, e) = c.on_odom(f64::NAN, 0.0, 0.04);
        assert_eq!(m, MotorCommand::ZERO);
        assert!(matches!(
            e,
            Some(ControllerError::NonFiniteMeasurement { .. })
        ));
    }

    #[test]
    fn motor_cmd_message_is_e_am_then_e_ad() {
        let m = MotorCommand {
            e_am_v: 3.0,
            e_ad_v: -1.0,
            saturated: false,
        };
        assert_eq!(m.to_msg().data, vec![3.0, -1.0]);
    }
}
