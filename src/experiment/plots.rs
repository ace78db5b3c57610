//! The paper's Figs. 7–9 from our trials (plotters, PNG and SVG): per plan mean ± sd as bars with error
//! bars, every trial as a dot, the paper's value as a red tick. Text uses DejaVu Sans (ab_glyph).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::ranged1d::SegmentedCoord;
use plotters::coord::types::{RangedCoordf64, RangedCoordi32};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::paper::{paper_collisions, paper_completion_time_s};
use super::summary::Summary;
use super::{ExperimentError, Task, TrialRecord};

/// Default font file (Debian `fonts-dejavu-core`); `PARSURG_FONT` names another TrueType file.
pub const DEFAULT_FONT: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";

const SIZE_PX: (u32, u32) = (1100, 640);
const FOOTER_PX: u32 = 44;

/// What a figure shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    CompletionTime,
    Collisions,
}

/// One figure of the report.
#[derive(Debug, Clone, Copy)]
pub struct Figure {
    pub file_stem: &'static str,
    pub task: Task,
    pub metric: Metric,
    pub caption: &'static str,
}

/// The figures, as the paper numbers them.
pub const FIGURES: [Figure; 3] = [
    Figure {
        file_stem: "fig7_debridement_completion_time",
        task: Task::Debridement,
        metric: Metric::CompletionTime,
        caption: "Fig. 7: debridement completion time per execution model",
    },
    Figure {
        file_stem: "fig8_debridement_collisions",
        task: Task::Debridement,
        metric: Metric::Collisions,
        caption: "Fig. 8: arm-arm collisions per debridement trial",
    },
    Figure {
        file_stem: "fig9_mts_completion_time",
        task: Task::Mts,
        metric: Metric::CompletionTime,
        caption: "Fig. 9: multi-throw suturing completion time per execution model",
    },
];

/// One bar of a figure.
struct Bar {
    label: String,
    mean: Option<f64>,
    sd: f64,
    /// Each trial's value, in trial order.
    points: Vec<f64>,
    paper: Option<f64>,
    colour: RGBColor,
}

fn colour(plan: &str) -> RGBColor {
    // Okabe–Ito palette: sequential baselines in greys, parallel models in colour.
    match plan {
        "case1_one_arm" | "caseA_single" => RGBColor(150, 150, 150),
        "case2_sequential" | "caseB_two_arm" => RGBColor(95, 105, 120),
        "case3_parallel" => RGBColor(230, 159, 0),
        _ => RGBColor(0, 114, 178),
    }
}

/// The font file could not be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FontError {
    #[error("font `{path}`: {message} (install Debian's fonts-dejavu-core or set PARSURG_FONT to a .ttf)")]
    Unreadable { path: String, message: String },
    #[error("font `{path}` is not a TrueType/OpenType font")]
    NotAFont { path: String },
}

/// Registers the font text is drawn with (once per process).
pub fn register_font() -> Result<(), FontError> {
    static FONT: OnceLock<Result<(), FontError>> = OnceLock::new();
    FONT.get_or_init(|| {
        let path = std::env::var("PARSURG_FONT").unwrap_or_else(|_| DEFAULT_FONT.to_owned());
        let bytes = std::fs::read(&path).map_err(|e| FontError::Unreadable {
            path: path.clone(),
            message: e.to_string(),
        })?;
        // plotters keeps fonts for the life of the program; the leak happens once.
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| FontError::NotAFont { path })
    })
    .clone()
}

/// Draws every figure whose subtask is in `summary` into `dir`, as `STEM.png` and `STEM.svg`.
pub fn draw_figures(
    summary: &Summary,
    records: &[TrialRecord],
    dir: &Path,
) -> Result<Vec<PathBuf>, ExperimentError> {
    let mut written = Vec::new();
    for fig in FIGURES {
        let Some(task) = summary.task(fig.task) else {
            continue;
        };
        let bars: Vec<Bar> = task
            .plans
            .iter()
            .map(|p| {
                let free = summary.experiment.collision_response;
                let rows = records.iter().filter(|r| r.is_of(fig.task, &p.plan, free));
                let (d, points, paper): (_, Vec<f64>, _) = match fig.metric {
                    Metric::CompletionTime => (
                        &p.completion_time_s,
                        rows.filter(|r| r.result.success)
                            .map(|r| r.result.completion_time_s)
                            .collect(),
                        paper_completion_time_s(&p.plan),
                    ),
                    Metric::Collisions => (
                        &p.collisions,
                        rows.map(|r| f64::from(r.result.collisions)).collect(),
                        paper_collisions(&p.plan),
                    ),
                };
                Bar {
                    label: p.label.clone(),
                    mean: d.mean,
                    sd: d.sd.unwrap_or(0.0),
                    points,
                    paper,
                    colour: colour(&p.plan),
                }
            })
            .collect();
        let trials = summary.experiment.trials;
        let seed = summary.experiment.seed;
        for ext in ["png", "svg"] {
            let path = dir.join(format!("{}.{ext}", fig.file_stem));
            let plot_err = |message: String| ExperimentError::Plot {
                path: path.clone(),
                message,
            };
            register_font().map_err(|e| plot_err(e.to_string()))?;
            let drawn = if ext == "png" {
                let root = BitMapBackend::new(&path, SIZE_PX).into_drawing_area();
                draw(&root, &fig, &bars, trials, seed)
                    .and_then(|()| root.present())
                    .map_err(|e| e.to_string())
            } else {
                let root = SVGBackend::new(&path, SIZE_PX).into_drawing_area();
                draw(&root, &fig, &bars, trials, seed)
                    .and_then(|()| root.present())
                    .map_err(|e| e.to_string())
            };
            drawn.map_err(plot_err)?;
            written.push(path);
        }
    }
    Ok(written)
}

/// What drawing on a backend can fail with.
pub(super) type Drawn<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// A figure's chart: plans along x (one segment each), the metric along y.
type Chart<'a, DB> =
    ChartContext<'a, DB, Cartesian2d<SegmentedCoord<RangedCoordi32>, RangedCoordf64>>;

/// One figure: title, axes, a bar per plan, the paper's means, the footer.
fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &Figure,
    bars: &[Bar],
    trials: u32,
    seed: u64,
) -> Drawn<DB> {
    root.fill(&WHITE)?;
    let (chart_area, footer) = root.split_vertically(SIZE_PX.1 - FOOTER_PX);
    let (title, y_desc) = match fig.metric {
        Metric::CompletionTime => (
            format!(
                "{} (mean ± SD, {trials} paired trials per plan)",
                fig.caption
            ),
            "Completion time (s)",
        ),
        Metric::Collisions => (
            format!(
                "{} (mean ± SD, {trials} paired trials per plan)",
                fig.caption
            ),
            "Arm-arm collisions per trial (count)",
        ),
    };
    let y_max = bars
        .iter()
        .flat_map(|b| {
            let top = b.mean.map(|m| m + b.sd);
            b.points.iter().copied().chain(top).chain(b.paper)
        })
        .fold(0.0_f64, f64::max);
    let y_max = if y_max > 0.0 { y_max * 1.15 } else { 1.0 };
    let last = bars.len().max(1) as i32 - 1;
    let labels: Vec<String> = bars.iter().map(|b| b.label.clone()).collect();

    let mut chart = ChartBuilder::on(&chart_area)
        .caption(title, ("sans-serif", 22))
        .margin(18)
        .x_label_area_size(46)
        .y_label_area_size(76)
        .build_cartesian_2d((0..last).into_segmented(), 0.0..y_max)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_desc("Execution model")
        .y_desc(y_desc)
        .axis_desc_style(("sans-serif", 18))
        .label_style(("sans-serif", 15))
        .x_labels(bars.len())
        .x_label_formatter(&|v| match v {
            SegmentValue::CenterOf(i) => labels.get(*i as usize).cloned().unwrap_or_default(),
            _ => String::new(),
        })
        .y_label_formatter(&|y| format!("{y:.1}"))
        .draw()?;

    for (i, bar) in bars.iter().enumerate() {
        draw_bar(&mut chart, i as i32, bar, y_max)?;
    }
    draw_paper_means(&mut chart, fig, bars)?;
    draw_footer(&footer, fig, seed)
}

/// Plan `i`'s bar: the mean, a whisker of ± 1 sd, a dot per trial and the mean's value; or a note
/// when no trial succeeded.
fn draw_bar<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    i: i32,
    bar: &Bar,
    y_max: f64,
) -> Drawn<DB> {
    let Some(mean) = bar.mean else {
        chart.draw_series(std::iter::once(Text::new(
            "no successful trial",
            (SegmentValue::CenterOf(i), y_max * 0.05),
            ("sans-serif", 15).into_font().color(&RED),
        )))?;
        return Ok(());
    };
    let mut rect = Rectangle::new(
        [
            (SegmentValue::Exact(i), 0.0),
            (SegmentValue::Exact(i + 1), mean),
        ],
        bar.colour.mix(0.75).filled(),
    );
    rect.set_margin(0, 0, 45, 45);
    chart.draw_series(std::iter::once(rect))?;
    // Whisker: mean ± 1 sd (cut at 0), with 24 px caps.
    let (lo, hi) = ((mean - bar.sd).max(0.0), mean + bar.sd);
    let whisker = BLACK.stroke_width(2);
    chart.draw_series(std::iter::once(PathElement::new(
        vec![
            (SegmentValue::CenterOf(i), lo),
            (SegmentValue::CenterOf(i), hi),
        ],
        whisker,
    )))?;
    chart.draw_series([lo, hi].into_iter().map(|y| {
        EmptyElement::at((SegmentValue::CenterOf(i), y))
            + PathElement::new(vec![(-12, 0), (12, 0)], whisker)
    }))?;
    let n = bar.points.len().max(1) as i32;
    chart.draw_series(bar.points.iter().enumerate().map(|(k, v)| {
        // Spread the dots across the bar in trial order, so equal values stay visible.
        let dx = -50 + (100 * k as i32) / n.max(2).saturating_sub(1).max(1);
        EmptyElement::at((SegmentValue::CenterOf(i), *v))
            + Circle::new((dx.clamp(-50, 50), 0), 3, BLACK.mix(0.55).filled())
    }))?;
    chart.draw_series(std::iter::once(
        EmptyElement::at((SegmentValue::CenterOf(i), mean + bar.sd))
            + Text::new(format!("{mean:.2}"), (8, -22), ("sans-serif", 16)),
    ))?;
    Ok(())
}

/// The paper's mean of each plan that has one, as a red tick, with its legend.
fn draw_paper_means<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    fig: &Figure,
    bars: &[Bar],
) -> Drawn<DB> {
    let paper_style = RED.stroke_width(3);
    let mut paper_series = chart.draw_series(bars.iter().enumerate().filter_map(|(i, b)| {
        b.paper.map(|v| {
            EmptyElement::at((SegmentValue::CenterOf(i as i32), v))
                + PathElement::new(vec![(-70, 0), (70, 0)], paper_style)
        })
    }))?;
    if bars.iter().any(|b| b.paper.is_some()) {
        paper_series = paper_series
            .label(match fig.task {
                Task::Debridement => "the paper's mean (Sec. V-A)",
                Task::Mts => {
                    "the paper's mean (Sec. V-B; Cases A, B derived from its 41 % and 47 %)"
                }
            })
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], paper_style));
        let _ = paper_series;
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .label_font(("sans-serif", 15))
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .draw()?;
    }
    Ok(())
}

/// The footer: what bars, whiskers and dots are, and the experiment's seed.
fn draw_footer<DB: DrawingBackend>(
    footer: &DrawingArea<DB, Shift>,
    fig: &Figure,
    seed: u64,
) -> Drawn<DB> {
    footer.draw(&Text::new(
        format!(
            "Bars: mean; whiskers: ± 1 sample SD; dots: single trials{}. \
             Same randomized layouts for every plan (experiment seed {seed}). parsurg experiment.",
            if fig.metric == Metric::CompletionTime {
                " (successful ones)"
            } else {
                ""
            }
        ),
        (20, 10),
        ("sans-serif", 15),
    ))
}
