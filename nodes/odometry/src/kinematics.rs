//! Differential-drive kinematics of seed 002, section 3.1, and exact-arc pose integration.

/// A planar pose [m, m, rad] (REP 103).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose2 {
    /// x [m].
    pub x_m: f64,
    /// y [m].
    pub y_m: f64,
    /// Heading (yaw) [rad], wrapped to (−π, π].
    pub yaw_rad: f64,
}

/// Body twist from wheel angular velocities [rad/s]: (V_x [m/s], ω [rad/s]).
///
/// seed 002, eq. 3.3: V_x = (ω_r + ω_l) R / 2; eq. 3.5: ω = (ω_r − ω_l) R / L.
pub fn twist_from_wheels(
    left_radps: f64,
    right_radps: f64,
    wheel_radius_m: f64,
    track_width_m: f64,
) -> (f64, f64) {
    let v_mps = (right_radps + left_radps) * wheel_radius_m / 2.0;
    let w_radps = (right_radps - left_radps) * wheel_radius_m / track_width_m;
    (v_mps, w_radps)
}

/// Inverse kinematics: wheel angular velocities [rad/s] (left, right) for a body twist.
///
/// seed 002, eq. 3.6: ω_r = (2V_x + ωL) / 2R; eq. 3.7: ω_l = (2V_x − ωL) / 2R (the seed
/// writes them v_r, v_l but divides by R, so they are wheel angular velocities).
pub fn wheels_from_twist(
    v_mps: f64,
    w_radps: f64,
    wheel_radius_m: f64,
    track_width_m: f64,
) -> (f64, f64) {
    let right = (2.0 * v_mps + w_radps * track_width_m) / (2.0 * wheel_radius_m);
    let left = (2.0 * v_mps - w_radps * track_width_m) / (2.0 * wheel_radius_m);
    (left, right)
}

/// Heading changes below this [rad] use the straight-line (second-order Runge–Kutta)
/// update: the exact-arc formula divides by Δθ (diff_drive_controller uses 1e-6 too).
pub const EXACT_ARC_MIN_DTHETA_RAD: f64 = 1e-6;

/// Wraps an angle to (−π, π].
pub fn wrap_angle(a_rad: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut w = a_rad.rem_euclid(two_pi);
    if w > std::f64::consts::PI {
        w -= two_pi;
    }
    w
}

/// Advances `pose` by a path length `ds_m` and a heading change `dtheta_rad` travelled on
/// one arc of constant curvature: the integral of seed 002, eq. 3.8–3.10 for constant V, ω.
///
/// Exact arc: x += (ds/Δθ)(sin(θ+Δθ) − sin θ), y −= (ds/Δθ)(cos(θ+Δθ) − cos θ). For
/// |Δθ| < [`EXACT_ARC_MIN_DTHETA_RAD`] the straight-line update at the mid heading
/// (x += ds cos(θ + Δθ/2)) is used, as diff_drive_controller's `integrateExact` does.
pub fn integrate_arc(pose: Pose2, ds_m: f64, dtheta_rad: f64) -> Pose2 {
    let theta0 = pose.yaw_rad;
    let (dx, dy) = if dtheta_rad.abs() < EXACT_ARC_MIN_DTHETA_RAD {
        let mid = theta0 + 0.5 * dtheta_rad;
        (ds_m * mid.cos(), ds_m * mid.sin())
    } else {
        let r = ds_m / dtheta_rad;
        let theta1 = theta0 + dtheta_rad;
        (
            r * (theta1.sin() - theta0.sin()),
            -r * (theta1.cos() - theta0.cos()),
        )
    };
    Pose2 {
        x_m: pose.x_m + dx,
        y_m: pose.y_m + dy,
        yaw_rad: wrap_angle(theta0 + dtheta_rad),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    const R: f64 = 0.0975;
    const L: f64 = 0.33;

    #[test]
    fn equal_wheel_speeds_drive_straight_at_omega_times_r() {
        // ω_l = ω_r = 10 rad/s → V = 10 · 0.0975 = 0.975 m/s, ω = 0.
        let (v, w) = twist_from_wheels(10.0, 10.0, R, L);
        assert!((v - 0.975).abs() < 1e-12);
        assert_eq!(w, 0.0);
    }

    #[test]
    fn opposite_wheel_speeds_turn_in_place() {
        // ω_l = −1, ω_r = +1 rad/s → V = 0, ω = 2 · 0.0975 / 0.33 = 0.590 909 rad/s (CCW).
        let (v, w) = twist_from_wheels(-1.0, 1.0, R, L);
        assert_eq!(v, 0.0);
        assert!((w - 2.0 * R / L).abs() < 1e-12);
    }

    #[test]
    fn inverse_kinematics_inverts_forward_kinematics() {
        for (v, w) in [(0.5, 0.0), (0.0, 0.5), (0.3, -1.2), (-0.7, 2.0)] {
            let (l, r) = wheels_from_twist(v, w, R, L);
            let (v2, w2) = twist_from_wheels(l, r, R, L);
            assert!((v - v2).abs() < 1e-12 && (w - w2).abs() < 1e-12);
        }
    }

    #[test]
    fn quarter_circle_of_radius_one_ends_at_one_one() {
        // From (0,0) facing +x, an arc of radius 1 m turning left by π/2 (ds = π/2 m)
        // ends at (1, 1) facing +y.
        let p = integrate_arc(Pose2::default(), FRAC_PI_2, FRAC_PI_2);
        assert!((p.x_m - 1.0).abs() < 1e-12);
        assert!((p.y_m - 1.0).abs() < 1e-12);
        assert!((p.yaw_rad - FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn tiny_heading_change_uses_straight_line_fallback_without_nan() {
        // Δθ = 0 exactly would divide by zero in the exact-arc branch.
        let p = integrate_arc(Pose2::default(), 0.25, 0.0);
        assert_eq!((p.x_m, p.y_m, p.yaw_rad), (0.25, 0.0, 0.0));
        // Δθ = 1e-7 (below the threshold): y ≈ ds · Δθ / 2 = 1.25e-8.
        let q = integrate_arc(Pose2::default(), 0.25, 1e-7);
        assert!((q.y_m - 1.25e-8).abs() < 1e-15);
    }

    #[test]
    fn heading_wraps_to_minus_pi_pi() {
        assert!((wrap_angle(3.0 * PI / 2.0) + FRAC_PI_2).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert_eq!(wrap_angle(0.5), 0.5);
    }
}
