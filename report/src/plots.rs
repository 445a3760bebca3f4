//! PNG line charts: one figure of stacked panels, each with named series and
//! optional horizontal limit lines.

use std::path::Path;
use std::sync::Once;

use anyhow::Context;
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

/// Draws `panels` stacked vertically into a PNG at `path`, time on the x axis.
pub fn draw(path: &Path, title: &str, x_label: &str, panels: &[Panel]) -> anyhow::Result<()> {
    register_font()?;
    let height = 60 + 320 * panels.len() as u32;
    let root = BitMapBackend::new(path, (1200, height)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 26))?;
    let areas = root.split_evenly((panels.len(), 1));
    for (panel, area) in panels.iter().zip(areas.iter()) {
        draw_panel(area, panel, x_label)?;
    }
    root.present()
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

fn draw_panel(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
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
        .chain(panel.limits.iter().map(|limit| limit.0))
        .chain(panel.markers.iter().map(|marker| marker.1));
    let (x_min, x_max) = finite_range(all_x);
    let (y_min, y_max) = finite_range(all_y);
    let margin = ((y_max - y_min) * 0.05).max(1e-9);
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(x_min..x_max, (y_min - margin)..(y_max + margin))?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(&panel.y_label)
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    for (index, series) in panel.series.iter().enumerate() {
        let colour = COLOURS[index % COLOURS.len()];
        let style = colour.stroke_width(if series.dashed { 1 } else { 2 });
        let points = series.points.iter().copied().filter(|p| p.1.is_finite());
        let drawn = if series.dashed {
            chart.draw_series(DashedLineSeries::new(points, 6, 4, style))?
        } else {
            chart.draw_series(LineSeries::new(points, style))?
        };
        drawn
            .label(series.name.as_str())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(2)));
    }
    for (value, label) in &panel.limits {
        let grey = RGBColor(120, 120, 120);
        chart
            .draw_series(DashedLineSeries::new(
                [(x_min, *value), (x_max, *value)],
                8,
                6,
                grey.stroke_width(1),
            ))?
            .label(label.as_str())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], grey));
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
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()?;
    Ok(())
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
