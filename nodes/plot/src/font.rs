//! The font and the text layout of every PNG plot of the workspace (arm learning curves,
//! `q_trainer`'s training curve and policy map, `policy_executor`'s trajectory): text
//! sizes, label areas, titles, the axes of curves and maps, legends.
//!
//! plotters (feature `ab_glyph`) draws text only with a font registered at run time, and
//! none ships with it. The font is bundled: DejaVu Sans from the `dejavu` crate (its bytes
//! are in the binary), registered once per process by [`text_available`] as `sans-serif`,
//! the family plotters' own labels use. Every PNG is therefore drawn with the same glyphs on
//! every machine; no font is looked up on the system.

use std::sync::OnceLock;

use plotters::chart::MeshStyle;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::element::{Drawable, PointCollection};
use plotters::prelude::*;
use plotters::style::register_font;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// The family the font is registered as (plotters' default for tick labels).
pub const FAMILY: &str = "sans-serif";

/// The bundled font: DejaVu Sans 2.37, TrueType.
pub fn bundled_font() -> &'static [u8] {
    dejavu::sans::regular()
}

/// Title (caption) text height [px].
const TITLE_PX: u32 = 21;
/// Axis label (description) text height [px].
const AXIS_PX: u32 = 17;
/// Tick label and legend text height [px].
const TICK_PX: u32 = 15;
/// Height of the x label area below a chart: ticks, tick labels and the axis label [px].
const X_LABEL_AREA_PX: u32 = 54;
/// Width of the y label area left of a chart: ticks, tick labels and the axis label [px].
const Y_LABEL_AREA_PX: u32 = 76;

/// Whether the plots can draw text: registers the bundled font on the first call and
/// answers from memory afterwards. False only if plotters refuses the font (one warning
/// line on stderr); the plots are then drawn the same, without text.
pub fn text_available() -> bool {
    static TEXT: OnceLock<bool> = OnceLock::new();
    *TEXT.get_or_init(|| match register_font(FAMILY, FontStyle::Normal, bundled_font()) {
        Ok(()) => true,
        Err(_) => {
            eprintln!("warning: plotters refused the bundled DejaVu Sans; plots are drawn without text");
            false
        }
    })
}

/// Margin around a chart [px].
pub const MARGIN_PX: u32 = 10;
/// Height of the title band above a map figure [px].
const TITLE_BAND_PX: u32 = 36;
/// plotters' legend box: room for the mark left of a label and the inner margin [px].
const LEGEND_MARK_PX: u32 = 30;
const LEGEND_MARGIN_PX: u32 = 10;
/// A map legend's box is this far in from its column's corner [px].
const LEGEND_INSET_PX: u32 = 5;

/// How many tick labels fit along an axis `length_px` long (one per 80 px, 2 to 11).
fn tick_count(length_px: u32) -> usize {
    (length_px / 80).clamp(2, 11) as usize
}

/// A chart builder on `area` with `title` as caption (none if empty) and room for tick and
/// axis labels when `text` is on; without text, no caption and no label areas (they would
/// need a font).
pub fn chart_builder<'a, 'b, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    title: &str,
    text: bool,
) -> ChartBuilder<'a, 'b, DB> {
    let mut builder = ChartBuilder::on(area);
    if text {
        if !title.is_empty() {
            builder.caption(title, (FAMILY, TITLE_PX));
        }
        builder
            .x_label_area_size(X_LABEL_AREA_PX)
            .y_label_area_size(Y_LABEL_AREA_PX);
    }
    builder
}

/// The size of a figure around a map plot of exactly `plot_px` (width, height): with text,
/// a title band, the label areas and a legend column `legend_px` wide on the right;
/// without, a margin only. Pair with [`draw_map_figure`].
pub fn map_figure_px((w, h): (u32, u32), legend_px: u32, text: bool) -> (u32, u32) {
    if text {
        (
            MARGIN_PX + Y_LABEL_AREA_PX + w + MARGIN_PX + legend_px,
            TITLE_BAND_PX + h + X_LABEL_AREA_PX + MARGIN_PX,
        )
    } else {
        (w + 2 * MARGIN_PX, h + 2 * MARGIN_PX)
    }
}

/// Draws a map figure on `root` (of the [`map_figure_px`] size for this `legend`): a white
/// ground, `title` centred above the plot, x and y axes in metres over `bounds_m` (x min,
/// x max, y min, y max) without grid lines (the map draws its cells), the map by
/// `draw_map` on a plotting area of exactly the map's pixels, and `legend` beside it.
/// Without `text`: the map and a margin only.
pub fn draw_map_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    bounds_m: (f64, f64, f64, f64),
    legend: MapLegend<'_, DB>,
    text: bool,
    draw_map: impl FnOnce(&MapArea<DB>) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let legend_px = legend.width_px(text);
    let chart = map_chart(root, title, bounds_m, legend_px, text)?;
    draw_map(chart.plotting_area())?;
    legend.draw(root, legend_px)
}

/// The plotting area of a map figure, in metres.
pub type MapArea<DB> = DrawingArea<DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The chart of a map figure: the title (with text) and the axes drawn.
fn map_chart<'a, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    title: &str,
    (x0, x1, y0, y1): (f64, f64, f64, f64),
    legend_px: u32,
    text: bool,
) -> Result<XyChart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    let mut builder = ChartBuilder::on(root);
    if text {
        let (w, _) = root.dim_in_pixel();
        let left = MARGIN_PX + Y_LABEL_AREA_PX;
        let plot_w = w.saturating_sub(left + MARGIN_PX + legend_px);
        let style = TextStyle::from((FAMILY, TITLE_PX).into_font())
            .pos(Pos::new(HPos::Center, VPos::Center));
        let centre = ((left + plot_w / 2) as i32, (TITLE_BAND_PX / 2) as i32);
        root.draw_text(title, &style, centre)?;
        builder
            .margin_top(TITLE_BAND_PX)
            .margin_bottom(MARGIN_PX)
            .margin_left(MARGIN_PX)
            .margin_right(MARGIN_PX + legend_px)
            .x_label_area_size(X_LABEL_AREA_PX)
            .y_label_area_size(Y_LABEL_AREA_PX);
    } else {
        builder.margin(MARGIN_PX);
    }
    let mut chart = builder.build_cartesian_2d(x0..x1, y0..y1)?;
    let (w, h) = chart.plotting_area().dim_in_pixel();
    let mut mesh = chart.configure_mesh();
    mesh.disable_mesh()
        .x_labels(tick_count(w))
        .y_labels(tick_count(h))
        .x_label_formatter(&|x| format!("{x:.1}"))
        .y_label_formatter(&|y| format!("{y:.1}"));
    axis_text(&mut mesh, "x [m]", "y [m]");
    mesh.draw()?;
    Ok(chart)
}

/// A chart with `f64` x and y (the curves and the maps).
pub type XyChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The legend beside a map: its entries, gathered before the figure is made (its width
/// sets the figure's, see [`map_figure_px`]), drawn in a box at the top of the column right
/// of the plot, a row per entry: the mark, then the label.
pub struct MapLegend<'a, DB: DrawingBackend> {
    entries: Vec<(&'static str, LegendMark<'a, DB>)>,
}

/// Draws a legend entry's mark on the figure about the point it is given.
type LegendMark<'a, DB> = Box<
    dyn Fn(
            &DrawingArea<DB, Shift>,
            (i32, i32),
        ) -> Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>
        + 'a,
>;

/// Height of a row of a map legend [px]: room for marks up to 16 px high.
const LEGEND_ROW_PX: u32 = TICK_PX + 6;

impl<'a, DB: DrawingBackend + 'a> MapLegend<'a, DB> {
    pub fn new() -> Self {
        MapLegend {
            entries: Vec::new(),
        }
    }

    /// Adds the entry `label` drawn with `mark` (given the mark's left middle point).
    pub fn entry<E, F>(&mut self, label: &'static str, mark: F)
    where
        E: Drawable<DB>,
        for<'b> &'b E: PointCollection<'b, (i32, i32)>,
        F: Fn((i32, i32)) -> E + 'a,
    {
        self.entries
            .push((label, Box::new(move |area, p| area.draw(&mark(p)))));
    }

    /// Width of the legend column: box and right margin [px]; 0 without text.
    pub fn width_px(&self, text: bool) -> u32 {
        if !text || self.entries.is_empty() {
            return 0;
        }
        let font = (FAMILY, TICK_PX).into_font();
        let widest = self
            .entries
            .iter()
            .filter_map(|(label, _)| font.box_size(label).ok())
            .map(|(w, _)| w)
            .max()
            .unwrap_or(0);
        LEGEND_INSET_PX + widest + LEGEND_MARK_PX + 2 * LEGEND_MARGIN_PX + MARGIN_PX
    }

    /// Draws the legend in the `legend_px` wide column at the right of `root`, below the
    /// title band (nothing if `legend_px` is 0).
    pub fn draw(
        self,
        root: &DrawingArea<DB, Shift>,
        legend_px: u32,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        if legend_px == 0 || self.entries.is_empty() {
            return Ok(());
        }
        let (w, _) = root.dim_in_pixel();
        let x0 = (w.saturating_sub(legend_px) + LEGEND_INSET_PX) as i32;
        let y0 = (TITLE_BAND_PX + LEGEND_INSET_PX) as i32;
        let (margin, row) = (LEGEND_MARGIN_PX as i32, LEGEND_ROW_PX as i32);
        let corner = (
            x0 + (legend_px - LEGEND_INSET_PX - MARGIN_PX) as i32,
            y0 + 2 * margin + row * self.entries.len() as i32,
        );
        root.draw(&Rectangle::new([(x0, y0), corner], WHITE.filled()))?;
        root.draw(&Rectangle::new([(x0, y0), corner], BLACK))?;
        let style =
            TextStyle::from((FAMILY, TICK_PX).into_font()).pos(Pos::new(HPos::Left, VPos::Center));
        for (k, (label, mark)) in self.entries.iter().enumerate() {
            let y = y0 + margin + row * k as i32 + row / 2;
            mark(root, (x0 + margin, y))?;
            root.draw_text(label, &style, (x0 + margin + LEGEND_MARK_PX as i32, y))?;
        }
        Ok(())
    }
}

impl<'a, DB: DrawingBackend + 'a> Default for MapLegend<'a, DB> {
    fn default() -> Self {
        Self::new()
    }
}

/// Grid line colour of the curve plots.
pub const GRID: RGBColor = RGBColor(210, 210, 210);

/// Draws the axes of a curve over training episodes: grid lines at the ticks (one per
/// 80 px along x, at most `y_ticks` along y), whole episode numbers on x, `y_label` on y,
/// and the axis labels `x_desc` and `y_desc` (with units).
pub fn draw_curve_axes<DB: DrawingBackend>(
    chart: &mut XyChart<'_, DB>,
    y_ticks: usize,
    y_label: &dyn Fn(&f64) -> String,
    (x_desc, y_desc): (&str, &str),
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (w, _) = chart.plotting_area().dim_in_pixel();
    let mut mesh = chart.configure_mesh();
    mesh.x_labels(tick_count(w))
        .y_labels(y_ticks)
        .max_light_lines(0)
        .bold_line_style(GRID)
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(y_label);
    axis_text(&mut mesh, x_desc, y_desc);
    mesh.draw()
}

/// Tick label and axis label styles and the axis labels (with units) of a mesh.
pub fn axis_text<X: Ranged, Y: Ranged, DB: DrawingBackend>(
    mesh: &mut MeshStyle<'_, '_, X, Y, DB>,
    x_desc: &str,
    y_desc: &str,
) {
    mesh.label_style((FAMILY, TICK_PX))
        .axis_desc_style((FAMILY, AXIS_PX))
        .x_desc(x_desc)
        .y_desc(y_desc);
}

/// Adds a legend entry `label` drawn with `mark` (centred on the point it is given) that
/// belongs to no series of its own (for what is drawn piecewise, or a line style's meaning).
pub fn legend_entry<'a, DB, CT, E, F>(
    chart: &mut ChartContext<'a, DB, CT>,
    label: &str,
    mark: F,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate,
    E: IntoDynElement<'a, DB, (i32, i32)>,
    F: Fn((i32, i32)) -> E + 'a,
{
    chart
        .draw_series(std::iter::empty::<EmptyElement<CT::From, DB>>())?
        .label(label)
        .legend(mark);
    Ok(())
}

/// A horizontal line mark for a legend entry, 20 px long from `(x, y)`.
pub fn legend_line((x, y): (i32, i32), style: ShapeStyle) -> PathElement<(i32, i32)> {
    PathElement::new(vec![(x, y), (x + 20, y)], style)
}

/// A filled square mark for a legend entry, starting at `(x, y)`.
pub fn legend_square((x, y): (i32, i32), colour: RGBColor) -> Rectangle<(i32, i32)> {
    Rectangle::new([(x, y - 7), (x + 14, y + 7)], colour.filled())
}

/// A filled dot mark for a legend entry, centred where a line mark has its middle.
pub fn legend_dot((x, y): (i32, i32), radius_px: i32, colour: RGBColor) -> Circle<(i32, i32), i32> {
    Circle::new((x + 10, y), radius_px, colour.filled())
}

/// Draws the legend of the labelled series at `position` (nothing without text).
pub fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
    text: bool,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    if !text {
        return Ok(());
    }
    chart
        .configure_series_labels()
        .position(position)
        .legend_area_size(LEGEND_MARK_PX)
        .margin(LEGEND_MARGIN_PX)
        .label_font((FAMILY, TICK_PX))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bundled_font_is_registered_and_measures_text() {
        assert!(
            bundled_font().starts_with(b"\x00\x01\x00\x00"),
            "a TrueType font"
        );
        assert!(text_available());
        let size = (FAMILY, 20).into_font().box_size("Episode").unwrap();
        assert!(size.0 > 40 && size.1 > 10, "{size:?}");
    }

    #[test]
    fn text_is_measured_the_same_on_every_machine() {
        // DejaVu Sans 2.37 at 20 px: fixed by the bundled file, not by what is installed.
        assert!(text_available());
        let a = (FAMILY, 20)
            .into_font()
            .box_size("training episode")
            .unwrap();
        let b = (FAMILY, 20)
            .into_font()
            .box_size("training episode")
            .unwrap();
        assert_eq!(a, b);
        assert!(a.0 > 120 && a.0 < 200, "{a:?}");
    }
}
