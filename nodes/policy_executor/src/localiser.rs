//! Localisation: odometry fused with the 16-sonar ring by scan matching against the map
//! (our addition; the report relied on negligible wheel slip, §4.6.2).
//!
//! Prediction: the odometry increment (eq. 3.8–3.10 integrated by `odometry`) is turned
//! by the heading correction and added to the estimate. Correction, once per ring scan:
//! every finite reading within `max_range_m` is compared with the range a cone cast from
//! the estimated transducer pose into the map would give (the map: the known arena, the
//! sensed obstacles, off the arena a wall; every obstacle face lies on a cell edge, so the
//! sensed map's faces are exact even when its cells were sensed from a drifted pose).
//! The pose offset (Δx, Δy, Δθ) that best explains the residuals is found by damped
//! Gauss–Newton (Levenberg–Marquardt, numeric Jacobian), readings whose residual exceeds
//! `max_residual_m` are left out (an obstacle not in the map yet, a cone edge on a
//! corner), and a fraction `gain` of the offset is applied, so noise averages out over
//! scans while drift (slow) is removed. A direction the scan does not constrain (one
//! straight wall) is held by the damping, not moved.

use std::collections::VecDeque;

use sonar::{P3DX_FIELD_OF_VIEW_RAD, P3DX_RING, SONAR_COUNT};

use crate::sensing::Pose2;

/// Settings of the scan matcher.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocaliserConfig {
    /// Fraction of the matched offset applied per scan (0 = odometry only).
    pub gain: f64,
    /// Longest reading used [m].
    pub max_range_m: f64,
    /// Readings farther from the map's prediction are outliers [m].
    pub max_residual_m: f64,
    /// How much older a reading's value is than its stamp [s] (the sonar's median filter
    /// lags its newest echo): each reading is matched at the estimate of its stamp minus this.
    pub range_delay_s: f64,
}

/// What a ring scan is matched against: `occupied(x, y)` of a point [m] in the map frame.
pub trait RangeMap {
    fn occupied_at(&self, x_m: f64, y_m: f64) -> bool;
    /// Cell size [m] (ray steps are a fraction of it).
    fn cell_size_m(&self) -> f64;
    /// A box `[x_min, x_max, y_min, y_max]` [m] around the free point (x, y) inside which
    /// `occupied_at` is everywhere what it is at (x, y) (`None`: not known, every point is
    /// asked). A ray's march asks again only once it leaves the box: the same samples with
    /// the same answers, a cell's worth of them per question.
    fn uniform_box(&self, _x_m: f64, _y_m: f64) -> Option<[f64; 4]> {
        None
    }
}

/// The cell of `map` around (x, y) as a [`RangeMap::uniform_box`], shrunk by 1 nm on every
/// side, so that each point strictly inside it is in that cell by `GridMap::cell_at`'s
/// rounding too (its error is ~1e-15 m at these magnitudes); `None` off the map.
pub fn cell_box(map: &gridmap::GridMap, x_m: f64, y_m: f64) -> Option<[f64; 4]> {
    const MARGIN_M: f64 = 1e-9;
    let c = map.cell_at(x_m, y_m)?;
    let (cx, cy) = map.centre_of(c);
    let h = 0.5 * map.cell_size_m() - MARGIN_M;
    Some([cx - h, cx + h, cy - h, cy + h])
}

impl LocaliserConfig {
    /// The executor's settings (its `localiser_*` parameters).
    pub fn of(params: &crate::Params) -> LocaliserConfig {
        LocaliserConfig {
            gain: params.localiser_gain,
            max_range_m: params.localiser_max_range_m,
            max_residual_m: params.localiser_max_residual_m,
            range_delay_s: params.localiser_range_delay_s,
        }
    }
}

/// A known map alone: occupied off the arena and in its occupied cells.
impl RangeMap for gridmap::GridMap {
    fn occupied_at(&self, x_m: f64, y_m: f64) -> bool {
        self.cell_at(x_m, y_m).is_none_or(|c| self.is_occupied(c))
    }
    fn cell_size_m(&self) -> f64 {
        gridmap::GridMap::cell_size_m(self)
    }
    fn uniform_box(&self, x_m: f64, y_m: f64) -> Option<[f64; 4]> {
        cell_box(self, x_m, y_m)
    }
}

/// Odometry fused with the ring: the localiser with the ring's latest readings and their
/// stamps. The executor localises with it (its map: the arena and what it sensed,
/// [`crate::Executor::on_range_at`]); a driver of its own can too, on a known map, fed as
/// the executor's lockstep loop feeds it: the readings stamped up to an `/odom`'s stamp,
/// then that `/odom` (q_trainer's online tasks 1 and 2 drive on it; on odometry alone the
/// sim's 1 % wheel slip drifted the robot 5–14 cm within a long episode, and legal moves
/// along the walls touched them).
#[derive(Clone, Debug)]
pub struct RingFusion {
    localiser: Localiser,
    readings: [f64; SONAR_COUNT],
    /// Each reading's stamp [s, the odometry's clock].
    stamps_s: [f64; SONAR_COUNT],
}

impl RingFusion {
    pub fn new(config: LocaliserConfig) -> RingFusion {
        RingFusion {
            localiser: Localiser::new(config),
            readings: [f64::INFINITY; SONAR_COUNT],
            stamps_s: [f64::NEG_INFINITY; SONAR_COUNT],
        }
    }

    /// The robot and its odometry were put elsewhere (a set-pose): estimate, history and
    /// readings forgotten; the next odometry is the estimate.
    pub fn restart(&mut self) {
        *self = RingFusion::new(self.localiser.config);
    }

    /// Keeps a reading [m] of transducer `index` < [`SONAR_COUNT`] (±inf: nothing in range,
    /// NaN: none) stamped `stamp_s` [s]; the estimate it was taken from
    /// ([`Localiser::pose_of_reading`]'s error if there is none).
    pub fn place(
        &mut self,
        index: usize,
        range_m: f64,
        stamp_s: f64,
    ) -> Result<Pose2, Option<f64>> {
        self.readings[index] = if range_m.is_nan() {
            f64::INFINITY
        } else {
            range_m
        };
        self.stamps_s[index] = stamp_s;
        self.localiser.pose_of_reading(stamp_s)
    }

    /// Matches the readings kept against `map` ([`Localiser::correct`]).
    pub fn close_scan(&mut self, map: &dyn RangeMap, relocalise: bool) {
        self.localiser
            .correct(map, &self.readings, &self.stamps_s, relocalise);
    }

    /// [`Self::place`], and the ring's last transducer closes a scan, matched against
    /// `map`. False if it could not be placed (not of the ring, or no estimate of its time).
    pub fn on_range_at(
        &mut self,
        map: &dyn RangeMap,
        index: usize,
        range_m: f64,
        stamp_s: f64,
    ) -> bool {
        if index >= SONAR_COUNT || self.place(index, range_m, stamp_s).is_err() {
            return false;
        }
        if index == SONAR_COUNT - 1 {
            self.close_scan(map, false);
        }
        true
    }

    /// The latest reading of each transducer [m] (+inf: none, or nothing in range).
    pub fn readings(&self) -> &[f64; SONAR_COUNT] {
        &self.readings
    }

    /// The localiser (its estimate, history and last match).
    pub fn localiser(&self) -> &Localiser {
        &self.localiser
    }

    /// An odometry pose stamped `stamp_s` [s]: the estimate.
    pub fn predict(&mut self, odom: Pose2, stamp_s: f64) -> Pose2 {
        self.localiser.predict(odom, stamp_s)
    }

    /// The estimate (`None` before the first odometry since the last restart).
    pub fn pose(&self) -> Option<Pose2> {
        self.localiser.pose()
    }
}

/// The estimate and its odometry reference.
#[derive(Clone, Debug)]
pub struct Localiser {
    pub config: LocaliserConfig,
    pose: Option<Pose2>,
    odom_prev: Option<Pose2>,
    /// The estimate at each odometry stamp [s] of the last [`Self::HISTORY_S`], oldest
    /// first: a reading is matched at the pose the robot had when it was taken, not at the
    /// pose when it arrived (on a loaded machine a ring scan came 0.3 s late, the robot
    /// 0.1 m on, and the match pulled the estimate that far back; `faults_dds`'s sonar kill).
    history: VecDeque<(f64, Pose2)>,
    /// Heading drift added to the odometry heading [rad].
    yaw_correction_rad: f64,
    /// Last matched offset (x, y, θ) and readings used, for logs and tests.
    last_match: Option<([f64; 3], usize)>,
    /// How far the estimate may be off along map x and y beyond the residual gate [m]:
    /// grows by [`Self::DRIFT_PER_M`] per metre driven, and after a match that constrains
    /// that axis is what the match found there and did not apply yet. A reading's gate is
    /// `max_residual_m` plus this along the reading's direction (its Jacobian), so that the
    /// error odometry builds up on a long stretch with nothing in range (an empty arena's
    /// diagonal: 0.136 m over 4.5 m at 1 % slip, the former in-process loop, `nav_eval --occupancy 0 --first-map 31`)
    /// does not leave every wall reading outside the gate once a wall is near; and a match
    /// on one wall (which says nothing of the other axis) does not close the gate of the
    /// other (`executor_eval --occupancy 0 --first-map 12`: the south wall matched y, the
    /// x error of 0.13 m stayed out of a closed gate, a contact with the west wall).
    excess_m: [f64; 2],
    /// The same for the heading [rad]: grows by [`Self::DRIFT_PER_RAD`] per radian turned
    /// (wheel slip in a turn on the spot) and the gate on a match's heading offset is
    /// [`Self::MAX_MATCH_RAD`] plus this (the former `nav_eval --occupancy 0.15 --first-map 32
    /// --sim-seed 42`: 6° off after a turn, every match refused, a contact on the next leg).
    excess_rad: f64,
}

impl Localiser {
    /// Rays across a cone for the predicted range.
    const RAYS: usize = 9;
    /// Fewest readings for a match. Three readings fit three unknowns exactly, noise
    /// included: in clutter (three transducers on one face or corner) such fits proposed
    /// offsets of 0.2–0.4 m and 20°, mostly to one side, and the applied fractions walked
    /// the estimate a cell off while odometry alone stayed within 2 cm (executor_eval seed
    /// 1, map 32; the former `nav_eval --first-map 32 --sim-seed 8 --trace`). One spare reading at least.
    const MIN_READINGS: usize = 4;
    /// Damping: a prior on the offset per scan, (σ_range / σ_prior)² with a range noise of
    /// 2 cm and a prior of 6 cm and 0.06 rad, so that a direction the readings hardly
    /// constrain (the heading from readings on one face: lever arms of 0.15 m) stays where
    /// odometry put it instead of fitting noise. (0.44, a prior of 3 cm, held the pose too
    /// firmly at 3 % slip: 7.4 cm in the localisation test.)
    const DAMPING: [f64; 3] = [0.1, 0.1, 0.1];
    /// Largest correction per scan, position [m] and heading [rad].
    const MAX_STEP_M: f64 = 0.02;
    const MAX_STEP_RAD: f64 = 0.02;
    /// Largest heading offset a match may propose [rad] (see the gate in `correct`).
    const MAX_MATCH_RAD: f64 = 0.06;
    /// Widest that heading gate grows [rad] (10°).
    const MAX_MATCH_GROWN_RAD: f64 = 0.175;
    /// Growth of the heading gate per radian turned [rad/rad]: 1 % slip on each wheel in
    /// a quarter turn gives about 0.02 rad (1.3 %), with a margin.
    pub const DRIFT_PER_RAD: f64 = 0.03;
    /// Residual gate while relocalising [m], and the widest the gate grows driving.
    pub const RELOCALISE_RESIDUAL_M: f64 = 0.2;
    /// Growth of the gate per metre driven unmatched [m/m]: odometry's drift at 3 % wheel
    /// slip with a heading error of 1–2° (0.03 m/m measured), with a margin.
    pub const DRIFT_PER_M: f64 = 0.04;
    /// Information Σ J² along an axis that counts as constraining it (about two readings
    /// on a face across that axis).
    const AXIS_INFO: f64 = 1.5;
    /// Oldest estimate kept [s]: a reading older than its stamp allows is left out.
    pub const HISTORY_S: f64 = 1.0;

    pub fn new(config: LocaliserConfig) -> Localiser {
        Localiser {
            config,
            pose: None,
            odom_prev: None,
            history: VecDeque::new(),
            yaw_correction_rad: 0.0,
            last_match: None,
            excess_m: [0.0; 2],
            excess_rad: 0.0,
        }
    }

    /// The estimate (`None` before the first odometry).
    pub fn pose(&self) -> Option<Pose2> {
        self.pose
    }

    /// The last scan's matched offset and how many readings it used.
    pub fn last_match(&self) -> Option<([f64; 3], usize)> {
        self.last_match
    }

    /// The estimate at time `t_s` [s, the odometry's clock]: interpolated between the
    /// estimates of the odometry stamps around it, the newest for a later time, `None`
    /// for a time before the history kept (or before the first odometry).
    pub fn pose_at(&self, t_s: f64) -> Option<Pose2> {
        // The first estimate stamped after t.
        let after = self.history.partition_point(|(s, _)| *s <= t_s);
        if after == self.history.len() {
            return self.history.back().map(|(_, p)| *p);
        }
        let (s1, p1) = self.history[after];
        let (s0, p0) = *self.history.get(after.checked_sub(1)?)?;
        let f = ((t_s - s0) / (s1 - s0)).clamp(0.0, 1.0);
        let turn = (p1.yaw_rad - p0.yaw_rad + std::f64::consts::PI)
            .rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        Some(Pose2 {
            x_m: p0.x_m + f * (p1.x_m - p0.x_m),
            y_m: p0.y_m + f * (p1.y_m - p0.y_m),
            yaw_rad: p0.yaw_rad + f * turn,
        })
    }

    /// The newest odometry stamp [s] (`None` before the first odometry).
    pub fn newest_stamp_s(&self) -> Option<f64> {
        self.history.back().map(|(s, _)| *s)
    }

    /// The estimate a reading stamped `stamp_s` [s] was taken from: [`Self::pose_at`] of its
    /// stamp less `range_delay_s`. `Err(None)`: no odometry that early yet (before the
    /// first, or at the start, before the history spans its second); `Err(Some(age_s))`:
    /// stamped `age_s` before the newest odometry, older than the history kept.
    pub fn pose_of_reading(&self, stamp_s: f64) -> Result<Pose2, Option<f64>> {
        let t = stamp_s - self.config.range_delay_s;
        if let Some(p) = self.pose_at(t) {
            return Ok(p);
        }
        match self.newest_stamp_s() {
            Some(newest) if t < newest - Self::HISTORY_S => Err(Some(newest - stamp_s)),
            _ => Err(None),
        }
    }

    /// A new odometry pose stamped `stamp_s` [s]: the estimate moves by its increment.
    pub fn predict(&mut self, odom: Pose2, stamp_s: f64) -> Pose2 {
        let pose = match (self.pose, self.odom_prev) {
            (Some(p), Some(prev)) => {
                let (s, c) = self.yaw_correction_rad.sin_cos();
                let (dx, dy) = (odom.x_m - prev.x_m, odom.y_m - prev.y_m);
                for e in &mut self.excess_m {
                    *e += Self::DRIFT_PER_M * dx.hypot(dy);
                }
                let turned = (odom.yaw_rad - prev.yaw_rad + std::f64::consts::PI)
                    .rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI;
                self.excess_rad += Self::DRIFT_PER_RAD * turned.abs();
                Pose2 {
                    x_m: p.x_m + c * dx - s * dy,
                    y_m: p.y_m + s * dx + c * dy,
                    yaw_rad: odom.yaw_rad + self.yaw_correction_rad,
                }
            }
            _ => odom,
        };
        self.odom_prev = Some(odom);
        self.pose = Some(pose);
        if self.history.back().is_some_and(|(s, _)| *s > stamp_s) {
            // Time went back (a sim reset, a bag played again): the old poses mean nothing.
            self.history.clear();
        }
        self.history.push_back((stamp_s, pose));
        while self
            .history
            .front()
            .is_some_and(|(s, _)| *s < stamp_s - Self::HISTORY_S)
        {
            self.history.pop_front();
        }
        pose
    }

    /// Moves the estimate by (dx, dy) [m] (e.g. a known contact).
    pub fn shift(&mut self, dx_m: f64, dy_m: f64) {
        self.apply([dx_m, dy_m, 0.0]);
    }

    /// Moves the estimate, and the history it is matched in, by (dx, dy, dθ) [m, rad].
    fn apply(&mut self, c: [f64; 3]) {
        let poses = self
            .pose
            .iter_mut()
            .chain(self.history.iter_mut().map(|(_, p)| p));
        for p in poses {
            p.x_m += c[0];
            p.y_m += c[1];
            p.yaw_rad += c[2];
        }
    }

    /// The range transducer `index` would read at `pose` in `map` (+inf: none within
    /// `max_m`), the nearest of the cone's rays.
    pub fn predicted_range_m(map: &dyn RangeMap, pose: Pose2, index: usize, max_m: f64) -> f64 {
        let Some(t) = P3DX_RING.get(index) else {
            return f64::INFINITY;
        };
        let (s, c) = pose.yaw_rad.sin_cos();
        let ox = pose.x_m + c * t.x_m - s * t.y_m;
        let oy = pose.y_m + s * t.x_m + c * t.y_m;
        let axis = pose.yaw_rad + t.yaw_rad;
        let half = P3DX_FIELD_OF_VIEW_RAD / 2.0;
        let mut nearest = f64::INFINITY;
        for k in 0..Self::RAYS {
            let a = axis - half + 2.0 * half * k as f64 / (Self::RAYS - 1) as f64;
            nearest = nearest.min(cast(map, ox, oy, a, nearest.min(max_m)));
        }
        nearest
    }

    /// Matches one ring scan (`readings[i]` [m], from each transducer, stamped
    /// `stamps_s[i]` [s, the odometry's clock]) against `map`, each reading at the estimate
    /// of its time ([`Self::pose_at`] of its stamp less `range_delay_s`; a reading older
    /// than the history is left out); corrects the estimate. `relocalise` (standing still
    /// after a contact, when the estimate may be off by more than drift): residuals up to
    /// [`Self::RELOCALISE_RESIDUAL_M`] count and half the offset is applied per scan.
    pub fn correct(
        &mut self,
        map: &dyn RangeMap,
        readings: &[f64; SONAR_COUNT],
        stamps_s: &[f64; SONAR_COUNT],
        relocalise: bool,
    ) {
        if self.pose.is_none() {
            return;
        }
        let mut cfg = self.config;
        // The gate grows along each axis by its excess, to the relocalising gate at most.
        let widest = Self::RELOCALISE_RESIDUAL_M.max(cfg.max_residual_m);
        let mut excess = self.excess_m.map(|e| e.min(widest - cfg.max_residual_m));
        if relocalise && cfg.gain > 0.0 {
            cfg.gain = cfg.gain.max(0.5);
            cfg.max_residual_m = widest;
            excess = [0.0; 2];
        }
        if cfg.gain <= 0.0 {
            return;
        }
        let gate_of = |j: [f64; 3]| {
            cfg.max_residual_m + j[0].abs().min(1.0) * excess[0] + j[1].abs().min(1.0) * excess[1]
        };
        // Each reading with the estimate of when it was taken.
        let used: Vec<(usize, f64, Pose2)> = (0..SONAR_COUNT)
            .filter_map(|i| {
                let r = readings[i];
                if !(r.is_finite() && r > 0.0 && r <= cfg.max_range_m) {
                    return None;
                }
                let then = self.pose_of_reading(stamps_s[i]).ok()?;
                Some((i, r, then))
            })
            .collect();
        let far = cfg.max_range_m + widest;
        let residuals = |d: [f64; 3]| -> Vec<Option<f64>> {
            used.iter()
                .map(|&(i, r, then)| {
                    let p = Pose2 {
                        x_m: then.x_m + d[0],
                        y_m: then.y_m + d[1],
                        yaw_rad: then.yaw_rad + d[2],
                    };
                    let e = Self::predicted_range_m(map, p, i, far);
                    e.is_finite().then_some(r - e)
                })
                .collect()
        };
        let mut d = [0.0; 3];
        let mut n_used = 0;
        let mut info = [0.0; 2];
        for _ in 0..3 {
            let r0 = residuals(d);
            // Numeric Jacobian of the predicted ranges: residual = r − e(p), so
            // ∂residual/∂p = −∂e/∂p; steps of 5 mm and 5 mrad.
            let h = [0.005, 0.005, 0.005];
            let mut jac = vec![[0.0; 3]; r0.len()];
            for (j, hj) in h.iter().enumerate() {
                let mut dp = d;
                dp[j] += hj;
                let rp = residuals(dp);
                for k in 0..r0.len() {
                    if let (Some(a), Some(b)) = (rp[k], r0[k]) {
                        jac[k][j] = (a - b) / hj;
                    }
                }
            }
            let inl: Vec<usize> = (0..r0.len())
                .filter(|&k| r0[k].is_some_and(|e| e.abs() <= gate_of(jac[k])))
                .collect();
            n_used = inl.len();
            if inl.len() < Self::MIN_READINGS {
                self.last_match = Some(([0.0; 3], inl.len()));
                return;
            }
            // (JᵀJ + λI) δ = −Jᵀr
            let mut a = [[0.0; 3]; 3];
            let mut g = [0.0; 3];
            for &k in &inl {
                let e = r0[k].unwrap_or(0.0);
                for i in 0..3 {
                    g[i] -= jac[k][i] * e;
                    for j in 0..3 {
                        a[i][j] += jac[k][i] * jac[k][j];
                    }
                }
            }
            info = [a[0][0], a[1][1]];
            for (i, row) in a.iter_mut().enumerate() {
                row[i] += Self::DAMPING[i] + 1e-9;
            }
            let Some(delta) = solve3(a, g) else {
                return;
            };
            for i in 0..3 {
                d[i] += delta[i];
            }
            if delta.iter().all(|x| x.abs() < 1e-4) {
                break;
            }
        }
        // An offset beyond the residual gate cannot come from readings within it: a
        // degenerate fit (the readings explained by a jump), not drift. Left out.
        let max_match_rad = (Self::MAX_MATCH_RAD + self.excess_rad).min(Self::MAX_MATCH_GROWN_RAD);
        let beyond = d[0].abs() > cfg.max_residual_m + excess[0]
            || d[1].abs() > cfg.max_residual_m + excess[1]
            || d[0].hypot(d[1]) > widest;
        if beyond || d[2].abs() > max_match_rad {
            self.last_match = Some(([0.0; 3], 0));
            return;
        }
        let step = |x: f64, lim: f64| (cfg.gain * x).clamp(-lim, lim);
        let c = [
            step(d[0], Self::MAX_STEP_M),
            step(d[1], Self::MAX_STEP_M),
            step(d[2], Self::MAX_STEP_RAD),
        ];
        self.last_match = Some((d, n_used));
        for i in 0..2 {
            if info[i] >= Self::AXIS_INFO {
                self.excess_m[i] = (d[i] - c[i]).abs();
            }
        }
        self.excess_rad = (d[2] - c[2]).abs();
        self.yaw_correction_rad += c[2];
        self.apply(c);
    }
}

/// Distance along the ray from (x, y) at angle `a` to the first occupied point, marching
/// in steps of a twentieth of a cell then bisecting the crossing (+inf: none within
/// `max_m`). A sample inside the [`RangeMap::uniform_box`] of the last free sample asked
/// is free without asking (the ring's casts were 40 % of the online learner's time).
fn cast(map: &dyn RangeMap, x_m: f64, y_m: f64, a: f64, max_m: f64) -> f64 {
    let (dx, dy) = (a.cos(), a.sin());
    let step = map.cell_size_m() / 20.0;
    let mut d = 0.0;
    if map.occupied_at(x_m, y_m) {
        return 0.0;
    }
    let mut free_box = map.uniform_box(x_m, y_m);
    while d < max_m {
        let next = d + step;
        let (px, py) = (x_m + dx * next, y_m + dy * next);
        if free_box.is_some_and(|b| b[0] < px && px < b[1] && b[2] < py && py < b[3]) {
            d = next;
            continue;
        }
        free_box = map.uniform_box(px, py);
        if map.occupied_at(px, py) {
            let (mut lo, mut hi) = (d, next);
            for _ in 0..8 {
                let mid = 0.5 * (lo + hi);
                if map.occupied_at(x_m + dx * mid, y_m + dy * mid) {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            let r = 0.5 * (lo + hi);
            return if r <= max_m { r } else { f64::INFINITY };
        }
        d = next;
    }
    f64::INFINITY
}

/// Solves a 3 × 3 system by Cramer's rule (`None` if singular).
fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    if d.abs() < 1e-15 {
        return None;
    }
    let mut x = [0.0; 3];
    for (j, xj) in x.iter_mut().enumerate() {
        let mut m = a;
        for i in 0..3 {
            m[i][j] = b[i];
        }
        *xj = det(m) / d;
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use gridmap::GridMap;

    struct Known(GridMap);
    impl RangeMap for Known {
        fn occupied_at(&self, x_m: f64, y_m: f64) -> bool {
            self.0
                .cell_at(x_m, y_m)
                .is_none_or(|c| self.0.is_occupied(c))
        }
        fn cell_size_m(&self) -> f64 {
            self.0.cell_size_m()
        }
    }

    /// The stamp of every reading of a scan [s]: the time of the tests' one odometry.
    const NOW: [f64; SONAR_COUNT] = [0.0; SONAR_COUNT];

    fn config() -> LocaliserConfig {
        LocaliserConfig {
            gain: 0.5,
            max_range_m: 1.5,
            max_residual_m: 0.15,
            range_delay_s: 0.0,
        }
    }

    #[test]
    fn a_cast_that_skips_whole_cells_gives_the_same_ranges_as_asking_every_sample() {
        // `Known` has no uniform box (every sample asked, the march as it was); the
        // `GridMap` skips the samples within a free cell: the same range, bit for bit, for
        // every transducer from poses all over a cluttered map.
        let ascii = ["....#.", ".#....", "...##.", "#.....", "..#..#", "......"];
        let map = GridMap::from_ascii(&ascii, 0.5).expect("valid");
        let slow = Known(map.clone());
        let mut checked = 0;
        for k in 0..400 {
            let f = f64::from(k);
            let p = Pose2 {
                x_m: -1.45 + (f * 0.6180339887).fract() * 2.9,
                y_m: -1.45 + (f * 0.4142135623).fract() * 2.9,
                yaw_rad: f * 0.7,
            };
            if map.occupied_at(p.x_m, p.y_m) {
                continue;
            }
            for i in 0..SONAR_COUNT {
                let fast = Localiser::predicted_range_m(&map, p, i, 3.2);
                let asked = Localiser::predicted_range_m(&slow, p, i, 3.2);
                assert_eq!(fast.to_bits(), asked.to_bits(), "pose {p:?} transducer {i}");
                checked += 1;
            }
        }
        assert!(checked > 3000, "{checked}");
    }

    #[test]
    fn ring_fusion_pulls_a_drifted_odometry_back_onto_a_border_cells_centre_line() {
        // The robot stands in border cell (m 0, n 5) of a 10 × 10 arena, 0.25 m from the
        // north wall, facing it, while odometry says 5 cm south of that: the ring's echoes
        // move the estimate onto the truth (the executor's gain 0.1 per scan).
        let arena = GridMap::from_ascii(&[".........."; 10], 0.5).expect("valid");
        let truth = Pose2 {
            x_m: 0.25,
            y_m: 2.25,
            yaw_rad: std::f64::consts::FRAC_PI_2,
        };
        let odom = Pose2 { y_m: 2.20, ..truth };
        let mut f = RingFusion::new(LocaliserConfig::of(&crate::Params::default()));
        for k in 0..100 {
            let t = 0.04 * k as f64;
            for i in 0..SONAR_COUNT {
                let r = Localiser::predicted_range_m(&arena, truth, i, 5.0);
                // Closer than the sonar's 0.1 m: no reading (REP 117's −inf).
                let r = if r < 0.1 { f64::NEG_INFINITY } else { r };
                f.on_range_at(&arena, i, r, t);
            }
            f.predict(odom, t);
        }
        let p = f.pose().expect("estimate");
        assert!((p.y_m - truth.y_m).abs() < 0.005, "{p:?}");
        assert!((p.x_m - truth.x_m).abs() < 0.005, "{p:?}");
        f.restart();
        assert_eq!(f.pose(), None);
        assert_eq!(
            f.predict(odom, 5.0),
            odom,
            "after a restart odometry is the estimate"
        );
        assert!(
            !f.on_range_at(&arena, SONAR_COUNT, 1.0, 5.0),
            "not of the ring"
        );
    }

    fn corner_map() -> Known {
        // A 4 × 4 arena of 0.5 m, origin at its centre (−1…1 m), one obstacle at (1, 2).
        Known(GridMap::from_ascii(&["....", "..#.", "....", "...."], 0.5).expect("valid"))
    }

    fn scan(map: &Known, p: Pose2) -> [f64; SONAR_COUNT] {
        let mut r = [f64::INFINITY; SONAR_COUNT];
        for (i, ri) in r.iter_mut().enumerate() {
            *ri = Localiser::predicted_range_m(map, p, i, 1.5);
        }
        r
    }

    #[test]
    fn predicted_range_is_the_perpendicular_to_a_face_in_the_cone() {
        let map = corner_map();
        // Facing +x at (−0.75, −0.75) (cell (3, 0)); transducer 3 (0.166, 0.027 m, 10°,
        // cone −5°…25°) would see the east wall at x = 1.0 only 1.0 − (−0.75 + 0.166) =
        // 1.584 m away, and the obstacle (x 0…0.5, y 0…0.5) is above its cone: none
        // within 1.5 m.
        let p = Pose2 {
            x_m: -0.75,
            y_m: -0.75,
            yaw_rad: 0.0,
        };
        assert!(Localiser::predicted_range_m(&map, p, 3, 1.5).is_infinite());
        // Transducer 7 (right side, −90°, at (0.069, −0.136)) sees the south wall at
        // y = −1.0: 1.0 − 0.75 − 0.136 = 0.114 m (its axis ray is the perpendicular).
        let r = Localiser::predicted_range_m(&map, p, 7, 1.5);
        assert!((r - 0.114).abs() < 1e-3, "{r}");
    }

    #[test]
    fn a_drifted_estimate_converges_on_the_truth_in_a_corner() {
        let map = corner_map();
        let truth = Pose2 {
            x_m: -0.75,
            y_m: 0.75,
            yaw_rad: 0.1,
        };
        let mut loc = Localiser::new(config());
        // The estimate starts 4 cm and 3 cm off and 0.03 rad turned.
        loc.predict(
            Pose2 {
                x_m: -0.71,
                y_m: 0.72,
                yaw_rad: 0.13,
            },
            0.0,
        );
        for _ in 0..40 {
            loc.correct(&map, &scan(&map, truth), &NOW, false);
        }
        let p = loc.pose().expect("estimate");
        let err = (p.x_m - truth.x_m).hypot(p.y_m - truth.y_m);
        assert!(err < 0.005, "{p:?}");
        assert!((p.yaw_rad - truth.yaw_rad).abs() < 0.01, "{p:?}");
    }

    #[test]
    fn after_a_contact_a_larger_error_is_relocalised() {
        let map = corner_map();
        let truth = Pose2 {
            x_m: -0.75,
            y_m: 0.75,
            yaw_rad: 0.0,
        };
        let start = Pose2 {
            x_m: -0.63,
            ..truth
        };
        // 12 cm off along x: the readings that measure x have residuals of 0.12 m, beyond
        // the 0.08 m gate, so as drift correction it stays; relocalising (gate 0.2 m, half
        // the offset per scan) removes it.
        let mut loc = Localiser::new(LocaliserConfig {
            max_residual_m: 0.08,
            ..config()
        });
        loc.predict(start, 0.0);
        for _ in 0..20 {
            loc.correct(&map, &scan(&map, truth), &NOW, false);
        }
        let p = loc.pose().expect("estimate");
        assert!((p.x_m - truth.x_m).abs() > 0.1, "{p:?}");
        for _ in 0..20 {
            loc.correct(&map, &scan(&map, truth), &NOW, true);
        }
        let p = loc.pose().expect("estimate");
        assert!(
            (p.x_m - truth.x_m).hypot(p.y_m - truth.y_m) < 0.005,
            "{p:?}"
        );
    }

    /// Drives the corner map's (−0.75, −0.25) → +x at 0.5 m/s for 1.2 s with exact
    /// odometry (every 10 ms); every 40 ms a ring scan of where the robot was `late_s`
    /// earlier is matched, stamped `stamp_lag_s` before now. Returns how far the estimate
    /// ends from the truth [m].
    fn drive_with_late_scans(late_s: f64, stamp_lag_s: f64) -> f64 {
        let map = corner_map();
        let at = |t: f64| Pose2 {
            x_m: -0.75 + 0.5 * t,
            y_m: -0.25,
            yaw_rad: 0.0,
        };
        let mut loc = Localiser::new(config());
        for k in 0..=120 {
            let t = k as f64 * 0.01;
            loc.predict(at(t), t);
            if k % 4 == 0 && t >= late_s {
                let r = scan(&map, at(t - late_s));
                loc.correct(&map, &r, &[t - stamp_lag_s; SONAR_COUNT], false);
            }
        }
        let (p, truth) = (loc.pose().expect("estimate"), at(1.2));
        (p.x_m - truth.x_m).hypot(p.y_m - truth.y_m)
    }

    #[test]
    fn a_late_scan_is_matched_where_the_robot_was_when_it_was_stamped() {
        // Scans 0.3 s late (a loaded machine), stamped when taken: the estimate stays on
        // the truth. Matched where the robot is when they arrive, the same scans pull it
        // the whole 0.15 m back.
        let stamped = drive_with_late_scans(0.3, 0.3);
        assert!(stamped < 1e-3, "{stamped} m off");
        let unstamped = drive_with_late_scans(0.3, 0.0);
        assert!(unstamped > 0.1, "{unstamped} m off");
    }

    #[test]
    fn the_pose_of_a_time_is_interpolated_and_a_reading_older_than_the_history_is_left_out() {
        let mut loc = Localiser::new(config());
        assert_eq!(loc.pose_at(0.0), None, "no odometry yet");
        let p = |x_m: f64, yaw_rad: f64| Pose2 {
            x_m,
            y_m: 0.0,
            yaw_rad,
        };
        loc.predict(p(0.0, 3.1), 10.0);
        loc.predict(p(1.0, -3.1), 10.1);
        let mid = loc.pose_at(10.025).expect("inside");
        assert!((mid.x_m - 0.25).abs() < 1e-9, "{mid:?}");
        // A quarter of the way across ±π: 3.1 + 0.25 · (2π − 6.2).
        let turned = 3.1 + 0.25 * (std::f64::consts::TAU - 6.2);
        assert!((mid.yaw_rad - turned).abs() < 1e-9, "{mid:?}");
        assert_eq!(loc.pose_at(10.5), loc.pose(), "later: the newest");
        assert_eq!(loc.pose_at(9.99), None, "before the first odometry");
        // A second of odometry later the first poses are forgotten.
        loc.predict(p(2.0, 0.0), 11.05);
        assert_eq!(loc.pose_at(10.025), None);
        // A scan stamped before the history corrects nothing, even far off the truth.
        let before = loc.pose();
        let map = corner_map();
        let r = scan(&map, p(-0.5, 0.0));
        loc.correct(&map, &r, &[10.0; SONAR_COUNT], true);
        assert_eq!(loc.pose(), before);
        // Time going back (a sim reset) starts the history again.
        loc.predict(p(0.0, 0.0), 0.5);
        assert_eq!(loc.pose_at(0.5), loc.pose());
        assert_eq!(loc.pose_at(0.4), None);
    }

    /// The corner map's (−0.75, 0.75) facing +x, the estimate 12 cm off along x (beyond a
    /// 0.08 m gate), as odometry leaves it after 3 m driven with nothing matched.
    fn twelve_cm_off_after_three_unmatched_metres() -> (Known, Pose2, Localiser) {
        let truth = Pose2 {
            x_m: -0.75,
            y_m: 0.75,
            yaw_rad: 0.0,
        };
        let mut loc = Localiser::new(LocaliserConfig {
            max_residual_m: 0.08,
            ..config()
        });
        for k in 0..=30 {
            loc.predict(
                Pose2 {
                    x_m: -3.63 + 0.1 * k as f64,
                    ..truth
                },
                0.0,
            );
        }
        (corner_map(), truth, loc)
    }

    #[test]
    fn after_a_long_unmatched_drive_the_gate_has_grown_to_take_the_drift_back() {
        // The error of `after_a_contact_a_larger_error_is_relocalised` (12 cm along x,
        // beyond the 0.08 m gate), built up as odometry builds it: 3 m driven with nothing
        // matched (the gate grows by 0.04 m/m to 0.2 m). The first wall readings are
        // then inside the gate and the drift comes back out, driving, not relocalising.
        let (map, truth, mut loc) = twelve_cm_off_after_three_unmatched_metres();
        let p = loc.pose().expect("estimate");
        assert!((p.x_m - (-0.63)).abs() < 1e-9, "{p:?}");
        for _ in 0..40 {
            loc.correct(&map, &scan(&map, truth), &NOW, false);
        }
        let p = loc.pose().expect("estimate");
        assert!(
            (p.x_m - truth.x_m).hypot(p.y_m - truth.y_m) < 0.005,
            "{p:?}"
        );
        // Matched, the gate is back at its setting: a new 12 cm jump stays out.
        loc.shift(0.12, 0.0);
        for _ in 0..20 {
            loc.correct(&map, &scan(&map, truth), &NOW, false);
        }
        let p = loc.pose().expect("estimate");
        assert!((p.x_m - truth.x_m).abs() > 0.1, "{p:?}");
    }

    #[test]
    fn a_match_on_one_axis_leaves_the_gate_of_the_other_open() {
        // As above, 12 cm off along x after 3 m unmatched; but the first scans have only
        // the readings that say nothing of x (the north wall's). They must not close the
        // x gate: once the x readings come, the x error still comes out.
        let (map, truth, mut loc) = twelve_cm_off_after_three_unmatched_metres();
        let full = scan(&map, truth);
        let moved = scan(
            &map,
            Pose2 {
                x_m: -0.74,
                ..truth
            },
        );
        let mut y_only = [f64::INFINITY; SONAR_COUNT];
        for i in 0..SONAR_COUNT {
            if full[i].is_finite() && (full[i] - moved[i]).abs() < 1e-6 {
                y_only[i] = full[i];
            }
        }
        let n = y_only.iter().filter(|r| r.is_finite()).count();
        assert!(
            n >= 4 && n < full.iter().filter(|r| r.is_finite()).count(),
            "{y_only:?}"
        );
        for _ in 0..20 {
            loc.correct(&map, &y_only, &NOW, false);
        }
        let p = loc.pose().expect("estimate");
        assert!((p.x_m - (-0.63)).abs() < 0.01, "{p:?}");
        for _ in 0..40 {
            loc.correct(&map, &full, &NOW, false);
        }
        let p = loc.pose().expect("estimate");
        assert!(
            (p.x_m - truth.x_m).hypot(p.y_m - truth.y_m) < 0.005,
            "{p:?}"
        );
    }

    #[test]
    fn three_readings_do_not_move_the_estimate() {
        // Three readings fit the three unknowns exactly, their noise included (map 32 of
        // executor_eval seed 1 walked a cell off that way): at least four are needed.
        let map = corner_map();
        let truth = Pose2 {
            x_m: -0.75,
            y_m: 0.75,
            yaw_rad: 0.0,
        };
        let start = Pose2 {
            x_m: -0.72,
            ..truth
        };
        let full = scan(&map, truth);
        let mut r = [f64::INFINITY; SONAR_COUNT];
        let seen: Vec<usize> = (0..SONAR_COUNT).filter(|&i| full[i].is_finite()).collect();
        assert!(seen.len() >= 4, "{full:?}");
        for &i in &seen[..3] {
            r[i] = full[i];
        }
        let mut loc = Localiser::new(config());
        loc.predict(start, 0.0);
        for _ in 0..20 {
            loc.correct(&map, &r, &NOW, false);
        }
        assert_eq!(loc.pose(), Some(start));
        // With all of them it converges.
        for _ in 0..40 {
            loc.correct(&map, &full, &NOW, false);
        }
        let p = loc.pose().expect("estimate");
        assert!(
            (p.x_m - truth.x_m).hypot(p.y_m - truth.y_m) < 0.005,
            "{p:?}"
        );
    }

    #[test]
    fn an_echo_the_map_does_not_explain_is_left_out() {
        let map = corner_map();
        let truth = Pose2 {
            x_m: -0.75,
            y_m: 0.75,
            yaw_rad: 0.0,
        };
        let mut loc = Localiser::new(config());
        loc.predict(truth, 0.0);
        let mut r = scan(&map, truth);
        // Transducer 4 sees something 0.3 m away that the map does not have.
        r[4] = 0.3;
        for _ in 0..20 {
            loc.correct(&map, &r, &NOW, false);
        }
        let p = loc.pose().expect("estimate");
        assert!((p.x_m - truth.x_m).hypot(p.y_m - truth.y_m) < 1e-3, "{p:?}");
    }

    #[test]
    fn odometry_increments_are_turned_by_the_heading_correction() {
        let mut loc = Localiser::new(config());
        loc.predict(Pose2::default(), 0.0);
        loc.yaw_correction_rad = std::f64::consts::FRAC_PI_2;
        // Odometry moves 1 m along its x: with a quarter turn of correction that is +y.
        let p = loc.predict(
            Pose2 {
                x_m: 1.0,
                y_m: 0.0,
                yaw_rad: 0.0,
            },
            0.0,
        );
        assert!(p.x_m.abs() < 1e-12 && (p.y_m - 1.0).abs() < 1e-12, "{p:?}");
        assert!((p.yaw_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }
}
