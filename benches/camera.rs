//! Criterion benchmarks of the endoscope, per stereo pair, on both scenes (debridement, suturing):
//! rendering the frames of a sim run with both arms moving, as the sim's endoscope does (one renderer,
//! whose still layer holds what does not move; the images copied out) and in full (every shape drawn, in list order: the
//! renderer before the still layer); perceiving (HSV, contours, association, triangulation) the scene's
//! start frame and the frames of that run.
//!
//! With `PARSURG_BENCH_CPU_TIME=1` the same benchmarks also run measured in the process's CPU time
//! (all threads), named `cpu_time/…`: on a machine shared with other work, wall time includes the
//! time the process waited for a core, CPU time much less so.

#[path = "support/cpu_time.rs"]
mod cpu_time;
use cpu_time::CpuTime;

use criterion::measurement::{Measurement, WallTime};
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use parsurg::camera::{Eye, Perception, PerceptionConfig, Renderer, StereoCamera, StereoFrame};
use parsurg::world::arm::{ArmCommand, OperatingState};
use parsurg::world::{SceneConfig, Sim, SimOptions, VisualShape};

/// Two joint-space poses each arm swings between (as in the `sim` bench), so both keep moving
/// through the camera's view.
const SWING: [[f64; 6]; 2] = [
    [0.3, 0.2, 0.10, 0.5, 0.3, -0.3],
    [-0.3, -0.2, 0.12, -0.5, -0.3, 0.3],
];
/// Frames of the run: one every this many control periods (0.2 s)...
const FRAME_EVERY_PERIODS: usize = 20;
/// ...this many, after the first 2 s (pieces at rest).
const FRAMES: usize = 40;

/// The visual shapes of `FRAMES` moments of a sim run in which both arms swing.
fn moving_shapes(sim: &mut Sim) -> Vec<Vec<VisualShape>> {
    let mut next = [0, 1];
    let mut out = Vec::new();
    for period in 0..200 + FRAMES * FRAME_EVERY_PERIODS {
        for (i, n) in next.iter_mut().enumerate() {
            if sim.arm_state(i).operating_state != OperatingState::Busy {
                let name = sim.arm_names()[i].to_owned();
                sim.command(&name, ArmCommand::MoveJp(SWING[*n]))
                    .expect("the swing pose is reachable");
                *n = 1 - *n;
            }
        }
        sim.step().expect("the sim steps");
        if period >= 200 && period % FRAME_EVERY_PERIODS == 0 {
            out.push(sim.visual_shapes());
        }
    }
    out
}

fn benches<M: Measurement + 'static>(c: &mut Criterion<M>, prefix: &str) {
    let models = parsurg::models::models_dir(None);
    for scene in ["debridement", "mts"] {
        let layout = SceneConfig::load(&models.join("scenes").join(format!("{scene}.toml")))
            .expect("scene loads")
            .layout(0)
            .expect("seed 0 lays out");
        let mut sim = Sim::new(&layout, SimOptions::default()).expect("sim builds");
        let start_shapes = sim.visual_shapes();
        let runs = moving_shapes(&mut sim);
        let camera = StereoCamera::load(&models.join("ecm.toml"))
            .expect("models/ecm.toml loads")
            .with_world_from_camera(layout.world_from_camera);
        let mut renderer = Renderer::new(camera.clone());
        let mut frames = renderer.render(&runs[0]);
        let mut k = 0;
        // As the sim's endoscope does: the images copied out for the message.
        c.bench_function(&format!("{prefix}render_stereo_pair_{scene}"), |b| {
            b.iter(|| {
                k = (k + 1) % runs.len();
                let view = renderer.render_view(black_box(&runs[k]));
                (view.left.bgr.clone(), view.right.bgr.clone())
            })
        });
        let mut full = Renderer::new(camera.clone());
        c.bench_function(&format!("{prefix}render_stereo_pair_{scene}_full"), |b| {
            b.iter(|| {
                k = (k + 1) % runs.len();
                full.render_eye(Eye::Left, black_box(&runs[k]), &mut frames.left);
                full.render_eye(Eye::Right, black_box(&runs[k]), &mut frames.right);
            })
        });
        let config = PerceptionConfig::load(&models.join("perception.toml"))
            .expect("models/perception.toml loads")
            .for_task(layout.task);
        let mut perception = Perception::new(camera, config).expect("perception builds");
        let start = renderer.render(&start_shapes);
        c.bench_function(&format!("{prefix}perceive_stereo_pair_{scene}"), |b| {
            b.iter(|| {
                perception
                    .detect_frames(black_box(&start))
                    .expect("perceives")
            })
        });
        let moving: Vec<StereoFrame> = runs.iter().map(|s| renderer.render(s)).collect();
        // The instruments are in view: their share of the pixels (both eyes, all frames).
        let instrument_px: usize = moving
            .iter()
            .zip(&runs)
            .flat_map(|(f, s)| {
                [&f.left, &f.right].map(|e| {
                    e.shape_index
                        .iter()
                        .filter(|&&i| s.get(i as usize).is_some_and(|v| v.name.starts_with("PSM")))
                        .count()
                })
            })
            .sum();
        let share =
            instrument_px as f64 / (2 * moving.len() * moving[0].left.shape_index.len()) as f64;
        eprintln!(
            "{scene}: instruments cover {:.1} % of the pixels of the moving frames",
            100.0 * share
        );
        assert!(share > 0.02, "the instruments are out of view");
        c.bench_function(
            &format!("{prefix}perceive_stereo_pair_{scene}_moving"),
            |b| {
                b.iter(|| {
                    k = (k + 1) % moving.len();
                    perception
                        .detect_frames(black_box(&moving[k]))
                        .expect("perceives")
                })
            },
        );
    }
}

fn wall_time(c: &mut Criterion<WallTime>) {
    benches(c, "");
}

fn cpu_time(c: &mut Criterion<CpuTime>) {
    if std::env::var_os("PARSURG_BENCH_CPU_TIME").is_some() {
        benches(c, "cpu_time/");
    }
}

criterion_group!(camera, wall_time);
criterion_group! {
    name = camera_cpu;
    config = Criterion::default().with_measurement(CpuTime::PROCESS);
    targets = cpu_time
}
criterion_main!(camera, camera_cpu);
