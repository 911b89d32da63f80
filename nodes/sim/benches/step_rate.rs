//! Physics + 16-sonar step rate of the sim core, in-process (`cargo bench -p sim`).
//!
//! Runs the default P3-DX world (1 kHz physics, sonar ring at 25 Hz, 5 rays per cone, slip
//! and noise on) on the default 10 × 10 arena with a few obstacle cells, driving a circle
//! so the ray lengths vary, and prints steps per second. A second figure fires the whole
//! ring on every step (the worst case) to show the ray caster's cost on its own.

use std::hint::black_box;
use std::time::Instant;

use gridmap::{Cell, GridMap};
use sim::{Params, World};

const STEPS: usize = 2_000_000;

fn arena() -> GridMap {
    let mut map = GridMap::empty(10, 10, 0.5);
    for (m, n) in [(1, 1), (1, 8), (8, 1), (8, 8), (2, 5), (7, 4)] {
        map.set_occupied(Cell::new(m, n), true);
    }
    map
}

fn measure(label: &str, params: Params, steps: usize) -> f64 {
    let dt = params.step_dt_s();
    let mut world = World::new(params, arena()).expect("free start");
    let start = Instant::now();
    let mut fired = 0usize;
    for k in 0..steps {
        if k % 10 == 0 {
            // 100 Hz control: a 0.6 m radius circle (e_am 3 V, e_ad 1.5 V).
            world.set_motor_command(3.0, 1.5).expect("finite");
        }
        fired += usize::from(world.step(dt).sonar_fired);
    }
    let secs = start.elapsed().as_secs_f64();
    black_box(world.pose());
    let rate = steps as f64 / secs;
    println!(
        "{label}: {steps} steps in {secs:.3} s = {rate:.0} steps/s ({fired} sonar firings, {:.0}x real time)",
        rate * dt
    );
    rate
}

fn main() {
    let default = Params::default();
    let rate = measure(
        "physics 1 kHz + 16-sonar ring at 25 Hz",
        default.clone(),
        STEPS,
    );
    let every_step = Params {
        sonar_rate_hz: default.physics_rate_hz,
        ..default
    };
    measure(
        "physics + 16-sonar ring on every step",
        every_step,
        STEPS / 10,
    );
    println!(
        "target >= 200000 steps/s: {}",
        if rate >= 200_000.0 { "met" } else { "NOT met" }
    );
}
