//! PNG plots with plotters, labelled like matplotlib figures (the font comes from
//! [`pioneer_plot::font`], bundled): the learning
//! curve (mean return per block on top, success rate over the last 100 episodes below, grid
//! lines at the tick labels, axis labels, a legend per panel) and the policy map (obstacles
//! black, goal green, one arrow per free cell pointing along the greedy action; x and y in
//! metres; a legend beside the map).

use std::path::{Path, PathBuf};

use grid_policy::navigator::{NavOutcome, Navigator};
use grid_policy::{Policy, SonarZones, Task};
use gridmap::{Cell, GridMap};
use pioneer_plot::font::{
    self as plot_font, MapLegend, chart_builder, draw_curve_axes, draw_legend, draw_map_figure,
    legend_dot, legend_line, legend_square, map_figure_px,
};
use plotters::coord::Shift;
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
    let title = format!(
        "Q-learning training curve, {}",
        outcome.policy.header.task.name()
    );
    learning_curve(path, &outcome.curve, &title)?;
    let stem = path
        .file_stem()
        .map_or_else(|| "plot".into(), |s| s.to_string_lossy().into_owned());
    let policy_path = path.with_file_name(format!("{stem}_policy.png"));
    policy_map(&policy_path, &outcome.policy, map)?;
    Ok(vec![path.to_path_buf(), policy_path])
}

/// Learning curve titled `title`: top panel mean return per block (blue), bottom success
/// rate over the last 100 episodes (red, in %).
pub fn learning_curve(path: &Path, curve: &[CurvePoint], title: &str) -> Result<(), PlotError> {
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    draw_learning_curve(&root, curve, title, plot_font::text_available())
        .and_then(|()| root.present())
        .map_err(|e| err(path, e))
}

fn draw_learning_curve<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    curve: &[CurvePoint],
    title: &str,
    text: bool,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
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
    // A point closes each block of episodes; the first one closes the first block.
    let block = curve.first().map_or(1, |c| c.episode + 1);
    let returns = Panel {
        title,
        y_range: (lo, hi),
        y_desc: "mean return",
        label: &format!("mean return per block of {block} episodes"),
        colour: BLUE,
        percent: false,
    };
    panel(
        &top,
        &returns,
        x_max,
        finite.iter().map(|c| (c.episode as f64, c.mean_return)),
        text,
    )?;
    let success = Panel {
        title: "",
        y_range: (0.0, 1.0),
        y_desc: "success rate [%]",
        label: "episodes that reached the goal, of the last 100",
        colour: RED,
        percent: true,
    };
    panel(
        &bottom,
        &success,
        x_max,
        curve.iter().map(|c| (c.episode as f64, c.success_rate)),
        text,
    )
}

/// What one panel of the learning curve shows.
struct Panel<'a> {
    title: &'a str,
    y_range: (f64, f64),
    y_desc: &'a str,
    label: &'a str,
    colour: RGBColor,
    /// Values are fractions shown as percent.
    percent: bool,
}

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    p: &Panel<'_>,
    x_max: f64,
    points: impl Iterator<Item = (f64, f64)>,
    text: bool,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (y_min, y_max) = p.y_range;
    let mut chart = chart_builder(area, p.title, text)
        .margin(if text { 12 } else { 25 })
        .margin_right(25)
        .build_cartesian_2d(0.0..x_max, y_min..y_max)?;
    // Decimals enough to tell the ticks (about six) apart.
    let step = (y_max - y_min) / 6.0;
    let decimals = (-step.log10().floor()).clamp(0.0, 6.0) as usize;
    let y_label = |y: &f64| {
        if p.percent {
            format!("{:.0}", 100.0 * y)
        } else {
            format!("{y:.decimals$}")
        }
    };
    draw_curve_axes(&mut chart, 6, &y_label, ("episode", p.y_desc))?;
    let axes = vec![(0.0, y_max), (0.0, y_min), (x_max, y_min)];
    chart.draw_series(std::iter::once(PathElement::new(
        axes,
        BLACK.stroke_width(2),
    )))?;
    let style = p.colour.stroke_width(2);
    chart
        .draw_series(LineSeries::new(points, style))?
        .label(p.label)
        .legend(move |c| legend_line(c, style));
    draw_legend(&mut chart, SeriesLabelPosition::LowerRight, text)
}

/// The greedy move of a primitive policy at `c` (task 1 and 3 towards `goal`, task 3 with
/// the zones of `map`).
fn greedy_move(policy: &Policy, map: &GridMap, c: Cell, goal: Cell) -> Option<(i32, i32)> {
    let enc = &policy.header.state_encoding;
    let s = enc.state(policy.header.task, c, Some(goal), || {
        SonarZones::of_map(map, c)
    })?;
    let a = policy.greedy_action(s)?;
    let act = &policy.header.actions[a];
    Some((act.dm, act.dn))
}

/// Policy map. Task 2 on its map and goal; task 1 on an empty arena towards the report's
/// (1250, 1250) mm goal; task 3 (both kinds) on a seeded random map with 20 % obstacles,
/// towards its goal; for options policies (20 × 20) the navigator's path from the farthest cell.
pub fn policy_map(path: &Path, policy: &Policy, map: &GridMap) -> Result<(), PlotError> {
    let scene = PolicyScene::new(policy, map);
    let text = plot_font::text_available();
    let legend = policy_legend(&scene);
    let size = map_figure_px(scene.plot_px(), legend.width_px(text), text);
    let root = BitMapBackend::new(path, size).into_drawing_area();
    let bounds = scene.map.bounds_m();
    draw_map_figure(&root, &scene.title, bounds, legend, text, |area| {
        draw_policy_map(&area.strip_coord_spec(), &scene)
    })
    .and_then(|()| root.present())
    .map_err(|e| err(path, e))
}

/// What a policy map shows: the policy on a map towards a goal.
struct PolicyScene<'a> {
    policy: &'a Policy,
    map: GridMap,
    goal: Cell,
    title: String,
    /// An options policy: the navigator's path instead of arrows.
    options: bool,
    /// Cell size [px].
    px: i32,
}

impl<'a> PolicyScene<'a> {
    fn new(policy: &'a Policy, map: &GridMap) -> PolicyScene<'a> {
        let h = &policy.header;
        let (map, goal, shown) = match h.task {
            Task::Task2 => (
                map.clone(),
                h.goal.unwrap_or(Cell::new(0, 0)),
                "training map and goal",
            ),
            Task::Task1 => {
                let m = GridMap::empty(h.grid.rows, h.grid.cols, h.grid.cell_size_m);
                let centre = Cell::new(h.grid.rows as i32 / 2, h.grid.cols as i32 / 2);
                let g = m.cell_at(1.25, 1.25).unwrap_or(centre);
                (m, g, "empty arena")
            }
            _ => {
                let mut rng = ChaCha8Rng::seed_from_u64(3);
                let size = if h.task == Task::Task3Options {
                    20
                } else {
                    h.grid.rows.min(40)
                };
                let case = random_case(size, h.grid.cell_size_m, 0.2, &mut rng);
                (case.map, case.goal, "random map, 20 % obstacles (seed 3)")
            }
        };
        let px = (720 / map.rows().max(map.cols())).clamp(6, 60) as i32;
        PolicyScene {
            policy,
            title: format!("Greedy policy, {}: {shown}", h.task.name()),
            options: h.task == Task::Task3Options,
            map,
            goal,
            px,
        }
    }

    fn plot_px(&self) -> (u32, u32) {
        let side = |cells: usize| (self.px * cells as i32) as u32;
        (side(self.map.cols()), side(self.map.rows()))
    }
}

/// The cells (`scene.px` pixels each, on `cells`), with the greedy arrows or, for options,
/// the navigator's path.
fn draw_policy_map<DB: DrawingBackend>(
    cells: &DrawingArea<DB, Shift>,
    scene: &PolicyScene<'_>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    draw_cells(cells, scene)?;
    if scene.options {
        draw_navigator_path(cells, scene)?;
    }
    Ok(())
}

/// The legend of a policy map.
fn policy_legend<'a, DB: DrawingBackend + 'a>(scene: &PolicyScene<'_>) -> MapLegend<'a, DB> {
    let mut legend = MapLegend::new();
    if scene.map.free_cells().len() < scene.map.rows() * scene.map.cols() {
        legend.entry("obstacle", |p| legend_square(p, BLACK));
    }
    legend.entry("goal", |p| legend_square(p, GOAL_GREEN));
    if scene.options {
        legend.entry("navigator path", |p| legend_line(p, BLUE.stroke_width(3)));
        legend.entry("start", |p| legend_dot(p, 6, BLUE));
    } else {
        legend.entry("greedy move", |(x, y)| {
            let (shaft, head) = arrow((x + 10, y), (1, 0), 26);
            EmptyElement::at((0, 0)) + shaft + head
        });
    }
    legend
}

const GOAL_GREEN: RGBColor = RGBColor(40, 170, 60);

/// The cells of the scene's map with the greedy arrows of a primitive policy.
fn draw_cells<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    scene: &PolicyScene<'_>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (policy, map, goal, px) = (scene.policy, &scene.map, scene.goal, scene.px);
    for m in 0..map.rows() as i32 {
        for n in 0..map.cols() as i32 {
            let c = Cell::new(m, n);
            let (x0, y0) = (n * px, m * px);
            let fill = if c == goal {
                GOAL_GREEN.filled()
            } else if map.is_occupied(c) {
                BLACK.filled()
            } else {
                WHITE.filled()
            };
            area.draw(&Rectangle::new([(x0, y0), (x0 + px, y0 + px)], fill))?;
            area.draw(&Rectangle::new(
                [(x0, y0), (x0 + px, y0 + px)],
                RGBColor(200, 200, 200),
            ))?;
            if map.is_occupied(c) || c == goal || scene.options {
                continue;
            }
            if let Some((dm, dn)) = greedy_move(policy, map, c, goal) {
                let (shaft, head) = arrow(cell_centre(c, px), (dn, dm), px);
                area.draw(&shaft)?;
                area.draw(&head)?;
            }
        }
    }
    Ok(())
}

fn cell_centre(c: Cell, px: i32) -> (i32, i32) {
    (c.n * px + px / 2, c.m * px + px / 2)
}

/// The navigator's path from the free cell farthest (by Dijkstra) from the goal.
fn draw_navigator_path<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    scene: &PolicyScene<'_>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (policy, map, goal, px) = (scene.policy, &scene.map, scene.goal, scene.px);
    let dist = map.distances_to(goal);
    let far = (0..dist.len())
        .filter(|&i| dist[i].is_finite())
        .max_by(|&a, &b| dist[a].total_cmp(&dist[b]))
        .map(|i| map.cell_of_index(i));
    let Some(start) = far else {
        return Ok(());
    };
    let mut nav = Navigator::new();
    let mut c = start;
    let mut pts = vec![cell_centre(c, px)];
    for _ in 0..4 * map.rows() * map.cols() {
        let here = c;
        let sensor = |dm: i32, dn: i32| map.is_occupied(here.offset(dm, dn));
        match nav.step(c, goal, &sensor, &mut |s| {
            policy.greedy_action(s).unwrap_or(0)
        }) {
            NavOutcome::Move { dm, dn, .. } => {
                c = c.offset(dm, dn);
                pts.push(cell_centre(c, px));
            }
            _ => break,
        }
    }
    area.draw(&PathElement::new(pts, BLUE.stroke_width(3)))?;
    area.draw(&Circle::new(cell_centre(start, px), px / 3, BLUE.filled()))
}

/// An arrow's shaft and head, in pixels.
type Arrow = (PathElement<(i32, i32)>, Polygon<(i32, i32)>);

/// An arrow through `(cx, cy)` along `(dx, dy)` sized for a cell of `px` pixels: shaft and head.
fn arrow((cx, cy): (i32, i32), (dx, dy): (i32, i32), px: i32) -> Arrow {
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
    (
        PathElement::new(vec![tail, tip], blue.stroke_width(2)),
        Polygon::new(vec![tip, left, right], blue.filled()),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::{TrainConfig, train};

    /// Width and height from a PNG's IHDR chunk (after checking the signature).
    fn png_size(path: &Path) -> (u32, u32) {
        let bytes = std::fs::read(path).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        let be =
            |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
        (be(16), be(20))
    }

    #[test]
    fn training_plots_are_written_with_room_for_text() {
        assert!(
            plot_font::text_available(),
            "DejaVu Sans is on this machine"
        );
        let mut cfg = TrainConfig::report_defaults(Task::Task1);
        cfg.episodes = 2_000;
        let outcome = train(&cfg, &mut |_, _, _, _| {}).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let map = GridMap::empty(10, 10, 0.5);
        let written = plot_training(&dir.path().join("t1.png"), &outcome, &map).unwrap();
        assert_eq!(png_size(&written[0]), (900, 600));
        // 10 × 10 cells of 60 px (the largest), with the title band, the axis labels and
        // the legend column.
        let scene = PolicyScene::new(&outcome.policy, &map);
        let legend_px = policy_legend::<BitMapBackend>(&scene).width_px(true);
        let with_text = map_figure_px((600, 600), legend_px, true);
        assert!(
            with_text.0 > 600 + 2 * plot_font::MARGIN_PX + 100,
            "{with_text:?}"
        );
        assert_eq!(png_size(&written[1]), with_text);
    }
}
