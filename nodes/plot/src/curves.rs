//! Learning-curve PNG: accuracy (wins / episodes) per bin of 10 episodes, one line per goal,
//! drawn like a matplotlib figure: a title, the axes labelled "training episode" and
//! "accuracy [%]" with tick labels, horizontal grid lines at 0 %, 25 %, 50 %, 75 %, 100 %,
//! light vertical grid lines at the episode ticks, a frame, and a legend. Each curve is drawn
//! per 10 episodes (light, thin) and per 200 episodes (bold) on top. The text needs the font
//! of [`crate::font`] (bundled).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::PlotError;
use crate::font::{
    self as plot_font, XyChart, chart_builder, draw_curve_axes, draw_legend, legend_entry,
    legend_line,
};

/// One curve: win flags per episode and its colour.
pub struct Curve<'a> {
    /// Win (true) or loss per episode, in order.
    pub wins: &'a [bool],
    /// Line colour.
    pub color: RGBColor,
}

/// The words of a learning-curve plot.
pub struct CurveText<'a> {
    /// The title above the plot.
    pub title: &'a str,
    /// The legend names of the curves, in the order of the curves (a curve without a name
    /// has no legend entry of its own).
    pub labels: &'a [&'a str],
}

/// The title [`write_learning_curves`] gives its plot.
pub const DEFAULT_TITLE: &str = "Arm learning curves: training accuracy";

/// Accuracy of each consecutive bin of `bin` episodes (a last partial bin included).
pub fn binned_accuracy(wins: &[bool], bin: usize) -> Vec<f64> {
    wins.chunks(bin.max(1))
        .map(|c| c.iter().filter(|w| **w).count() as f64 / c.len() as f64)
        .collect()
}

/// Writes the curves to `path` (PNG, `width_px` × `height_px`), accuracy per `bin` episodes,
/// titled [`DEFAULT_TITLE`], without curve names in the legend.
pub fn write_learning_curves(
    path: &Path,
    curves: &[Curve<'_>],
    bin: usize,
    width_px: u32,
    height_px: u32,
) -> Result<(), PlotError> {
    let text = CurveText {
        title: DEFAULT_TITLE,
        labels: &[],
    };
    write_labelled_learning_curves(path, curves, &text, bin, width_px, height_px)
}

/// [`write_learning_curves`] with a title and curve names of the caller's.
pub fn write_labelled_learning_curves(
    path: &Path,
    curves: &[Curve<'_>],
    text: &CurveText<'_>,
    bin: usize,
    width_px: u32,
    height_px: u32,
) -> Result<(), PlotError> {
    let root = BitMapBackend::new(path, (width_px, height_px)).into_drawing_area();
    draw(&root, curves, text, bin, plot_font::text_available())
        .and_then(|()| root.present())
        .map_err(|e| PlotError {
            path: path.display().to_string(),
            reason: e.to_string(),
        })
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    curves: &[Curve<'_>],
    text: &CurveText<'_>,
    bin: usize,
    with_text: bool,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let longest = curves
        .iter()
        .map(|c| c.wins.len())
        .max()
        .unwrap_or(0)
        .max(1) as f64;
    let mut builder = chart_builder(root, text.title, with_text);
    if with_text {
        // Room on the right for half of the last episode tick label.
        builder.margin(10).margin_right(28);
    } else {
        builder.margin(20);
    }
    // y in quarters (0…4): plotters puts ticks at 1, 2 or 5 × 10ⁿ, which on this scale
    // are 0 %, 25 %, 50 %, 75 % and 100 %.
    let mut chart = builder.build_cartesian_2d(0.0..longest, 0.0..4.0)?;
    let quarters = |q: &f64| format!("{:.0}", 25.0 * q);
    let descs = ("training episode", "accuracy (wins / episodes) [%]");
    draw_curve_axes(&mut chart, 5, &quarters, descs)?;
    chart.draw_series(std::iter::once(Rectangle::new(
        [(0.0, 0.0), (longest, 4.0)],
        BLACK.stroke_width(2),
    )))?;
    draw_curves(&mut chart, curves, text.labels, bin.max(1), longest)?;
    // Early in training the accuracy is low: the upper left is where curves are not.
    draw_legend(&mut chart, SeriesLabelPosition::UpperLeft, with_text)
}

/// Each curve per `bin` episodes as a light thin line and per 20 bins as a bold line on
/// top (named by `labels` in the legend), and legend entries for what thin and bold mean.
fn draw_curves<'a, DB: DrawingBackend + 'a>(
    chart: &mut XyChart<'a, DB>,
    curves: &[Curve<'_>],
    labels: &[&str],
    bin: usize,
    longest: f64,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let light = |c: RGBColor| RGBColor(c.0 / 2 + 128, c.1 / 2 + 128, c.2 / 2 + 128);
    for (bin_episodes, bold) in [(bin, false), (bin * 20, true)] {
        for (i, curve) in curves.iter().enumerate() {
            let acc = binned_accuracy(curve.wins, bin_episodes);
            let pts = acc.iter().enumerate().map(|(k, a)| {
                let mid = (k * bin_episodes) as f64 + bin_episodes as f64 / 2.0;
                (mid.min(longest), 4.0 * a)
            });
            let style = if bold {
                curve.color.stroke_width(3)
            } else {
                light(curve.color).stroke_width(1)
            };
            let series = chart.draw_series(LineSeries::new(pts, style))?;
            if let (true, Some(label)) = (bold, labels.get(i)) {
                series.label(*label).legend(move |p| legend_line(p, style));
            }
        }
    }
    // What thin and bold mean, in the colour of a single curve (grey for several).
    let key = match curves {
        [one] => one.color,
        _ => RGBColor(90, 90, 90),
    };
    for (bin_episodes, style) in [
        (bin, light(key).stroke_width(1)),
        (bin * 20, key.stroke_width(3)),
    ] {
        let label = format!("per {bin_episodes} episodes");
        legend_entry(chart, &label, move |p| legend_line(p, style))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_of_ten() {
        let mut wins = vec![false; 10];
        wins.extend(vec![true; 10]);
        wins.extend([true, false]);
        assert_eq!(binned_accuracy(&wins, 10), vec![0.0, 1.0, 0.5]);
    }

    fn sample_wins() -> Vec<bool> {
        (0..200).map(|i| i % 3 != 0 || i > 100).collect()
    }

    #[test]
    fn writes_a_png() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.png");
        let wins = sample_wins();
        write_learning_curves(
            &path,
            &[Curve {
                wins: &wins,
                color: BLUE,
            }],
            10,
            320,
            200,
        )
        .unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
    }

    /// Renders two labelled curves into an RGB buffer of `w` × `h`.
    fn render(with_text: bool, (w, h): (u32, u32)) -> Vec<u8> {
        let wins = sample_wins();
        let losses = vec![false; 150];
        let curves = [
            Curve {
                wins: &wins,
                color: BLUE,
            },
            Curve {
                wins: &losses,
                color: RED,
            },
        ];
        let text = CurveText {
            title: "Arm learning curves of two goals",
            labels: &["any part", "gripper"],
        };
        let mut rgb = vec![0u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
            draw(&root, &curves, &text, 10, with_text).unwrap();
            root.present().unwrap();
        }
        rgb
    }

    /// Dark (text or frame) pixels in rows `rows` of an RGB buffer `w` pixels wide.
    fn dark_pixels(rgb: &[u8], w: u32, rows: std::ops::Range<u32>) -> usize {
        let row_bytes = 3 * w as usize;
        rgb[rows.start as usize * row_bytes..rows.end as usize * row_bytes]
            .chunks(3)
            .filter(|p| p.iter().all(|c| *c < 100))
            .count()
    }

    #[test]
    fn the_title_is_drawn_with_the_font_and_left_out_without() {
        assert!(
            plot_font::text_available(),
            "DejaVu Sans is on this machine"
        );
        let size = (640, 400);
        // The top 18 rows hold the title only (the frame starts below the 20 px margin
        // without text, below the caption with it).
        let with = dark_pixels(&render(true, size), size.0, 0..18);
        let without = dark_pixels(&render(false, size), size.0, 0..18);
        assert_eq!(without, 0);
        assert!(with > 100, "{with} dark pixels in the title band");
    }
}
