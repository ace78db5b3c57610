//! The renderer's still layer never goes stale: in real trials (debridement, where the arms carry
//! pieces to the bowl, and suturing, where they carry needles), every frame the sim renders through one
//! long-lived `Renderer` (which copies its layer of still shapes and draws only what moves) equals a
//! full render of the same shape list in list order, bit for bit: colour, depth and shape index.

use std::cell::RefCell;
use std::rc::Rc;

use parsurg::camera::{Eye, Frame, Renderer, StereoCamera, StereoFrame};
use parsurg::experiment::TrialResult;
use parsurg::trial::run::opencv_perception;
use parsurg::trial::sim_node::Endoscope;
use parsurg::trial::{run_trial, TrialConfig};
use parsurg::world::collision::CollisionResponse;
use parsurg::world::sim::Sim;
use parsurg::world::VisualShape;

use crate::support::{models, repo};

/// Renders each frame twice — with the still layer and in full — and keeps count in `Counts`.
struct CheckedEndoscope {
    cached: Renderer,
    full: Renderer,
    counts: Rc<RefCell<Counts>>,
    last: Option<Vec<VisualShape>>,
}

/// What a checked trial rendered.
#[derive(Debug, Default)]
struct Counts {
    frames: usize,
    /// Frames drawn over the still layer (the first two cannot be: a shape is still once seen twice).
    from_layer: usize,
    /// Frames in which an instrument stood elsewhere than in the frame before.
    arms_moved: usize,
    /// Frames in which a piece or needle stood elsewhere than in the frame before.
    objects_moved: usize,
    mismatches: Vec<String>,
}

impl CheckedEndoscope {
    fn moved(&self, shapes: &[VisualShape], of: impl Fn(&VisualShape) -> bool) -> bool {
        let Some(last) = &self.last else {
            return false;
        };
        shapes.iter().filter(|s| of(s)).any(|s| {
            last.iter()
                .find(|l| l.name == s.name)
                .is_none_or(|l| l.world_from_shape != s.world_from_shape)
        })
    }
}

fn differences(eye: &str, a: &Frame, b: &Frame) -> Option<String> {
    let pixels = |f: &Frame| f.shape_index.len();
    if (a.width, a.height) != (b.width, b.height) {
        return Some(format!("{eye}: sizes differ"));
    }
    let bgr = a.bgr.iter().zip(&b.bgr).filter(|(x, y)| x != y).count();
    let index = (0..pixels(a))
        .filter(|&i| a.shape_index[i] != b.shape_index[i])
        .count();
    let depth = a
        .depth_map_m()
        .iter()
        .zip(b.depth_map_m())
        .filter(|(x, y)| x.to_bits() != y.to_bits())
        .count();
    (bgr + index + depth > 0)
        .then(|| format!("{eye}: {bgr} bytes, {index} shape indices, {depth} depths differ"))
}

impl Endoscope for CheckedEndoscope {
    fn render(&mut self, sim: &Sim) -> (u32, u32, Vec<u8>, Vec<u8>) {
        let shapes = sim.visual_shapes();
        let cached = self.cached.render(&shapes);
        let mut full = StereoFrame {
            left: Frame::new(0, 0, [0; 3]),
            right: Frame::new(0, 0, [0; 3]),
        };
        self.full.render_eye(Eye::Left, &shapes, &mut full.left);
        self.full.render_eye(Eye::Right, &shapes, &mut full.right);
        let arms_moved = self.moved(&shapes, |s| s.name.starts_with("PSM"));
        let objects_moved = self.moved(&shapes, |s| s.class.is_some());
        let mut counts = self.counts.borrow_mut();
        for (eye, a, b) in [
            ("left", &cached.left, &full.left),
            ("right", &cached.right, &full.right),
        ] {
            if let Some(d) = differences(eye, a, b) {
                let at = format!("frame {} at {} us", counts.frames, sim.utime());
                counts.mismatches.push(format!("{at}: {d}"));
            }
        }
        counts.frames += 1;
        counts.from_layer += usize::from(self.cached.still_shapes() > 0);
        counts.arms_moved += usize::from(arms_moved);
        counts.objects_moved += usize::from(objects_moved);
        self.last = Some(shapes);
        (
            cached.left.width,
            cached.left.height,
            cached.left.bgr,
            cached.right.bgr,
        )
    }
}

/// Runs a trial with the checked endoscope; returns its result and counts.
fn checked_trial(scene: &str, plan: &str, seed: u64) -> (TrialResult, Counts) {
    let config = TrialConfig {
        scene: repo(&format!("models/scenes/{scene}.toml")),
        plan: repo(&format!("models/plans/{plan}.scxml")),
        seed,
        collision_response: CollisionResponse::None,
        url: "memq://".into(),
        log: None,
        realtime: false,
        models: models(),
        // Besides the frames the executive asks for, one every 0.2 s: more frames with moving arms.
        frame_rate_hz: Some(5.0),
        lockstep: parsurg::trial::wake::LockstepMode::default(),
    };
    let counts = Rc::new(RefCell::new(Counts::default()));
    let result = run_trial(
        &config,
        |layout| {
            let camera = StereoCamera::load(&models().join("ecm.toml"))?
                .with_world_from_camera(layout.world_from_camera);
            Ok(CheckedEndoscope {
                cached: Renderer::new(camera.clone()),
                full: Renderer::new(camera),
                counts: counts.clone(),
                last: None,
            })
        },
        |layout| Ok(opencv_perception(&models(), layout)?),
    )
    .expect("the trial runs");
    let counts = counts.take();
    (result, counts)
}

fn check(scene: &str, plan: &str, seed: u64) {
    let (result, counts) = checked_trial(scene, plan, seed);
    let what = format!("{scene} {plan} seed {seed}: {counts:?}");
    assert!(counts.mismatches.is_empty(), "{what}");
    assert!(result.success, "{what}: {result:?}");
    // Enough frames, most of them from the layer, with arms and objects moving between them.
    assert!(counts.frames >= 10, "{what}");
    assert!(counts.from_layer + 2 >= counts.frames, "{what}");
    assert!(counts.arms_moved * 2 >= counts.frames, "{what}");
    assert!(counts.objects_moved >= 2, "{what}");
}

#[test]
fn debridement_frames_with_the_still_layer_equal_full_renders() {
    check("debridement", "hcsm", 1);
}

#[test]
fn suturing_frames_with_the_still_layer_equal_full_renders() {
    check("mts", "parallel", 1);
}
