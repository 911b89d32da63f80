//! Per-goal figures, the evaluation table and the trajectory PNG, shared by the clients
//! (`goal_sender`, `executor_eval`). The PNG has a title, x and y axes in metres and a
//! legend beside the map, in the bundled font of [`pioneer_plot::font`] (drawn without text only if plotters
//! refused it), and [`LEGEND`], printed beside its path, still says what is what.

use std::path::Path;

use gridmap::GridMap;
use pioneer_plot::font::{
    self as plot_font, MapArea, MapLegend, draw_map_figure, legend_dot, legend_line, legend_square,
    map_figure_px,
};
use plotters::element::ComposedElement;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};

/// The outcome of one goal, measured by the client on `/ground_truth/odom` and `/bumper`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GoalResult {
    pub index: usize,
    pub goal_x_m: f64,
    pub goal_y_m: f64,
    pub reached: bool,
    /// Final `/executor/status` text (`reached`, `failed: …`, or `timeout`).
    pub status: String,
    /// Sim time from sending the goal to the final status [s].
    pub time_s: f64,
    /// Driven length by ground truth [m].
    pub path_length_m: f64,
    /// Grid optimum (8-connected Dijkstra from the start cell) [m], when the map is known.
    pub optimal_m: Option<f64>,
    /// Rising edges of `/bumper`.
    pub collisions: u32,
    /// Ground-truth distance to the goal point at the end [m].
    pub final_error_m: f64,
    /// `recovering: …` statuses the executor went through on this goal (contacts backed
    /// off from, goal cells looked at again).
    #[serde(default)]
    pub recoveries: u32,
}

/// A goal counts as reached when the executor says `reached` and the ground truth is
/// within this of the goal [m] (half a 0.5 m cell: issue 12).
pub const REACHED_WITHIN_M: f64 = 0.25;

/// What `/ground_truth/odom` and `/bumper` told over all goals of a run: where the robot
/// is, how far it drove, its path for the plot (points 1 cm apart) and its collisions. The
/// goal client (`goal_sender`) and the in-process runner (`pioneer_graph`) measure with it.
#[derive(Clone, Debug, Default)]
pub struct Track {
    /// Position [m] in `map`.
    pub cur: (f64, f64),
    /// Sim time of the newest ground truth [s]: goal times are differences of these, so in
    /// lockstep (the sim stands still while a goal is handed over) they are exact.
    pub stamp_s: f64,
    /// Driven length [m].
    pub length_m: f64,
    pub trajectory: Vec<(f64, f64)>,
    bumper_on: bool,
    /// Bumper rising edges, and where they happened [m].
    pub collisions: u32,
    pub collisions_m: Vec<(f64, f64)>,
}

/// A goal as it was sent: what [`Track::result`] measures from.
#[derive(Clone, Debug)]
pub struct GoalStart {
    pub index: usize,
    pub goal: (f64, f64),
    truth_t0_s: f64,
    length_before_m: f64,
    collisions_before: u32,
    optimal_m: Option<f64>,
}

/// What an `/executor/status` text says of the goal being driven to (the rules of the
/// goal clients: goal_sender, `pioneer_graph`'s in-process one).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StatusEvent {
    /// `driving`.
    Driving,
    /// `recovering: …`: one recovery of the goal.
    Recovering,
    /// `reached` or `failed: …`: the goal is over.
    Ended,
    /// Anything else (`idle`, `waiting: …`).
    Other,
}

impl StatusEvent {
    /// The event of the status `text`.
    pub fn of(text: &str) -> StatusEvent {
        if text == "driving" {
            StatusEvent::Driving
        } else if text.starts_with("recovering") {
            StatusEvent::Recovering
        } else if text.starts_with("failed") || text == "reached" {
            StatusEvent::Ended
        } else {
            StatusEvent::Other
        }
    }
}

impl GoalStart {
    /// Sim time of the ground truth when the goal was sent [s].
    pub fn sent_s(&self) -> f64 {
        self.truth_t0_s
    }
}

impl Track {
    /// Starts at the first ground truth: at `at` [m], sim time `stamp_s`.
    pub fn new(at: (f64, f64), stamp_s: f64) -> Track {
        Track {
            cur: at,
            stamp_s,
            trajectory: vec![at],
            ..Track::default()
        }
    }

    /// A `/ground_truth/odom` stamped `stamp_s` at position `(x, y)` [m].
    pub fn on_truth(&mut self, stamp_s: f64, x_m: f64, y_m: f64) {
        self.stamp_s = self.stamp_s.max(stamp_s);
        self.length_m += (x_m - self.cur.0).hypot(y_m - self.cur.1);
        self.cur = (x_m, y_m);
        if self
            .trajectory
            .last()
            .is_none_or(|l| (l.0 - x_m).hypot(l.1 - y_m) > 0.01)
        {
            self.trajectory.push(self.cur);
        }
    }

    /// A `/bumper` reading.
    pub fn on_bumper(&mut self, on: bool) {
        if on && !self.bumper_on {
            self.collisions += 1;
            self.collisions_m.push(self.cur);
        }
        self.bumper_on = on;
    }

    /// Goal `index` at `goal` [m] sent now; the grid optimum from here on `map`.
    pub fn start_goal(&self, index: usize, goal: (f64, f64), map: &GridMap) -> GoalStart {
        let optimal_m = match (
            map.cell_at(self.cur.0, self.cur.1),
            map.cell_at(goal.0, goal.1),
        ) {
            (Some(a), Some(b)) => map.shortest_path_8(a, b).map(|(_, m)| m),
            _ => None,
        };
        GoalStart {
            index,
            goal,
            truth_t0_s: self.stamp_s,
            length_before_m: self.length_m,
            collisions_before: self.collisions,
            optimal_m,
        }
    }

    /// The goal's outcome, its final status text being `status`: reached is what the
    /// ground truth says (within [`REACHED_WITHIN_M`]), not only what the executor believes.
    pub fn result(&self, g: &GoalStart, status: String, recoveries: u32) -> GoalResult {
        let (gx, gy) = g.goal;
        let final_error_m = (self.cur.0 - gx).hypot(self.cur.1 - gy);
        GoalResult {
            index: g.index,
            goal_x_m: gx,
            goal_y_m: gy,
            reached: status == "reached" && final_error_m <= REACHED_WITHIN_M,
            status,
            time_s: self.stamp_s - g.truth_t0_s,
            path_length_m: self.length_m - g.length_before_m,
            optimal_m: g.optimal_m,
            collisions: self.collisions - g.collisions_before,
            final_error_m,
            recoveries,
        }
    }
}

impl GoalResult {
    /// One printed line.
    pub fn line(&self) -> String {
        let opt = self
            .optimal_m
            .map_or_else(|| "-".to_string(), |o| format!("{o:.2}"));
        format!(
            "goal {:>2} ({:>6.2}, {:>6.2}) m: {:<8} time {:>6.1} s  path {:>5.2} m (grid optimum {opt} m)  collisions {}  recoveries {}  final error {:.3} m  [{}]",
            self.index,
            self.goal_x_m,
            self.goal_y_m,
            if self.reached { "reached" } else { "NOT" },
            self.time_s,
            self.path_length_m,
            self.collisions,
            self.recoveries,
            self.final_error_m,
            self.status
        )
    }
}

/// Aggregate figures over many goals.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub goals: usize,
    pub reached: usize,
    pub success_rate: f64,
    /// Goals with at least one collision / all goals.
    pub collision_rate: f64,
    pub collisions: u32,
    /// Mean driven / grid-optimal length over reached goals with a known optimum.
    pub path_length_ratio: f64,
    /// Mean time per reached goal [s sim].
    pub mean_time_s: f64,
    pub mean_final_error_m: f64,
    /// Goals with at least one recovery / all goals.
    #[serde(default)]
    pub recovery_rate: f64,
    /// Recoveries over all goals.
    #[serde(default)]
    pub recoveries: u32,
}

pub fn summarise(results: &[GoalResult]) -> Summary {
    let goals = results.len();
    let reached: Vec<&GoalResult> = results.iter().filter(|r| r.reached).collect();
    let mean = |v: Vec<f64>| {
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    Summary {
        goals,
        reached: reached.len(),
        success_rate: if goals == 0 {
            f64::NAN
        } else {
            reached.len() as f64 / goals as f64
        },
        collision_rate: if goals == 0 {
            f64::NAN
        } else {
            results.iter().filter(|r| r.collisions > 0).count() as f64 / goals as f64
        },
        collisions: results.iter().map(|r| r.collisions).sum(),
        path_length_ratio: mean(
            reached
                .iter()
                .filter_map(|r| {
                    r.optimal_m
                        .filter(|o| *o > 0.0)
                        .map(|o| r.path_length_m / o)
                })
                .collect(),
        ),
        mean_time_s: mean(reached.iter().map(|r| r.time_s).collect()),
        mean_final_error_m: mean(reached.iter().map(|r| r.final_error_m).collect()),
        recovery_rate: if goals == 0 {
            f64::NAN
        } else {
            results.iter().filter(|r| r.recoveries > 0).count() as f64 / goals as f64
        },
        recoveries: results.iter().map(|r| r.recoveries).sum(),
    }
}

/// A Markdown table row of a summary.
pub fn table_row(label: &str, s: &Summary) -> String {
    format!(
        "| {label} | {} | {:.1} % | {:.1} % ({}) | {:.1} % ({}) | {:.3} | {:.1} | {:.3} |",
        s.goals,
        100.0 * s.success_rate,
        100.0 * s.collision_rate,
        s.collisions,
        100.0 * s.recovery_rate,
        s.recoveries,
        s.path_length_ratio,
        s.mean_time_s,
        s.mean_final_error_m
    )
}

/// The Markdown table header matching [`table_row`].
pub fn table_header() -> String {
    "| run | goals | success | goals with collisions (total) | goals with recoveries (total) | path / grid optimum | mean time [s sim] | mean final error [m] |\n| --- | --- | --- | --- | --- | --- | --- | --- |".into()
}

#[derive(Debug, thiserror::Error)]
#[error("trajectory plot {path}: {reason}")]
pub struct PlotError {
    pub path: String,
    pub reason: String,
}

/// Colours of the PNG (its legend).
pub const LEGEND: &str = "grey squares: obstacles; thin lines: 0.5 m cells; blue: driven path (ground truth); green dot: start; red rings: goals (filled: reached); orange crosses: collisions";

/// Writes the trajectory PNG: map, obstacles, driven path, goals.
pub fn plot_trajectory(
    path: &Path,
    map: &GridMap,
    trajectory_m: &[(f64, f64)],
    goals: &[GoalResult],
    collisions_m: &[(f64, f64)],
) -> Result<(), PlotError> {
    let text = plot_font::text_available();
    let px_per_cell = (800 / map.rows().max(map.cols()).max(1)).clamp(8, 80) as u32;
    let plot_px = (
        px_per_cell * map.cols() as u32,
        px_per_cell * map.rows() as u32,
    );
    let drawn = Trajectory {
        map,
        trajectory_m,
        goals,
        collisions_m,
    };
    let legend = trajectory_legend(&drawn);
    let size = map_figure_px(plot_px, legend.width_px(text), text);
    let root = BitMapBackend::new(path, size).into_drawing_area();
    let title = trajectory_title(goals);
    draw_map_figure(&root, &title, map.bounds_m(), legend, text, |area| {
        draw_trajectory(area, &drawn)
    })
    .and_then(|()| root.present())
    .map_err(|e| PlotError {
        path: path.display().to_string(),
        reason: e.to_string(),
    })
}

/// What [`plot_trajectory`] draws.
struct Trajectory<'a> {
    map: &'a GridMap,
    trajectory_m: &'a [(f64, f64)],
    goals: &'a [GoalResult],
    collisions_m: &'a [(f64, f64)],
}

/// "Driven path (ground truth): 3 of 4 goals reached".
fn trajectory_title(goals: &[GoalResult]) -> String {
    let reached = goals.iter().filter(|g| g.reached).count();
    match goals.len() {
        0 => "Driven path (ground truth)".to_string(),
        n => format!("Driven path (ground truth): {reached} of {n} goals reached"),
    }
}

/// The map's cells, obstacles, the driven path, its start, goals and collisions.
fn draw_trajectory<DB: DrawingBackend>(
    area: &MapArea<DB>,
    t: &Trajectory<'_>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let map = t.map;
    let c = map.cell_size_m();
    let cell_box = |i: usize| {
        let (cx, cy) = map.centre_of(map.cell_of_index(i));
        [(cx - c / 2.0, cy - c / 2.0), (cx + c / 2.0, cy + c / 2.0)]
    };
    let cells = 0..map.rows() * map.cols();
    for i in cells.clone() {
        if map.is_occupied(map.cell_of_index(i)) {
            area.draw(&Rectangle::new(cell_box(i), OBSTACLE_GREY.filled()))?;
        }
    }
    let grid_line = RGBColor(215, 215, 215).stroke_width(1);
    for i in cells {
        area.draw(&Rectangle::new(cell_box(i), grid_line))?;
    }
    let (x0, x1, y0, y1) = map.bounds_m();
    area.draw(&Rectangle::new([(x0, y0), (x1, y1)], BLACK.stroke_width(2)))?;
    if t.trajectory_m.len() > 1 {
        area.draw(&PathElement::new(t.trajectory_m.to_vec(), DRIVEN))?;
    }
    if let Some(&start) = t.trajectory_m.first() {
        area.draw(&Circle::new(start, 7, GREEN.filled()))?;
    }
    for g in t.goals {
        area.draw(&goal_mark((g.goal_x_m, g.goal_y_m), g.reached, (8, 12)))?;
    }
    for &p in t.collisions_m {
        area.draw(&Cross::new(p, 8, COLLISION))?;
    }
    Ok(())
}

/// The legend of the trajectory PNG: an entry for each kind drawn.
fn trajectory_legend<'a, DB: DrawingBackend + 'a>(t: &Trajectory<'_>) -> MapLegend<'a, DB> {
    let mut legend = MapLegend::new();
    if t.map.free_cells().len() < t.map.rows() * t.map.cols() {
        legend.entry("obstacle", |p| legend_square(p, OBSTACLE_GREY));
    }
    if t.trajectory_m.len() > 1 {
        legend.entry("driven path", |p| legend_line(p, DRIVEN));
    }
    if !t.trajectory_m.is_empty() {
        legend.entry("start", |p| legend_dot(p, 7, GREEN));
    }
    for (reached, label) in [(true, "goal reached"), (false, "goal not reached")] {
        if t.goals.iter().any(|g| g.reached == reached) {
            legend.entry(label, move |(x, y)| goal_mark((x + 10, y), reached, (5, 8)));
        }
    }
    if !t.collisions_m.is_empty() {
        legend.entry("collision (bumper)", |(x, y)| {
            Cross::new((x + 10, y), 7, COLLISION)
        });
    }
    legend
}

const OBSTACLE_GREY: RGBColor = RGBColor(110, 110, 110);
const DRIVEN: ShapeStyle = ShapeStyle {
    color: RGBAColor(0, 0, 255, 1.0),
    filled: false,
    stroke_width: 3,
};
const COLLISION: ShapeStyle = ShapeStyle {
    color: RGBAColor(255, 140, 0, 1.0),
    filled: false,
    stroke_width: 3,
};

/// Two rings about a point `C`.
type GoalMark<C, DB> = ComposedElement<C, DB, Ring, Ring>;
type Ring = Circle<(i32, i32), i32>;

/// A goal: a red ring, filled inside if reached, in a wider thin ring; radii [px].
fn goal_mark<C, DB: DrawingBackend>(
    at: C,
    reached: bool,
    (inner_px, outer_px): (i32, i32),
) -> GoalMark<C, DB> {
    let inner = if reached {
        RED.filled()
    } else {
        RED.stroke_width(inner_px as u32 * 3 / 8)
    };
    EmptyElement::at(at)
        + Circle::new((0, 0), inner_px, inner)
        + Circle::new((0, 0), outer_px, RED.stroke_width(2))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> (GridMap, Vec<(f64, f64)>, Vec<GoalResult>) {
        let mut rows = vec!["..........".to_string(); 10];
        rows[4] = "....##....".into();
        let rows: Vec<&str> = rows.iter().map(String::as_str).collect();
        let map = GridMap::from_ascii(&rows, 0.5).unwrap();
        let path = (0..50).map(|i| (-2.0 + 0.07 * f64::from(i), -2.0 + 0.06 * f64::from(i)));
        let goal = |index, goal_x_m, reached| GoalResult {
            index,
            goal_x_m,
            goal_y_m: 1.0,
            reached,
            ..Default::default()
        };
        (
            map,
            path.collect(),
            vec![goal(0, 1.25, true), goal(1, -1.5, false)],
        )
    }

    #[test]
    fn the_trajectory_png_has_room_for_title_axes_and_legend() {
        assert!(
            plot_font::text_available(),
            "DejaVu Sans is on this machine"
        );
        let (map, path, goals) = sample();
        let dir = tempfile::tempdir().unwrap();
        let png = dir.path().join("t.png");
        plot_trajectory(&png, &map, &path, &goals, &[(0.0, -0.5)]).unwrap();
        let bytes = std::fs::read(&png).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        let be =
            |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
        // 10 × 10 cells of 80 px: 800 px of map, and more for the text beside it.
        let drawn = Trajectory {
            map: &map,
            trajectory_m: &path,
            goals: &goals,
            collisions_m: &[(0.0, -0.5)],
        };
        let legend_px = trajectory_legend::<BitMapBackend>(&drawn).width_px(true);
        assert!(legend_px > 100, "{legend_px}");
        assert_eq!((be(16), be(20)), map_figure_px((800, 800), legend_px, true));
    }

    #[test]
    fn without_text_the_trajectory_is_drawn_as_before() {
        let (map, path, goals) = sample();
        let (w, h) = map_figure_px((800, 800), 0, false);
        assert_eq!((w, h), (820, 820));
        let mut rgb = vec![0u8; (w * h * 3) as usize];
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        let drawn = Trajectory {
            map: &map,
            trajectory_m: &path,
            goals: &goals,
            collisions_m: &[],
        };
        let legend = trajectory_legend(&drawn);
        let bounds = map.bounds_m();
        draw_map_figure(&root, "", bounds, legend, false, |a| {
            draw_trajectory(a, &drawn)
        })
        .unwrap();
        root.present().unwrap();
        drop(root);
        // The 10 px margin above the map's frame (2 px wide, 1 px of it outside) stays
        // white: no title.
        assert!(rgb[..(9 * w * 3) as usize].iter().all(|&c| c == 255));
    }
}
