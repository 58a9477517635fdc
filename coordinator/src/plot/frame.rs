//! What every figure shares: text sizes, colours, the chart of a cost over
//! a count (generations, evaluations) with its own ticks, the framed
//! plotting area, the legend beside it and writing the SVG.

use std::error::Error;
use std::path::Path;

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::axis::{count_ticks, CostAxis, Tick};
use super::inspect::{Rect, CHAR_EM};
use crate::input::write_atomically;
use crate::RunError;

pub(crate) type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;
pub(crate) type Drawn = Result<(), Box<dyn Error>>;

/// plotters' SVG backend writes `font-size = size / 1.24`.
const SVG_FONT_SCALE: f64 = 1.24;

/// Text sizes in SVG px (all at least 12, so a figure reads at its size).
pub const TITLE_PX: f64 = 19.0;
pub const AXIS_TITLE_PX: f64 = 16.0;
pub const TICK_PX: f64 = 14.0;
pub const LEGEND_PX: f64 = 14.0;
pub const NOTE_PX: f64 = 13.0;

pub const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// See [`super::inspect::FRAME_STROKE`] and [`super::inspect::LEGEND_STROKE`].
const FRAME: RGBColor = RGBColor(0, 0, 0);
const LEGEND_BORDER: RGBColor = RGBColor(0x60, 0x60, 0x60);
const GRID: RGBColor = RGBColor(210, 210, 210);
const MINOR_GRID: RGBColor = RGBColor(238, 238, 238);
/// Opacity of a shaded band.
pub const BAND_OPACITY: f64 = 0.22;

/// A sans-serif font of `px` SVG pixels, black.
pub(crate) fn font(px: f64) -> TextStyle<'static> {
    TextStyle::from(("sans-serif", px * SVG_FONT_SCALE).into_font()).color(&BLACK)
}

/// `font(px)` anchored at its left end, vertically centred.
pub(crate) fn left_font(px: f64) -> TextStyle<'static> {
    font(px).pos(Pos::new(HPos::Left, VPos::Center))
}

/// An upper estimate of the width of `text` at `px`.
pub(crate) fn text_width(text: &str, px: f64) -> i32 {
    (text.chars().count() as f64 * CHAR_EM * px).ceil() as i32
}

/// Draws into an SVG of `size` px and returns its text; `what` names the
/// figure in an error.
pub(crate) fn render(what: &str, size: (u32, u32), draw: impl FnOnce(&Area) -> Drawn) -> Result<String, RunError> {
    let mut out = String::new();
    let drawn: Drawn = (|| {
        let root = SVGBackend::with_string(&mut out, size).into_drawing_area();
        root.fill(&WHITE)?;
        draw(&root)?;
        root.present()?;
        Ok(())
    })();
    drawn.map_err(|e| RunError::failed(format!("cannot draw {what}: {e}")))?;
    Ok(out)
}

/// Writes a rendered figure (atomically: a reader never sees half of it).
pub(crate) fn write_svg(path: &Path, svg: &str) -> Result<(), RunError> {
    write_atomically(path, svg.as_bytes()).map_err(RunError::io(format!("cannot write {}", path.display())))
}

/// How an entry of a legend is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mark {
    Line {
        colour: RGBColor,
        dashed: bool,
    },
    /// A shaded band with its line (median and interquartile range).
    Band {
        colour: RGBColor,
    },
    Dot {
        colour: RGBColor,
    },
    Ring {
        colour: RGBColor,
    },
    Plus {
        colour: RGBColor,
    },
    Triangle {
        colour: RGBColor,
    },
    DashedRing {
        colour: RGBColor,
    },
    /// No mark: a line of explanation.
    Note,
}

#[derive(Debug, Clone, PartialEq)]
pub struct LegendEntry {
    pub label: String,
    pub mark: Mark,
}

impl LegendEntry {
    pub fn new(label: impl Into<String>, mark: Mark) -> LegendEntry {
        LegendEntry {
            label: label.into(),
            mark,
        }
    }
}

const LEGEND_PAD: i32 = 10;
const SWATCH: i32 = 30;
const SWATCH_GAP: i32 = 8;
const ROW: i32 = (LEGEND_PX * 1.75) as i32;

/// Width and height of the legend of `entries`.
pub(crate) fn legend_size(entries: &[LegendEntry]) -> (i32, i32) {
    let text = entries
        .iter()
        .map(|e| {
            let px = if e.mark == Mark::Note { NOTE_PX } else { LEGEND_PX };
            let indent = if e.mark == Mark::Note { 0 } else { SWATCH + SWATCH_GAP };
            indent + text_width(&e.label, px)
        })
        .max()
        .unwrap_or(0);
    (2 * LEGEND_PAD + text, 2 * LEGEND_PAD + ROW * entries.len() as i32)
}

/// Draws `mark` centred on `(x, y)` (px), `half` px to either side.
pub(crate) fn draw_mark(root: &Area, mark: Mark, (x, y): (i32, i32), half: i32) -> Drawn {
    let line = |colour: RGBColor| colour.stroke_width(3);
    match mark {
        Mark::Line { colour, dashed: false } => {
            root.draw(&PathElement::new(vec![(x - half, y), (x + half, y)], line(colour)))?
        }
        Mark::Line { colour, dashed: true } => root.draw(&DashedPathElement::new(
            vec![(x - half, y), (x + half, y)],
            7,
            4,
            line(colour),
        ))?,
        Mark::Band { colour } => {
            root.draw(&Rectangle::new(
                [(x - half, y - 8), (x + half, y + 8)],
                colour.mix(BAND_OPACITY).filled(),
            ))?;
            root.draw(&PathElement::new(vec![(x - half, y), (x + half, y)], line(colour)))?;
        }
        Mark::Dot { colour } => root.draw(&Circle::new((x, y), 5, colour.filled()))?,
        Mark::Ring { colour } => root.draw(&Circle::new((x, y), 6, colour.stroke_width(2)))?,
        Mark::Plus { colour } => {
            root.draw(&PathElement::new(vec![(x - 8, y), (x + 8, y)], colour.stroke_width(2)))?;
            root.draw(&PathElement::new(vec![(x, y - 8), (x, y + 8)], colour.stroke_width(2)))?;
        }
        Mark::Triangle { colour } => root.draw(&TriangleMarker::new((x, y), 8, colour.filled()))?,
        Mark::DashedRing { colour } => {
            let ring: Vec<(i32, i32)> = (0..=24)
                .map(|i| {
                    let a = std::f64::consts::TAU * i as f64 / 24.0;
                    (x + (8.0 * a.cos()).round() as i32, y + (8.0 * a.sin()).round() as i32)
                })
                .collect();
            root.draw(&DashedPathElement::new(ring, 4, 3, colour.stroke_width(2)))?
        }
        Mark::Note => {}
    }
    Ok(())
}

/// Draws the legend of `entries` with its top-left corner at `at` (px)
/// and returns its box.
pub(crate) fn draw_legend(root: &Area, at: (i32, i32), entries: &[LegendEntry]) -> Result<Rect, Box<dyn Error>> {
    let (w, h) = legend_size(entries);
    let (x0, y0) = at;
    root.draw(&Rectangle::new([(x0, y0), (x0 + w, y0 + h)], WHITE.filled()))?;
    root.draw(&Rectangle::new(
        [(x0, y0), (x0 + w, y0 + h)],
        LEGEND_BORDER.stroke_width(1),
    ))?;
    for (i, entry) in entries.iter().enumerate() {
        let y = y0 + LEGEND_PAD + ROW * i as i32 + ROW / 2;
        let x = x0 + LEGEND_PAD;
        if entry.mark == Mark::Note {
            root.draw(&Text::new(entry.label.clone(), (x, y), left_font(NOTE_PX)))?;
        } else {
            draw_mark(root, entry.mark, (x + SWATCH / 2, y), SWATCH / 2)?;
            root.draw(&Text::new(
                entry.label.clone(),
                (x + SWATCH + SWATCH_GAP, y),
                left_font(LEGEND_PX),
            ))?;
        }
    }
    Ok(Rect::new(x0 as f64, y0 as f64, (x0 + w) as f64, (y0 + h) as f64))
}

/// The frame of a plotting area (pixel range as plotters gives it).
pub(crate) fn frame_of(range: (std::ops::Range<i32>, std::ops::Range<i32>)) -> [(i32, i32); 2] {
    let (x, y) = range;
    [(x.start, y.start), (x.end - 1, y.end - 1)]
}

/// Draws the frame that marks a plotting area.
pub(crate) fn draw_frame(root: &Area, corners: [(i32, i32); 2]) -> Drawn {
    root.draw(&Rectangle::new(corners, FRAME.stroke_width(1)))?;
    Ok(())
}

/// The horizontal axis of a count (generations, function evaluations):
/// integer ticks, from 0.
#[derive(Debug, Clone, PartialEq)]
pub struct CountAxis {
    pub range: std::ops::Range<f64>,
    pub ticks: Vec<Tick>,
}

impl CountAxis {
    /// 0 … the largest of `counts` (at least 1).
    pub fn fit(counts: impl IntoIterator<Item = f64>) -> CountAxis {
        let hi = counts.into_iter().filter(|c| c.is_finite()).fold(1.0, f64::max);
        CountAxis {
            range: 0.0..hi,
            ticks: count_ticks(0.0, hi),
        }
    }
}

/// A linear coordinate whose grid lines and labels stand at given values
/// (plotters' own f64 coordinate picks its ticks itself).
#[derive(Debug, Clone)]
pub(crate) struct Ticked {
    range: std::ops::Range<f64>,
    labelled: Vec<f64>,
    light: Vec<f64>,
}

impl Ticked {
    pub(crate) fn new(range: std::ops::Range<f64>, labelled: Vec<f64>, light: Vec<f64>) -> Ticked {
        Ticked { range, labelled, light }
    }
}

impl Ranged for Ticked {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let span = self.range.end - self.range.start;
        let fraction = if span > 0.0 {
            (value - self.range.start) / span
        } else {
            0.5
        };
        limit.0 + (fraction * f64::from(limit.1 - limit.0)).round() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.light.clone()
        } else {
            self.labelled.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.range.clone()
    }
}

pub(crate) type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<Ticked, Ticked>>;

/// Margins of a chart inside its area, px.
const CHART_MARGIN: i32 = 14;
const X_LABEL_AREA: i32 = 62;
const Y_LABEL_AREA: i32 = 104;

/// A chart of a cost over a count on `area`, its mesh drawn at the axes'
/// own ticks: every cost tick labelled (`2e-4` style), the count's
/// integers, light lines at the minor cost ticks of a log axis.
pub(crate) fn cost_chart<'a, 'b>(
    area: &'a Area<'b>,
    x: &CountAxis,
    x_title: &str,
    cost: &CostAxis,
    cost_title: &str,
) -> Result<Chart<'a, 'b>, Box<dyn Error>> {
    let (cost_ticks, cost_minor) = cost.tick_coords();
    let x_ticks: Vec<f64> = x.ticks.iter().map(|t| t.value()).collect();
    let mut chart = ChartBuilder::on(area)
        .margin(CHART_MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(
            Ticked::new(x.range.clone(), x_ticks, Vec::new()),
            Ticked::new(cost.range.clone(), cost_ticks, cost_minor),
        )?;
    let cost_label = |v: &f64| cost.label_at(*v);
    let count_label = |v: &f64| format!("{}", v.round() as i64);
    chart
        .configure_mesh()
        .x_label_formatter(&count_label)
        .y_label_formatter(&cost_label)
        .x_desc(x_title)
        .y_desc(cost_title)
        .label_style(font(TICK_PX))
        .axis_desc_style(font(AXIS_TITLE_PX))
        .bold_line_style(GRID)
        .light_line_style(MINOR_GRID)
        .draw()?;
    Ok(chart)
}

/// Splits the area under a title into the chart's part and, on its right,
/// room for a legend `legend_width` px wide; returns both.
pub(crate) fn beside_legend<'b>(body: &Area<'b>, legend_width: i32) -> (Area<'b>, Area<'b>) {
    let (w, _) = body.dim_in_pixel();
    let split = (w as i32 - legend_width - 2 * LEGEND_GAP).max(w as i32 / 2);
    body.split_horizontally(split)
}

/// Space between a plotting area and its legend, px.
pub(crate) const LEGEND_GAP: i32 = 16;

#[cfg(test)]
mod tests {
    use super::super::inspect::Figure;
    use super::*;

    #[test]
    fn frames_and_legends_are_drawn_as_inspect_finds_them() {
        let entries = [
            LegendEntry::new(
                "a line",
                Mark::Line {
                    colour: PALETTE[0],
                    dashed: true,
                },
            ),
            LegendEntry::new("a note", Mark::Note),
        ];
        let mut legend = None;
        let svg = render("a test figure", (400, 300), |root| {
            draw_frame(root, [(10, 20), (200, 250)])?;
            legend = Some(draw_legend(root, (220, 20), &entries)?);
            Ok(())
        })
        .unwrap();
        let figure = Figure::parse(&svg).unwrap();
        assert_eq!(figure.frames(), vec![Rect::new(10.0, 20.0, 200.0, 250.0)]);
        assert_eq!(figure.legends(), vec![legend.unwrap()]);
        let (w, h) = legend_size(&entries);
        assert_eq!(
            (legend.unwrap().width(), legend.unwrap().height()),
            (w as f64, h as f64)
        );
        for text in &figure.texts {
            assert!(text.font_px >= 12.0, "{text:?}");
            assert!(
                legend.unwrap().contains((text.bbox().x1, text.y), 0.0),
                "{text:?} inside"
            );
        }
    }

    #[test]
    fn count_axes_start_at_zero_with_integer_ticks() {
        let axis = CountAxis::fit([40.0, 80.0, 2040.0, f64::NAN]);
        assert_eq!(axis.range, 0.0..2040.0);
        assert_eq!(
            axis.ticks.iter().map(|t| t.decimal()).collect::<Vec<_>>(),
            ["0", "500", "1000", "1500", "2000"]
        );
        assert_eq!(CountAxis::fit([0.0]).range, 0.0..1.0);
    }
}
