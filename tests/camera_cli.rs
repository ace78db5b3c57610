//! `parsurg render` and `parsurg perceive` as a lab runs them: files out, JSON out (the contract's
//! shape), and clear errors for unreadable images, mismatched pairs and incomplete camera files.

use std::path::Path;
use std::process::Output;

use crate::support::parsurg_output as parsurg;

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn render_then_perceive_finds_the_scene_in_world_metres() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("frames");
    let r = parsurg(&[
        "render",
        "--scene",
        "debridement",
        "--seed",
        "1",
        "--out",
        path(&out),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    for f in ["left.png", "right.png", "depth.png", "camera.toml"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let p = parsurg(&[
        "perceive",
        "--left",
        path(&out.join("left.png")),
        "--right",
        path(&out.join("right.png")),
        "--camera",
        path(&out.join("camera.toml")),
        "--task",
        "debridement",
        "--json",
    ]);
    assert!(p.status.success(), "{}", String::from_utf8_lossy(&p.stderr));
    let detections: serde_json::Value = serde_json::from_slice(&p.stdout).unwrap();
    let list = detections.as_array().unwrap();
    assert!(list.len() >= 7, "{list:?}");
    for d in list {
        let keys: Vec<&str> = d.as_object().unwrap().keys().map(String::as_str).collect();
        assert_eq!(keys.len(), 5, "{d}");
        for k in ["label", "position", "left_px", "right_px", "area_px"] {
            assert!(keys.contains(&k), "{d}");
        }
    }
    // The bowl stands at (0, 22 mm) in the scene file; its rim centre is 12 mm up.
    let bowl = list
        .iter()
        .find(|d| d["label"] == "bowl")
        .expect("bowl found");
    let p: Vec<f64> = bowl["position"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(
        p[0].abs() < 5e-4 && (p[1] - 0.022).abs() < 5e-4 && (p[2] - 0.012).abs() < 5e-4,
        "{p:?}"
    );
    // In the camera frame the same bowl is ≈ 12.8 cm in front of the left eye.
    let c = parsurg(&[
        "perceive",
        "--left",
        path(&out.join("left.png")),
        "--right",
        path(&out.join("right.png")),
        "--camera",
        path(&out.join("camera.toml")),
        "--task",
        "debridement",
        "--frame",
        "camera",
        "--json",
    ]);
    let list: serde_json::Value = serde_json::from_slice(&c.stdout).unwrap();
    let bowl = list
        .as_array()
        .unwrap()
        .iter()
        .find(|d| d["label"] == "bowl")
        .unwrap();
    assert!(
        (bowl["position"][2].as_f64().unwrap() - 0.128).abs() < 5e-4,
        "{bowl}"
    );
}

#[test]
fn bad_inputs_give_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("frames");
    assert!(parsurg(&[
        "render",
        "--scene",
        "mts",
        "--seed",
        "2",
        "--out",
        path(&out)
    ])
    .status
    .success());
    let (left, right) = (out.join("left.png"), out.join("right.png"));
    let stderr = |o: Output| {
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    // Unreadable image.
    let junk = dir.path().join("junk.png");
    std::fs::write(&junk, b"no image here").unwrap();
    let e = stderr(parsurg(&[
        "perceive",
        "--left",
        path(&junk),
        "--right",
        path(&right),
        "--json",
    ]));
    assert!(
        e.contains("junk.png") && e.contains("cannot read as an image"),
        "{e}"
    );
    // A pair of different sizes: the depth map (640×480 but 16-bit) is read as colour, so make a small one.
    let small = dir.path().join("small.png");
    let tiny = parsurg::camera::Frame::new(320, 240, [0, 0, 0]);
    parsurg::camera::write_bgr(&small, &tiny).unwrap();
    let e = stderr(parsurg(&[
        "perceive",
        "--left",
        path(&left),
        "--right",
        path(&small),
        "--json",
    ]));
    assert!(e.contains("different sizes") && e.contains("320"), "{e}");
    // A camera file with a missing field.
    let camera = std::fs::read_to_string(out.join("camera.toml")).unwrap();
    let broken = dir.path().join("broken.toml");
    std::fs::write(
        &broken,
        camera
            .lines()
            .filter(|l| !l.starts_with("fy"))
            .collect::<Vec<_>>()
            .join("\n"),
    )
    .unwrap();
    let e = stderr(parsurg(&[
        "perceive",
        "--left",
        path(&left),
        "--right",
        path(&right),
        "--camera",
        path(&broken),
        "--json",
    ]));
    assert!(e.contains("broken.toml") && e.contains("fy"), "{e}");
}
