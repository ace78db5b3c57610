//! The generated LCM codec's cost: encode and decode of an arm joint state (6 joints) and of a
//! 640x480 bgr8 stereo frame (two 921,600-byte images), the two hot messages of a trial.

use criterion::{criterion_group, criterion_main, Criterion};
use parsurg::bus::msg::{Image, JointState, StereoFrame};
use parsurg::bus::LcmMessage;
use std::hint::black_box;

fn joint_state() -> JointState {
    let names = [
        "outer_yaw",
        "outer_pitch",
        "outer_insertion",
        "outer_roll",
        "outer_wrist_pitch",
        "outer_wrist_yaw",
    ];
    JointState {
        utime: 1_234_567,
        num_joints: 6,
        name: names.iter().map(|n| n.to_string()).collect(),
        position: vec![0.1, -0.2, 0.12, 0.3, -0.4, 0.5],
        velocity: vec![0.01; 6],
        effort: vec![0.0; 6],
    }
}

fn eye(seed: u8) -> Image {
    // models/SOURCES.md: 640x480 per eye; bgr8 without row padding.
    let (width, height) = (640, 480);
    let size = width * height * 3;
    Image {
        width,
        height,
        row_stride: width * 3,
        pixel_format: "bgr8".into(),
        size,
        data: (0..size as usize)
            .map(|i| (i as u8).wrapping_add(seed))
            .collect(),
    }
}

fn bench_codec(c: &mut Criterion) {
    let js = joint_state();
    let js_bytes = js.encode();
    c.bench_function("lcm_encode_joint_state", |b| {
        b.iter(|| black_box(&js).encode())
    });
    c.bench_function("lcm_decode_joint_state", |b| {
        b.iter(|| JointState::decode(black_box(&js_bytes)).unwrap())
    });

    let frame = StereoFrame {
        utime: 1_234_567,
        camera_id: "ECM".into(),
        request_utime: 1_230_000,
        left: eye(0),
        right: eye(7),
    };
    let frame_bytes = frame.encode();
    c.bench_function("lcm_encode_stereo_frame_640x480", |b| {
        b.iter(|| black_box(&frame).encode())
    });
    c.bench_function("lcm_decode_stereo_frame_640x480", |b| {
        b.iter(|| StereoFrame::decode(black_box(&frame_bytes)).unwrap())
    });
}

criterion_group!(benches, bench_codec);
criterion_main!(benches);
