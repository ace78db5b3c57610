//! Layouts are deterministic per seed and differ across seeds; pieces keep their spacing inside the
//! area; the MTS tissue turns by at most ±15° and its throws turn with it.

use parsurg::world::{Layout, SceneConfig, Shape};

fn scene(name: &str) -> SceneConfig {
    let file = parsurg::models::models_dir(None)
        .join("scenes")
        .join(format!("{name}.toml"));
    SceneConfig::load(&file).unwrap()
}

#[test]
fn the_same_seed_gives_the_same_layout_and_other_seeds_differ() {
    for name in ["debridement", "mts"] {
        let c = scene(name);
        let a = c.layout(7).unwrap();
        assert_eq!(a, c.layout(7).unwrap());
        let b = c.layout(8).unwrap();
        assert_ne!(a, b, "{name}: seeds 7 and 8 gave the same layout");
    }
}

#[test]
fn pieces_keep_their_spacing_inside_the_area() {
    let c = scene("debridement");
    let p = c.pieces.clone().unwrap();
    let mut closest = f64::INFINITY;
    for seed in 0..50 {
        let layout = c.layout(seed).unwrap();
        assert_eq!(layout.pieces.len(), p.count);
        for (i, a) in layout.pieces.iter().enumerate() {
            let pos = a.position();
            assert!((pos.x - p.area_centre_m[0]).abs() <= p.area_half_extent_m[0] + 1e-12);
            assert!((pos.y - p.area_centre_m[1]).abs() <= p.area_half_extent_m[1] + 1e-12);
            assert!(
                (pos.z - p.size_m[2] / 2.0).abs() < 1e-12,
                "piece {i} not on the surface"
            );
            for b in &layout.pieces[i + 1..] {
                let d = (a.position() - b.position()).norm();
                assert!(
                    d >= p.min_spacing_m,
                    "seed {seed}: pieces {} and {} {d} m apart",
                    a.id,
                    b.id
                );
                closest = closest.min(d);
            }
        }
        let colors: Vec<_> = layout.pieces.iter().map(|p| p.color.as_str()).collect();
        assert_eq!(colors[..4], ["green", "blue", "yellow", "purple"]);
    }
    // The spacing is a real constraint, not slack: some pair comes close to it.
    assert!(closest < 1.5 * p.min_spacing_m, "closest pair {closest}");
}

fn throw_direction(layout: &Layout) -> f64 {
    let (first, last) = (&layout.throws[0], layout.throws.last().unwrap());
    let along = first.entry - last.entry;
    along.y.atan2(along.x)
}

#[test]
fn mts_rotation_stays_within_15_degrees_and_moves_the_throws() {
    let c = scene("mts");
    let limit = 15f64.to_radians();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for seed in 0..200 {
        let layout = c.layout(seed).unwrap();
        let angle = layout.tissue_rotation_rad;
        assert!(angle.abs() <= limit + 1e-12, "seed {seed}: {angle}");
        lo = lo.min(angle);
        hi = hi.max(angle);
        // Throw 1 is at the pad's +x end; the wound direction turns with the tissue.
        assert!((throw_direction(&layout) - angle).abs() < 1e-9);
        for t in &layout.throws {
            let across = t.exit - t.entry;
            assert!((across.norm() - 0.014).abs() < 1e-12);
            assert!(
                (across.y.atan2(across.x) - (angle + std::f64::consts::FRAC_PI_2)).abs() < 1e-9
            );
        }
        let spacing = (layout.throws[0].entry - layout.throws[1].entry).norm();
        assert!((spacing - 0.014).abs() < 1e-12);
    }
    assert!(
        lo < -0.8 * limit && hi > 0.8 * limit,
        "rotations only in [{lo}, {hi}]"
    );
}

#[test]
fn needles_start_in_their_holders_jaws() {
    let layout = scene("mts").layout(3).unwrap();
    let suturing = layout.suturing.clone().unwrap();
    assert_eq!(layout.needles.len(), 2);
    for n in &layout.needles {
        let state = n.start_state(&suturing);
        assert_eq!(state.status(), parsurg::world::NeedleStatus::Grasped);
        assert!(
            (state.world_from_needle().translation.vector - n.world_from_needle.translation.vector)
                .norm()
                < 1e-12
        );
        // The jaws touch the needle where they hold it.
        assert!(state.grasp_distance(&n.world_from_jaw()) < 1e-9);
        assert!((n.tip() - n.tail()).norm() > 1.99 * n.radius_m);
    }
}

#[test]
fn visual_shapes_cover_every_static_thing() {
    let d = scene("debridement").layout(1).unwrap();
    let shapes = d.visual_shapes();
    let count = |class: &str| {
        shapes
            .iter()
            .filter(|s| s.class.as_deref() == Some(class))
            .count()
    };
    assert_eq!(count("bowl"), 1);
    let pieces = shapes
        .iter()
        .filter(|s| s.class.as_deref().is_some_and(|c| c.starts_with("piece_")))
        .count();
    assert_eq!(pieces, d.pieces.len());
    assert!(shapes
        .iter()
        .any(|s| s.name == "tissue" && matches!(s.shape, Shape::Box { .. })));
    let m = scene("mts").layout(1).unwrap();
    let shapes = m.visual_shapes();
    let count = |class: &str| {
        shapes
            .iter()
            .filter(|s| s.class.as_deref() == Some(class))
            .count()
    };
    assert_eq!(count("throw_mark"), 12);
    assert_eq!(count("needle"), 2);
    assert!(shapes.iter().any(|s| s.name == "wound"));
}

#[test]
fn the_camera_looks_down_from_10_to_15_cm() {
    for name in ["debridement", "mts"] {
        let layout = scene(name).layout(0).unwrap();
        let cam = layout.world_from_camera;
        let forward = cam.rotation * nalgebra::Vector3::z();
        assert!(forward.z < -0.99, "{name}: optical axis {forward:?}");
        assert!((0.10..=0.15).contains(&cam.translation.z));
        // Image right is world +x, image down is world −y.
        assert!((cam.rotation * nalgebra::Vector3::x()).x > 0.99);
        assert!((cam.rotation * nalgebra::Vector3::y()).y < -0.99);
    }
}
