//! PNG plots with plotters, drawn without text (no font is shipped with the crate):
//! the learning curve (mean return on top, greedy-window success rate below, grid lines
//! at every tenth of the run) and the policy map (obstacles black, goal green, one arrow
//! per free cell pointing along the greedy action).

use std::path::{Path, PathBuf};

use grid_policy::navigator::{NavOutcome, Navigator};
use grid_policy::{Policy, SonarZones, Task};
use gridmap::{Cell, GridMap};
use plotters::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::options::random_case;
use crate::train::{CurvePoint, TrainOutcome};

#[derive(Debug, thiserror::Error)]
#[error("plot {path}: {reason}")]
pub struct PlotError {
    pub path: String,
    pub reason: String,
}

fn err(path: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

/// Writes `path` (learning curve) and `<stem>_policy.png` (policy map) beside it.
pub fn plot_training(
    path: &Path,
    outcome: &TrainOutcome,
    map: &GridMap,
) -> Result<Vec<PathBuf>, PlotError> {
    learning_curve(path, &outcome.curve)?;
    let stem = path
        .file_stem()
        .map_or_else(|| "plot".into(), |s| s.to_string_lossy().into_owned());
    let policy_path = path.with_file_name(format!("{stem}_policy.png"));
    policy_map(&policy_path, &outcome.policy, map)?;
    Ok(vec![path.to_path_buf(), policy_path])
}

/// Learning curve: top panel mean return per block (blue), bottom success rate (red, 0…1).
pub fn learning_curve(path: &Path, curve: &[CurvePoint]) -> Result<(), PlotError> {
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let (top, bottom) = root.split_vertically(360);
    let finite: Vec<&CurvePoint> = curve.iter().filter(|c| c.mean_return.is_finite()).collect();
    let x_max = curve.last().map_or(1.0, |c| c.episode as f64 + 1.0);
    let (lo, hi) = finite
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), c| {
            (lo.min(c.mean_return), hi.max(c.mean_return))
        });
    let (lo, hi) = if lo.is_finite() && hi > lo {
        (lo, hi)
    } else {
        (-1.0, 0.0)
    };
    panel(
        path,
        &top,
        x_max,
        lo,
        hi,
        finite.iter().map(|c| (c.episode as f64, c.mean_return)),
        BLUE,
    )?;
    panel(
        path,
        &bottom,
        x_max,
        0.0,
        1.0,
        curve.iter().map(|c| (c.episode as f64, c.success_rate)),
        RED,
    )?;
    root.present().map_err(|e| err(path, e))
}

fn panel(
    path: &Path,
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    x_max: f64,
    y_min: f64,
    y_max: f64,
    points: impl Iterator<Item = (f64, f64)>,
    colour: RGBColor,
) -> Result<(), PlotError> {
    let mut chart = ChartBuilder::on(area)
        .margin(25)
        .build_cartesian_2d(0.0..x_max, y_min..y_max)
        .map_err(|e| err(path, e))?;
    let grey = RGBColor(220, 220, 220);
    for k in 0..=10 {
        let x = x_max * f64::from(k) / 10.0;
        let y = y_min + (y_max - y_min) * f64::from(k) / 10.0;
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(x, y_min), (x, y_max)],
                grey,
            )))
            .map_err(|e| err(path, e))?;
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(0.0, y), (x_max, y)],
                grey,
            )))
            .map_err(|e| err(path, e))?;
    }
    let axes = vec![(0.0, y_max), (0.0, y_min), (x_max, y_min)];
    chart
        .draw_series(std::iter::once(PathElement::new(
            axes,
            BLACK.stroke_width(2),
        )))
        .map_err(|e| err(path, e))?;
    chart
        .draw_series(LineSeries::new(points, colour.stroke_width(2)))
        .map_err(|e| err(path, e))?;
    Ok(())
}

/// The greedy move of a primitive policy at `c` (task 1 and 3 towards `goal`, task 3 with
/// the zones of `map`).
fn greedy_move(policy: &Policy, map: &GridMap, c: Cell, goal: Cell) -> Option<(i32, i32)> {
    let enc = &policy.header.state_encoding;
    let s = match policy.header.task {
        Task::Task1 => enc.relative(c, goal),
        Task::Task2 => enc.absolute(c),
        Task::Task3 => {
            let z = SonarZones {
                north: map.is_occupied(c.offset(-1, 0)),
                west: map.is_occupied(c.offset(0, -1)),
                east: map.is_occupied(c.offset(0, 1)),
                south: map.is_occupied(c.offset(1, 0)),
            };
            enc.relative_sonar(c, goal, z)
        }
        _ => None,
    }?;
    let a = policy.greedy_action(s)?;
    let act = &policy.header.actions[a];
    Some((act.dm, act.dn))
}

/// Policy map. Task 2 on its map and goal; task 1 on an empty arena towards the report's
/// (1250, 1250) mm goal; task 3 (both kinds) on a seeded random map with 20 % obstacles,
/// towards its goal; for options policies (20 × 20) the navigator's path from the farthest cell.
pub fn policy_map(path: &Path, policy: &Policy, map: &GridMap) -> Result<(), PlotError> {
    let h = &policy.header;
    let (map, goal) = match h.task {
        Task::Task2 => (map.clone(), h.goal.unwrap_or(Cell::new(0, 0))),
        Task::Task1 => {
            let m = GridMap::empty(h.grid.rows, h.grid.cols, h.grid.cell_size_m);
            let centre = Cell::new(h.grid.rows as i32 / 2, h.grid.cols as i32 / 2);
            let g = m.cell_at(1.25, 1.25).unwrap_or(centre);
            (m, g)
        }
        _ => {
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            let size = if h.task == Task::Task3Options {
                20
            } else {
                h.grid.rows.min(40)
            };
            let case = random_case(size, h.grid.cell_size_m, 0.2, &mut rng);
            (case.map, case.goal)
        }
    };
    let px = (720 / map.rows().max(map.cols())).clamp(6, 60) as i32;
    let (w, ht) = (px * map.cols() as i32, px * map.rows() as i32);
    let root = BitMapBackend::new(path, (w as u32 + 2, ht as u32 + 2)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let centre = |c: Cell| (c.n * px + px / 2, c.m * px + px / 2);
    for m in 0..map.rows() as i32 {
        for n in 0..map.cols() as i32 {
            let c = Cell::new(m, n);
            let (x0, y0) = (n * px, m * px);
            let fill = if c == goal {
                RGBColor(40, 170, 60).filled()
            } else if map.is_occupied(c) {
                BLACK.filled()
            } else {
                WHITE.filled()
            };
            root.draw(&Rectangle::new([(x0, y0), (x0 + px, y0 + px)], fill))
                .map_err(|e| err(path, e))?;
            root.draw(&Rectangle::new(
                [(x0, y0), (x0 + px, y0 + px)],
                RGBColor(200, 200, 200),
            ))
            .map_err(|e| err(path, e))?;
            if map.is_occupied(c) || c == goal || h.task == Task::Task3Options {
                continue;
            }
            if let Some((dm, dn)) = greedy_move(policy, &map, c, goal) {
                arrow(&root, centre(c), (dn, dm), px).map_err(|e| err(path, e))?;
            }
        }
    }
    if h.task == Task::Task3Options {
        // The navigator's path from the free cell farthest (by Dijkstra) from the goal.
        let dist = map.distances_to(goal);
        let far = (0..dist.len())
            .filter(|&i| dist[i].is_finite())
            .max_by(|&a, &b| dist[a].total_cmp(&dist[b]))
            .map(|i| map.cell_of_index(i));
        if let Some(start) = far {
            let mut nav = Navigator::new();
            let mut c = start;
            let mut pts = vec![centre(c)];
            for _ in 0..4 * map.rows() * map.cols() {
                let here = c;
                let sensor = |dm: i32, dn: i32| map.is_occupied(here.offset(dm, dn));
                match nav.step(c, goal, &sensor, &mut |s| {
                    policy.greedy_action(s).unwrap_or(0)
                }) {
                    NavOutcome::Move { dm, dn, .. } => {
                        c = c.offset(dm, dn);
                        pts.push(centre(c));
                    }
                    _ => break,
                }
            }
            root.draw(&PathElement::new(pts, BLUE.stroke_width(3)))
                .map_err(|e| err(path, e))?;
            let (x, y) = centre(start);
            root.draw(&Circle::new((x, y), px / 3, BLUE.filled()))
                .map_err(|e| err(path, e))?;
        }
    }
    root.present().map_err(|e| err(path, e))
}

fn arrow<'a>(
    root: &DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>,
    (cx, cy): (i32, i32),
    (dx, dy): (i32, i32),
    px: i32,
) -> Result<(), DrawingAreaErrorKind<<BitMapBackend<'a> as DrawingBackend>::ErrorType>> {
    let len = f64::from(px) * 0.38;
    let norm = f64::from(dx * dx + dy * dy).sqrt().max(1.0);
    let (ux, uy) = (f64::from(dx) / norm, f64::from(dy) / norm);
    let tail = (cx - (ux * len) as i32, cy - (uy * len) as i32);
    let tip = (cx + (ux * len) as i32, cy + (uy * len) as i32);
    let head = len * 0.6;
    let left = (
        tip.0 - ((ux + uy * 0.6) * head) as i32,
        tip.1 - ((uy - ux * 0.6) * head) as i32,
    );
    let right = (
        tip.0 - ((ux - uy * 0.6) * head) as i32,
        tip.1 - ((uy + ux * 0.6) * head) as i32,
    );
    let blue = RGBColor(30, 80, 200);
    root.draw(&PathElement::new(vec![tail, tip], blue.stroke_width(2)))?;
    root.draw(&Polygon::new(vec![tip, left, right], blue.filled()))?;
    Ok(())
}
