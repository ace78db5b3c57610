//! Scene files load strictly: both shipped scenes load; a bad file (missing field, wrong type, bad value,
//! unknown field) fails with an error that names the file and the field (and the value where it has one).

use std::path::{Path, PathBuf};

use parsurg::files::FileError;
use parsurg::world::{SceneConfig, Task};

fn shipped(name: &str) -> PathBuf {
    parsurg::models::models_dir(None)
        .join("scenes")
        .join(format!("{name}.toml"))
}

/// Loads the shipped scene `name` edited by `edit`, from a temporary folder (arm files made absolute).
fn load_edited(
    name: &str,
    edit: impl Fn(String) -> String,
) -> (PathBuf, Result<SceneConfig, FileError>) {
    let original = std::fs::read_to_string(shipped(name)).unwrap();
    let edited = edit(original.clone());
    assert_ne!(edited, original, "the edit must change the file");
    let dvrk = parsurg::models::models_dir(None).join("dvrk");
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join(format!("bad-{name}.toml"));
    let text = edited.replace("\"../dvrk/", &format!("\"{}/", dvrk.display()));
    std::fs::write(&file, text).unwrap();
    let result = SceneConfig::load(&file);
    (file, result)
}

fn assert_error(file: &Path, result: Result<SceneConfig, FileError>, needles: &[&str]) {
    let message = result
        .expect_err("the bad file must be refused")
        .to_string();
    assert!(
        message.contains(&file.display().to_string()),
        "no file name in: {message}"
    );
    for n in needles {
        assert!(message.contains(n), "`{n}` missing from: {message}");
    }
}

#[test]
fn both_shipped_scenes_load() {
    let d = SceneConfig::load(&shipped("debridement")).unwrap();
    assert_eq!(d.scene.task, Task::Debridement);
    assert_eq!(d.pieces.as_ref().unwrap().count % 2, 0);
    assert!(d.bowl.is_some() && d.throws.is_none() && d.needles.is_empty());
    let m = SceneConfig::load(&shipped("mts")).unwrap();
    assert_eq!(m.scene.task, Task::Mts);
    assert_eq!(m.throws.as_ref().unwrap().count, 6);
    let spacing = m.throws.as_ref().unwrap().spacing_m;
    assert!((0.012..=0.016).contains(&spacing));
    assert!(m.needles.iter().all(|n| (n.radius_m - 0.010).abs() < 0.001));
    assert!(m.pieces.is_none() && m.bowl.is_none());
    for c in [&d, &m] {
        assert_eq!(c.arms.keys().collect::<Vec<_>>(), ["PSM1", "PSM2"]);
    }
}

#[test]
fn a_missing_field_is_named() {
    let (file, r) = load_edited("debridement", |s| s.replace("min_spacing_m = 0.012\n", ""));
    assert_error(&file, r, &["pieces", "min_spacing_m"]);
}

#[test]
fn a_wrong_type_is_named_with_its_line() {
    let (file, r) = load_edited("mts", |s| s.replace("bite_m = 0.014", "bite_m = \"wide\""));
    assert_error(&file, r, &["throws.bite_m", "wide"]);
}

#[test]
fn an_odd_piece_count_is_refused() {
    let (file, r) = load_edited("debridement", |s| s.replace("count = 8", "count = 7"));
    assert_error(&file, r, &["pieces.count", "7", "even"]);
}

#[test]
fn a_negative_radius_is_refused() {
    let (file, r) = load_edited("debridement", |s| {
        s.replace("top_radius_m = 0.0125", "top_radius_m = -0.0125")
    });
    assert_error(&file, r, &["bowl.top_radius_m", "-0.0125"]);
    let (file, r) = load_edited("mts", |s| {
        s.replacen("radius_m = 0.01018", "radius_m = -0.01", 1)
    });
    assert_error(&file, r, &["needles[0].radius_m", "-0.01"]);
}

#[test]
fn an_unknown_field_is_refused() {
    let (file, r) = load_edited("debridement", |s| {
        s.replace("height_m = 0.012", "height_m = 0.012\ndepth_m = 0.01")
    });
    assert_error(&file, r, &["bowl", "depth_m"]);
}

#[test]
fn a_bite_wider_than_the_needle_is_refused() {
    let (file, r) = load_edited("mts", |s| s.replace("bite_m = 0.014", "bite_m = 0.025"));
    assert_error(&file, r, &["throws.bite_m", "0.025", "diameter"]);
}

#[test]
fn a_missing_arm_file_is_named() {
    let (file, r) = load_edited("mts", |s| s.replace("arm/PSM2.json", "arm/PSM9.json"));
    assert_error(&file, r, &["arms.PSM2.arm_file", "PSM9.json"]);
}

#[test]
fn a_needle_held_by_no_arm_is_refused() {
    let (file, r) = load_edited("mts", |s| {
        s.replace("held_by = \"PSM2\"", "held_by = \"PSM3\"")
    });
    assert_error(&file, r, &["needles[1].held_by", "PSM3"]);
}

#[test]
fn too_many_pieces_for_the_area_are_refused() {
    let (file, r) = load_edited("debridement", |s| s.replace("count = 8", "count = 40"));
    assert_error(&file, r, &["pieces.count", "40"]);
}

#[test]
fn an_unreadable_file_is_named() {
    let file = shipped("no-such-scene");
    assert_error(&file.clone(), SceneConfig::load(&file), &["cannot read"]);
}

#[test]
fn a_bowl_over_the_piece_area_is_refused() {
    let (file, r) = load_edited("debridement", |s| {
        s.replace("position_m = [0.0, 0.022]", "position_m = [0.0, -0.01]")
    });
    assert_error(&file, r, &["bowl.position_m", "-0.01", "under its rim"]);
}

/// A shipped scene copied elsewhere, unchanged: its `arm_file = "../dvrk/arm/PSM1.json"` is not beside
/// the copy, so it is found as the shipped scene finds it (from the models folder's `scenes/`).
#[test]
fn a_copied_scene_finds_its_arm_files_in_the_models_folder() {
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("my-debridement.toml");
    std::fs::copy(shipped("debridement"), &copy).unwrap();
    let config = SceneConfig::load(&copy).unwrap();
    let models = parsurg::models::models_dir(None);
    for arm in config.arms.values() {
        let found = config.arm_file(arm);
        assert!(found.is_file(), "{}", found.display());
        assert!(
            found.starts_with(models.join("scenes")),
            "{}",
            found.display()
        );
    }
}

/// A lab's own arm file beside its scene (relative to the scene file) comes first.
#[test]
fn an_arm_file_beside_the_scene_comes_first() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(dir.path().join("scenes")).unwrap();
    let copy = dir.path().join("scenes/mine.toml");
    std::fs::copy(shipped("debridement"), &copy).unwrap();
    // The lab's own copy of the dVRK folder (arm, kinematic and tool files) beside its scenes.
    let models = parsurg::models::models_dir(None);
    for sub in ["arm", "kinematic", "tool"] {
        let to = dir.path().join("dvrk").join(sub);
        std::fs::create_dir_all(&to).unwrap();
        for entry in std::fs::read_dir(models.join("dvrk").join(sub)).unwrap() {
            let entry = entry.unwrap();
            std::fs::copy(entry.path(), to.join(entry.file_name())).unwrap();
        }
    }
    let own = dir.path().join("dvrk/arm/PSM1.json");
    let config = SceneConfig::load(&copy).unwrap();
    let found = config.arm_file(&config.arms["PSM1"]);
    assert_eq!(found.canonicalize().unwrap(), own.canonicalize().unwrap());
}

#[test]
fn a_missing_arm_file_names_every_path_tried() {
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("mine.toml");
    let text = std::fs::read_to_string(shipped("mts"))
        .unwrap()
        .replace("arm/PSM2.json", "arm/PSM9.json");
    std::fs::write(&copy, text).unwrap();
    let message = SceneConfig::load(&copy).unwrap_err().to_string();
    let models = parsurg::models::models_dir(None);
    for tried in [
        dir.path().join("../dvrk/arm/PSM9.json"),
        models.join("scenes/../dvrk/arm/PSM9.json"),
        models.join("../dvrk/arm/PSM9.json"),
    ] {
        assert!(
            message.contains(&tried.display().to_string()),
            "`{}` missing from: {message}",
            tried.display()
        );
    }
    assert!(message.contains("arms.PSM2.arm_file"), "{message}");
}

#[test]
fn arrays_of_the_wrong_length_are_refused_naming_the_field() {
    for (from, to, field) in [
        (
            "rcm_position_m = [0.08, 0.0, 0.10]",
            "rcm_position_m = [0.08, 0.0, 0.10, 0.5]",
            "arms.PSM1.rcm_position_m",
        ),
        (
            "rcm_position_m = [0.08, 0.0, 0.10]",
            "rcm_position_m = [0.08, 0.0]",
            "arms.PSM1.rcm_position_m",
        ),
    ] {
        let (file, result) = load_edited("debridement", |t| t.replacen(from, to, 1));
        let length = to.matches(',').count() + 1;
        assert_error(
            &file,
            result,
            &[
                field,
                &format!("invalid length {length}"),
                "an array of 3 values",
            ],
        );
    }
}

#[test]
fn nan_and_infinity_are_refused_naming_the_field() {
    for value in ["nan", "inf", "-inf"] {
        let to = format!("rcm_position_m = [0.08, {value}, 0.10]");
        let (file, result) = load_edited("debridement", |t| {
            t.replacen("rcm_position_m = [0.08, 0.0, 0.10]", &to, 1)
        });
        assert_error(&file, result, &["arms.PSM1.rcm_position_m", "finite"]);
    }
}
