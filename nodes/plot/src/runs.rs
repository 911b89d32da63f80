//! Learning runs against wall-clock time: the return of every episode (top) and the success
//! rate of the last 100 episodes (bottom), one colour per run, on a shared logarithmic time
//! axis. Made for a run learnt online through DDS beside the same task learnt on the model
//! (issue 14): the model's run takes milliseconds, the online one minutes, so a linear axis
//! would show one of them as a vertical line. Each panel has a title or label, axes with
//! units, grid lines and a legend; the text is the bundled font's ([`crate::font`]).

use std::path::Path;

use plotters::coord::Shift;
use plotters::coord::combinators::LogCoord;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::PlotError;
use crate::font::{
    GRID, axis_text, chart_builder, draw_legend, legend_entry, legend_line, text_available,
};

/// One episode of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunPoint {
    /// Wall-clock time since the run started, at the episode's end [s].
    pub wall_s: f64,
    /// Undiscounted return of the episode.
    pub episode_return: f64,
    /// Share of the last (up to) 100 episodes that reached the goal, in [0, 1].
    pub success_rate: f64,
}

/// One run: its episodes, legend name and colour.
pub struct Run<'a> {
    /// Legend name.
    pub label: &'a str,
    /// Line colour.
    pub color: RGBColor,
    /// Its episodes, in order (wall time not decreasing).
    pub points: &'a [RunPoint],
}

/// Episodes averaged by the bold return line.
pub const RETURN_WINDOW: usize = 25;

/// The earliest time the axis shows [s]: a model run's first episodes end within
/// microseconds, which a log axis would stretch over decades.
const EARLIEST_S: f64 = 1e-3;

/// Why runs cannot be drawn: said before anything is written.
#[derive(Debug, PartialEq, thiserror::Error)]
pub enum RunsError {
    /// Nothing to draw.
    #[error("no run has an episode to plot")]
    Empty,
    /// A value that is not a number, or a time going back.
    #[error("run \"{run}\", episode {episode}: {what}")]
    Bad {
        /// The run's label.
        run: String,
        /// The episode's index (from 0).
        episode: usize,
        /// What is wrong.
        what: String,
    },
}

/// Checks every point of every run: finite values, a success rate in [0, 1], wall time
/// ≥ 0 and not decreasing.
pub fn check_runs(runs: &[Run<'_>]) -> Result<(), RunsError> {
    if runs.iter().all(|r| r.points.is_empty()) {
        return Err(RunsError::Empty);
    }
    for r in runs {
        let mut last = 0.0;
        for (episode, p) in r.points.iter().enumerate() {
            let bad = |what: String| RunsError::Bad {
                run: r.label.to_owned(),
                episode,
                what,
            };
            if !(p.wall_s.is_finite() && p.wall_s >= 0.0) {
                return Err(bad(format!("wall time {} s is not a time", p.wall_s)));
            }
            if p.wall_s < last {
                return Err(bad(format!(
                    "wall time {} s is before the episode before's {last} s",
                    p.wall_s
                )));
            }
            if !p.episode_return.is_finite() {
                return Err(bad(format!("return {} is not finite", p.episode_return)));
            }
            if !(0.0..=1.0).contains(&p.success_rate) {
                return Err(bad(format!(
                    "success rate {} is not in [0, 1]",
                    p.success_rate
                )));
            }
            last = p.wall_s;
        }
    }
    Ok(())
}

/// Mean return of the `window` episodes up to and including each one.
pub fn running_mean(points: &[RunPoint], window: usize) -> Vec<f64> {
    let window = window.max(1);
    let mut sum = 0.0;
    points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            sum += p.episode_return;
            if i >= window {
                sum -= points[i - window].episode_return;
            }
            sum / (i + 1).min(window) as f64
        })
        .collect()
}

/// Writes `runs` to `path` (PNG, `width_px` × `height_px`) under `title`.
pub fn write_runs(
    path: &Path,
    runs: &[Run<'_>],
    title: &str,
    width_px: u32,
    height_px: u32,
) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    check_runs(runs)?;
    let root = BitMapBackend::new(path, (width_px, height_px)).into_drawing_area();
    draw(&root, runs, title, text_available())
        .and_then(|()| root.present())
        .map_err(|e| PlotError {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
    Ok(())
}

/// The time axis: from the earliest episode end (not before [`EARLIEST_S`]) to the latest,
/// widened to whole decades.
fn time_range(runs: &[Run<'_>]) -> (f64, f64) {
    let times = runs.iter().flat_map(|r| r.points.iter().map(|p| p.wall_s));
    let lo = times.clone().fold(f64::INFINITY, f64::min).max(EARLIEST_S);
    let hi = times.fold(0.0, f64::max).max(lo * 10.0);
    (
        10f64.powf(lo.log10().floor()),
        10f64.powf(hi.log10().ceil()),
    )
}

/// A time tick label: whole seconds from 1 s on, else the decimal needed (0.01, 0.001).
fn seconds_label(x: &f64) -> String {
    if *x >= 1.0 {
        format!("{x:.0}")
    } else {
        let digits = (-x.log10()).ceil().max(0.0) as usize;
        format!("{x:.digits$}")
    }
}

/// A chart over wall time (log scale) of the value on y.
type TimeChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<LogCoord<f64>, RangedCoordf64>>;

/// Grid lines at the ticks (decades on x, at most `y_ticks` on y) and, with text, the axes'
/// tick labels and descriptions (wall time on x, `y_desc` on y).
fn draw_time_mesh<DB: DrawingBackend>(
    chart: &mut TimeChart<'_, DB>,
    y_desc: &str,
    y_ticks: usize,
    with_text: bool,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let mut mesh = chart.configure_mesh();
    mesh.max_light_lines(0)
        .y_labels(y_ticks)
        .bold_line_style(GRID)
        .x_label_formatter(&seconds_label)
        .y_label_formatter(&|y| format!("{y:.0}"));
    if with_text {
        axis_text(
            &mut mesh,
            "wall-clock time since the run started [s], log scale",
            y_desc,
        );
    }
    mesh.draw()
}

/// A run's bold line through `points`, named in the legend; a run of one episode is a dot
/// (a line needs two points).
fn draw_run_line<DB: DrawingBackend>(
    chart: &mut TimeChart<'_, DB>,
    run: &Run<'_>,
    points: &[(f64, f64)],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let style = run.color.stroke_width(3);
    chart
        .draw_series(LineSeries::new(points.iter().copied(), style))?
        .label(run.label)
        .legend(move |p| legend_line(p, style));
    if let [one] = points {
        chart.draw_series(std::iter::once(Circle::new(*one, 5, run.color.filled())))?;
    }
    Ok(())
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    runs: &[Run<'_>],
    title: &str,
    with_text: bool,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(root.dim_in_pixel().1 / 2);
    let (t0, t1) = time_range(runs);
    let light = |c: RGBColor| RGBColor(c.0 / 2 + 128, c.1 / 2 + 128, c.2 / 2 + 128);

    // Top: the return of every episode (light) and its running mean (bold).
    let returns = runs
        .iter()
        .flat_map(|r| r.points.iter().map(|p| p.episode_return));
    let r_lo = returns.clone().fold(f64::INFINITY, f64::min);
    let r_hi = returns.fold(f64::NEG_INFINITY, f64::max);
    let pad = ((r_hi - r_lo) * 0.05).max(0.5);
    let mut builder = chart_builder(&top, title, with_text);
    builder.margin(10).margin_right(28);
    let mut chart = builder.build_cartesian_2d((t0..t1).log_scale(), (r_lo - pad)..(r_hi + pad))?;
    draw_time_mesh(&mut chart, "episode return (sum of rewards)", 10, with_text)?;
    for r in runs {
        let at = |i: usize| r.points[i].wall_s.max(t0);
        chart.draw_series(LineSeries::new(
            (0..r.points.len()).map(|i| (at(i), r.points[i].episode_return)),
            light(r.color).stroke_width(1),
        ))?;
        let mean = running_mean(r.points, RETURN_WINDOW);
        let line: Vec<(f64, f64)> = mean.iter().enumerate().map(|(i, m)| (at(i), *m)).collect();
        draw_run_line(&mut chart, r, &line)?;
    }
    legend_entry(&mut chart, "thin: each episode", |p| {
        legend_line(p, RGBColor(150, 150, 150).stroke_width(1))
    })?;
    legend_entry(
        &mut chart,
        &format!("bold: mean of the last {RETURN_WINDOW}"),
        |p| legend_line(p, RGBColor(100, 100, 100).stroke_width(3)),
    )?;
    // A model run ends within milliseconds near its best return (upper left); an online
    // run's first episodes end after seconds (low, right of the middle): the lower left is
    // where curves are not.
    draw_legend(&mut chart, SeriesLabelPosition::LowerLeft, with_text)?;

    // Bottom: the success rate of the last 100 episodes.
    let mut builder = chart_builder(&bottom, "", with_text);
    builder.margin(10).margin_right(28);
    let mut chart = builder.build_cartesian_2d((t0..t1).log_scale(), 0.0..100.0)?;
    draw_time_mesh(&mut chart, "success, last 100 episodes [%]", 5, with_text)?;
    for r in runs {
        let line: Vec<(f64, f64)> = r
            .points
            .iter()
            .map(|p| (p.wall_s.max(t0), 100.0 * p.success_rate))
            .collect();
        draw_run_line(&mut chart, r, &line)?;
    }
    // The model's curve rises at the left edge, the online one right of the middle.
    draw_legend(&mut chart, SeriesLabelPosition::LowerMiddle, with_text)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(n: usize, dt_s: f64) -> Vec<RunPoint> {
        (0..n)
            .map(|i| RunPoint {
                wall_s: dt_s * (i + 1) as f64,
                episode_return: -((n - i) as f64),
                success_rate: i as f64 / n as f64,
            })
            .collect()
    }

    #[test]
    fn the_running_mean_covers_the_episodes_so_far_then_the_window() {
        let p = run(4, 1.0); // returns −4, −3, −2, −1
        assert_eq!(running_mean(&p, 2), vec![-4.0, -3.5, -2.5, -1.5]);
        assert_eq!(running_mean(&p, 10), vec![-4.0, -3.5, -3.0, -2.5]);
    }

    #[test]
    fn the_time_axis_spans_whole_decades_from_a_millisecond_on() {
        let a = run(10, 1e-6);
        let b = run(10, 30.0);
        let runs = [
            Run {
                label: "model",
                color: RED,
                points: &a,
            },
            Run {
                label: "online",
                color: BLUE,
                points: &b,
            },
        ];
        assert_eq!(time_range(&runs), (1e-3, 1e3));
        assert_eq!(seconds_label(&0.01), "0.01");
        assert_eq!(seconds_label(&100.0), "100");
    }

    #[test]
    fn bad_points_are_refused_with_the_run_and_episode() {
        let mut p = run(3, 1.0);
        p[1].episode_return = f64::NAN;
        let runs = [Run {
            label: "online",
            color: BLUE,
            points: &p,
        }];
        let e = check_runs(&runs).unwrap_err().to_string();
        assert_eq!(e, "run \"online\", episode 1: return NaN is not finite");
        let mut p = run(3, 1.0);
        p[2].wall_s = 0.5;
        let runs = [Run {
            label: "m",
            color: BLUE,
            points: &p,
        }];
        assert!(
            check_runs(&runs)
                .unwrap_err()
                .to_string()
                .contains("episode 2: wall time 0.5 s is before")
        );
        assert_eq!(check_runs(&[]), Err(RunsError::Empty));
    }

    #[test]
    fn a_run_of_one_episode_is_drawn_as_a_dot_on_both_panels() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("one.png");
        let p = run(1, 5.0);
        let colour = RGBColor(30, 160, 30);
        let runs = [Run {
            label: "one",
            color: colour,
            points: &p,
        }];
        write_runs(&path, &runs, "one episode", 600, 600).unwrap();
        let pic = image::open(&path).unwrap().to_rgb8();
        for (y0, y1) in [(0, 300), (300, 600)] {
            let n = (y0..y1)
                .flat_map(|y| (0..600).map(move |x| (x, y)))
                .filter(|&(x, y)| pic.get_pixel(x, y).0 == [30, 160, 30])
                .count();
            // The dot (≈ 80 px) besides the legend's line mark (≈ 60 px).
            assert!(n > 100, "rows {y0}..{y1}: {n} pixels");
        }
    }

    #[test]
    fn both_runs_are_drawn_in_their_colours_on_both_panels() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("runs.png");
        let a = run(300, 1e-4);
        let b = run(60, 2.0);
        let runs = [
            Run {
                label: "model",
                color: RGBColor(200, 30, 30),
                points: &a,
            },
            Run {
                label: "online",
                color: RGBColor(30, 30, 200),
                points: &b,
            },
        ];
        write_runs(&path, &runs, "task 1 online beside the model", 900, 700).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert!(bytes.starts_with(b"\x89PNG"), "a PNG");
        // Decode it (the image crate plotters encodes with) and count each colour per panel.
        let pic = image::load_from_memory(&bytes).unwrap().to_rgb8();
        assert_eq!(pic.dimensions(), (900, 700));
        for (colour, name) in [([200u8, 30, 30], "model"), ([30, 30, 200], "online")] {
            for (y0, y1, panel) in [(0, 350, "top"), (350, 700, "bottom")] {
                let n = (y0..y1)
                    .flat_map(|y| (0..900).map(move |x| (x, y)))
                    .filter(|&(x, y)| pic.get_pixel(x, y).0 == colour)
                    .count();
                assert!(n > 200, "{name} on the {panel} panel: {n} pixels");
            }
        }
    }
}
