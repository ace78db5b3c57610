//! Criterion benchmarks of the coordination check per motion command: predicting a `move_cp`'s swept
//! volume (IK, trapezoid, FK and capsules per control period) and granting it against the other
//! arm's reservations — clear at once, or after a search for the start delay of a crossing.
//!
//! Measured in the thread's CPU time (`CLOCK_THREAD_CPUTIME_ID`), not wall time: on a machine shared
//! with other jobs, wall time counts the time the thread waited for a core; what the executive's tick
//! spends is its CPU time.

#[path = "support/arms.rs"]
mod arms;
#[path = "support/cpu_time.rs"]
mod cpu_time;
use arms::layout_kinematics;
use cpu_time::CpuTime;
use criterion::{black_box, criterion_group, criterion_main, BatchSize, Criterion};
use nalgebra::{Isometry3, Translation3};
use parsurg::kinematics::tool_down_rotation;
use parsurg::skills::coordination::{
    ArmKinematics, ArmStart, Decision, MotionGoal, Reservations, MARGIN_M,
};
use parsurg::world::{SceneConfig, Sim, SimOptions};

fn down_at(x: f64, y: f64, z: f64) -> MotionGoal {
    MotionGoal::MoveCp(Isometry3::from_parts(
        Translation3::new(x, y, z),
        tool_down_rotation(),
    ))
}

fn benches(c: &mut Criterion<CpuTime>) {
    let models = parsurg::models::models_dir(None);
    let layout = SceneConfig::load(&models.join("scenes/debridement.toml"))
        .expect("models/scenes/debridement.toml loads")
        .layout(3)
        .expect("a layout");
    let arms: Vec<ArmKinematics> = layout_kinematics(&layout);
    // Where the sim starts each arm (the scene's home).
    let sim = Sim::new(&layout, SimOptions::default()).expect("the sim builds");
    let start = |i: usize| ArmStart {
        joints: *sim.arm(i).joints(),
        jaw_setpoint_rad: sim.arm(i).jaw_setpoint_rad(),
        jaw_measured_rad: sim.arm(i).jaw_rad(),
    };
    let (home1, home) = (start(0), start(1));
    let mut base = Reservations::new(MARGIN_M);
    base.add_arm("PSM1", arms[0].hold(&home1), "home").unwrap();
    base.add_arm("PSM2", arms[1].hold(&home), "home").unwrap();
    // PSM1 goes to the middle and back out to its side.
    let in1 = arms[0]
        .predict(&home1, &down_at(0.0, -0.01, 0.02), "in")
        .unwrap();
    let out1 = arms[0]
        .predict(&in1.end, &down_at(0.035, -0.01, 0.03), "out")
        .unwrap();
    let Decision::Granted(g) = base.request(&in1, 0).unwrap() else {
        panic!("free")
    };
    base.request(&out1, g.end_utime).unwrap();

    let far = down_at(-0.04, 0.02, 0.03);
    let crossing = down_at(0.0, -0.01, 0.02);
    let predicted_far = arms[1].predict(&home, &far, "far").unwrap();
    let predicted_crossing = arms[1].predict(&home, &crossing, "crossing").unwrap();
    eprintln!(
        "samples: far {} ({:.2} s), crossing {} ({:.2} s); PSM1 reserved {} + {}",
        predicted_far.samples.len(),
        predicted_far.duration_s,
        predicted_crossing.samples.len(),
        predicted_crossing.duration_s,
        in1.samples.len(),
        out1.samples.len()
    );

    c.bench_function("coordination/predict_move_cp", |b| {
        b.iter(|| black_box(arms[1].predict(&home, black_box(&crossing), "m").unwrap()))
    });
    // The same motion as a joint goal: the prediction without the IK.
    let joint_goal = MotionGoal::MoveJp(predicted_crossing.end.joints);
    c.bench_function("coordination/predict_move_jp", |b| {
        b.iter(|| black_box(arms[1].predict(&home, black_box(&joint_goal), "m").unwrap()))
    });
    c.bench_function("coordination/request_clear", |b| {
        b.iter_batched(
            || base.clone(),
            |mut r| black_box(r.request(&predicted_far, 0).unwrap()),
            BatchSize::SmallInput,
        )
    });
    c.bench_function("coordination/request_delayed", |b| {
        b.iter_batched(
            || base.clone(),
            |mut r| {
                let d = r.request(&predicted_crossing, 0).unwrap();
                assert!(matches!(&d, Decision::Granted(g) if g.delay_utime > 0));
                black_box(d)
            },
            BatchSize::SmallInput,
        )
    });
    c.bench_function("coordination/check_per_command", |b| {
        b.iter_batched(
            || base.clone(),
            |mut r| {
                let m = arms[1].predict(&home, black_box(&crossing), "m").unwrap();
                black_box(r.request(&m, 0).unwrap())
            },
            BatchSize::SmallInput,
        )
    });
}

criterion_group! {
    name = coordination;
    config = Criterion::default().with_measurement(CpuTime::THREAD);
    targets = benches
}
criterion_main!(coordination);
