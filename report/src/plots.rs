//! PNG line charts: one figure of stacked panels, each with named series and
//! optional horizontal limit lines.

use std::path::Path;
use std::sync::Once;

use anyhow::Context;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::FontStyle;

/// One line on a panel.
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub dashed: bool,
}

/// One panel of a figure.
pub struct Panel {
    pub title: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Horizontal lines, such as force limits: (value, label).
    pub limits: Vec<(f64, String)>,
    /// Points marked with a cross and labelled, such as where a run diverged:
    /// (x, y, label).
    pub markers: Vec<(f64, f64, String)>,
}

/// Eight distinct colours, so a figure of six schemes and a reference repeats none.
const COLOURS: [RGBColor; 8] = [
    RGBColor(0, 0, 0),
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
];

/// Registers the embedded DejaVu Sans so text renders without system fonts.
fn register_font() -> anyhow::Result<()> {
    static REGISTER: Once = Once::new();
    let mut result = Ok(());
    REGISTER.call_once(|| {
        result = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        )
        .map_err(|_| anyhow::anyhow!("the embedded DejaVu Sans font did not load"));
    });
    result
}

/// `legs.png` in `dir`: one series per leg against the stroke `[min, max]` (m).
pub fn draw_legs(dir: &Path, legs: Vec<Series>, [min_m, max_m]: [f64; 2]) -> anyhow::Result<()> {
    let panel = Panel {
        title: "leg lengths".into(),
        y_label: "m".into(),
        series: legs,
        limits: vec![
            (min_m, format!("stroke min {min_m} m")),
            (max_m, format!("stroke max {max_m} m")),
        ],
        markers: Vec::new(),
    };
    draw(
        &dir.join("legs.png"),
        "Leg lengths against stroke",
        "t (s)",
        &[panel],
    )
}

/// `forces.png` in `dir`: one series per leg against the force limit (N).
pub fn draw_leg_forces(dir: &Path, forces: Vec<Series>, limit_n: f64) -> anyhow::Result<()> {
    let panel = Panel {
        title: "leg forces".into(),
        y_label: "N".into(),
        series: forces,
        limits: vec![
            (limit_n, format!("+{limit_n} N limit")),
            (-limit_n, format!("-{limit_n} N limit")),
        ],
        markers: Vec::new(),
    };
    draw(
        &dir.join("forces.png"),
        "Leg forces against the limit",
        "t (s)",
        &[panel],
    )
}

/// Width of a figure, and of the column its legends take on the right (px).
const WIDTH_PX: u32 = 1300;
const LEGEND_PX: u32 = 290;

/// Draws `panels` stacked vertically into a PNG at `path`, time on the x axis.
/// Each panel's y axis fits its data; its legend sits in a column to the
/// right of the data.
pub fn draw(path: &Path, title: &str, x_label: &str, panels: &[Panel]) -> anyhow::Result<()> {
    register_font()?;
    let height = 60 + 300 * panels.len() as u32;
    let root = BitMapBackend::new(path, (WIDTH_PX, height)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 26))?;
    let areas = root.split_evenly((panels.len(), 1));
    for (panel, area) in panels.iter().zip(areas.iter()) {
        let (chart, legend) = area.split_horizontally(WIDTH_PX - LEGEND_PX);
        draw_panel(&chart, &legend, panel, x_label)?;
    }
    root.present()
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// How a line is drawn: solid, dashed or dotted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Dash {
    Solid,
    Dashed,
    Dotted,
}

/// The colour, dash and width of series `index` of a panel: no two series
/// of a panel share a colour, and neighbours differ in dash too, so a trace
/// under another still shows.
fn style_of(index: usize, dashed: bool) -> (RGBColor, Dash, u32) {
    let colour = COLOURS[index % COLOURS.len()];
    let dash = if dashed {
        Dash::Dashed
    } else {
        [Dash::Solid, Dash::Dashed, Dash::Dotted][index % 3]
    };
    let width = if index == 0 { 3 } else { 2 };
    (colour, dash, width)
}

/// The grey of limit lines: in no series' palette.
const LIMIT_GREY: RGBColor = RGBColor(120, 120, 120);

/// A y axis that fits a panel's data: the data's range with a margin,
/// stretched to take in the limits near it. Limits further out are left off
/// the axis (and noted), so a ±2000 N limit cannot flatten 100 N of data.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisRange {
    pub min: f64,
    pub max: f64,
    /// Per limit, whether it is in view.
    pub limit_shown: Vec<bool>,
}

/// A limit further outside the data than this share of the data's span is
/// left off the axis.
pub const NEAR_LIMIT_SHARE: f64 = 0.3;
/// The margin above and below the data, as a share of its span.
const MARGIN_SHARE: f64 = 0.06;

/// The y range for `values` (non-finite ones ignored) and `limits`.
pub fn fit_axis(values: impl Iterator<Item = f64>, limits: &[f64]) -> AxisRange {
    let (mut min, mut max) = values
        .filter(|value| value.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !min.is_finite() {
        // No data: the limits, if any, set the range.
        let finite = limits.iter().copied().filter(|l| l.is_finite());
        let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
        (min, max) = if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) };
    }
    // A flat line gets a span of its own size (or a small absolute one).
    let span = (max - min).max(1e-3 * min.abs().max(max.abs())).max(1e-9);
    if max - min < span {
        let middle = 0.5 * (min + max);
        (min, max) = (middle - 0.5 * span, middle + 0.5 * span);
    }
    let near = NEAR_LIMIT_SHARE * span;
    let limit_shown: Vec<bool> = limits
        .iter()
        .map(|limit| limit.is_finite() && *limit >= min - near && *limit <= max + near)
        .collect();
    for (limit, shown) in limits.iter().zip(&limit_shown) {
        if *shown {
            min = min.min(*limit);
            max = max.max(*limit);
        }
    }
    let margin = MARGIN_SHARE * (max - min);
    AxisRange {
        min: min - margin,
        max: max + margin,
        limit_shown,
    }
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

fn draw_panel(
    area: &Area<'_>,
    legend: &Area<'_>,
    panel: &Panel,
    x_label: &str,
) -> anyhow::Result<()> {
    let all_x = panel
        .series
        .iter()
        .flat_map(|series| series.points.iter().map(|p| p.0));
    let all_y = panel
        .series
        .iter()
        .flat_map(|series| series.points.iter().map(|p| p.1))
        .chain(panel.markers.iter().map(|marker| marker.1));
    let (x_min, x_max) = finite_range(all_x);
    let limits: Vec<f64> = panel.limits.iter().map(|limit| limit.0).collect();
    let range = fit_axis(all_y, &limits);
    let hidden: Vec<&str> = panel
        .limits
        .iter()
        .zip(&range.limit_shown)
        .filter(|(_, shown)| !**shown)
        .map(|((_, label), _)| label.as_str())
        .collect();
    let caption = if hidden.is_empty() {
        panel.title.clone()
    } else {
        format!("{} (off the scale: {})", panel.title, hidden.join(", "))
    };
    let mut chart = ChartBuilder::on(area)
        .caption(&caption, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(x_min..x_max, range.min..range.max)?;
    let y_span = range.max - range.min;
    let y_format = |value: &f64| tick_label(*value, y_span);
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(&panel.y_label)
        .y_label_formatter(&y_format)
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    let mut entries: Vec<(String, RGBColor, Dash, u32)> = Vec::new();
    for (index, series) in panel.series.iter().enumerate() {
        let (colour, dash, width) = style_of(index, series.dashed);
        let style = colour.stroke_width(width);
        let points = series.points.iter().copied().filter(|p| p.1.is_finite());
        match dash {
            Dash::Solid => chart.draw_series(LineSeries::new(points, style))?,
            Dash::Dashed => chart.draw_series(DashedLineSeries::new(points, 10, 5, style))?,
            Dash::Dotted => chart.draw_series(DashedLineSeries::new(points, 3, 4, style))?,
        };
        entries.push((series.name.clone(), colour, dash, width));
    }
    for ((value, label), shown) in panel.limits.iter().zip(&range.limit_shown) {
        if !shown {
            continue;
        }
        chart.draw_series(DashedLineSeries::new(
            [(x_min, *value), (x_max, *value)],
            14,
            6,
            LIMIT_GREY.stroke_width(1),
        ))?;
        entries.push((label.clone(), LIMIT_GREY, Dash::Dashed, 1));
    }
    for (x, y, label) in &panel.markers {
        if !(x.is_finite() && y.is_finite()) {
            continue;
        }
        let red = RGBColor(200, 0, 0);
        // The label above the cross, to its left when near the right edge.
        let left = *x > x_min + 0.7 * (x_max - x_min);
        let offset = if left {
            (-10 - 8 * label.len() as i32, -24)
        } else {
            (8, -24)
        };
        let marker = EmptyElement::at((*x, *y))
            + Cross::new((0, 0), 8, red.stroke_width(3))
            + Text::new(
                label.clone(),
                offset,
                ("sans-serif", 15).into_font().color(&red),
            );
        chart.draw_series([marker])?;
    }
    draw_legend(legend, &entries)
}

/// The legend in its own column: a sample of each line and its name.
fn draw_legend(area: &Area<'_>, entries: &[(String, RGBColor, Dash, u32)]) -> anyhow::Result<()> {
    let font = ("sans-serif", 14).into_font().color(&BLACK);
    for (row, (name, colour, dash, width)) in entries.iter().enumerate() {
        let y = 40 + 22 * row as i32;
        let sample = [(4, y), (40, y)];
        let style = colour.stroke_width(*width);
        match dash {
            Dash::Solid => area.draw(&PathElement::new(sample, style))?,
            Dash::Dashed => area.draw(&DashedPathElement::new(sample, 8, 4, style))?,
            Dash::Dotted => area.draw(&DashedPathElement::new(sample, 3, 4, style))?,
        }
        area.draw(&Text::new(name.clone(), (48, y - 8), font.clone()))?;
    }
    Ok(())
}

/// A y tick label with as many decimals as ticks `span` apart need, and no
/// "-0".
fn tick_label(value: f64, span: f64) -> String {
    let step = (span / 10.0).max(f64::MIN_POSITIVE);
    let decimals = (-step.log10().floor()).clamp(0.0, 9.0) as usize;
    let text = format!("{value:.decimals$}");
    if text
        .trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        text.trim_start_matches('-').to_string()
    } else {
        text
    }
}

/// Min and max of the finite values, widened if they coincide.
fn finite_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (min, max) = values
        .filter(|value| value.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !min.is_finite() {
        (0.0, 1.0)
    } else if max - min < 1e-12 {
        (min - 0.5, max + 0.5)
    } else {
        (min, max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_far_outside_the_data_do_not_set_the_range() {
        // 77 to 101 N of leg force against a ±2000 N limit.
        let range = fit_axis([77.0, 90.0, 101.0].into_iter(), &[2000.0, -2000.0]);
        assert_eq!(range.limit_shown, [false, false]);
        assert!(range.min > 70.0 && range.min < 77.0, "{range:?}");
        assert!(range.max > 101.0 && range.max < 108.0, "{range:?}");
    }

    #[test]
    fn limits_near_the_data_are_taken_into_the_range() {
        // Legs of 1.70 to 2.30 m on a 1.6 to 2.4 m stroke.
        let range = fit_axis([1.7, 2.0, 2.3].into_iter(), &[1.6, 2.4, 3.5]);
        assert_eq!(range.limit_shown, [true, true, false]);
        assert!(
            range.min < 1.6 && range.max > 2.4 && range.max < 2.5,
            "{range:?}"
        );
    }

    #[test]
    fn tick_labels_carry_the_decimals_their_spacing_needs() {
        assert_eq!(tick_label(0.012, 0.07), "0.012");
        assert_eq!(tick_label(-0.0001, 0.07), "0.000");
        assert_eq!(tick_label(450.0, 480.0), "450");
        assert_eq!(tick_label(2.25, 0.2), "2.25");
        assert_eq!(tick_label(2.25, 1.0), "2.2");
    }

    #[test]
    fn flat_or_missing_data_still_gets_an_axis() {
        let flat = fit_axis([5.0, 5.0].into_iter(), &[]);
        assert!(flat.min < 5.0 && flat.max > 5.0, "{flat:?}");
        let none = fit_axis([f64::NAN].into_iter(), &[-1.0, 1.0]);
        assert!(none.min <= -1.0 && none.max >= 1.0, "{none:?}");
        assert_eq!(none.limit_shown, [true, true]);
    }

    #[test]
    fn every_series_of_a_panel_differs_in_colour_and_neighbours_in_dash() {
        let styles: Vec<_> = (0..8).map(|index| style_of(index, false)).collect();
        for (i, a) in styles.iter().enumerate() {
            for b in &styles[i + 1..] {
                assert_ne!(a.0, b.0, "colours repeat");
            }
            assert_ne!(a.0, LIMIT_GREY);
        }
        for pair in styles.windows(2) {
            assert_ne!(pair[0].1, pair[1].1, "neighbours share a dash");
        }
    }
}
