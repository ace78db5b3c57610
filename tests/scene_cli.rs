//! `parsurg scene --scene NAME|FILE --seed N --json`: the JSON shape the issue spells out, identical bytes
//! for the same seed, and a clear error for a bad scene file.

use crate::support::parsurg_output as run;

fn layout(scene: &str, seed: &str) -> (Vec<u8>, serde_json::Value) {
    let out = run(&["scene", "--scene", scene, "--seed", seed, "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json = serde_json::from_slice(&out.stdout).unwrap();
    (out.stdout, json)
}

#[test]
fn debridement_json_has_the_contract_shape() {
    let (_, j) = layout("debridement", "4");
    for arm in ["PSM1", "PSM2"] {
        assert_eq!(
            j["arms"][arm]["world_from_rcm"].as_array().unwrap().len(),
            16
        );
    }
    let pieces = j["pieces"].as_array().unwrap();
    assert_eq!(pieces.len(), 8);
    for p in pieces {
        assert!(p["id"].is_u64() && p["color"].is_string());
        assert_eq!(p["position"].as_array().unwrap().len(), 3);
    }
    assert_eq!(j["bowl"]["position"].as_array().unwrap().len(), 3);
    assert!(j["bowl"]["radius_m"].as_f64().unwrap() > 0.0);
    assert_eq!(j["throws"].as_array().unwrap().len(), 0);
    assert_eq!(j["needles"].as_array().unwrap().len(), 0);
}

#[test]
fn mts_json_has_throws_and_needles() {
    let (_, j) = layout("mts", "4");
    let throws = j["throws"].as_array().unwrap();
    assert_eq!(throws.len(), 6);
    for t in throws {
        assert_eq!(t["entry"].as_array().unwrap().len(), 3);
        assert_eq!(t["exit"].as_array().unwrap().len(), 3);
    }
    let needles = j["needles"].as_array().unwrap();
    assert_eq!(needles.len(), 2);
    assert_eq!(needles[0]["position"].as_array().unwrap().len(), 3);
    assert_eq!(j["pieces"].as_array().unwrap().len(), 0);
    assert!(j["bowl"].is_null());
}

#[test]
fn the_same_seed_prints_the_same_bytes() {
    for scene in ["debridement", "mts"] {
        let (a, _) = layout(scene, "11");
        let (b, _) = layout(scene, "11");
        assert_eq!(a, b);
        let (c, _) = layout(scene, "12");
        assert_ne!(a, c);
    }
}

#[test]
fn a_scene_path_is_accepted() {
    let file = parsurg::models::models_dir(None)
        .join("scenes")
        .join("mts.toml");
    let (by_path, _) = layout(file.to_str().unwrap(), "2");
    let (by_name, _) = layout("mts", "2");
    assert_eq!(by_path, by_name);
}

#[test]
fn a_bad_scene_file_fails_naming_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("broken.toml");
    let text =
        std::fs::read_to_string(parsurg::models::models_dir(None).join("scenes/debridement.toml"))
            .unwrap()
            .replace("count = 8", "count = \"eight\"");
    std::fs::write(&file, text).unwrap();
    let out = run(&[
        "scene",
        "--scene",
        file.to_str().unwrap(),
        "--seed",
        "0",
        "--json",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("broken.toml") && err.contains("pieces.count"),
        "{err}"
    );
}
