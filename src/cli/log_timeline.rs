//! `parsurg log timeline LOG --out FILE.svg|FILE.png`: a trial's timeline, one lane per arm, and what
//! each arm did with its time, printed per arm.

use std::path::Path;
use std::process::ExitCode;

use anyhow::Context as _;
use parsurg::experiment::timeline::{SpanKind, Timeline};
use parsurg::experiment::timeline_plot::draw_timeline;

pub fn run(file: &Path, out: &Path) -> anyhow::Result<ExitCode> {
    let timeline = Timeline::from_log(file)?;
    draw_timeline(&timeline, out).context("drawing the timeline")?;
    let end = timeline.end_s();
    println!(
        "{}: plan {}, {:.2} s, {} collision(s) -> {}",
        file.display(),
        timeline.plan,
        end,
        timeline.collisions.len(),
        out.display()
    );
    for lane in &timeline.lanes {
        let busy = lane.total_of(&[SpanKind::Motion, SpanKind::Action]);
        println!(
            "  {}: moving {:.2} s, other actions {:.2} s, idle {:.2} s ({:.0} %), waiting for a resource {:.2} s, holding one {:.2} s, {} collision(s)",
            lane.arm,
            lane.total_of(&[SpanKind::Motion]),
            lane.total_of(&[SpanKind::Action]),
            end - busy,
            100.0 * (end - busy) / end.max(1e-9),
            lane.total_of(&[SpanKind::Wait]),
            lane.total_of(&[SpanKind::Hold]),
            timeline
                .collisions
                .iter()
                .filter(|c| c.arms.contains(&lane.arm))
                .count()
        );
    }
    Ok(ExitCode::SUCCESS)
}
