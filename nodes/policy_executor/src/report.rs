//! Per-goal figures, the evaluation table and the trajectory PNG, shared by the clients
//! (`goal_sender`, `executor_eval`). The PNG has no text (no font ships with plotters'
//! bitmap backend): the legend is in the caption printed beside it.

use std::path::Path;

use gridmap::GridMap;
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
}

impl GoalResult {
    /// One printed line.
    pub fn line(&self) -> String {
        let opt = self
            .optimal_m
            .map_or_else(|| "-".to_string(), |o| format!("{o:.2}"));
        format!(
            "goal {:>2} ({:>6.2}, {:>6.2}) m: {:<8} time {:>6.1} s  path {:>5.2} m (grid optimum {opt} m)  collisions {}  final error {:.3} m  [{}]",
            self.index,
            self.goal_x_m,
            self.goal_y_m,
            if self.reached { "reached" } else { "NOT" },
            self.time_s,
            self.path_length_m,
            self.collisions,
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
    }
}

/// A Markdown table row of a summary.
pub fn table_row(label: &str, s: &Summary) -> String {
    format!(
        "| {label} | {} | {:.1} % | {:.1} % ({}) | {:.3} | {:.1} | {:.3} |",
        s.goals,
        100.0 * s.success_rate,
        100.0 * s.collision_rate,
        s.collisions,
        s.path_length_ratio,
        s.mean_time_s,
        s.mean_final_error_m
    )
}

/// The Markdown table header matching [`table_row`].
pub fn table_header() -> String {
    "| run | goals | success | goals with collisions (total) | path / grid optimum | mean time [s sim] | mean final error [m] |\n| --- | --- | --- | --- | --- | --- | --- |".into()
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
    let err = |e: &dyn std::fmt::Display| PlotError {
        path: path.display().to_string(),
        reason: e.to_string(),
    };
    let px_per_cell = (800 / map.rows().max(map.cols()).max(1)).clamp(8, 80) as u32;
    let (w, h) = (
        px_per_cell * map.cols() as u32 + 20,
        px_per_cell * map.rows() as u32 + 20,
    );
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (x0, x1, y0, y1) = map.bounds_m();
    let area = root.margin(10, 10, 10, 10);
    let mut chart = ChartBuilder::on(&area)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(&e))?;
    let c = map.cell_size_m();
    for i in 0..map.rows() * map.cols() {
        let cell = map.cell_of_index(i);
        let (cx, cy) = map.centre_of(cell);
        let (a, b) = ((cx - c / 2.0, cy - c / 2.0), (cx + c / 2.0, cy + c / 2.0));
        if map.is_occupied(cell) {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [a, b],
                    RGBColor(110, 110, 110).filled(),
                )))
                .map_err(|e| err(&e))?;
        }
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [a, b],
                RGBColor(215, 215, 215).stroke_width(1),
            )))
            .map_err(|e| err(&e))?;
    }
    chart
        .draw_series(std::iter::once(Rectangle::new(
            [(x0, y0), (x1, y1)],
            BLACK.stroke_width(2),
        )))
        .map_err(|e| err(&e))?;
    if trajectory_m.len() > 1 {
        chart
            .draw_series(std::iter::once(PathElement::new(
                trajectory_m.to_vec(),
                BLUE.stroke_width(3),
            )))
            .map_err(|e| err(&e))?;
    }
    if let Some(&start) = trajectory_m.first() {
        chart
            .draw_series(std::iter::once(Circle::new(start, 7, GREEN.filled())))
            .map_err(|e| err(&e))?;
    }
    for g in goals {
        let style = if g.reached {
            RED.filled()
        } else {
            RED.stroke_width(3)
        };
        chart
            .draw_series(std::iter::once(Circle::new(
                (g.goal_x_m, g.goal_y_m),
                8,
                style,
            )))
            .map_err(|e| err(&e))?;
        chart
            .draw_series(std::iter::once(Circle::new(
                (g.goal_x_m, g.goal_y_m),
                12,
                RED.stroke_width(2),
            )))
            .map_err(|e| err(&e))?;
    }
    for &p in collisions_m {
        chart
            .draw_series(std::iter::once(Cross::new(
                p,
                8,
                RGBColor(255, 140, 0).stroke_width(3),
            )))
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
