//! Criterion benchmarks of the LCM transport: memq publish→handle (1 KB, 1 MB) and a udpm round trip of an
//! arm state through a second handle on loopback (private port). The codec's own benches: bus_codec.rs.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use parsurg::bus::msg::JointState;
use parsurg::bus::{Inbox, Lcm, LcmMessage};

fn arm_state() -> JointState {
    // A PSM's measured_js: the dVRK's six joint names, positions within the joint limits.
    let name = [
        "yaw",
        "pitch",
        "insertion",
        "roll",
        "wrist_pitch",
        "wrist_yaw",
    ]
    .map(String::from)
    .to_vec();
    JointState {
        utime: 1_234_567,
        num_joints: 6,
        name,
        position: vec![0.1, -0.2, 0.12, 0.3, -0.1, 0.05],
        velocity: vec![0.01; 6],
        effort: vec![0.0; 6],
    }
}

fn memq(c: &mut Criterion) {
    let bus = Arc::new(Lcm::new("memq://").unwrap());
    let mut g = c.benchmark_group("memq_publish_handle");
    for (label, len) in [("1KB", 1024), ("1MB", 1 << 20)] {
        let channel = format!("bench/{label}");
        let payload = vec![7u8; len];
        let received = Arc::new(std::sync::atomic::AtomicUsize::new(0));
        let sink = Arc::clone(&received);
        bus.subscribe(&channel, move |m| {
            sink.fetch_add(m.data.len(), Ordering::Relaxed);
        })
        .unwrap();
        g.throughput(Throughput::Bytes(len as u64));
        g.bench_function(label, |b| {
            b.iter(|| {
                bus.publish(&channel, &payload).unwrap();
                assert!(bus.handle_timeout(Duration::from_secs(1)).unwrap());
            })
        });
    }
    g.finish();
}

fn udpm_round_trip(c: &mut Criterion) {
    let port = 40000 + (std::process::id() % 10000) as u16;
    let url = format!("udpm://239.255.76.67:{port}?ttl=0&recv_buf_size=4194304");
    let (near, far) = (
        Arc::new(Lcm::new(&url).unwrap()),
        Arc::new(Lcm::new(&url).unwrap()),
    );
    let stop = Arc::new(AtomicBool::new(false));
    let echo = {
        let (far, stop) = (Arc::clone(&far), Arc::clone(&stop));
        let pings = Inbox::<JointState>::new(Arc::clone(&far), "ping").unwrap();
        std::thread::spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                far.handle_timeout(Duration::from_millis(20)).unwrap();
                for ping in pings.drain() {
                    far.publish("pong", &ping.message.encode()).unwrap();
                }
            }
        })
    };
    let pongs = Inbox::<JointState>::new(Arc::clone(&near), "pong").unwrap();
    let ping = arm_state().encode();
    c.bench_function("udpm_round_trip_arm_state", |b| {
        b.iter(|| {
            near.publish("ping", &ping).unwrap();
            while pongs.drain().is_empty() {
                if !near.handle_timeout(Duration::from_secs(1)).unwrap() {
                    near.publish("ping", &ping).unwrap(); // lost on the way: ask again
                }
            }
        })
    });
    stop.store(true, Ordering::Relaxed);
    echo.join().unwrap();
}

criterion_group!(benches, memq, udpm_round_trip);
criterion_main!(benches);
