//! The P3-DX sonar ring: the one place its geometry is written down (the `sim` crate reads
//! it from here, so the simulated echoes and the published `/tf_static` cannot disagree).

/// Number of transducers on a P3-DX with front and rear arrays.
pub const SONAR_COUNT: usize = 16;

/// Pose of one transducer in `base_link` (REP 103: x forward, y left, yaw counter-clockwise).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transducer {
    /// Forward offset from the wheel axle centre [m].
    pub x_m: f64,
    /// Leftward offset [m].
    pub y_m: f64,
    /// Heading of the transducer's axis [rad].
    pub yaw_rad: f64,
}

const fn t(x_mm: f64, y_mm: f64, heading_deg: f64) -> Transducer {
    Transducer {
        x_m: x_mm / 1000.0,
        y_m: y_mm / 1000.0,
        yaw_rad: heading_deg * std::f64::consts::PI / 180.0,
    }
}

/// The 16 transducers of a P3-DX, index = ARIA sonar number = `sonar_NN` frame.
///
/// Source: the ARIA robot parameter file `p3dx.p`, section "Sonar parameters"
/// (`SonarUnit <n> <x mm> <y mm> <heading deg>`), the same table MobileSim — the simulator
/// the seed's robot was tested in — reads. Front array 0–7 sweeps left to right
/// (90°, 50°, 30°, 10°, −10°, −30°, −50°, −90°), rear array 8–15 right to left
/// (−90°, −130°, −150°, −170°, 170°, 150°, 130°, 90°).
pub const P3DX_RING: [Transducer; SONAR_COUNT] = [
    t(69.0, 136.0, 90.0),
    t(114.0, 119.0, 50.0),
    t(148.0, 78.0, 30.0),
    t(166.0, 27.0, 10.0),
    t(166.0, -27.0, -10.0),
    t(148.0, -78.0, -30.0),
    t(114.0, -119.0, -50.0),
    t(69.0, -136.0, -90.0),
    t(-157.0, -136.0, -90.0),
    t(-203.0, -119.0, -130.0),
    t(-237.0, -78.0, -150.0),
    t(-255.0, -27.0, -170.0),
    t(-255.0, 27.0, 170.0),
    t(-237.0, 78.0, 150.0),
    t(-203.0, 119.0, 130.0),
    t(-157.0, 136.0, 90.0),
];

/// Full opening angle of one transducer's cone [rad]: 30°, the `view [0.1 5.0 30]` of the
/// `p3dxsonar` model in Stage's `pioneer.inc` (Polaroid/SensComp 600-series transducers
/// have a ≈ 15° half-power half-angle).
pub const P3DX_FIELD_OF_VIEW_RAD: f64 = 30.0 * std::f64::consts::PI / 180.0;

/// Shortest measurable range [m] (Stage `pioneer.inc`: `view [0.1 5.0 30]`); closer echoes
/// arrive while the transducer is still ringing.
pub const P3DX_MIN_RANGE_M: f64 = 0.1;

/// Longest range reported [m] (Stage `pioneer.inc`: `view [0.1 5.0 30]`).
pub const P3DX_MAX_RANGE_M: f64 = 5.0;

/// Speed of sound in air at 20 °C [m/s].
pub const SPEED_OF_SOUND_MPS: f64 = 343.0;

/// The frame of transducer `index`: `sonar_00` … `sonar_15` (DESIGN.md, "Frames").
pub fn frame_id(index: usize) -> String {
    format!("sonar_{index:02}")
}

/// The topic of transducer `index`: `/sonar/range_00` … `/sonar/range_15`.
pub fn range_topic(index: usize) -> String {
    format!("/sonar/range_{index:02}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_is_mirror_symmetric_about_the_x_axis() {
        // Front: n and 7 − n mirror each other; rear: 8 + k and 15 − k.
        for (a, b) in [
            (0, 7),
            (1, 6),
            (2, 5),
            (3, 4),
            (8, 15),
            (9, 14),
            (10, 13),
            (11, 12),
        ] {
            let (p, q) = (P3DX_RING[a], P3DX_RING[b]);
            assert_eq!(p.x_m, q.x_m, "{a} vs {b}");
            assert_eq!(p.y_m, -q.y_m, "{a} vs {b}");
            // 8 and 15 both face sideways (−90°, +90°), the rest mirror their heading.
            assert!((p.yaw_rad + q.yaw_rad).abs() < 1e-12, "{a} vs {b}");
        }
    }

    #[test]
    fn front_sonar_3_is_166_mm_ahead_27_mm_left_facing_10_degrees() {
        let s = P3DX_RING[3];
        assert_eq!((s.x_m, s.y_m), (0.166, 0.027));
        assert!((s.yaw_rad - 10f64.to_radians()).abs() < 1e-12);
    }

    #[test]
    fn frames_and_topics_are_zero_padded() {
        assert_eq!(frame_id(0), "sonar_00");
        assert_eq!(frame_id(15), "sonar_15");
        assert_eq!(range_topic(7), "/sonar/range_07");
    }
}
