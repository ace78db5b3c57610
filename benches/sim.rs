//! Criterion benchmarks of the sim: one control period (ten 1 ms physics ticks) with 2 PSMs moving and
//! 8 pieces, the time of each stage of a tick, and the real-time factor of a scripted 20 s run.

use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use parsurg::world::arm::{ArmCommand, OperatingState};
use parsurg::world::script::{parse_script, run_script};
use parsurg::world::{Layout, SceneConfig, Sim, SimOptions, Stage};

fn layout() -> Layout {
    let models = parsurg::models::models_dir(None);
    let layout = SceneConfig::load(&models.join("scenes/debridement.toml"))
        .expect("debridement scene loads")
        .layout(1)
        .expect("seed 1 lays out");
    assert_eq!(layout.pieces.len(), 8, "the benchmark assumes 8 pieces");
    layout
}

/// Two joint-space poses each arm swings between, so both are always moving.
const SWING: [[f64; 6]; 2] = [
    [0.3, 0.2, 0.10, 0.5, 0.3, -0.3],
    [-0.3, -0.2, 0.12, -0.5, -0.3, 0.3],
];

/// Keeps both arms busy: an idle arm gets the other swing pose.
fn keep_moving(sim: &mut Sim, next: &mut [usize; 2]) {
    for (i, n) in next.iter_mut().enumerate() {
        if sim.arm_state(i).operating_state != OperatingState::Busy {
            let name = sim.arm_names()[i].to_owned();
            sim.command(&name, ArmCommand::MoveJp(SWING[*n])).unwrap();
            *n = 1 - *n;
        }
    }
}

fn moving_sim() -> (Sim, [usize; 2]) {
    let mut sim = Sim::new(&layout(), SimOptions::default()).unwrap();
    let mut next = [0, 1];
    // Past the first 2 s, so pieces at rest have gone to sleep as they do in a trial.
    for _ in 0..300 {
        keep_moving(&mut sim, &mut next);
        sim.step().unwrap();
    }
    (sim, next)
}

fn control_period(c: &mut Criterion) {
    let (mut sim, mut next) = moving_sim();
    c.bench_function(
        "sim/control_period (10 physics ticks, 2 PSMs, 8 pieces)",
        |b| {
            b.iter(|| {
                keep_moving(&mut sim, &mut next);
                sim.step().unwrap();
            })
        },
    );
}

/// Per-stage time of one physics tick: each benchmark sums only its stage's share of ten ticks.
fn stages(c: &mut Criterion) {
    let (mut sim, mut next) = moving_sim();
    let mut group = c.benchmark_group("sim/stage per control period");
    for (label, wanted) in [
        ("controllers", Stage::Controllers),
        ("kinematics", Stage::Kinematics),
        ("contacts", Stage::Contacts),
        ("bullet_step", Stage::BulletStep),
    ] {
        group.bench_function(label, |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    keep_moving(&mut sim, &mut next);
                    let mut last = Instant::now();
                    sim.step_observed(&mut |stage| {
                        let now = Instant::now();
                        if stage == wanted {
                            total += now - last;
                        }
                        last = now;
                    })
                    .unwrap();
                }
                total
            })
        });
    }
    group.finish();
}

/// Both arms cycle over the workspace with the tool down, opening and closing their jaws, for 20 s.
fn twenty_second_script() -> String {
    let mut lines = Vec::new();
    let spots = [
        ([0.02, -0.015, 0.03], [-0.02, 0.015, 0.03]),
        ([0.01, 0.024, 0.04], [-0.025, -0.02, 0.02]),
        ([0.03, 0.0, 0.015], [-0.01, 0.024, 0.04]),
    ];
    for k in 0..12 {
        let (a, b) = spots[k % spots.len()];
        let at = k as f64 * 1.6;
        for (arm, p) in [("PSM1", a), ("PSM2", b)] {
            lines.push(format!(
                r#"{{"at_s":{at},"arm":"{arm}","move_cp":{{"position":[{},{},{}]}}}}"#,
                p[0], p[1], p[2]
            ));
            let jaw = if k % 2 == 0 { 0.8 } else { 0.0 };
            lines.push(format!(r#"{{"at_s":{at},"arm":"{arm}","jaw":{jaw}}}"#));
        }
    }
    // Due only at the end: the run lasts the full 20 s.
    for arm in ["PSM1", "PSM2"] {
        lines.push(format!(r#"{{"at_s":20,"arm":"{arm}","jaw":0.0}}"#));
    }
    lines.join("\n")
}

fn real_time_factor(c: &mut Criterion) {
    let layout = layout();
    let text = twenty_second_script();
    let mut group = c.benchmark_group("sim/scripted run");
    group.sample_size(10);
    group.bench_function("20 s of sim time (real-time factor = 20 s / this)", |b| {
        b.iter(|| {
            let mut sim = Sim::new(&layout, SimOptions::default()).unwrap();
            let names = sim
                .arm_names()
                .iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>();
            let names: Vec<&str> = names.iter().map(String::as_str).collect();
            let script = parse_script(&text, std::path::Path::new("bench"), &names).unwrap();
            let summary = run_script(&mut sim, &script, 20.0).unwrap();
            assert!(summary.sim_time_s >= 19.99, "{summary:?}");
            summary
        })
    });
    group.finish();
}

criterion_group!(benches, control_period, stages, real_time_factor);
criterion_main!(benches);
