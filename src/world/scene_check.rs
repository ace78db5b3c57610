//! The checks a parsed scene file must pass before a layout is made from it: each failure names the
//! field and its value (positive sizes, an even piece count, a bite the needle can span, …).

use super::scene::{SceneConfig, Task};
use crate::files::FileError;

/// Fraction of the randomisation area the pieces' spacing discs may cover; random sequential placement
/// jams near 0.55, so 0.3 keeps placement quick for every seed.
const MAX_PIECE_DENSITY: f64 = 0.3;

type Check = Result<(), FileError>;

fn positive(c: &SceneConfig, field: &str, v: f64) -> Check {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(c.invalid(field, v, "must be a positive number"))
    }
}

fn finite(c: &SceneConfig, field: &str, v: &[f64]) -> Check {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(c.invalid(field, v, "must be finite numbers"))
    }
}

fn nonzero_vector(c: &SceneConfig, field: &str, v: &[f64; 3]) -> Check {
    finite(c, field, v)?;
    if v.iter().map(|x| x * x).sum::<f64>().sqrt() > 1e-9 {
        Ok(())
    } else {
        Err(c.invalid(field, v, "must be a non-zero direction"))
    }
}

fn unit_sign(c: &SceneConfig, field: &str, v: f64) -> Check {
    if v == 1.0 || v == -1.0 {
        Ok(())
    } else {
        Err(c.invalid(field, v, "must be 1 or -1"))
    }
}

/// Runs every check on `c`.
pub(crate) fn check(c: &SceneConfig) -> Check {
    positive(c, "scene.timeout_s", c.scene.timeout_s)?;
    check_arms(c)?;
    check_tissue(c)?;
    check_task_tables(c)?;
    check_pieces(c)?;
    check_bowl(c)?;
    check_pieces_clear_of_bowl(c)?;
    check_suturing(c)?;
    check_reach(c)?;
    check_camera(c)
}

/// At least one arm, each placed by finite numbers, with an arm file that exists.
fn check_arms(c: &SceneConfig) -> Check {
    if c.arms.is_empty() {
        return Err(c.invalid("arms", "{}", "a scene needs at least one arm"));
    }
    for (name, arm) in &c.arms {
        finite(
            c,
            &format!("arms.{name}.rcm_position_m"),
            &arm.rcm_position_m,
        )?;
        finite(c, &format!("arms.{name}.rcm_rpy_deg"), &arm.rcm_rpy_deg)?;
        if let Some(home) = &arm.home_tip_m {
            finite(c, &format!("arms.{name}.home_tip_m"), home)?;
        }
        if !c.arm_file(arm).is_file() {
            let tried: Vec<String> = c
                .arm_file_candidates(arm)
                .iter()
                .map(|p| p.display().to_string())
                .collect();
            return Err(c.invalid(
                &format!("arms.{name}.arm_file"),
                &arm.arm_file,
                format!(
                    "no such file (relative to the scene file, then the models folder); tried {}",
                    tried.join(", ")
                ),
            ));
        }
    }
    Ok(())
}

/// The tissue placed by finite numbers, with a positive size and a turn of 0–90°.
fn check_tissue(c: &SceneConfig) -> Check {
    let t = &c.tissue;
    finite(c, "tissue.surface_height_m", &[t.surface_height_m])?;
    finite(c, "tissue.centre_m", &t.centre_m)?;
    positive(c, "tissue.extent_m[0]", t.extent_m[0])?;
    positive(c, "tissue.extent_m[1]", t.extent_m[1])?;
    positive(c, "tissue.thickness_m", t.thickness_m)?;
    if !(0.0..=90.0).contains(&t.random_rotation_deg) {
        return Err(c.invalid(
            "tissue.random_rotation_deg",
            t.random_rotation_deg,
            "must be between 0 and 90",
        ));
    }
    Ok(())
}

/// The tables the scene's task needs.
fn check_task_tables(c: &SceneConfig) -> Check {
    match c.scene.task {
        Task::Debridement => {
            for (field, present) in [("pieces", c.pieces.is_some()), ("bowl", c.bowl.is_some())] {
                if !present {
                    return Err(c.invalid(
                        field,
                        "missing",
                        "a debridement scene needs this table",
                    ));
                }
            }
        }
        Task::Mts => {
            for (field, present) in [
                ("wound", c.wound.is_some()),
                ("throws", c.throws.is_some()),
                ("suturing", c.suturing.is_some()),
                ("needles", !c.needles.is_empty()),
            ] {
                if !present {
                    return Err(c.invalid(field, "missing", "an MTS scene needs this table"));
                }
            }
        }
    }
    Ok(())
}

/// The grasp height positive, the clearance height above it.
fn check_reach(c: &SceneConfig) -> Check {
    let r = &c.reach;
    positive(c, "reach.grasp_height_m", r.grasp_height_m)?;
    if !(r.clearance_height_m.is_finite() && r.clearance_height_m > r.grasp_height_m) {
        return Err(c.invalid(
            "reach.clearance_height_m",
            r.clearance_height_m,
            "must be above reach.grasp_height_m",
        ));
    }
    Ok(())
}

/// A camera placed by finite numbers, whose view is not along its image's up.
fn check_camera(c: &SceneConfig) -> Check {
    let cam = &c.camera;
    finite(c, "camera.position_m", &cam.position_m)?;
    finite(c, "camera.look_at_m", &cam.look_at_m)?;
    nonzero_vector(c, "camera.image_up", &cam.image_up)?;
    let view: Vec<f64> = (0..3)
        .map(|i| cam.look_at_m[i] - cam.position_m[i])
        .collect();
    let view = nalgebra::Vector3::new(view[0], view[1], view[2]);
    let up = nalgebra::Vector3::from(cam.image_up);
    if view.norm() < 1e-6 || view.normalize().cross(&up.normalize()).norm() < 1e-3 {
        return Err(c.invalid(
            "camera.look_at_m",
            cam.look_at_m,
            "must differ from camera.position_m, and the view must not be parallel to camera.image_up",
        ));
    }
    Ok(())
}

fn check_pieces(c: &SceneConfig) -> Check {
    let Some(p) = &c.pieces else { return Ok(()) };
    let arms = c.arms.len().max(1);
    if p.count == 0 || p.count % arms != 0 {
        return Err(c.invalid(
            "pieces.count",
            p.count,
            format!(
                "must be positive and a multiple of the scene's {arms} arms (pieces are shared \
                 evenly between the arms)"
            ),
        ));
    }
    for (i, s) in p.size_m.iter().enumerate() {
        positive(c, &format!("pieces.size_m[{i}]"), *s)?;
    }
    if p.colors.is_empty() {
        return Err(c.invalid("pieces.colors", "[]", "needs at least one colour"));
    }
    for (i, col) in p.colors.iter().enumerate() {
        if p.colors[..i].iter().any(|o| o.name == col.name) {
            return Err(c.invalid(&format!("pieces.colors[{i}].name"), &col.name, "repeated"));
        }
    }
    finite(c, "pieces.area_centre_m", &p.area_centre_m)?;
    for (i, h) in p.area_half_extent_m.iter().enumerate() {
        if !(h.is_finite() && *h >= 0.0) {
            return Err(c.invalid(
                &format!("pieces.area_half_extent_m[{i}]"),
                *h,
                "must be zero or positive",
            ));
        }
    }
    let footprint = p.size_m[0].hypot(p.size_m[1]);
    if !(p.min_spacing_m.is_finite() && p.min_spacing_m >= footprint) {
        return Err(c.invalid(
            "pieces.min_spacing_m",
            p.min_spacing_m,
            format!(
                "must be at least the pieces' diagonal ({footprint:.4} m) so they never overlap"
            ),
        ));
    }
    let s = p.min_spacing_m;
    let area = (2.0 * p.area_half_extent_m[0] + s) * (2.0 * p.area_half_extent_m[1] + s);
    let covered = p.count as f64 * std::f64::consts::PI * (s / 2.0).powi(2);
    if covered > MAX_PIECE_DENSITY * area {
        return Err(c.invalid(
            "pieces.count",
            p.count,
            format!(
                "{} pieces {s} m apart do not fit in the area; enlarge pieces.area_half_extent_m",
                p.count
            ),
        ));
    }
    Ok(())
}

fn check_bowl(c: &SceneConfig) -> Check {
    let Some(b) = &c.bowl else { return Ok(()) };
    finite(c, "bowl.position_m", &b.position_m)?;
    positive(c, "bowl.bottom_radius_m", b.bottom_radius_m)?;
    positive(c, "bowl.top_radius_m", b.top_radius_m)?;
    positive(c, "bowl.height_m", b.height_m)?;
    if b.top_radius_m < b.bottom_radius_m {
        return Err(c.invalid(
            "bowl.top_radius_m",
            b.top_radius_m,
            "must be at least bowl.bottom_radius_m (the bowl opens upwards)",
        ));
    }
    Ok(())
}

/// No piece may be placed under the bowl: the randomisation area, at any tissue rotation, keeps every
/// piece's footprint outside the bowl's rim.
fn check_pieces_clear_of_bowl(c: &SceneConfig) -> Check {
    let (Some(p), Some(b)) = (&c.pieces, &c.bowl) else {
        return Ok(());
    };
    let clearance = b.top_radius_m + 0.5 * p.size_m[0].hypot(p.size_m[1]);
    let range = c.tissue.random_rotation_deg.to_radians();
    const SAMPLES: usize = 31;
    for k in 0..SAMPLES {
        let angle = range * (2.0 * k as f64 / (SAMPLES - 1) as f64 - 1.0);
        // The bowl's centre in the tissue frame turned by `angle` about the tissue centre.
        let (dx, dy) = (
            b.position_m[0] - c.tissue.centre_m[0],
            b.position_m[1] - c.tissue.centre_m[1],
        );
        let (sin, cos) = (-angle).sin_cos();
        let local = [cos * dx - sin * dy, sin * dx + cos * dy];
        let outside: Vec<f64> = (0..2)
            .map(|i| ((local[i] - p.area_centre_m[i]).abs() - p.area_half_extent_m[i]).max(0.0))
            .collect();
        let distance = outside[0].hypot(outside[1]);
        if distance < clearance {
            return Err(c.invalid(
                "bowl.position_m",
                b.position_m,
                format!(
                    "pieces could be placed {distance:.4} m from the bowl's centre, under its rim \
                     (need {clearance:.4} m): move the bowl or pieces.area_centre_m"
                ),
            ));
        }
    }
    Ok(())
}

fn check_suturing(c: &SceneConfig) -> Check {
    if let Some(w) = &c.wound {
        finite(c, "wound.centre_m", &w.centre_m)?;
        positive(c, "wound.length_m", w.length_m)?;
        positive(c, "wound.width_m", w.width_m)?;
    }
    if let Some(s) = &c.suturing {
        positive(c, "suturing.entry_tolerance_m", s.entry_tolerance_m)?;
        positive(c, "suturing.circle_tolerance_m", s.circle_tolerance_m)?;
        positive(c, "suturing.grasp_tolerance_m", s.grasp_tolerance_m)?;
        positive(c, "suturing.jaw_length_m", s.jaw_length_m)?;
    }
    for (i, n) in c.needles.iter().enumerate() {
        let f = |name: &str| format!("needles[{i}].{name}");
        positive(c, &f("radius_m"), n.radius_m)?;
        positive(c, &f("wire_radius_m"), n.wire_radius_m)?;
        finite(c, &f("centre_m"), &n.centre_m)?;
        nonzero_vector(c, &f("axis"), &n.axis)?;
        nonzero_vector(c, &f("tail_direction"), &n.tail_direction)?;
        let axis = nalgebra::Vector3::from(n.axis).normalize();
        let tail = nalgebra::Vector3::from(n.tail_direction).normalize();
        if axis.cross(&tail).norm() < 1e-3 {
            return Err(c.invalid(
                &f("tail_direction"),
                n.tail_direction,
                "is parallel to the axis",
            ));
        }
        if !c.arms.contains_key(&n.held_by) {
            return Err(c.invalid(&f("held_by"), &n.held_by, "names no arm of [arms]"));
        }
        if !(0.0..=180.0).contains(&n.grasp_angle_deg) {
            return Err(c.invalid(
                &f("grasp_angle_deg"),
                n.grasp_angle_deg,
                "must be in [0, 180]",
            ));
        }
        positive(c, &f("grasp_depth_m"), n.grasp_depth_m)?;
        unit_sign(c, &f("axis_sign"), n.axis_sign)?;
    }
    if let Some(t) = &c.throws {
        if t.count == 0 {
            return Err(c.invalid("throws.count", t.count, "must be at least 1"));
        }
        positive(c, "throws.spacing_m", t.spacing_m)?;
        positive(c, "throws.bite_m", t.bite_m)?;
        positive(c, "throws.mark_radius_m", t.mark_radius_m)?;
        unit_sign(c, "throws.first_at_x_sign", t.first_at_x_sign)?;
        for (i, n) in c.needles.iter().enumerate() {
            if t.bite_m >= 2.0 * n.radius_m {
                return Err(c.invalid(
                    "throws.bite_m",
                    t.bite_m,
                    format!(
                        "must be below the diameter of needles[{i}] ({} m)",
                        2.0 * n.radius_m
                    ),
                ));
            }
        }
    }
    Ok(())
}
