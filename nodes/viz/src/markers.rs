//! `/viz/markers`: what the bridge draws from the messages passing through it — a cone per
//! sonar reading, the executor's planned path, and the running policy's greedy action per
//! cell as arrows.

use std::collections::BTreeMap;

use grid_policy::{Policy, SonarZones, StateEncoding, Task};
use gridmap::{Cell, GridMap};
use msgs::{
    ColorRGBA, Header, Marker, MarkerArray, OccupancyGrid, Path, Point, PoseStamped, Range, Time,
    Vector3, from_cdr,
};

/// Segments of the triangle fan that draws a sonar cone.
const CONE_SEGMENTS: usize = 6;
/// Line width of the path [m].
const PATH_WIDTH_M: f64 = 0.03;
/// Line width of the policy arrows [m].
const ARROW_WIDTH_M: f64 = 0.02;
/// Arrow length as a share of the cell size.
const ARROW_LENGTH_CELLS: f64 = 0.7;

fn point(x: f64, y: f64) -> Point {
    Point { x, y, z: 0.0 }
}

fn color(r: f32, g: f32, b: f32, a: f32) -> ColorRGBA {
    ColorRGBA { r, g, b, a }
}

/// The triangles (in the transducer's frame, x along the axis) of a cone of full opening
/// `fov_rad` out to `range_m`: a fan of [`CONE_SEGMENTS`] triangles from the origin.
pub fn sonar_cone(fov_rad: f64, range_m: f64) -> Vec<Point> {
    let mut pts = Vec::with_capacity(3 * CONE_SEGMENTS);
    let half = fov_rad / 2.0;
    let at = |k: usize| {
        let a = -half + fov_rad * k as f64 / CONE_SEGMENTS as f64;
        point(range_m * a.cos(), range_m * a.sin())
    };
    for k in 0..CONE_SEGMENTS {
        pts.push(point(0.0, 0.0));
        pts.push(at(k));
        pts.push(at(k + 1));
    }
    pts
}

/// Line segments (pairs of points) of an arrow from `from` along `(dx, dy)` [m]: the shaft
/// and two barbs of a third of its length at ±30°.
pub fn arrow_segments(from: (f64, f64), dx: f64, dy: f64) -> [Point; 6] {
    let tip = (from.0 + dx, from.1 + dy);
    let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    let (bx, by) = (-dx / 3.0, -dy / 3.0);
    let barb = |sign: f64| {
        point(
            tip.0 + c * bx - sign * s * by,
            tip.1 + sign * s * bx + c * by,
        )
    };
    [
        point(from.0, from.1),
        point(tip.0, tip.1),
        point(tip.0, tip.1),
        barb(1.0),
        point(tip.0, tip.1),
        barb(-1.0),
    ]
}

/// What the markers are built from: the latest of each message, taken from the raw CDR the
/// bridge forwards.
#[derive(Clone, Debug)]
pub struct MarkerState {
    ranges: BTreeMap<String, Range>,
    path: Option<Path>,
    goal: Option<PoseStamped>,
    arena: Option<GridMap>,
    policy: Option<Policy>,
    map_frame_id: String,
}

impl MarkerState {
    /// Markers for a `policy` (if any) drawn in `map_frame_id`.
    pub fn new(policy: Option<Policy>, map_frame_id: &str) -> MarkerState {
        MarkerState {
            ranges: BTreeMap::new(),
            path: None,
            goal: None,
            arena: None,
            policy,
            map_frame_id: map_frame_id.to_owned(),
        }
    }

    /// Takes in one forwarded sample; returns whether it was one the markers use. A
    /// payload that does not decode is ignored (the bridge forwards it all the same).
    pub fn observe(&mut self, topic: &str, ros_type: &str, payload: &[u8]) -> bool {
        match ros_type {
            "sensor_msgs/msg/Range" => from_cdr::<Range>(payload)
                .map(|r| {
                    self.ranges.insert(topic.to_owned(), r);
                })
                .is_ok(),
            "nav_msgs/msg/Path" if topic.ends_with("executor/path") => from_cdr::<Path>(payload)
                .map(|p| self.path = Some(p))
                .is_ok(),
            "geometry_msgs/msg/PoseStamped" if topic.ends_with("goal_pose") => {
                from_cdr::<PoseStamped>(payload)
                    .map(|g| self.goal = Some(g))
                    .is_ok()
            }
            "nav_msgs/msg/OccupancyGrid" if topic == "/map" || topic.ends_with("/map") => {
                match from_cdr::<OccupancyGrid>(payload)
                    .ok()
                    .and_then(|g| gridmap::ros::grid_of(&g))
                {
                    Some(a) => {
                        self.arena = Some(a);
                        true
                    }
                    None => false,
                }
            }
            _ => false,
        }
    }

    /// The arena the arrows are drawn on: `/map` once seen, else the policy's grid centred
    /// on the map origin (DESIGN.md: the default arena is centred).
    fn arena(&self) -> Option<GridMap> {
        self.arena.clone().or_else(|| {
            let g = self.policy.as_ref()?.header.grid;
            Some(GridMap::empty(g.rows, g.cols, g.cell_size_m))
        })
    }

    /// The whole picture: one cone per sonar (ns `sonar`, id = its index in name order),
    /// the path (ns `path`) and the policy's arrows (ns `policy`).
    pub fn markers(&self, stamp: Time) -> MarkerArray {
        let mut markers = Vec::new();
        for (id, r) in self.ranges.values().enumerate() {
            markers.push(self.cone(id, r));
        }
        if let Some(p) = &self.path {
            markers.push(Marker {
                header: Header::new(stamp, p.header.frame_id.clone()),
                ns: "path".into(),
                id: 0,
                type_: Marker::LINE_STRIP,
                action: Marker::ADD,
                scale: Vector3 {
                    x: PATH_WIDTH_M,
                    y: 0.0,
                    z: 0.0,
                },
                color: color(0.1, 0.8, 0.2, 1.0),
                points: p.poses.iter().map(|s| s.pose.position).collect(),
                ..Marker::default()
            });
        }
        if let Some(points) = self.policy_arrows().filter(|p| !p.is_empty()) {
            markers.push(Marker {
                header: Header::new(stamp, self.map_frame_id.clone()),
                ns: "policy".into(),
                id: 0,
                type_: Marker::LINE_LIST,
                action: Marker::ADD,
                scale: Vector3 {
                    x: ARROW_WIDTH_M,
                    y: 0.0,
                    z: 0.0,
                },
                color: color(0.9, 0.6, 0.1, 0.9),
                points,
                ..Marker::default()
            });
        }
        MarkerArray { markers }
    }

    fn cone(&self, id: usize, r: &Range) -> Marker {
        // Nothing within range (+inf) or NaN: draw the cone to max_range, faint; closer
        // than min_range (−inf): to min_range.
        let (reach, alpha) = if r.range.is_finite() {
            (f64::from(r.range), 0.45)
        } else if r.range == f32::NEG_INFINITY {
            (f64::from(r.min_range), 0.45)
        } else {
            (f64::from(r.max_range), 0.12)
        };
        Marker {
            header: r.header.clone(),
            ns: "sonar".into(),
            id: i32::try_from(id).unwrap_or(i32::MAX),
            type_: Marker::TRIANGLE_LIST,
            action: Marker::ADD,
            scale: Vector3 {
                x: 1.0,
                y: 1.0,
                z: 1.0,
            },
            color: color(0.2, 0.5, 1.0, alpha),
            points: sonar_cone(f64::from(r.field_of_view), reach.max(0.0)),
            ..Marker::default()
        }
    }

    /// The greedy action per free cell but the goal as arrow segments: task 1 and 3 towards
    /// the current goal (task 3 with no obstacle sensed around), task 2 towards the goal it
    /// was trained for; `None` with
    /// no policy, an options policy, or (tasks 1, 3) no goal yet.
    fn policy_arrows(&self) -> Option<Vec<Point>> {
        let policy = self.policy.as_ref()?;
        let arena = self.arena()?;
        // Task 2's policy is for its own fixed goal; the others head for the current goal.
        let goal = match (policy.header.task, policy.header.goal) {
            (Task::Task2, Some(fixed)) => Some(fixed),
            _ => self
                .goal
                .as_ref()
                .and_then(|g| arena.cell_at(g.pose.position.x, g.pose.position.y)),
        };
        let enc: &StateEncoding = &policy.header.state_encoding;
        let state = |c: Cell| enc.state(policy.header.task, c, goal, SonarZones::default);
        let len = ARROW_LENGTH_CELLS * arena.cell_size_m();
        let mut points = Vec::new();
        for m in 0..arena.rows() as i32 {
            for n in 0..arena.cols() as i32 {
                let c = Cell::new(m, n);
                if arena.is_occupied(c) || Some(c) == goal {
                    continue;
                }
                let Some((dm, dn)) = state(c).and_then(|s| policy.greedy_move(s)) else {
                    continue;
                };
                // Column n grows along +x, row m grows along −y (row 0 is the top).
                let (dx, dy) = (f64::from(dn), -f64::from(dm));
                let norm = dx.hypot(dy);
                if norm == 0.0 {
                    continue;
                }
                points.extend(arrow_segments(
                    arena.centre_of(c),
                    len * dx / norm,
                    len * dy / norm,
                ));
            }
        }
        Some(points)
    }
}

#[cfg(test)]
mod tests {
    use grid_policy::encoding::{task1_actions, task2_actions};
    use grid_policy::{GridInfo, TrainingStats};
    use msgs::to_cdr;

    use super::*;

    fn range(frame: &str, value: f32) -> Range {
        Range {
            header: Header::new(Time::default(), frame),
            radiation_type: Range::ULTRASOUND,
            field_of_view: 30f32.to_radians(),
            min_range: 0.1,
            max_range: 5.0,
            range: value,
            variance: 0.0,
        }
    }

    #[test]
    fn cone_is_a_fan_out_to_the_range() {
        let pts = sonar_cone(30f64.to_radians(), 2.0);
        assert_eq!(pts.len(), 3 * CONE_SEGMENTS);
        // Every outer point lies on the arc of radius 2 within ±15°.
        for p in pts.iter().filter(|p| p.x != 0.0 || p.y != 0.0) {
            assert!((p.x.hypot(p.y) - 2.0).abs() < 1e-12);
            assert!(p.y.atan2(p.x).abs() <= 15f64.to_radians() + 1e-12);
        }
        // The first edge starts at −15°: (2 cos 15°, −2 sin 15°) = (1.9319, −0.5176).
        assert!((pts[1].x - 1.931_851_652_578_136_6).abs() < 1e-12);
        assert!((pts[1].y + 0.517_638_090_205_041_5).abs() < 1e-12);
    }

    #[test]
    fn arrow_points_along_its_direction_with_barbs_behind_the_tip() {
        let a = arrow_segments((1.0, 1.0), 0.3, 0.0);
        assert_eq!((a[0].x, a[0].y), (1.0, 1.0));
        assert_eq!((a[1].x, a[1].y), (1.3, 1.0));
        // Barbs: 0.1 m back, ±0.1·tan-free: (1.3 − 0.1 cos 30°, ±0.1 sin 30°).
        assert!((a[3].x - (1.3 - 0.1 * 30f64.to_radians().cos())).abs() < 1e-12);
        assert!((a[3].y - a[5].y).abs() > 0.09);
    }

    #[test]
    fn ranges_become_cones_in_their_own_frames() {
        let mut s = MarkerState::new(None, "map");
        assert!(s.observe(
            "/sonar/range_03",
            "sensor_msgs/msg/Range",
            &to_cdr(&range("sonar_03", 1.5))
        ));
        assert!(s.observe(
            "/sonar/range_00",
            "sensor_msgs/msg/Range",
            &to_cdr(&range("sonar_00", f32::INFINITY))
        ));
        // Not a marker input, and a broken payload: both ignored.
        assert!(!s.observe("/cmd_vel", "geometry_msgs/msg/Twist", &[0, 1, 0, 0]));
        assert!(!s.observe("/sonar/range_01", "sensor_msgs/msg/Range", &[0, 1, 0, 0]));
        let m = s.markers(Time::default());
        assert_eq!(m.markers.len(), 2);
        // Name order: range_00 (id 0, nothing in range → max_range, faint), then range_03.
        assert_eq!(m.markers[0].header.frame_id, "sonar_00");
        let far = m.markers[0].points[1].x.hypot(m.markers[0].points[1].y);
        assert!((far - 5.0).abs() < 1e-6);
        assert_eq!(m.markers[1].header.frame_id, "sonar_03");
        let near = m.markers[1].points[1].x.hypot(m.markers[1].points[1].y);
        assert!((near - 1.5).abs() < 1e-6);
        assert!(m.markers[0].color.a < m.markers[1].color.a);
    }

    #[test]
    fn path_becomes_a_line_strip() {
        let mut s = MarkerState::new(None, "map");
        let pose_at = |x, y| PoseStamped {
            header: Header::new(Time::default(), "map"),
            pose: msgs::Pose {
                position: point(x, y),
                orientation: msgs::Quaternion::default(),
            },
        };
        let path = Path {
            header: Header::new(Time::default(), "map"),
            poses: vec![pose_at(0.25, 0.25), pose_at(0.75, 0.25)],
        };
        assert!(s.observe("/executor/path", "nav_msgs/msg/Path", &to_cdr(&path)));
        let m = s.markers(Time::default());
        assert_eq!(m.markers.len(), 1);
        assert_eq!(m.markers[0].type_, Marker::LINE_STRIP);
        assert_eq!(
            m.markers[0].points,
            vec![point(0.25, 0.25), point(0.75, 0.25)]
        );
    }

    /// A task-1 policy on a 3 × 3 grid whose greedy move from every state is the one of
    /// action `best` (task1_actions order).
    fn constant_policy(best: usize) -> Policy {
        let actions = task1_actions();
        let enc = StateEncoding::RelativeCell { rows: 3, cols: 3 };
        let mut q = vec![0.0; enc.n_states() * actions.len()];
        for s in 0..enc.n_states() {
            q[s * actions.len() + best] = 1.0;
        }
        Policy::new(
            Task::Task1,
            enc,
            GridInfo {
                rows: 3,
                cols: 3,
                cell_size_m: 0.5,
            },
            actions,
            None,
            None,
            0.9,
            TrainingStats::default(),
            q,
        )
        .unwrap()
    }

    #[test]
    fn greedy_actions_become_one_arrow_per_free_cell_but_the_goal() {
        let best = 0;
        let (dm, dn) = (task1_actions()[best].dm, task1_actions()[best].dn);
        let mut s = MarkerState::new(Some(constant_policy(best)), "map");
        // No goal yet: no arrows (task 1's state is relative to the goal).
        assert!(s.markers(Time::default()).markers.is_empty());
        // A 3 × 3 map with the centre cell (1, 1) occupied, centred: x, y in −0.75 … 0.75.
        let arena = GridMap::from_ascii(&["...", ".#.", "..."], 0.5).unwrap();
        let grid = gridmap::ros::arena_grid(&arena, Time::default(), "map");
        assert!(s.observe("/map", "nav_msgs/msg/OccupancyGrid", &to_cdr(&grid)));
        // Goal at the centre of the top-left cell (0, 0): (−0.5, 0.5).
        let goal = PoseStamped {
            header: Header::new(Time::default(), "map"),
            pose: msgs::Pose {
                position: point(-0.5, 0.5),
                orientation: msgs::Quaternion::default(),
            },
        };
        assert!(s.observe(
            "/goal_pose",
            "geometry_msgs/msg/PoseStamped",
            &to_cdr(&goal)
        ));
        let m = s.markers(Time::default());
        assert_eq!(m.markers.len(), 1);
        let arrows = &m.markers[0];
        assert_eq!(arrows.ns, "policy");
        assert_eq!(arrows.header.frame_id, "map");
        // 9 cells − 1 occupied − 1 goal = 7 arrows of 3 segments (6 points) each.
        assert_eq!(arrows.points.len(), 7 * 6);
        // Each shaft starts at a cell centre and points along (Δn, −Δm).
        let (dx, dy) = (f64::from(dn), -f64::from(dm));
        for a in arrows.points.chunks(6) {
            let (sx, sy) = (a[1].x - a[0].x, a[1].y - a[0].y);
            assert!((sx * dy - sy * dx).abs() < 1e-12, "shaft along the move");
            assert!(sx * dx + sy * dy > 0.0);
            assert!((sx.hypot(sy) - 0.35).abs() < 1e-12, "0.7 cells long");
        }
    }

    #[test]
    fn task2_arrows_leave_out_the_goal_the_policy_was_trained_for() {
        // 2 × 2 free arena, task 2 (absolute cell) with its fixed goal (0, 1) and no
        // /goal_pose seen: arrows on the other three cells only.
        let actions = task2_actions();
        let enc = StateEncoding::AbsoluteCell { rows: 2, cols: 2 };
        let mut q = vec![0.0; enc.n_states() * actions.len()];
        for st in 0..enc.n_states() {
            q[st * actions.len()] = 1.0;
        }
        let policy = Policy::new(
            Task::Task2,
            enc,
            GridInfo {
                rows: 2,
                cols: 2,
                cell_size_m: 0.5,
            },
            actions,
            Some(Cell::new(0, 1)),
            None,
            0.9,
            TrainingStats::default(),
            q,
        )
        .unwrap();
        let s = MarkerState::new(Some(policy), "map");
        let m = s.markers(Time::default());
        let arrows = &m.markers[0].points;
        assert_eq!(arrows.len(), 3 * 6);
        // Centred 1 m × 1 m: cell (0, 1)'s centre is (0.25, 0.25); no shaft starts there.
        assert!(arrows.chunks(6).all(|a| (a[0].x, a[0].y) != (0.25, 0.25)));
    }
}
