//! Learning-curve PNG: accuracy (wins / episodes) per bin of 10 episodes, one line per goal.
//! Drawn without text (the workspace's plotters has no bundled font): a frame, horizontal
//! grid lines at 0 %, 25 %, 50 %, 75 %, 100 %, a vertical tick every 10 % of the episodes;
//! each curve per 10 episodes (light, thin) and per 200 episodes (bold) on top.

use std::path::Path;

use plotters::prelude::*;

use crate::ArmError;

/// One curve: win flags per episode and its colour.
pub struct Curve<'a> {
    /// Win (true) or loss per episode, in order.
    pub wins: &'a [bool],
    /// Line colour.
    pub color: RGBColor,
}

/// Accuracy of each consecutive bin of `bin` episodes (a last partial bin included).
pub fn binned_accuracy(wins: &[bool], bin: usize) -> Vec<f64> {
    wins.chunks(bin.max(1))
        .map(|c| c.iter().filter(|w| **w).count() as f64 / c.len() as f64)
        .collect()
}

/// Writes the curves to `path` (PNG, `width_px` × `height_px`), accuracy per `bin` episodes.
pub fn write_learning_curves(
    path: &Path,
    curves: &[Curve<'_>],
    bin: usize,
    width_px: u32,
    height_px: u32,
) -> Result<(), ArmError> {
    let err = |e: String| ArmError::Plot {
        path: path.display().to_string(),
        reason: e,
    };
    let root = BitMapBackend::new(path, (width_px, height_px)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let margin = 20i32;
    let (w, h) = (width_px as i32 - 2 * margin, height_px as i32 - 2 * margin);
    let to_px = |fx: f64, fy: f64| {
        (
            margin + (fx * f64::from(w)).round() as i32,
            margin + ((1.0 - fy) * f64::from(h)).round() as i32,
        )
    };
    for k in 0..=4 {
        let y = f64::from(k) / 4.0;
        let style = if k == 0 || k == 4 {
            BLACK.stroke_width(2)
        } else {
            RGBColor(200, 200, 200).stroke_width(1)
        };
        root.draw(&PathElement::new(vec![to_px(0.0, y), to_px(1.0, y)], style))
            .map_err(|e| err(e.to_string()))?;
    }
    for k in 0..=10 {
        let x = f64::from(k) / 10.0;
        let (px, py) = to_px(x, 0.0);
        let style = if k == 0 || k == 10 {
            BLACK.stroke_width(2)
        } else {
            BLACK.stroke_width(1)
        };
        let top = if k == 0 || k == 10 {
            to_px(x, 1.0).1
        } else {
            py - 8
        };
        root.draw(&PathElement::new(vec![(px, py), (px, top)], style))
            .map_err(|e| err(e.to_string()))?;
    }
    let longest = curves
        .iter()
        .map(|c| c.wins.len())
        .max()
        .unwrap_or(0)
        .max(1);
    // Per `bin` episodes as a light thin line, and per 20 bins as a bold line on top.
    let light = |c: RGBColor| RGBColor(c.0 / 2 + 128, c.1 / 2 + 128, c.2 / 2 + 128);
    for (bin_episodes, bold) in [(bin.max(1), false), (bin.max(1) * 20, true)] {
        for curve in curves {
            let acc = binned_accuracy(curve.wins, bin_episodes);
            let pts: Vec<(i32, i32)> = acc
                .iter()
                .enumerate()
                .map(|(i, a)| {
                    let mid = (i * bin_episodes) as f64 + bin_episodes as f64 / 2.0;
                    to_px((mid / longest as f64).min(1.0), *a)
                })
                .collect();
            let style = if bold {
                curve.color.stroke_width(3)
            } else {
                light(curve.color).stroke_width(1)
            };
            root.draw(&PathElement::new(pts, style))
                .map_err(|e| err(e.to_string()))?;
        }
    }
    root.present().map_err(|e| err(e.to_string()))?;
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

    #[test]
    fn writes_a_png() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.png");
        let wins: Vec<bool> = (0..200).map(|i| i % 3 != 0 || i > 100).collect();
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
}
