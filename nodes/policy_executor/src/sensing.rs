//! What the robot knows of obstacles from its sonar ring: the report's four zones
//! (seed 002 §4.8.2, the `get_mat_pol` of Figure 4.19) and, for the options navigator
//! (§5.2.2) the echoes go into the sensed map ([`crate::occupancy`]).

use grid_policy::SonarZones;
use sonar::P3DX_RING;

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
