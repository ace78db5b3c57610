//! Criterion benchmarks of the schedule solver (`ps:schedule`): building the task model from the
//! arms' kinematics and solving it by branch-and-bound within the default node budget, for the
//! two-arm debridement scene (8 pieces) and the three-arm one (12 pieces). The pieces are the
//! layout's own positions (what perception finds within a fraction of a millimetre): the bench times
//! the solver, it is not a trial. Medians are criterion's; `cargo bench --bench schedule`.
//!
//! Measured in the thread's CPU time, as the coordination bench (support/cpu_time.rs).

#[path = "support/arms.rs"]
mod arms;
#[path = "support/cpu_time.rs"]
mod cpu_time;
use arms::layout_kinematics;
use cpu_time::CpuTime;
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use nalgebra::Point3;

use parsurg::skills::coordination::{ArmKinematics, ArmStart};
use parsurg::skills::schedule::{build, solve, ArmState, Instance, DEFAULT_NODE_BUDGET};
use parsurg::skills::sim_skills::SkillParams;
use parsurg::world::SceneConfig;

/// The task model of `scene`'s layout for `seed`, the arms at their start joints.
fn instance(scene: &str, seed: u64) -> Instance {
    let models = parsurg::models::models_dir(None);
    let config =
        SceneConfig::load(&models.join(format!("scenes/{scene}.toml"))).expect("the scene loads");
    let layout = config.layout(seed).expect("a layout");
    let params = SkillParams::from_scene(&config, &layout);
    let kinematics: Vec<ArmKinematics> = layout_kinematics(&layout);
    let rcms: Vec<Point3<f64>> = layout
        .arms
        .iter()
        .map(|a| a.world_from_rcm.translation.vector.into())
        .collect();
    let states: Vec<ArmState<'_>> = layout
        .arms
        .iter()
        .zip(&kinematics)
        .zip(&rcms)
        .map(|((a, k), rcm)| {
            let joints = parsurg::arm_api::start_joints(
                k.psm(),
                &a.world_from_rcm,
                a.world_from_home.as_ref(),
                &parsurg::arm_api::HOME_JOINTS,
            )
            .expect("start joints");
            ArmState {
                kinematics: k,
                start: ArmStart {
                    joints,
                    jaw_setpoint_rad: 0.0,
                    jaw_measured_rad: 0.0,
                },
                rcm: *rcm,
                home: a.world_from_home.expect("the scene has homes"),
                drops_done: 0,
                open_jaw_first: true,
            }
        })
        .collect();
    let pieces: Vec<Point3<f64>> = layout.pieces.iter().map(|p| p.position()).collect();
    let bowl = layout.bowl.as_ref().expect("a bowl").position;
    build(&params, &rcms, &bowl, &pieces, &states).expect("the model builds")
}

fn benches(c: &mut Criterion<CpuTime>) {
    for (scene, label) in [
        ("debridement", "8 pieces 2 arms"),
        ("debridement3", "12 pieces 3 arms"),
    ] {
        let inst = instance(scene, 1);
        let mut group = c.benchmark_group(format!("schedule {label}"));
        group.sample_size(10);
        group.bench_function("solve (default node budget)", |b| {
            b.iter(|| solve(black_box(&inst), DEFAULT_NODE_BUDGET).expect("a schedule"))
        });
        group.bench_function("build the task model", |b| {
            b.iter(|| instance(black_box(scene), 1))
        });
        group.finish();
    }
}

criterion_group! {
    name = schedule;
    config = Criterion::default().with_measurement(CpuTime::THREAD);
    targets = benches
}
criterion_main!(schedule);
