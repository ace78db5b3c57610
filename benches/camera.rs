//! Criterion benchmarks of the endoscope: rendering a stereo pair of the debridement scene (with the
//! instruments) and perceiving it (HSV, contours, association, triangulation), and both for suturing.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use parsurg::camera::{Perception, PerceptionConfig, Renderer, StereoCamera};
use parsurg::world::{SceneConfig, Sim, SimOptions};

fn benches(c: &mut Criterion) {
    let models = parsurg::models::models_dir(None);
    for scene in ["debridement", "mts"] {
        let layout = SceneConfig::load(&models.join("scenes").join(format!("{scene}.toml")))
            .expect("scene loads")
            .layout(0)
            .expect("seed 0 lays out");
        let shapes = Sim::new(&layout, SimOptions::default())
            .expect("sim builds")
            .visual_shapes();
        let camera = StereoCamera::load(&models.join("ecm.toml"))
            .expect("models/ecm.toml loads")
            .with_world_from_camera(layout.world_from_camera);
        let mut renderer = Renderer::new(camera.clone());
        let mut frames = renderer.render(&shapes);
        c.bench_function(&format!("render_stereo_pair_{scene}"), |b| {
            b.iter(|| renderer.render_into(black_box(&shapes), &mut frames))
        });
        let config = PerceptionConfig::load(&models.join("perception.toml"))
            .expect("models/perception.toml loads")
            .for_task(layout.task);
        let mut perception = Perception::new(camera, config).expect("perception builds");
        c.bench_function(&format!("perceive_stereo_pair_{scene}"), |b| {
            b.iter(|| {
                perception
                    .detect_frames(black_box(&frames))
                    .expect("perceives")
            })
        });
    }
}

criterion_group!(camera, benches);
criterion_main!(camera);
