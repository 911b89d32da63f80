//! The P3-DX plant of seed 002, section 3.2: first-order linear and angular dynamics driven
//! by the mean and differential motor voltages (eq. 3.17–3.18), integrated exactly.

/// Constants of eq. 3.17–3.18.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plant {
    /// M [kg].
    pub mass_kg: f64,
    /// J [kg·m²].
    pub inertia_kgm2: f64,
    /// K_m [N/V].
    pub k_m: f64,
    /// K_v [N·s/m].
    pub k_v: f64,
    /// K_d [N·m/V].
    pub k_d: f64,
    /// K_ω [N·m·s/rad].
    pub k_w: f64,
    /// Wheel voltage limit [V].
    pub battery_voltage_v: f64,
}

/// What one step of length dt does to one first-order channel x' = (−K x + K_in u)/I.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChannelStep {
    /// Velocity at the end of the step.
    pub end: f64,
    /// Integral of the velocity over the step (distance or angle).
    pub integral: f64,
}

/// Exact solution over `dt_s` of I·ẋ = −K·x + K_in·u with u held constant (zero-order
/// hold, which is what a motor driver does with a voltage command):
/// x(t) = x_ss + (x0 − x_ss)·e^(−t/τ), x_ss = K_in·u / K, τ = I / K, and its integral
/// x_ss·dt + (x0 − x_ss)·τ·(1 − e^(−dt/τ)). Exact for any dt, so no stiffness limit.
pub fn first_order_step(
    x0: f64,
    u: f64,
    k_in: f64,
    k: f64,
    inertia: f64,
    dt_s: f64,
) -> ChannelStep {
    let x_ss = k_in * u / k;
    let tau = inertia / k;
    let decay = (-dt_s / tau).exp();
    ChannelStep {
        end: x_ss + (x0 - x_ss) * decay,
        integral: x_ss * dt_s + (x0 - x_ss) * tau * (1.0 - decay),
    }
}

impl Plant {
    /// Limits (e_am, e_ad) so that neither wheel sees more than the battery voltage:
    /// e_r = e_am + e_ad/2 and e_l = e_am − e_ad/2 are clamped, then recombined.
    pub fn saturate(&self, e_am_v: f64, e_ad_v: f64) -> (f64, f64) {
        let vb = self.battery_voltage_v;
        let e_r = (e_am_v + e_ad_v / 2.0).clamp(-vb, vb);
        let e_l = (e_am_v - e_ad_v / 2.0).clamp(-vb, vb);
        ((e_r + e_l) / 2.0, e_r - e_l)
    }

    /// seed 002, eq. 3.17: M dV/dt = −K_v V + K_m e_am, over `dt_s`.
    pub fn linear(&self, v_mps: f64, e_am_v: f64, dt_s: f64) -> ChannelStep {
        first_order_step(v_mps, e_am_v, self.k_m, self.k_v, self.mass_kg, dt_s)
    }

    /// seed 002, eq. 3.18: J dω/dt = −K_ω ω + K_d e_ad, over `dt_s`.
    pub fn angular(&self, w_radps: f64, e_ad_v: f64, dt_s: f64) -> ChannelStep {
        first_order_step(w_radps, e_ad_v, self.k_d, self.k_w, self.inertia_kgm2, dt_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p3dx() -> Plant {
        Plant {
            mass_kg: 9.0,
            inertia_kgm2: 0.264,
            k_m: 4.5,
            k_v: 45.0,
            k_d: 0.371_25,
            k_w: 1.225_125,
            battery_voltage_v: 12.0,
        }
    }

    #[test]
    fn twelve_volts_reach_top_speed_with_a_0_2_s_time_constant() {
        // τ = M / K_v = 0.2 s: after one τ, V = 1.2 (1 − e⁻¹) = 0.758 545 m/s.
        let s = p3dx().linear(0.0, 12.0, 0.2);
        assert!((s.end - 1.2 * (1.0 - (-1.0f64).exp())).abs() < 1e-12);
        // After 10 τ it is at 1.2 m/s to within 1.2 e⁻¹⁰ = 5.4e-5.
        assert!((p3dx().linear(0.0, 12.0, 2.0).end - 1.2).abs() < 6e-5);
    }

    #[test]
    fn many_small_steps_equal_one_big_step() {
        // The solution is exact, so 1000 steps of 1 ms equal one step of 1 s.
        let plant = p3dx();
        let (mut v, mut dist) = (0.0, 0.0);
        for _ in 0..1000 {
            let s = plant.linear(v, 6.0, 0.001);
            v = s.end;
            dist += s.integral;
        }
        let big = plant.linear(0.0, 6.0, 1.0);
        assert!((v - big.end).abs() < 1e-12);
        assert!((dist - big.integral).abs() < 1e-12);
        // Distance from rest: V_ss (t − τ (1 − e^(−t/τ))) = 0.6 (1 − 0.2 (1 − e⁻⁵)).
        assert!((dist - 0.6 * (1.0 - 0.2 * (1.0 - (-5.0f64).exp()))).abs() < 1e-12);
    }

    #[test]
    fn full_differential_voltage_spins_at_2_vmax_over_l() {
        // e_ad = 24 V (e_r = +12, e_l = −12): ω_ss = K_d · 24 / K_ω = 0.371 25 · 24 / 1.225 125
        // = 7.2727 rad/s = 2 · 1.2 / 0.33.
        let s = p3dx().angular(0.0, 24.0, 10.0);
        assert!((s.end - 2.0 * 1.2 / 0.33).abs() < 1e-6);
    }

    #[test]
    fn wheel_voltages_saturate_at_the_battery() {
        let plant = p3dx();
        // e_am = 12, e_ad = 4 asks e_r = 14 → 12, e_l = 10: recombined (11, 2).
        assert_eq!(plant.saturate(12.0, 4.0), (11.0, 2.0));
        // Inside the limits nothing changes.
        assert_eq!(plant.saturate(3.0, -2.0), (3.0, -2.0));
        assert_eq!(plant.saturate(-50.0, 0.0), (-12.0, 0.0));
    }
}
