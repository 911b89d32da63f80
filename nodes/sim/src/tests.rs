//! Unit tests of the sim core; expected values derived in the comments.

use super::*;
use gridmap::GridMap;
use odometry::Pose2;

const DT: f64 = 0.001;

/// Noise-free, slip-free, no watchdog: every number below is exact physics.
fn quiet() -> Params {
    Params {
        wheel_slip_std: 0.0,
        sonar_noise_std_m: 0.0,
        motor_watchdog_s: 0.0,
        ..Params::default()
    }
}

fn world_in_empty_arena(params: Params, cells: usize) -> World {
    World::new(params, GridMap::empty(cells, cells, 0.5)).expect("free start")
}

fn run(world: &mut World, seconds: f64) {
    for _ in 0..(seconds / DT).round() as usize {
        world.step(DT);
    }
}

#[test]
fn twelve_volts_mean_drive_at_the_datasheet_top_speed() {
    // 40 × 40 cells (20 m), start at x = −9 m: 3 s at ≤ 1.2 m/s stays inside.
    let mut w = world_in_empty_arena(
        Params {
            start_x_m: -9.0,
            ..quiet()
        },
        40,
    );
    w.set_motor_command(12.0, 0.0).expect("finite");
    run(&mut w, 3.0);
    // 15 time constants: V = 1.2 (1 − e^−15) ≈ 1.2 − 3.7e-7.
    let (v, omega) = w.twist();
    assert!((v - 1.2).abs() < 1e-6, "{v}");
    assert_eq!(omega, 0.0);
    // Distance = 1.2 (3 − 0.2 (1 − e^−15)) = 3.36 m, straight along +x.
    assert!((w.pose().x_m + 9.0 - 3.36).abs() < 1e-6, "{:?}", w.pose());
    assert_eq!(w.pose().y_m, 0.0);
}

#[test]
fn motor_command_saturates_at_the_battery_voltage() {
    let mut w = world_in_empty_arena(quiet(), 10);
    // e_am = 30 V asks 30 V on both wheels → 12 V each → e_am 12, e_ad 0.
    w.set_motor_command(30.0, 0.0).expect("finite");
    assert_eq!(w.motor_voltages(), (12.0, 0.0));
    // e_am = 6, e_ad = 20: e_r = 16 → 12, e_l = −4 → (4, 16).
    w.set_motor_command(6.0, 20.0).expect("finite");
    assert_eq!(w.motor_voltages(), (4.0, 16.0));
}

#[test]
fn nan_motor_command_is_refused_and_the_last_one_kept() {
    let mut w = world_in_empty_arena(quiet(), 10);
    w.set_motor_command(2.0, 1.0).expect("finite");
    assert!(matches!(
        w.set_motor_command(f64::NAN, 0.0),
        Err(SimError::NonFiniteMotorCommand { .. })
    ));
    assert_eq!(w.motor_voltages(), (2.0, 1.0));
}

#[test]
fn watchdog_switches_the_motors_off_after_silence() {
    let mut w = world_in_empty_arena(
        Params {
            motor_watchdog_s: 0.5,
            ..quiet()
        },
        10,
    );
    w.set_motor_command(3.0, 0.0).expect("finite");
    run(&mut w, 0.5);
    assert_eq!(w.motor_voltages(), (3.0, 0.0));
    w.step(DT);
    assert_eq!(w.motor_voltages(), (0.0, 0.0));
}

#[test]
fn encoders_count_ground_travel_when_there_is_no_slip() {
    let mut w = world_in_empty_arena(
        Params {
            start_x_m: -2.0,
            ..quiet()
        },
        10,
    );
    w.set_motor_command(5.0, 0.0).expect("finite");
    run(&mut w, 2.0);
    let ws = w.wheel_states();
    let travelled = w.pose().x_m + 2.0;
    // Straight line: each wheel turned travelled / R, floored to a tick of
    // 2π / 19150 = 3.28e-4 rad (0.032 mm of travel).
    let tick = std::f64::consts::TAU / 19_150.0;
    for pos in [ws.left_position_rad, ws.right_position_rad] {
        let exact = travelled / 0.0975;
        assert!(
            pos <= exact + 1e-9 && exact - pos < tick,
            "{pos} vs {exact}"
        );
        // A whole number of ticks.
        assert!(((pos / tick) - (pos / tick).round()).abs() < 1e-6);
    }
    // Velocity is the true wheel rate V / R.
    assert!((ws.left_velocity_radps - w.twist().0 / 0.0975).abs() < 1e-9);
}

#[test]
fn slip_makes_the_wheels_turn_more_or_less_than_the_ground_travel() {
    let mut w = world_in_empty_arena(
        Params {
            start_x_m: -2.0,
            wheel_slip_std: 0.05,
            ..quiet()
        },
        10,
    );
    w.set_motor_command(5.0, 0.0).expect("finite");
    run(&mut w, 2.0);
    let ws = w.wheel_states();
    let exact = (w.pose().x_m + 2.0) / 0.0975;
    // 5 % slip over four 0.5 s draws: the wheels disagree with the ground by ~ 2.5 %.
    let rel = (ws.left_position_rad - exact).abs() / exact;
    assert!(rel > 1e-4 && rel < 0.2, "{rel}");
    assert_ne!(ws.left_position_rad, ws.right_position_rad);
}

#[test]
fn same_seed_same_run_different_seed_different_run() {
    let drive = |seed: u64| {
        let mut w = world_in_empty_arena(
            Params {
                seed,
                start_x_m: -1.5,
                ..Params::default()
            },
            10,
        );
        for k in 0..3000 {
            if k % 10 == 0 {
                w.set_motor_command(4.0, 1.0).expect("finite");
            }
            w.step(DT);
        }
        (w.wheel_states(), *w.echoes_s(), w.pose())
    };
    assert_eq!(drive(42), drive(42));
    assert_ne!(drive(42).0, drive(43).0);
}

#[test]
fn side_sonars_see_the_walls_at_the_perpendicular_distance() {
    // Robot at (0,0) facing +x in the 10 × 10 arena (walls at ±2.5 m).
    // Sonar 0 sits at y = +0.136 facing +90°: 2.5 − 0.136 = 2.364 m to the wall; the
    // cone's middle ray is the perpendicular, so it is also the nearest.
    // Echo = 2 · 2.364 / 343 = 13.784 ms.
    let w = world_in_empty_arena(quiet(), 10);
    let e = w.echoes_s();
    assert!((e[0] - 2.0 * 2.364 / 343.0).abs() < 1e-12, "{}", e[0]);
    assert!((e[7] - 2.0 * 2.364 / 343.0).abs() < 1e-12, "{}", e[7]);
    // Sonar 3 at (0.166, 0.027) facing 10°, cone ±15° sampled by 5 rays at −5°, 2.5°,
    // 10°, 17.5°, 25°: nearest along 2.5°: (2.5 − 0.166) / cos 2.5° = 2.336 22 m.
    let expect3 = (2.5 - 0.166) / 2.5f64.to_radians().cos();
    assert!(
        (e[3] * 343.0 / 2.0 - expect3).abs() < 1e-9,
        "{}",
        e[3] * 171.5
    );
}

#[test]
fn nothing_within_five_metres_gives_no_echo() {
    // 30 × 30 cells: walls 7.5 m away in every direction.
    let w = world_in_empty_arena(quiet(), 30);
    assert!(w.echoes_s().iter().all(|e| e.is_nan()));
}

#[test]
fn a_one_step_collision_is_still_reported_by_the_next_bumper_publication() {
    // Robot 1 µm from the wall (x = 2.249 999, wall at 2.5, r = 0.25) at 12 V from rest:
    // the first 1 ms step would travel 1.2 · dt² / (2τ) = 3 µm, so it hits; after three
    // steps it backs off and is free. The bumper published at the end of that 10 ms period
    // must still say "hit".
    let mut w = world_in_empty_arena(
        Params {
            start_x_m: 2.249_999,
            // The geometry above is for a 0.25 m disc (the default is 0.2 m).
            robot_radius_m: 0.25,
            ..quiet()
        },
        10,
    );
    w.set_motor_command(12.0, 0.0).expect("finite");
    let mut hits = 0;
    let mut published = None;
    for k in 0..10 {
        if k == 3 {
            w.set_motor_command(-12.0, 0.0).expect("finite");
        }
        let ev = w.step(DT);
        hits += usize::from(ev.collided);
        if ev.wheel_states_due {
            published = Some(w.bumper());
        }
    }
    assert!(hits >= 1);
    assert_eq!(published, Some(true));
}

#[test]
fn sonar_fires_at_its_own_rate() {
    // 25 Hz at 1 kHz physics: every 40th step, 25 times per second.
    let mut w = world_in_empty_arena(quiet(), 10);
    let fired = (0..1000).filter(|_| w.step(DT).sonar_fired).count();
    assert_eq!(fired, 25);
}

#[test]
fn collision_stops_the_robot_outside_the_obstacle_and_presses_the_bumper() {
    // An obstacle cell at column 7 of row 4 of a 10 × 10 arena spans x ∈ [1.0, 1.5],
    // y ∈ [0, 0.5]; the robot starts at (0, 0.25) facing it at full speed.
    let rows = [
        "..........",
        "..........",
        "..........",
        "..........",
        ".......#..",
        "..........",
        "..........",
        "..........",
        "..........",
        "..........",
    ];
    let map = GridMap::from_ascii(&rows, 0.5).expect("valid map");
    let mut w = World::new(
        Params {
            start_y_m: 0.25,
            // The bounds below are for a 0.25 m disc (the default is 0.2 m).
            robot_radius_m: 0.25,
            ..quiet()
        },
        map,
    )
    .expect("free start");
    w.set_motor_command(12.0, 0.0).expect("finite");
    let mut hit = false;
    for _ in 0..3000 {
        hit |= w.step(DT).collided;
        // Never inside: the centre stays ≥ r = 0.25 m left of the face at x = 1.0.
        assert!(w.pose().x_m <= 0.75, "{:?}", w.pose());
    }
    assert!(hit && w.bumper());
    assert_eq!(w.twist(), (0.0, 0.0));
    // Stopped within one step's travel (1.2 mm at top speed) of contact.
    assert!(w.pose().x_m > 0.75 - 0.0013, "{:?}", w.pose());
    // Backing off releases the bumper at the next publication (100 Hz: 10 steps).
    w.set_motor_command(-3.0, 0.0).expect("finite");
    run(&mut w, 0.01);
    assert!(!w.bumper());
}

#[test]
fn large_time_step_does_not_tunnel_through_a_one_cell_wall() {
    // One row of ten cells, y ∈ [−0.25, 0.25]; "#" at column 4 spans x ∈ [−0.5, 0].
    // A disc of 0.2 m at (−2, 0) fits. One 10 s step at 12 V would travel
    // 1.2 (10 − 0.2) = 11.76 m; the sub-stepped move stops before x = −0.5 − 0.2.
    let map = GridMap::from_ascii(&["....#....."], 0.5).expect("valid map");
    let mut w = World::new(
        Params {
            robot_radius_m: 0.2,
            start_x_m: -2.0,
            ..quiet()
        },
        map,
    )
    .expect("free start");
    w.set_motor_command(12.0, 0.0).expect("finite");
    assert!(w.step(10.0).collided);
    let x = w.pose().x_m;
    assert!(x <= -0.7 && x > -0.7 - 0.05, "{x}");
}

#[test]
fn a_start_outside_the_arena_is_refused_with_the_parameter_name() {
    // Issue 15: start_x_m:=1e20 was accepted (sonar round trips of 0 s).
    for (key, x, y) in [
        ("start_x_m", 1e20, 0.0),
        ("start_x_m", -2.6, 0.0),
        ("start_y_m", 0.0, 1e20),
        ("start_y_m", 0.0, -1e300),
    ] {
        let e = World::new(
            Params {
                start_x_m: x,
                start_y_m: y,
                ..quiet()
            },
            GridMap::empty(10, 10, 0.5),
        )
        .expect_err("must refuse");
        let text = e.to_string();
        assert!(
            text.starts_with(key) && text.contains("outside the arena (-2.5 to 2.5 m"),
            "{text}"
        );
    }
}

#[test]
fn start_inside_an_obstacle_is_refused() {
    let map = GridMap::from_ascii(&["#."], 0.5).expect("valid");
    // Cell "#" spans x ∈ [−0.5, 0]; the start (0, 0) is on its edge.
    let e = World::new(quiet(), map).expect_err("must refuse");
    assert!(e.to_string().contains("start pose"), "{e}");
}

#[test]
fn reset_puts_the_robot_back_and_keeps_time_running() {
    let mut w = world_in_empty_arena(quiet(), 10);
    w.set_motor_command(6.0, 2.0).expect("finite");
    run(&mut w, 1.0);
    assert_ne!(w.pose(), Pose2::default());
    w.reset();
    assert_eq!(w.pose(), Pose2::default());
    assert_eq!(w.twist(), (0.0, 0.0));
    assert_eq!(w.motor_voltages(), (0.0, 0.0));
    assert_eq!(w.time_ns(), 1_000_000_000);
}

#[test]
fn ticker_divides_rates_exactly() {
    let mut t = Ticker::new(100.0);
    let n = (0..100_000).filter(|_| t.tick(0.001)).count();
    assert_eq!(n, 10_000);
}

#[test]
fn messages_carry_names_frames_and_values() {
    let w = world_in_empty_arena(quiet(), 10);
    let js = wheel_states_msg(&w);
    assert_eq!(js.name, vec!["left_wheel_joint", "right_wheel_joint"]);
    assert_eq!(js.position.len(), 2);
    let gt = ground_truth_msg(&w);
    assert_eq!(gt.header.frame_id, "map");
    assert_eq!(gt.child_frame_id, "base_link");
    assert_eq!(echo_msg(&w).data.len(), 16);
    assert!(!bumper_msg(&w).data);
    assert_eq!(clock_msg(&w).clock, msgs::Time::from_nanos(0));
    assert_eq!(map_to_odom(&w, "odom").transforms[0].child_frame_id, "odom");
    let bad = Float64MultiArray::vector("x", vec![1.0]);
    assert!(matches!(
        motor_command_from_msg(&bad),
        Err(SimError::MotorCmdLength { got: 1 })
    ));
}

#[test]
fn params_load_an_inline_ascii_map() {
    let p = Params {
        map_ascii: vec!["...".into(), ".#.".into(), "...".into()],
        start_x_m: -0.5,
        start_y_m: 0.5,
        robot_radius_m: 0.2,
        ..quiet()
    };
    let w = World::from_params(p).expect("valid");
    assert_eq!((w.map().rows(), w.map().cols()), (3, 3));
    // The centre cell [−0.25, 0.25]² is occupied: the disc cannot be at the origin.
    assert!(w.collides_at(0.0, 0.0));
    assert!(!w.collides_at(-0.5, 0.5));
}

#[test]
fn an_arena_of_100000_cells_a_side_is_refused_before_it_is_built() {
    // Issue 15, finding 5: `-p arena_rows:=100000 -p arena_cols:=100000` took 50 s and
    // 9.8 GB to start.
    let p = Params {
        arena_rows: 100_000,
        arena_cols: 100_000,
        ..Params::default()
    };
    let e = p.validate().unwrap_err();
    assert_eq!((e.key, e.value.as_str()), ("arena_rows", "100000"));
    assert!(World::from_params(p).is_err());
    let p = Params {
        arena_rows: crate::params::MAX_ARENA_CELLS,
        ..Params::default()
    };
    assert!(p.validate().is_ok());
}

#[test]
fn a_new_map_with_a_pose_changes_the_arena_the_sonar_and_the_start() {
    // 10 × 10 arena of 0.5 m (x, y in −2.5 .. 2.5 m). The new map puts an obstacle at
    // row 4, column 7 (x 1.0 .. 1.5 m, y 0 .. 0.5 m); the robot at (0.25, 0.25) facing +x.
    let mut w = world_in_empty_arena(quiet(), 10);
    let mut rows = vec![".........."; 10];
    rows[4] = ".......#..";
    let map = GridMap::from_ascii(&rows, 0.5).unwrap();
    let pose = Pose2 {
        x_m: 0.25,
        y_m: 0.25,
        yaw_rad: 0.0,
    };
    assert!(!w.collides_at(1.25, 0.25));
    w.set_map_and_pose(map.clone(), pose).unwrap();
    assert_eq!(w.map(), &map);
    assert!(w.collides_at(1.25, 0.25));
    // Ahead the obstacle's face at x = 1.0: 0.75 m from the centre, the wall was 2.25 m.
    assert!((w.ray_distance_m(0.25, 0.25, 0.0, 5.0) - 0.75).abs() < 1e-9);
    // /sim/reset comes back to the pose of the map, not the old start (0, 0).
    run(&mut w, 0.1);
    w.reset();
    assert_eq!((w.pose().x_m, w.pose().y_m), (0.25, 0.25));
}

#[test]
fn a_new_map_is_refused_whole_for_another_cell_size_or_a_pose_in_its_obstacles() {
    let mut w = world_in_empty_arena(quiet(), 10);
    let before = w.map().clone();
    let coarse = GridMap::empty(5, 5, 1.0);
    let e = w
        .set_map_and_pose(coarse, Pose2::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("resolution is 1 m") && e.contains("cell_size_m is 0.5 m"),
        "{e}"
    );
    let mut rows = vec![".........."; 10];
    rows[4] = ".....#....";
    let blocked = GridMap::from_ascii(&rows, 0.5).unwrap();
    // (0.25, 0.25) is the centre of row 4, column 5: in the obstacle.
    let at = Pose2 {
        x_m: 0.25,
        y_m: 0.25,
        yaw_rad: 0.0,
    };
    let e = w.set_map_and_pose(blocked, at).unwrap_err().to_string();
    assert!(e.contains("into an obstacle or wall"), "{e}");
    assert_eq!(w.map(), &before);
    assert_eq!((w.pose().x_m, w.pose().y_m), (0.0, 0.0));
}

#[test]
fn a_set_pose_map_is_read_as_the_sim_publishes_its_map_and_bad_ones_are_refused() {
    let mut rows = vec!["......"; 4];
    rows[1] = "..#...";
    let map = GridMap::from_ascii(&rows, 0.5).unwrap();
    let msg = gridmap::ros::arena_grid(&map, msgs::Time::default(), "map");
    assert_eq!(map_of_set_pose(&msg, "map").unwrap(), Some(map));
    assert_eq!(
        map_of_set_pose(&msgs::OccupancyGrid::default(), "map").unwrap(),
        None
    );
    let refused = |m: &msgs::OccupancyGrid| map_of_set_pose(m, "map").unwrap_err().to_string();
    let mut other = msg.clone();
    other.header.frame_id = "odom".into();
    assert_eq!(
        refused(&other),
        "the map is in frame 'odom': give it in 'map'"
    );
    let mut short = msg.clone();
    short.data.pop();
    assert_eq!(
        map_of_set_pose(&short, "map"),
        Err(SetPoseMapError::DataLength {
            values: 23,
            width: 6,
            height: 4
        })
    );
    assert_eq!(
        refused(&short),
        "the map's data has 23 values for 6 x 4 cells"
    );
    let mut flat = msg.clone();
    flat.info.resolution = 0.0;
    assert_eq!(
        refused(&flat),
        "the map's resolution 0 m is not a positive cell size"
    );
    let mut nan = msg.clone();
    nan.info.origin.position.x = f64::NAN;
    // arena_grid puts the 6 x 4 map's lower-left corner at (−1.5, −1.0) m
    assert_eq!(refused(&nan), "the map's origin (NaN, -1) is not finite");
    let mut turned = msg.clone();
    turned.info.origin.orientation = msgs::Quaternion::from_yaw(0.5);
    assert!(
        refused(&turned).contains("rotated by 0.5")
            && refused(&turned).ends_with(" rad: the sim's arena is axis-aligned"),
        "{}",
        refused(&turned)
    );
    let mut huge = msg;
    huge.info.width = 100_000;
    assert_eq!(
        refused(&huge),
        "the map is 100000 x 4 cells, a side longer than the sim's 1000"
    );
}
