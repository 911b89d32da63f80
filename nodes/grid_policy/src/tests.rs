use super::*;
use crate::encoding::{relative_index, task1_actions, task2_actions, task3_actions};
use crate::navigator::{self, NavOutcome, Navigator};
use gridmap::GridMap;

fn sample() -> Policy {
    // Task 2 on a 2×2 grid, 8 actions: 4 states × 8 = 32 values.
    let mut q: Vec<f64> = (0..32).map(f64::from).collect();
    q[3] = f64::NEG_INFINITY;
    Policy::new(
        Task::Task2,
        StateEncoding::AbsoluteCell { rows: 2, cols: 2 },
        GridInfo {
            rows: 2,
            cols: 2,
            cell_size_m: 0.5,
        },
        task2_actions(),
        Some(Cell::new(1, 1)),
        Some("2x2@0.5:abc".into()),
        0.95,
        TrainingStats {
            method: "q-learning".into(),
            episodes: 3,
            ..Default::default()
        },
        q,
    )
    .unwrap()
}

#[test]
fn round_trip_keeps_everything_including_minus_infinity() {
    let p = sample();
    let back = Policy::from_bytes("mem", &p.to_bytes()).unwrap();
    assert_eq!(back.q(), p.q());
    assert_eq!(back.header.task, Task::Task2);
    assert_eq!(back.header.goal, Some(Cell::new(1, 1)));
    assert_eq!(back.q()[3], f64::NEG_INFINITY);
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("p.policy");
    p.save(&f).unwrap();
    assert_eq!(Policy::load(&f).unwrap().q(), p.q());
}

#[test]
fn truncated_file_is_refused_with_byte_counts() {
    // 32 values × 8 bytes = 256; cutting 10 bytes leaves 246.
    let bytes = sample().to_bytes();
    let e = Policy::from_bytes("p", &bytes[..bytes.len() - 10]).unwrap_err();
    assert!(
        matches!(
            e,
            PolicyError::Truncated {
                expected: 256,
                found: 246,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("truncated"));
    let e = Policy::from_bytes("p", &bytes[..20]).unwrap_err();
    assert!(matches!(e, PolicyError::NotAPolicy { .. }), "{e}");
}

#[test]
fn corrupt_and_trailing_bytes_are_refused() {
    let mut bytes = sample().to_bytes();
    let last = bytes.len() - 1;
    bytes[last] ^= 0xff;
    assert!(matches!(
        Policy::from_bytes("p", &bytes).unwrap_err(),
        PolicyError::Checksum { .. }
    ));
    let mut bytes = sample().to_bytes();
    bytes.push(0);
    assert!(matches!(
        Policy::from_bytes("p", &bytes).unwrap_err(),
        PolicyError::TrailingBytes { found: 1, .. }
    ));
}

#[test]
fn wrong_version_and_foreign_files_are_refused() {
    let bytes = sample().to_bytes();
    let text = String::from_utf8_lossy(&bytes).replacen("\"version\":2", "\"version\":7", 1);
    let e = Policy::from_bytes("p", text.as_bytes()).unwrap_err();
    assert!(
        matches!(
            e,
            PolicyError::WrongVersion {
                found: 7,
                expected: FORMAT_VERSION,
                ..
            }
        ),
        "{e}"
    );
    let e = Policy::from_bytes("p", b"{\"format\":\"other\"}\n").unwrap_err();
    assert!(e.to_string().contains("not a policy"), "{e}");
    let e = Policy::from_bytes("p", b"hello\n").unwrap_err();
    assert!(matches!(e, PolicyError::NotAPolicy { .. }));
}

#[test]
fn mismatched_task_grid_cell_size_and_map_are_named() {
    let p = sample();
    let e = p
        .check(
            "p",
            &Expectation {
                task: Some(Task::Task1),
                ..Default::default()
            },
        )
        .unwrap_err();
    assert!(e.to_string().contains("task task2, expected task1"), "{e}");
    let e = p
        .check(
            "p",
            &Expectation {
                rows: Some(10),
                cols: Some(10),
                ..Default::default()
            },
        )
        .unwrap_err();
    assert!(e.to_string().contains("grid 2×2, expected 10×10"), "{e}");
    let e = p
        .check(
            "p",
            &Expectation {
                cell_size_m: Some(1.0),
                ..Default::default()
            },
        )
        .unwrap_err();
    assert!(e.to_string().contains("cell size"), "{e}");
    let e = p
        .check(
            "p",
            &Expectation {
                map_identity: Some("x".into()),
                ..Default::default()
            },
        )
        .unwrap_err();
    assert!(e.to_string().contains("map"), "{e}");
    p.check(
        "p",
        &Expectation {
            task: Some(Task::Task2),
            rows: Some(2),
            cols: Some(2),
            ..Default::default()
        },
    )
    .unwrap();
}

#[test]
fn greedy_breaks_ties_low_and_survives_nan() {
    assert_eq!(greedy(&[1.0, 3.0, 3.0]), Some(1));
    assert_eq!(greedy(&[f64::NAN, 2.0, f64::NAN]), Some(1));
    assert_eq!(greedy(&[f64::NEG_INFINITY, f64::NAN]), None);
    assert_eq!(greedy(&[]), None);
    assert_eq!(greedy(&[f64::NEG_INFINITY, -5.0]), Some(1));
    // The learner's rule, the same but for −∞: returned when nothing better is available.
    assert_eq!(
        greedy_among(&[f64::NEG_INFINITY, f64::NAN], |_| true),
        Some(0)
    );
    assert_eq!(
        greedy_among(&[f64::NEG_INFINITY, -5.0], |a| a == 0),
        Some(0)
    );
    assert_eq!(greedy_among(&[f64::NEG_INFINITY, -5.0], |_| true), Some(1));
    let p = sample();
    // State 0 row = 0..8 with index 3 = −∞: the max is 7 at index 7.
    assert_eq!(p.greedy_action(0), Some(7));
    assert_eq!(p.greedy_action(4), None);
    // Action 7 of task 2's report order is (−1, −1) = NW.
    assert_eq!(p.greedy_move(0), Some((-1, -1)));
}

#[test]
fn wrong_table_size_is_refused_on_build() {
    let e = Policy::new(
        Task::Task1,
        StateEncoding::RelativeCell { rows: 2, cols: 2 },
        GridInfo {
            rows: 2,
            cols: 2,
            cell_size_m: 0.5,
        },
        task1_actions(),
        None,
        None,
        0.95,
        TrainingStats::default(),
        vec![0.0; 5],
    )
    .unwrap_err();
    assert!(matches!(e, PolicyError::BadTable { .. }));
}

#[test]
fn encoders_follow_the_report() {
    // Task 1 on 10×10: m_rel, n_rel ∈ [−9, 9], 19 × 19 = 361 rows;
    // goal (2,7) from (4,5): m_rel = −2, n_rel = 2 → (−2 + 9)·19 + (2 + 9) = 144.
    let e1 = StateEncoding::RelativeCell { rows: 10, cols: 10 };
    assert_eq!(e1.n_states(), 361);
    assert_eq!(e1.relative(Cell::new(4, 5), Cell::new(2, 7)), Some(144));
    assert_eq!(relative_index(10, 10, 10, 0), None);
    // Task 2: (m, n) → m·cols + n.
    let e2 = StateEncoding::AbsoluteCell { rows: 10, cols: 10 };
    assert_eq!(e2.absolute(Cell::new(3, 4)), Some(34));
    assert_eq!(e2.absolute(Cell::new(10, 0)), None);
    // Task 3: row · 16 + O_N·8 + O_W·4 + O_E·2 + O_S; north + south = 9.
    let e3 = StateEncoding::RelativeCellSonar4 { rows: 10, cols: 10 };
    assert_eq!(e3.n_states(), 361 * 16);
    let z = SonarZones {
        north: true,
        south: true,
        ..Default::default()
    };
    assert_eq!(z.bits(), 9);
    assert_eq!(SonarZones::from_bits(9), z);
    assert_eq!(
        e3.relative_sonar(Cell::new(4, 5), Cell::new(2, 7), z),
        Some(144 * 16 + 9)
    );
}

#[test]
fn one_dispatch_gives_every_tasks_row_and_asks_for_zones_only_in_task_3() {
    let (c, g) = (Cell::new(4, 5), Cell::new(2, 7));
    let e1 = StateEncoding::RelativeCell { rows: 10, cols: 10 };
    let e2 = StateEncoding::AbsoluteCell { rows: 10, cols: 10 };
    let e3 = StateEncoding::RelativeCellSonar4 { rows: 10, cols: 10 };
    let never = || -> SonarZones { panic!("zones asked for outside task 3") };
    assert_eq!(e1.state(Task::Task1, c, Some(g), never), Some(144));
    // Task 2's goal is the policy's own: none needed.
    assert_eq!(e2.state(Task::Task2, c, None, never), Some(45));
    // Task 3 zones off a map: (3, 5) north of (4, 5) is occupied, and (4, 5) at the east
    // edge of a 10 × 6 map has no neighbour east of it (off the map counts as occupied).
    let mut map = GridMap::empty(10, 6, 0.5);
    map.set_occupied(Cell::new(3, 5), true);
    let z = SonarZones::of_map(&map, c);
    assert_eq!(
        z,
        SonarZones {
            north: true,
            east: true,
            ..Default::default()
        }
    );
    assert_eq!(
        e3.state(Task::Task3, c, Some(g), || z),
        Some(144 * 16 + 8 + 2)
    );
    // No goal for task 1 or 3, an encoding of another task, a task without cell states.
    assert_eq!(e1.state(Task::Task1, c, None, never), None);
    assert_eq!(e3.state(Task::Task3, c, None, never), None);
    assert_eq!(e1.state(Task::Task2, c, Some(g), never), None);
    assert_eq!(e1.state(Task::Task3Options, c, Some(g), never), None);
    assert_eq!(e1.state(Task::Mdp, c, Some(g), never), None);
}

#[test]
fn action_sets_are_the_reports_in_robot_displacements() {
    // Task 2 (Figure 4.14) adds the change to the cell: first action (1, 1) = SE.
    assert_eq!(task2_actions()[0], Action::primitive("SE", 1, 1));
    // Task 1/3 change the relative coordinates: the robot moves the opposite way,
    // so task 3's (1, 0) = north of the robot, matching bit O_N.
    assert_eq!(task1_actions()[0], Action::primitive("NW", -1, -1));
    let t3: Vec<_> = task3_actions().iter().map(|a| a.name.clone()).collect();
    assert_eq!(t3, ["N", "W", "E", "S"]);
    let z = SonarZones {
        west: true,
        ..Default::default()
    };
    assert!(z.blocked(1) && !z.blocked(0));
}

#[test]
fn goal_octant_is_clockwise_from_north() {
    let c = Cell::new(5, 5);
    assert_eq!(navigator::goal_octant(c, Cell::new(0, 5)), 0); // straight up = N
    assert_eq!(navigator::goal_octant(c, Cell::new(0, 10)), 1); // NE
    assert_eq!(navigator::goal_octant(c, Cell::new(5, 9)), 2); // E
    assert_eq!(navigator::goal_octant(c, Cell::new(9, 5)), 4); // S
    assert_eq!(navigator::goal_octant(c, Cell::new(5, 0)), 6); // W
}

fn drive(map: &GridMap, start: Cell, goal: Cell, side: usize) -> Option<(usize, f64)> {
    let mut nav = Navigator::new();
    let mut c = start;
    let mut len = 0.0;
    for step in 0..1000 {
        match nav.step(
            c,
            goal,
            &|dm, dn| map.is_occupied(c.offset(dm, dn)),
            &mut |_| side,
        ) {
            NavOutcome::Reached => return Some((step, len)),
            NavOutcome::Stuck(_) => return None,
            NavOutcome::Move { dm, dn, .. } => {
                assert!(map.move_allowed(c, dm, dn), "illegal move from {c:?}");
                len += if dm != 0 && dn != 0 {
                    std::f64::consts::SQRT_2
                } else {
                    1.0
                };
                c = c.offset(dm, dn);
            }
        }
    }
    None
}

#[test]
fn navigator_goes_straight_in_open_space() {
    // (0,0) → (3,5) on a free map: octile = 5 + 3(√2 − 1) cells, reached in 5 moves.
    let map = GridMap::empty(10, 10, 1.0);
    let (steps, len) = drive(
        &map,
        Cell::new(0, 0),
        Cell::new(3, 5),
        navigator::FOLLOW_LEFT,
    )
    .unwrap();
    assert_eq!(steps, 5);
    assert!((len - (2.0 + 3.0 * std::f64::consts::SQRT_2)).abs() < 1e-9);
}

#[test]
fn navigator_escapes_a_u_trap_on_either_side() {
    // The robot at (1,2) heads south to (6,2) into a cup open to the north.
    let map = GridMap::from_ascii(
        &[
            ".....", ".....", "#...#", "#####", ".....", ".....", ".....",
        ],
        1.0,
    )
    .unwrap();
    for side in [navigator::FOLLOW_LEFT, navigator::FOLLOW_RIGHT] {
        assert!(
            drive(&map, Cell::new(2, 2), Cell::new(6, 2), side).is_none(),
            "wall spans the map"
        );
    }
    let map = GridMap::from_ascii(
        &[
            ".......", ".......", ".#...#.", ".#####.", ".......", ".......", ".......",
        ],
        1.0,
    )
    .unwrap();
    for side in [navigator::FOLLOW_LEFT, navigator::FOLLOW_RIGHT] {
        let r = drive(&map, Cell::new(2, 3), Cell::new(6, 3), side);
        assert!(r.is_some(), "side {side}");
    }
}

#[test]
fn lookahead_prefers_the_short_way_round() {
    // Goal 6 rows straight up from (6,5); a wall on row 5 from column 1 to 6 is 4 cells
    // long to the west of the robot and 1 to the east. FOLLOW_LEFT (wall on the left hand)
    // heads east, round the short end; FOLLOW_RIGHT heads west, round the long end.
    let map = GridMap::from_ascii(
        &[
            "..........",
            "..........",
            "..........",
            "..........",
            "..........",
            ".######...",
            "..........",
            "..........",
        ],
        1.0,
    )
    .unwrap();
    let (c, g) = (Cell::new(6, 5), Cell::new(0, 5));
    let sensor = |dm: i32, dn: i32| map.is_occupied(c.offset(dm, dn));
    let left = navigator::imagined_cost(c, g, &sensor, navigator::FOLLOW_LEFT);
    let right = navigator::imagined_cost(c, g, &sensor, navigator::FOLLOW_RIGHT);
    assert!(left + 1.0 < right, "left {left} right {right}");
    assert_eq!(navigator::lookahead_class(c, g, &sensor), 0);
    // Open space: the imagined drive is the straight line, 6 cells, nothing left over.
    let free = GridMap::empty(10, 10, 1.0);
    let open = |dm: i32, dn: i32| free.is_occupied(c.offset(dm, dn));
    assert_eq!(
        navigator::imagined_cost(c, g, &open, navigator::FOLLOW_LEFT),
        6.0
    );
    // 3 look-ahead classes × 5 goal classes × 7 × 7 extents.
    assert_eq!(navigator::N_DECISION_STATES, 735);
    assert_eq!(StateEncoding::HitPointExtents.n_states(), 735);
}

#[test]
fn an_edited_header_is_refused_by_the_checksum() {
    // Issue 15, finding 8: `grid.rows` 2 → 3 passed a checksum of the table alone.
    let bytes = sample().to_bytes();
    // Edit the JSON header only (the table is binary, not text).
    let nl = bytes.iter().position(|&b| b == b'\n').unwrap();
    let header = String::from_utf8(bytes[..nl].to_vec()).unwrap();
    let edited = header.replacen("\"grid\":{\"rows\":2", "\"grid\":{\"rows\":3", 1);
    assert_ne!(edited, header, "the edit applies");
    let mut edited = edited.into_bytes();
    edited.extend_from_slice(&bytes[nl..]);
    let e = Policy::from_bytes("p", &edited).unwrap_err();
    assert!(matches!(e, PolicyError::Checksum { .. }), "{e}");
    // The file as written still loads.
    assert_eq!(Policy::from_bytes("p", &bytes).unwrap().to_bytes(), bytes);
}

#[test]
fn a_header_claiming_a_huge_grid_or_table_is_refused_before_allocating() {
    // Issue 15, finding 5: a task-3 policy of `--grid 100000` made `evaluate` abort
    // allocating 1.28 TB.
    let bytes = sample().to_bytes();
    let text = String::from_utf8_lossy(&bytes);
    // The sample is a 2×2 grid, 8 actions; the size limits are 1000 cells a side, 1 GiB.
    for (from, to, says) in [
        (
            "\"grid\":{\"rows\":2",
            "\"grid\":{\"rows\":100000",
            Some("grid 100000×2 (each side must be 1 to 1000 cells)"),
        ),
        (
            "\"grid\":{\"rows\":2",
            "\"grid\":{\"rows\":0",
            Some("grid 0×2 (each side must be 1 to 1000 cells)"),
        ),
        (
            "\"rows\":2,\"cols\":2}",
            "\"rows\":100000,\"cols\":100000}",
            Some("state encoding for 100000×100000 cells (each side must be 1 to 1000)"),
        ),
        ("\"n_states\":4", "\"n_states\":18446744073709551615", None),
    ] {
        let edited = text.replacen(from, to, 1);
        assert_ne!(edited, text, "{from} is in the header");
        let e = Policy::from_bytes("p", edited.as_bytes()).unwrap_err();
        assert!(
            matches!(e, PolicyError::Inconsistent { .. }),
            "{from} -> {to}: {e}"
        );
        assert_eq!(e.to_string().lines().count(), 1);
        if let Some(says) = says {
            assert_eq!(e.to_string(), format!("p: inconsistent header: {says}"));
        }
    }
}

#[test]
fn a_directory_or_an_endless_device_is_not_read_as_a_policy() {
    let dir = tempfile::tempdir().unwrap();
    let e = Policy::load(dir.path()).unwrap_err();
    assert!(
        e.to_string().ends_with("not a policy file: a directory"),
        "{e}"
    );
    let e = Policy::load(std::path::Path::new("/dev/zero")).unwrap_err();
    assert!(matches!(e, PolicyError::NotAPolicy { .. }), "{e}");
}

proptest::proptest! {
    // Any bytes, and any bit flip of a good file: a one-line error or a policy, no panic.
    #[test]
    fn arbitrary_bytes_give_a_policy_or_one_line(bytes in proptest::collection::vec(0u8.., 0..512)) {
        if let Err(e) = Policy::from_bytes("p", &bytes) {
            proptest::prop_assert_eq!(e.to_string().lines().count(), 1);
        }
    }

    #[test]
    fn a_flipped_bit_is_refused(bit in 0usize..8 * 700) {
        let mut bytes = sample().to_bytes();
        let i = bit / 8 % bytes.len();
        bytes[i] ^= 1 << (bit % 8);
        match Policy::from_bytes("p", &bytes) {
            // A flip inside the JSON that leaves the same header (e.g. in white space
            // serde ignores) or a non-semantic spelling is not a change of the policy.
            Ok(p) => proptest::prop_assert_eq!(p.to_bytes(), sample().to_bytes()),
            Err(e) => proptest::prop_assert_eq!(e.to_string().lines().count(), 1),
        }
    }
}
