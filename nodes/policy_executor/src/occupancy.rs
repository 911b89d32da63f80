//! The sensed map: an occupancy grid in log-odds over the arena's cells, updated by an
//! inverse sonar beam model (our addition; the report's §4.8.2 used each echo once, for
//! the four zones). Per reading of one transducer:
//!
//! - the echo is the nearest obstacle anywhere in the 30° cone, so along every ray of the
//!   cone the cells nearer than the range less a noise margin are free: each such cell
//!   gets `free_logodds` once per reading ("free space along each beam counts");
//! - the obstacle lies at the range on *one* of the rays: each ray's end cell that this
//!   reading did not also clear is a candidate, and the `hit_logodds` of the reading is
//!   shared among them (log-odds of a cell = Σ updates, clamped to ±`clamp`,
//!   the standard recursive occupancy filter l_t = l_{t−1} + log(p/(1−p)) with a prior
//!   of 0.5);
//! - a reading with no echo within `max_range_m` clears the cone up to that range;
//! - explaining away: when a ray of the cone ends on the arena wall (known), the wall is
//!   taken as the echo's cause and no cell gets the hit; when some candidates are already
//!   believed occupied, only they share it.
//!
//! A cell is occupied above `occupied_logodds` and known free below `free_threshold`:
//! one stray echo (one `hit_logodds` at most) cannot decide a cell, and the misses of
//! the readings that look through a cell later undo a wrong hit. Off the arena counts as
//! occupied (the walls are known).

use gridmap::{Cell, GridMap};
use sonar::{P3DX_FIELD_OF_VIEW_RAD, P3DX_MIN_RANGE_M as MIN_RANGE_M, P3DX_RING};

use crate::sensing::Pose2;

/// The inverse sensor model's constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BeamModel {
    /// Readings farther than this [m] only clear up to it (the cone's width grows with
    /// range, so far echoes say little about which cell).
    pub max_range_m: f64,
    /// Cells closer than range − this are free [m]: range noise and filter lag.
    pub miss_margin_m: f64,
    /// How far past the range the obstacle cell is looked up [m].
    pub hit_depth_m: f64,
    /// Log-odds added to a cell a reading sees through (negative).
    pub free_logodds: f64,
    /// Log-odds of one reading's echo, shared by its candidate cells (positive).
    pub hit_logodds: f64,
    /// |log-odds| never exceeds this, so evidence can always be overturned.
    pub clamp: f64,
    /// Above this a cell is believed occupied.
    pub occupied_logodds: f64,
    /// Below this a cell is known free.
    pub free_threshold: f64,
}

impl BeamModel {
    /// Rays across a cone (the sim casts 5; more than the sim so every cell the cone
    /// covers at 1.2 m is crossed).
    pub const RAYS: usize = 7;

    /// The model with the executor's mapping range and the default constants: a cell is
    /// occupied after about three readings' worth of echo net of misses, free after three
    /// readings through it.
    pub fn new(max_range_m: f64) -> BeamModel {
        BeamModel {
            max_range_m,
            miss_margin_m: 0.08,
            hit_depth_m: 0.03,
            free_logodds: -0.4,
            hit_logodds: 0.9,
            clamp: 4.0,
            occupied_logodds: 1.5,
            free_threshold: -1.0,
        }
    }
}

/// Log-odds per cell of the arena (see the module comment).
#[derive(Clone, Debug)]
pub struct OccupancyGrid {
    /// Geometry only (its own obstacles are not copied in).
    geometry: GridMap,
    logodds: Vec<f64>,
    model: BeamModel,
}

impl OccupancyGrid {
    /// An unknown map (log-odds 0 everywhere) over `arena`'s cells.
    pub fn new(arena: &GridMap, model: BeamModel) -> OccupancyGrid {
        let n = arena.rows() * arena.cols();
        OccupancyGrid {
            geometry: GridMap::with_origin(
                arena.rows(),
                arena.cols(),
                arena.cell_size_m(),
                arena.origin_m(),
                vec![false; n],
            )
            .unwrap_or_else(|_| arena.clone()),
            logodds: vec![0.0; n],
            model,
        }
    }

    pub fn model(&self) -> &BeamModel {
        &self.model
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        self.logodds.iter_mut().for_each(|l| *l = 0.0);
    }

    /// The log-odds of `cell` (off the arena: `None`).
    pub fn logodds(&self, cell: Cell) -> Option<f64> {
        self.geometry.index(cell).map(|i| self.logodds[i])
    }

    fn bump(&mut self, i: usize, delta: f64) {
        let c = self.model.clamp;
        self.logodds[i] = (self.logodds[i] + delta).clamp(-c, c);
    }

    /// Adds transducer `index`'s reading `range_m` (from the transducer; +inf no echo,
    /// −inf closer than the minimum range) taken at `pose`.
    pub fn add(&mut self, pose: Pose2, index: usize, range_m: f64) {
        let Some(t) = P3DX_RING.get(index) else {
            return;
        };
        let m = self.model;
        let (s, c) = pose.yaw_rad.sin_cos();
        let ox = pose.x_m + c * t.x_m - s * t.y_m;
        let oy = pose.y_m + s * t.x_m + c * t.y_m;
        let axis = pose.yaw_rad + t.yaw_rad;
        // −inf: an echo closer than the transducer's minimum range, taken as at it.
        let close = range_m == f64::NEG_INFINITY;
        let range_m = if close { MIN_RANGE_M } else { range_m };
        let hit = range_m.is_finite() && range_m >= 0.0 && range_m <= m.max_range_m;
        let clear_to = if close || range_m.is_nan() {
            0.0
        } else if hit {
            range_m - m.miss_margin_m
        } else {
            m.max_range_m
        };
        let step = self.geometry.cell_size_m() / 10.0;
        let half = P3DX_FIELD_OF_VIEW_RAD / 2.0;
        let mut cleared: Vec<usize> = Vec::new();
        let mut candidates: Vec<usize> = Vec::new();
        // A ray ending off the arena: the known wall explains the echo.
        let mut wall = false;
        for k in 0..BeamModel::RAYS {
            let a = axis - half + 2.0 * half * k as f64 / (BeamModel::RAYS - 1) as f64;
            let (dx, dy) = (a.cos(), a.sin());
            let mut d = 0.0;
            while d < clear_to {
                if let Some(i) = self.index_at(ox + dx * d, oy + dy * d)
                    && !cleared.contains(&i)
                {
                    cleared.push(i);
                }
                d += step;
            }
            if hit {
                let e = range_m + m.hit_depth_m;
                match self.index_at(ox + dx * e, oy + dy * e) {
                    None => wall = true,
                    Some(i) if !candidates.contains(&i) => candidates.push(i),
                    Some(_) => {}
                }
            }
        }
        // The robot's own cell holds the robot, not the obstacle.
        let own = self.index_at(pose.x_m, pose.y_m);
        candidates.retain(|i| !cleared.contains(i) && Some(*i) != own);
        // Explaining away: the wall, or a cell already believed occupied, is the likelier
        // cause than a cell not yet known to be.
        if wall {
            candidates.clear();
        } else if candidates
            .iter()
            .any(|&i| self.logodds[i] > m.occupied_logodds)
        {
            candidates.retain(|&i| self.logodds[i] > m.occupied_logodds);
        }
        for &i in &cleared {
            self.bump(i, m.free_logodds);
        }
        if !candidates.is_empty() {
            let share = m.hit_logodds / candidates.len() as f64;
            for &i in &candidates {
                self.bump(i, share);
            }
        }
    }

    fn index_at(&self, x_m: f64, y_m: f64) -> Option<usize> {
        self.geometry
            .cell_at(x_m, y_m)
            .and_then(|c| self.geometry.index(c))
    }

    /// Sets `cell` to certainly occupied (the bumper touched it).
    pub fn mark_occupied(&mut self, cell: Cell) {
        if let Some(i) = self.geometry.index(cell) {
            self.logodds[i] = self.model.clamp;
        }
    }

    /// Puts `cell` back to unknown (to look at it again).
    pub fn forget(&mut self, cell: Cell) {
        if let Some(i) = self.geometry.index(cell) {
            self.logodds[i] = 0.0;
        }
    }

    /// Whether `cell` is believed occupied (off the arena: always).
    pub fn occupied(&self, cell: Cell) -> bool {
        self.logodds(cell)
            .is_none_or(|l| l > self.model.occupied_logodds)
    }

    /// Whether `cell` is known free.
    pub fn known_free(&self, cell: Cell) -> bool {
        self.logodds(cell)
            .is_some_and(|l| l < self.model.free_threshold)
    }

    /// The belief about `cell` as an OccupancyGrid value: −1 unknown (neither threshold
    /// passed), otherwise the probability 1 − 1/(1 + e^l) in percent (0..100).
    pub fn occupancy_value(&self, cell: Cell) -> i8 {
        if self.occupied(cell) {
            return 100;
        }
        match self.logodds(cell) {
            Some(l) if self.known_free(cell) => {
                let p = 1.0 - 1.0 / (1.0 + l.exp());
                (100.0 * p).round().clamp(0.0, 100.0) as i8
            }
            _ => -1,
        }
    }

    /// The believed obstacles, row-major.
    pub fn occupied_cells(&self) -> Vec<Cell> {
        (0..self.logodds.len())
            .filter(|&i| self.logodds[i] > self.model.occupied_logodds)
            .map(|i| self.geometry.cell_of_index(i))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(x_m: f64, y_m: f64, yaw_rad: f64) -> Pose2 {
        Pose2 { x_m, y_m, yaw_rad }
    }

    fn grid() -> OccupancyGrid {
        OccupancyGrid::new(&GridMap::empty(10, 10, 0.5), BeamModel::new(1.2))
    }

    #[test]
    fn one_stray_echo_does_not_decide_a_cell() {
        let mut g = grid();
        // Robot on the centre of (4, 5) = (0.25, 0.25) facing +x; transducer 4 (−10°,
        // 0.166 m ahead) echoes at 0.6 m once: at most 0.9 log-odds on any cell, below
        // the 1.5 threshold.
        g.add(pose(0.25, 0.25, 0.0), 4, 0.6);
        assert!(g.occupied_cells().is_empty(), "{:?}", g.occupied_cells());
        // The same echo again and again: the face in front (column 7, x 1.0…1.5) is
        // occupied, the cells the beam crossed are free.
        for _ in 0..6 {
            g.add(pose(0.25, 0.25, 0.0), 3, 0.6);
            g.add(pose(0.25, 0.25, 0.0), 4, 0.6);
        }
        let occ = g.occupied_cells();
        assert!(!occ.is_empty());
        assert!(occ.iter().all(|c| c.n == 6 || c.n == 7), "{occ:?}");
        assert!(g.known_free(Cell::new(4, 6)));
        assert!(!g.occupied(Cell::new(4, 5)));
    }

    #[test]
    fn free_space_along_later_beams_undoes_a_wrong_hit() {
        let mut g = grid();
        let wrong = Cell::new(4, 7);
        g.mark_occupied(wrong);
        assert!(g.occupied(wrong));
        // Nothing in range ahead: every reading clears the cone up to 1.2 m, −0.4 each;
        // from +4 below −1.0 takes ⌈5 / 0.4⌉ = 13 readings.
        for k in 0..13 {
            assert!(!g.known_free(wrong), "after {k}");
            g.add(pose(0.25, 0.25, 0.0), 3, f64::INFINITY);
        }
        assert!(g.known_free(wrong));
        let l = g.logodds(wrong).expect("on the arena");
        assert!((l - (4.0 - 13.0 * 0.4)).abs() < 1e-9, "{l}");
    }

    #[test]
    fn an_echo_too_close_to_measure_marks_the_cell_in_front_not_the_robots() {
        let mut g = grid();
        // On the centre of (4, 5) facing +x, an obstacle at x = 0.5: transducer 3 is
        // 0.084 m from it, under the 0.1 m minimum: −inf. Taken at 0.1 m, looked up at
        // 0.13 m: x ≈ 0.25 + 0.166 + 0.13 = 0.546, cell (4, 6).
        for _ in 0..4 {
            g.add(pose(0.25, 0.25, 0.0), 3, f64::NEG_INFINITY);
        }
        assert!(g.occupied(Cell::new(4, 6)));
        assert!(!g.occupied(Cell::new(4, 5)));
    }

    #[test]
    fn an_echo_the_arena_wall_explains_marks_no_cell() {
        let mut g = grid();
        // In the corner cell (9, 9) (x 2…2.5, y −2.5…−2) facing the corner (−45°), every
        // transducer reading the walls as they are: each echo is the walls', no cell of
        // the arena is marked.
        let p = pose(2.25, -2.25, -std::f64::consts::FRAC_PI_4);
        for _ in 0..10 {
            for i in 0..16 {
                let r = crate::localiser::Localiser::predicted_range_m(&Empty, p, i, 1.2);
                g.add(p, i, r);
            }
        }
        assert!(g.occupied_cells().is_empty(), "{:?}", g.occupied_cells());
    }

    /// The empty 10 × 10 arena of 0.5 m for the predicted ranges.
    struct Empty;
    impl crate::localiser::RangeMap for Empty {
        fn occupied_at(&self, x_m: f64, y_m: f64) -> bool {
            x_m.abs() >= 2.5 || y_m.abs() >= 2.5
        }
        fn cell_size_m(&self) -> f64 {
            0.5
        }
    }

    #[test]
    fn log_odds_are_clamped_and_off_the_arena_is_a_wall() {
        let mut g = grid();
        for _ in 0..100 {
            g.add(pose(0.25, 0.25, 0.0), 3, f64::INFINITY);
        }
        assert_eq!(g.logodds(Cell::new(4, 6)), Some(-4.0));
        assert!(g.occupied(Cell::new(-1, 0)));
        assert!(!g.known_free(Cell::new(-1, 0)));
    }

    #[test]
    fn sensed_map_values_are_unknown_probability_or_occupied() {
        let mut g = grid();
        assert_eq!(g.occupancy_value(Cell::new(4, 6)), -1);
        for _ in 0..3 {
            g.add(pose(0.25, 0.25, 0.0), 3, f64::INFINITY);
        }
        // l = −1.2: p = 1 − 1/(1 + e^−1.2) = 0.231 → 23.
        assert_eq!(g.occupancy_value(Cell::new(4, 6)), 23);
        g.mark_occupied(Cell::new(0, 0));
        assert_eq!(g.occupancy_value(Cell::new(0, 0)), 100);
        // Behind the robot nothing was seen.
        assert_eq!(g.occupancy_value(Cell::new(4, 0)), -1);
    }

    #[test]
    fn an_echo_is_shared_by_the_cells_it_may_have_come_from() {
        let mut g = grid();
        // Facing +y from (0.25, 0.25), transducer 3 (10°) at 1.1 m: the arc at 1.13 m
        // spans cells of two columns, each gets less than the whole 0.9.
        g.add(pose(0.25, 0.25, std::f64::consts::FRAC_PI_2), 3, 1.1);
        let touched: Vec<f64> = (0..10)
            .flat_map(|m| (0..10).map(move |n| Cell::new(m, n)))
            .filter_map(|c| g.logodds(c))
            .filter(|&l| l > 0.0)
            .collect();
        assert!(touched.len() >= 2, "{touched:?}");
        let total: f64 = touched.iter().sum();
        assert!((total - 0.9).abs() < 1e-9, "{touched:?}");
    }
}
