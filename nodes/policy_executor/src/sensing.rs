//! What the robot knows of obstacles from its sonar ring: the report's four zones
//! (seed 002 §4.8.2, the `get_mat_pol` of Figure 4.19) and, for the options navigator
//! (§5.2.2), a local obstacle map of the cells the echoes came from.

use grid_policy::SonarZones;
use gridmap::{Cell, GridMap};
use sonar::{P3DX_FIELD_OF_VIEW_RAD, P3DX_RING, SONAR_COUNT};

/// A planar pose in the odom (= map at start) frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose2 {
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
}

/// Wraps an angle in degrees to (−180, 180], the report's rule of §4.8.2
/// (Angle ≥ 180 → −360, Angle ≤ −180 → +360) with 180 itself kept.
pub fn wrap_deg(angle_deg: f64) -> f64 {
    let a = angle_deg.rem_euclid(360.0);
    if a > 180.0 { a - 360.0 } else { a }
}

/// Wraps radians to (−π, π].
pub fn wrap_rad(angle_rad: f64) -> f64 {
    wrap_deg(angle_rad.to_degrees()).to_radians()
}

/// The zone of an obstacle at map-frame `angle_deg` (= ∠sonar + ∠head), seed 002 §4.8.2:
/// N [45, 135), W [135, 180) ∪ (−180, −135), E [−45, 45), S [−135, −45). The report's
/// zones leave 180 itself out; it borders only W, so it is W here.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Zone {
    North,
    West,
    East,
    South,
}

pub fn zone_of(angle_deg: f64) -> Zone {
    let a = wrap_deg(angle_deg);
    if (45.0..135.0).contains(&a) {
        Zone::North
    } else if (-45.0..45.0).contains(&a) {
        Zone::East
    } else if (-135.0..-45.0).contains(&a) {
        Zone::South
    } else {
        Zone::West
    }
}

/// One echo as the report uses it: bearing of the obstacle from the robot centre relative
/// to the heading (∠sonar) and its range from the centre.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Echo {
    pub sonar_angle_deg: f64,
    pub range_from_centre_m: f64,
}

/// Turns transducer `index`'s range (from the transducer, as `/sonar/range_NN` reports it)
/// into an [`Echo`] about the robot centre, with the ring geometry of the `sonar` crate.
/// `None` for no echo (±inf, NaN) or an unknown transducer.
pub fn echo_of(index: usize, range_m: f64) -> Option<Echo> {
    let t = P3DX_RING.get(index)?;
    if !range_m.is_finite() || range_m < 0.0 {
        return None;
    }
    let x = t.x_m + range_m * t.yaw_rad.cos();
    let y = t.y_m + range_m * t.yaw_rad.sin();
    Some(Echo {
        sonar_angle_deg: y.atan2(x).to_degrees(),
        range_from_centre_m: x.hypot(y),
    })
}

/// The report's `get_mat_pol` (§4.8.2): Angle = ∠sonar + ∠head per echo; with
/// `nearest_only` only the nearest echo within `threshold_m` sets its zone (the report:
/// "one of O_N, O_W, O_E, O_S is assigned the value 1, while all others are 0"), otherwise
/// every echo within the threshold does.
pub fn zones(
    echoes: &[Option<Echo>],
    heading_rad: f64,
    threshold_m: f64,
    nearest_only: bool,
) -> SonarZones {
    let mut z = SonarZones::default();
    let mut near: Vec<&Echo> = echoes
        .iter()
        .flatten()
        .filter(|e| e.range_from_centre_m < threshold_m)
        .collect();
    near.sort_by(|a, b| a.range_from_centre_m.total_cmp(&b.range_from_centre_m));
    if nearest_only {
        near.truncate(1);
    }
    for e in near {
        match zone_of(e.sonar_angle_deg + heading_rad.to_degrees()) {
            Zone::North => z.north = true,
            Zone::West => z.west = true,
            Zone::East => z.east = true,
            Zone::South => z.south = true,
        }
    }
    z
}

/// Evidence per cell from sonar ([`LocalMap::add`]). A cell counts as occupied with at
/// least two hits and more than twice as many hits as misses. Off the arena counts as
/// occupied (the walls are known).
#[derive(Clone, Debug)]
pub struct LocalMap {
    arena: GridMap,
    hits: Vec<u32>,
    misses: Vec<u32>,
}

impl LocalMap {
    /// An empty belief over `arena`'s cells (its own obstacles are not copied in).
    pub fn new(arena: &GridMap) -> LocalMap {
        let n = arena.rows() * arena.cols();
        LocalMap {
            arena: GridMap::with_origin(
                arena.rows(),
                arena.cols(),
                arena.cell_size_m(),
                arena.origin_m(),
                vec![false; n],
            )
            .unwrap_or_else(|_| arena.clone()),
            hits: vec![0; n],
            misses: vec![0; n],
        }
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        self.hits.iter_mut().for_each(|h| *h = 0);
        self.misses.iter_mut().for_each(|m| *m = 0);
    }

    /// Adds transducer `index`'s reading taken at `pose`. The echo is the nearest obstacle
    /// anywhere in the 30° cone, so along every ray of the cone the cells nearer than the
    /// range (less a noise margin) are free (a miss each), and the cell at the range on
    /// one of the rays is the obstacle: each ray's end cell not cleared by this reading
    /// is a candidate (a hit each); misses of other readings sort the candidates out.
    /// Readings beyond `max_range_m` only clear up to that range.
    pub fn add(&mut self, pose: Pose2, index: usize, range_m: f64, max_range_m: f64) {
        let Some(t) = P3DX_RING.get(index) else {
            return;
        };
        let (s, c) = pose.yaw_rad.sin_cos();
        let ox = pose.x_m + c * t.x_m - s * t.y_m;
        let oy = pose.y_m + s * t.x_m + c * t.y_m;
        let axis = pose.yaw_rad + t.yaw_rad;
        let hit = range_m.is_finite() && range_m >= 0.0 && range_m <= max_range_m;
        let clear_to = if hit {
            range_m - Self::MISS_MARGIN_M
        } else if range_m == f64::NEG_INFINITY {
            0.0
        } else {
            max_range_m
        };
        let step = self.arena.cell_size_m() / 5.0;
        let half = P3DX_FIELD_OF_VIEW_RAD / 2.0;
        let mut cleared: Vec<Cell> = Vec::new();
        let mut candidates: Vec<Cell> = Vec::new();
        for k in 0..Self::RAYS {
            let a = axis - half + 2.0 * half * k as f64 / (Self::RAYS - 1) as f64;
            let (dx, dy) = (a.cos(), a.sin());
            let mut d = 0.0;
            while d < clear_to {
                if let Some(cell) = self.arena.cell_at(ox + dx * d, oy + dy * d)
                    && !cleared.contains(&cell)
                {
                    cleared.push(cell);
                }
                d += step;
            }
            if hit {
                let e = range_m + Self::HIT_DEPTH_M;
                if let Some(cell) = self.arena.cell_at(ox + dx * e, oy + dy * e)
                    && !candidates.contains(&cell)
                {
                    candidates.push(cell);
                }
            }
        }
        for cell in &cleared {
            if let Some(i) = self.arena.index(*cell) {
                self.misses[i] = self.misses[i].saturating_add(1);
            }
        }
        for cell in candidates.iter().filter(|c| !cleared.contains(c)) {
            if let Some(i) = self.arena.index(*cell) {
                self.hits[i] = self.hits[i].saturating_add(1);
            }
        }
    }

    /// Rays across a cone (the sim casts 5).
    const RAYS: usize = 5;
    /// Cells closer than range − this are taken as free [m]: range noise and filter lag.
    const MISS_MARGIN_M: f64 = 0.08;
    /// How far past the range the obstacle cell is looked up [m].
    const HIT_DEPTH_M: f64 = 0.03;

    /// Whether the cell has been seen free (enough rays crossed it, no obstacle evidence).
    pub fn known_free(&self, cell: Cell) -> bool {
        self.arena
            .index(cell)
            .is_some_and(|i| self.misses[i] >= 3 && !self.is_occupied_index(i))
    }

    fn is_occupied_index(&self, i: usize) -> bool {
        self.hits[i] >= 2 && self.hits[i] > 2 * self.misses[i]
    }

    /// Whether `cell` is believed occupied (off the arena: always).
    pub fn occupied(&self, cell: Cell) -> bool {
        match self.arena.index(cell) {
            None => true,
            Some(i) => self.is_occupied_index(i),
        }
    }

    /// The belief about `cell` as an OccupancyGrid value: 100 believed occupied, 0 seen
    /// free ([`LocalMap::known_free`]), −1 not known yet.
    pub fn occupancy_value(&self, cell: Cell) -> i8 {
        if self.occupied(cell) {
            100
        } else if self.known_free(cell) {
            0
        } else {
            -1
        }
    }

    /// The believed obstacles as a map (for plots and the path message).
    pub fn occupied_cells(&self) -> Vec<Cell> {
        (0..self.hits.len())
            .filter(|&i| self.is_occupied_index(i))
            .map(|i| self.arena.cell_of_index(i))
            .collect()
    }
}

/// All sixteen latest readings.
pub type Readings = [f64; SONAR_COUNT];

/// Odometry drift correction from the sonar (our addition; the report relied on negligible
/// wheel slip, §4.6.2): every obstacle face and arena wall lies on a cell edge, a multiple
/// of the cell size from the map origin. An echo from a transducer whose axis is within
/// [`GridSnap::MAX_AXIS_DEVIATION_DEG`] of a map axis has the perpendicular foot on a face
/// across that axis inside its cone, so it measures that face's coordinate; the distance
/// from the measured face to the nearest cell edge is the pose error along that axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridSnap {
    pub origin_m: (f64, f64),
    pub cell_size_m: f64,
    /// Fraction of a residual applied per reading (0 disables).
    pub gain: f64,
    /// Longest range used [m].
    pub max_range_m: f64,
    /// Residuals beyond this are not a face on an edge [m].
    pub max_residual_m: f64,
}

/// The axis an echo measured and how far the pose is off along it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SnapResidual {
    /// 0 for x, 1 for y.
    pub axis: usize,
    /// Add this to the pose coordinate on `axis` to put the face on its edge [m].
    pub residual_m: f64,
}

impl GridSnap {
    /// Half the 30° cone less a margin for heading error [deg].
    pub const MAX_AXIS_DEVIATION_DEG: f64 = 12.0;

    /// The residual of transducer `index`'s `range_m` taken at `pose`; `None` when the beam
    /// is not along an axis, the range is out of use, the axis is `skip_axis` (along the
    /// motion: the filtered range lags the pose), or the face is not near an edge.
    pub fn residual(
        &self,
        pose: Pose2,
        index: usize,
        range_m: f64,
        skip_axis: Option<usize>,
    ) -> Option<SnapResidual> {
        let t = P3DX_RING.get(index)?;
        if !range_m.is_finite() || range_m <= 0.0 || range_m > self.max_range_m {
            return None;
        }
        let dir_deg = wrap_deg((pose.yaw_rad + t.yaw_rad).to_degrees());
        let (axis_deg, axis, sign) = [
            (0.0, 0, 1.0),
            (90.0, 1, 1.0),
            (180.0, 0, -1.0),
            (-90.0, 1, -1.0),
        ]
        .into_iter()
        .find(|(a, _, _)| wrap_deg(dir_deg - a).abs() <= Self::MAX_AXIS_DEVIATION_DEG)?;
        let _ = axis_deg;
        if skip_axis == Some(axis) {
            return None;
        }
        let (s, c) = pose.yaw_rad.sin_cos();
        let origin = [
            pose.x_m + c * t.x_m - s * t.y_m,
            pose.y_m + s * t.x_m + c * t.y_m,
        ];
        let face_m = origin[axis] + sign * range_m;
        let o = if axis == 0 {
            self.origin_m.0
        } else {
            self.origin_m.1
        };
        let edge_m = o + ((face_m - o) / self.cell_size_m).round() * self.cell_size_m;
        let residual_m = edge_m - face_m;
        (residual_m.abs() <= self.max_residual_m).then_some(SnapResidual { axis, residual_m })
    }
}
