use super::*;
use std::io::Write;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

#[test]
fn default_arena_bounds_are_plus_minus_2_5_m() {
    // 10 cells × 0.5 m = 5 m, centred: −2.5 … 2.5 on both axes.
    let map = GridMap::empty(10, 10, 0.5);
    assert_eq!(map.bounds_m(), (-2.5, 2.5, -2.5, 2.5));
}

#[test]
fn report_goal_1250_1250_mm_is_a_cell_centre() {
    // x = 1.25: (1.25 + 2.5) / 0.5 = 7.5 → column 7; y = 1.25: row from bottom 7,
    // m = 10 − 1 − 7 = 2. Centre of (2, 7): x = −2.5 + 7.5·0.5 = 1.25, y = −2.5 + (10 − 2 − 0.5)·0.5 = 1.25.
    let map = GridMap::empty(10, 10, 0.5);
    let c = map.cell_at(1.25, 1.25).unwrap();
    assert_eq!(c, Cell::new(2, 7));
    let (x, y) = map.centre_of(c);
    assert!(close(x, 1.25) && close(y, 1.25));
    // (−750, 1250) mm: column (−0.75 + 2.5)/0.5 = 3.5 → 3, m = 2.
    assert_eq!(map.cell_at(-0.75, 1.25), Some(Cell::new(2, 3)));
}

#[test]
fn top_left_cell_is_m0_n0_and_bottom_right_is_last() {
    // Top-left cell spans x −2.5…−2.0, y 2.0…2.5: centre (−2.25, 2.25).
    let map = GridMap::empty(10, 10, 0.5);
    assert_eq!(map.cell_at(-2.4, 2.4), Some(Cell::new(0, 0)));
    assert_eq!(map.centre_of(Cell::new(0, 0)), (-2.25, 2.25));
    assert_eq!(map.cell_at(2.4, -2.4), Some(Cell::new(9, 9)));
    assert_eq!(map.centre_of(Cell::new(9, 9)), (2.25, -2.25));
}

#[test]
fn edges_round_down_and_the_far_edges_are_off_map() {
    // x = 0 is the edge between columns 4 and 5: floor(2.5/0.5) = 5. y = 0: row from bottom 5 → m = 4.
    let map = GridMap::empty(10, 10, 0.5);
    assert_eq!(map.cell_at(0.0, 0.0), Some(Cell::new(4, 5)));
    assert_eq!(map.cell_at(-2.5, -2.5), Some(Cell::new(9, 0)));
    assert_eq!(map.cell_at(2.5, 0.0), None);
    assert_eq!(map.cell_at(0.0, 2.5), None);
    assert_eq!(map.cell_at(-2.6, 0.0), None);
}

#[test]
fn nan_and_infinite_positions_are_off_map() {
    let map = GridMap::empty(10, 10, 0.5);
    assert_eq!(map.cell_at(f64::NAN, 0.0), None);
    assert_eq!(map.cell_at(0.0, f64::NAN), None);
    assert_eq!(map.cell_at(f64::INFINITY, 0.0), None);
    assert_eq!(map.cell_at(f64::NEG_INFINITY, 0.0), None);
}

#[test]
fn odd_sized_map_is_centred_too() {
    // 3 × 3 of 1 m: −1.5 … 1.5; the centre cell (1, 1) has its centre at the origin.
    let map = GridMap::empty(3, 3, 1.0);
    assert_eq!(map.centre_of(Cell::new(1, 1)), (0.0, 0.0));
    assert_eq!(map.cell_at(0.0, 0.0), Some(Cell::new(1, 1)));
}

#[test]
fn ascii_map_occupancy_and_off_map_is_occupied() {
    let map = GridMap::from_ascii(&["#..", "..#"], 0.5).unwrap();
    assert_eq!((map.rows(), map.cols()), (2, 3));
    assert!(map.is_occupied(Cell::new(0, 0)));
    assert!(map.is_free(Cell::new(0, 1)));
    assert!(map.is_occupied(Cell::new(1, 2)));
    assert!(map.is_occupied(Cell::new(-1, 0)));
    assert!(map.is_occupied(Cell::new(0, 3)));
    assert!(!map.contains(Cell::new(2, 0)));
    assert_eq!(
        map.free_cells(),
        vec![
            Cell::new(0, 1),
            Cell::new(0, 2),
            Cell::new(1, 0),
            Cell::new(1, 1)
        ]
    );
    assert_eq!(map.to_ascii(), vec!["#..".to_string(), "..#".to_string()]);
}

#[test]
fn ascii_errors_name_row_and_character() {
    let e = GridMap::from_ascii(&["...", ".."], 0.5).unwrap_err();
    assert!(
        matches!(
            e,
            MapError::RaggedRows {
                row: 1,
                expected: 3,
                found: 2,
                ..
            }
        ),
        "{e}"
    );
    let e = GridMap::from_ascii(&["..x"], 0.5).unwrap_err();
    assert!(
        matches!(
            e,
            MapError::UnknownChar {
                ch: 'x',
                row: 0,
                col: 2,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("'x'"));
    assert!(GridMap::from_ascii(&[], 0.5).is_err());
    assert!(GridMap::from_ascii(&["."], 0.0).is_err());
}

#[test]
fn shortest_path_straight_and_diagonal() {
    // Free 10×10, 0.5 m: (0,0) → (3,3) is 3 diagonals = 3·√2·0.5 m.
    let map = GridMap::empty(10, 10, 0.5);
    let (cells, len) = map
        .shortest_path_8(Cell::new(0, 0), Cell::new(3, 3))
        .unwrap();
    assert_eq!(cells.len(), 4);
    assert!(close(len, 1.5 * std::f64::consts::SQRT_2));
    // (0,0) → (0,4): 4 orthogonal steps = 2 m.
    let (_, len) = map
        .shortest_path_8(Cell::new(0, 0), Cell::new(0, 4))
        .unwrap();
    assert!(close(len, 2.0));
    // octile (0,0) → (1,3): one diagonal + two straight = (√2 + 2)·0.5.
    let (_, len) = map
        .shortest_path_8(Cell::new(0, 0), Cell::new(1, 3))
        .unwrap();
    assert!(close(len, (std::f64::consts::SQRT_2 + 2.0) * 0.5));
}

#[test]
fn no_corner_cutting() {
    // ".#"      (0,0) → (1,1): the diagonal passes between (0,1)# and (1,0)., cut → forbidden;
    // ".."      path goes (0,0) → (1,0) → (1,1): 2 cells = 2 m with 1 m cells.
    let map = GridMap::from_ascii(&[".#", ".."], 1.0).unwrap();
    assert!(!map.move_allowed(Cell::new(0, 0), 1, 1));
    let (cells, len) = map
        .shortest_path_8(Cell::new(0, 0), Cell::new(1, 1))
        .unwrap();
    assert_eq!(
        cells,
        vec![Cell::new(0, 0), Cell::new(1, 0), Cell::new(1, 1)]
    );
    assert!(close(len, 2.0));
}

#[test]
fn unreachable_and_occupied_ends_have_no_path() {
    let map = GridMap::from_ascii(&[".#.", "##.", "..."], 1.0).unwrap();
    assert!(
        map.shortest_path_8(Cell::new(0, 0), Cell::new(2, 2))
            .is_none()
    );
    assert!(
        map.shortest_path_8(Cell::new(0, 1), Cell::new(2, 2))
            .is_none()
    );
    let d = map.distances_to(Cell::new(2, 2));
    assert!(d[0].is_infinite());
    assert_eq!(d[map.index(Cell::new(2, 0)).unwrap()], 2.0);
}

#[test]
fn random_map_is_seeded_and_has_the_fraction() {
    // 20 % of 100 cells = 20 occupied.
    let a = GridMap::random(10, 10, 0.5, 0.2, 7);
    let b = GridMap::random(10, 10, 0.5, 0.2, 7);
    let c = GridMap::random(10, 10, 0.5, 0.2, 8);
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert_eq!(a.occupancy().iter().filter(|&&o| o).count(), 20);
    assert_eq!(a.identity(), b.identity());
    assert_ne!(a.identity(), c.identity());
}

#[test]
fn identity_depends_on_size_and_occupancy() {
    let a = GridMap::empty(10, 10, 0.5);
    let mut b = a.clone();
    b.set_occupied(Cell::new(3, 3), true);
    assert_ne!(a.identity(), b.identity());
    assert_ne!(a.identity(), GridMap::empty(10, 11, 0.5).identity());
    assert!(a.identity().starts_with("10x10@0.5:"));
}

fn write(dir: &std::path::Path, name: &str, bytes: &[u8]) -> std::path::PathBuf {
    let p = dir.join(name);
    let mut f = std::fs::File::create(&p).unwrap();
    f.write_all(bytes).unwrap();
    p
}

const YAML: &str = "image: m.pgm\nresolution: 0.5\norigin: [-1.0, -0.5, 0.0]\noccupied_thresh: 0.65\nfree_thresh: 0.196\nnegate: 0\n";

#[test]
fn map_server_p5_with_origin() {
    // 3 wide, 2 high; pixel 0 = black = occupied (p = 1), 254 = free (p ≈ 0.004),
    // 205 = unknown (p ≈ 0.196 ≥ free_thresh) → treated as occupied.
    let dir = tempfile::tempdir().unwrap();
    let mut pgm = b"P5\n# comment\n3 2\n255\n".to_vec();
    pgm.extend_from_slice(&[0, 254, 254, 254, 205, 254]);
    write(dir.path(), "m.pgm", &pgm);
    let map = GridMap::load(&write(dir.path(), "m.yaml", YAML.as_bytes())).unwrap();
    assert_eq!((map.rows(), map.cols()), (2, 3));
    assert!(map.is_occupied(Cell::new(0, 0)));
    assert!(map.is_free(Cell::new(0, 1)));
    assert!(map.is_occupied(Cell::new(1, 1)));
    // origin (−1, −0.5) is the lower-left corner: bounds x −1 … 0.5, y −0.5 … 0.5.
    assert_eq!(map.bounds_m(), (-1.0, 0.5, -0.5, 0.5));
    // Cell (1, 0) (bottom-left) has its centre at (−0.75, −0.25).
    assert_eq!(map.centre_of(Cell::new(1, 0)), (-0.75, -0.25));
    assert_eq!(map.cell_at(-0.75, -0.25), Some(Cell::new(1, 0)));
}

#[test]
fn map_server_p2_and_negate() {
    // negate: p = v / max, so 255 is occupied and 0 free.
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "m.pgm", b"P2\n2 1\n255\n255 0\n");
    let yaml = YAML.replace("negate: 0", "negate: 1");
    let map = GridMap::load(&write(dir.path(), "m.yaml", yaml.as_bytes())).unwrap();
    assert!(map.is_occupied(Cell::new(0, 0)));
    assert!(map.is_free(Cell::new(0, 1)));
}

#[test]
fn map_server_errors_say_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let y = write(dir.path(), "m.yaml", YAML.as_bytes());
    let e = GridMap::load(&y).unwrap_err();
    assert!(
        matches!(e, MapError::MissingImage { .. }) && e.to_string().contains("m.pgm"),
        "{e}"
    );

    write(dir.path(), "m.pgm", b"P6\n1 1\n255\n\0");
    let e = GridMap::load(&y).unwrap_err();
    assert!(
        matches!(e, MapError::BadPgmHeader { .. }) && e.to_string().contains("P6"),
        "{e}"
    );

    write(dir.path(), "m.pgm", b"P5\n3 2\n255\n\0\0\0");
    let e = GridMap::load(&y).unwrap_err();
    assert!(
        matches!(
            e,
            MapError::TruncatedPixels {
                expected: 6,
                found: 3,
                ..
            }
        ),
        "{e}"
    );

    write(dir.path(), "m.pgm", b"P2\n2 2\n255\n0 0 0");
    let e = GridMap::load(&y).unwrap_err();
    assert!(
        matches!(
            e,
            MapError::TruncatedPixels {
                expected: 4,
                found: 3,
                ..
            }
        ),
        "{e}"
    );

    write(dir.path(), "m.pgm", b"P5\nx 2\n255\n");
    let e = GridMap::load(&y).unwrap_err();
    assert!(e.to_string().contains("width"), "{e}");

    write(dir.path(), "m.pgm", b"P5\n1 1\n255\n\0");
    let bad = write(dir.path(), "b.yaml", YAML.replace("0.65", "1.5").as_bytes());
    let e = GridMap::load(&bad).unwrap_err();
    assert!(
        matches!(e, MapError::BadThreshold { .. }) && e.to_string().contains("occupied_thresh"),
        "{e}"
    );
    let bad = write(
        dir.path(),
        "c.yaml",
        YAML.replace("0.196", "0.9").as_bytes(),
    );
    assert!(matches!(
        GridMap::load(&bad).unwrap_err(),
        MapError::BadThreshold { .. }
    ));
    let bad = write(
        dir.path(),
        "d.yaml",
        b"resolution: 0.5\norigin: [0, 0, 0]\n",
    );
    assert!(matches!(
        GridMap::load(&bad).unwrap_err(),
        MapError::MissingKey { key: "image", .. }
    ));
    let bad = write(
        dir.path(),
        "e.yaml",
        YAML.replace("[-1.0, -0.5, 0.0]", "[0, 0, 0.3]").as_bytes(),
    );
    assert!(matches!(
        GridMap::load(&bad).unwrap_err(),
        MapError::Unsupported { .. }
    ));
    let bad = write(dir.path(), "f.yaml", b"{{{");
    assert!(matches!(
        GridMap::load(&bad).unwrap_err(),
        MapError::Yaml { .. }
    ));
    let e = GridMap::load(&dir.path().join("nope.yaml")).unwrap_err();
    assert!(matches!(e, MapError::Io { .. }) && e.to_string().contains("nope.yaml"));
}

#[test]
fn ascii_map_file_with_cell_size() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(
        dir.path(),
        "m.txt",
        b"; a comment\ncell_size_m: 1.0\n.#\n..\n",
    );
    let map = GridMap::load(&p).unwrap();
    assert_eq!(map.cell_size_m(), 1.0);
    assert!(map.is_occupied(Cell::new(0, 1)));
    let p = write(dir.path(), "r.txt", b"..\n.\n");
    let e = GridMap::load(&p).unwrap_err();
    assert!(
        e.to_string().contains("r.txt") && e.to_string().contains("row 1"),
        "{e}"
    );
}

#[test]
fn a_missing_map_or_a_directory_says_so_whatever_its_extension() {
    // Issue 15, finding 9: both said `unknown map file extension .`.
    let dir = tempfile::tempdir().unwrap();
    let e = GridMap::load(dir.path()).unwrap_err().to_string();
    assert!(
        e.ends_with("cannot read: is a directory, not a map file"),
        "{e}"
    );
    let e = GridMap::load(&dir.path().join("nope"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("cannot read: No such file"), "{e}");
}

#[test]
fn a_pgm_claiming_more_pixels_than_it_has_bytes_is_refused_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let pgm = dir.path().join("m.pgm");
    std::fs::write(&pgm, b"P5\n4000000000 4000000000\n255\n\x00\x00").unwrap();
    let yaml = dir.path().join("m.yaml");
    std::fs::write(
        &yaml,
        "image: m.pgm\nresolution: 0.5\norigin: [0, 0, 0]\noccupied_thresh: 0.65\nfree_thresh: 0.196\nnegate: 0\n",
    )
    .unwrap();
    let e = GridMap::load(&yaml).unwrap_err().to_string();
    assert!(e.contains("more pixels than the file has bytes"), "{e}");
}

proptest::proptest! {
    // Any bytes as an ASCII map file or a PGM image: a map or one line of error.
    #[test]
    fn arbitrary_map_files_give_a_map_or_one_line(bytes in proptest::collection::vec(0u8.., 0..400), pgm in proptest::bool::ANY) {
        let dir = tempfile::tempdir().unwrap();
        let path = if pgm {
            std::fs::write(dir.path().join("m.pgm"), &bytes).unwrap();
            let y = dir.path().join("m.yaml");
            std::fs::write(&y, "image: m.pgm\nresolution: 0.5\norigin: [0, 0, 0]\n").unwrap();
            y
        } else {
            let t = dir.path().join("m.txt");
            std::fs::write(&t, &bytes).unwrap();
            t
        };
        if let Err(e) = GridMap::load(&path) {
            proptest::prop_assert_eq!(e.to_string().lines().count(), 1, "{}", e);
        }
    }
}
