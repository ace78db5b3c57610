//! Draws a [`Timeline`] (plotters, SVG or PNG by the file's extension): one lane per arm, sim time
//! on the x axis; in each lane a row of states, a row of actions (motions in blue, others in grey;
//! the gaps are where the arm idles), a row of waits (orange) and holds (green) of resources, and
//! every collision as a red line through the lanes of the arms it involved.

use std::path::Path;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::plots::{register_font, Drawn};
use super::timeline::{Lane, Span, SpanKind, Timeline};

const WIDTH_PX: u32 = 1600;
const LANE_PX: u32 = 120;
const FRAME_PX: u32 = 150;

const MOTION: RGBColor = RGBColor(0, 114, 178);
const ACTION: RGBColor = RGBColor(150, 150, 150);
const WAIT: RGBColor = RGBColor(230, 159, 0);
const HOLD: RGBColor = RGBColor(0, 158, 115);
const COLLISION: RGBColor = RGBColor(213, 0, 0);
const STATES: [RGBColor; 4] = [
    RGBColor(204, 224, 245),
    RGBColor(230, 230, 205),
    RGBColor(215, 235, 215),
    RGBColor(240, 215, 225),
];

/// Why a timeline could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct PlotError {
    pub path: std::path::PathBuf,
    pub message: String,
}

/// Draws `timeline` into `path` (`.svg` or `.png`).
pub fn draw_timeline(timeline: &Timeline, path: &Path) -> Result<(), PlotError> {
    let error = |message: String| PlotError {
        path: path.to_owned(),
        message,
    };
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    register_font().map_err(|e| error(e.to_string()))?;
    let size = (
        WIDTH_PX,
        FRAME_PX + LANE_PX * timeline.lanes.len().max(1) as u32,
    );
    match ext.as_deref() {
        Some("png") => {
            let root = BitMapBackend::new(path, size).into_drawing_area();
            draw(&root, timeline)
                .and_then(|()| root.present())
                .map_err(|e| error(e.to_string()))
        }
        Some("svg") => {
            let root = SVGBackend::new(path, size).into_drawing_area();
            draw(&root, timeline)
                .and_then(|()| root.present())
                .map_err(|e| error(e.to_string()))
        }
        _ => Err(error(
            "the output must end in .svg or .png (the format is taken from it)".into(),
        )),
    }
}

/// Rows inside a lane (fractions of its height, from its bottom).
fn row(kind: SpanKind) -> (f64, f64) {
    match kind {
        SpanKind::State => (0.68, 0.94),
        SpanKind::Motion | SpanKind::Action => (0.38, 0.64),
        SpanKind::Wait | SpanKind::Hold => (0.08, 0.34),
    }
}

fn colour(kind: SpanKind, label: &str) -> RGBColor {
    match kind {
        SpanKind::Motion => MOTION,
        SpanKind::Action => ACTION,
        SpanKind::Wait => WAIT,
        SpanKind::Hold => HOLD,
        SpanKind::State => {
            let h = label
                .bytes()
                .fold(0usize, |h, b| h.wrapping_mul(31) + b as usize);
            STATES[h % STATES.len()]
        }
    }
}

/// The chart of the lanes: sim time (s) along x, one unit of y per lane (the first lane on top).
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The whole picture: title, axis, the lanes, the collisions across them, the legend.
fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, t: &Timeline) -> Drawn<DB> {
    root.fill(&WHITE)?;
    let n = t.lanes.len().max(1);
    let end_s = t.end_s().max(0.01);
    let (body, legend) = root.split_vertically(root.dim_in_pixel().1 - 40);
    let mut chart = ChartBuilder::on(&body)
        .caption(title(t), ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(170)
        .build_cartesian_2d(0.0..end_s, 0.0..n as f64)?;
    chart
        .configure_mesh()
        .disable_y_mesh()
        .y_labels(0)
        .x_desc("sim time (s)")
        .label_style(("sans-serif", 15))
        .draw()?;
    for (i, lane) in t.lanes.iter().enumerate() {
        let base = (n - 1 - i) as f64;
        draw_lane(root, &mut chart, lane, base, end_s)?;
    }
    draw_collisions(&mut chart, t, n)?;
    draw_legend(&legend)
}

fn title(t: &Timeline) -> String {
    format!(
        "plan {} — {} — {:.2} s of sim time, {} collision{}",
        if t.plan.is_empty() { "?" } else { &t.plan },
        t.outcome.as_deref().unwrap_or("no run.* event"),
        t.end_s(),
        t.collisions.len(),
        if t.collisions.len() == 1 { "" } else { "s" }
    )
}

/// One arm's lane with its bottom at `base`: background, spans (labelled where the label fits),
/// and left of the chart the arm's name, its idle share and its time waiting.
fn draw_lane<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: &mut Chart<DB>,
    lane: &Lane,
    base: f64,
    end_s: f64,
) -> Drawn<DB> {
    chart.draw_series([Rectangle::new(
        [(0.0, base + 0.02), (end_s, base + 0.98)],
        RGBColor(248, 248, 248).filled(),
    )])?;
    let small = ("sans-serif", 12).into_font();
    for s in &lane.spans {
        let (lo, hi) = row(s.kind);
        let (x0, x1) = (s.start_utime as f64 * 1e-6, s.end_utime as f64 * 1e-6);
        let c = colour(s.kind, &s.label);
        let corners = [(x0, base + lo), (x1.max(x0 + end_s * 1e-4), base + hi)];
        chart.draw_series([
            Rectangle::new(corners, c.filled()),
            // A white edge shows where one span ends and the next begins.
            Rectangle::new(corners, WHITE.stroke_width(1)),
        ])?;
        let (px0, _) = chart.backend_coord(&(x0, base));
        let (px1, _) = chart.backend_coord(&(x1, base));
        let label = span_label(s, &lane.arm);
        let fits = (px1 - px0) as usize > 7 * label.chars().count() + 6;
        if fits {
            let text_colour = if matches!(s.kind, SpanKind::State) {
                BLACK
            } else {
                WHITE
            };
            chart.draw_series([Text::new(
                label,
                (x0 + end_s * 0.002, base + hi - 0.04),
                small.clone().color(&text_colour),
            )])?;
        }
    }
    let busy = lane.total_of(&[SpanKind::Motion, SpanKind::Action]);
    let wait = lane.total_of(&[SpanKind::Wait]);
    let (_, py) = chart.backend_coord(&(0.0, base + 0.75));
    let (_, py2) = chart.backend_coord(&(0.0, base + 0.45));
    root.draw(&Text::new(
        lane.arm.clone(),
        (14, py),
        ("sans-serif", 20).into_font(),
    ))?;
    root.draw(&Text::new(
        format!(
            "idle {:.0} %, waits {:.1} s",
            100.0 * (1.0 - busy / end_s).max(0.0),
            wait
        ),
        (14, py2),
        ("sans-serif", 13).into_font(),
    ))
}

/// A span's label in its lane: a state's lane prefix and a motion's `move ` are not repeated.
fn span_label(s: &Span, arm: &str) -> String {
    match s.kind {
        SpanKind::State => s
            .label
            .strip_prefix(&format!("{arm}_"))
            .unwrap_or(&s.label)
            .to_owned(),
        SpanKind::Motion => s.label.strip_prefix("move ").unwrap_or(&s.label).to_owned(),
        _ => s.label.clone(),
    }
}

/// Every collision as a red line, topped by a marker, through the lanes of the arms it involved.
fn draw_collisions<DB: DrawingBackend>(chart: &mut Chart<DB>, t: &Timeline, n: usize) -> Drawn<DB> {
    for c in &t.collisions {
        let x = c.utime as f64 * 1e-6;
        for (i, lane) in t.lanes.iter().enumerate() {
            if !c.arms.contains(&lane.arm) {
                continue;
            }
            let base = (n - 1 - i) as f64;
            chart.draw_series([PathElement::new(
                vec![(x, base + 0.02), (x, base + 0.98)],
                COLLISION.stroke_width(3),
            )])?;
            chart.draw_series([TriangleMarker::new((x, base + 0.96), 7, COLLISION.filled())])?;
        }
    }
    Ok(())
}

/// The legend row under the chart.
fn draw_legend<DB: DrawingBackend>(legend: &DrawingArea<DB, Shift>) -> Drawn<DB> {
    let items: [(&str, RGBColor); 6] = [
        ("state", STATES[0]),
        ("motion", MOTION),
        ("other action", ACTION),
        ("waiting for a resource", WAIT),
        ("holding a resource", HOLD),
        ("collision", COLLISION),
    ];
    let mut x = 190;
    for (label, c) in items {
        legend.draw(&Rectangle::new([(x, 10), (x + 22, 26)], c.filled()))?;
        legend.draw(&Text::new(
            label,
            (x + 28, 11),
            ("sans-serif", 15).into_font(),
        ))?;
        x += 40 + 9 * label.len() as i32;
    }
    Ok(())
}
