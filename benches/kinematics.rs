//! Criterion benchmarks of the PSM kinematics over KDL: FK, IK warm-started near the answer, IK cold
//! (from the CLI's default start), and IK seeded with another random pose's joints (far).

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use parsurg::kinematics::{JointPositions, Psm};
use rand::{Rng, SeedableRng};

fn psm() -> Psm {
    let file = parsurg::models::arm_file(&parsurg::models::models_dir(None), "PSM1");
    Psm::load(&file).expect("models/dvrk/arm/PSM1.json loads")
}

fn random_q(psm: &Psm, rng: &mut impl Rng) -> JointPositions {
    let (lo, hi) = psm.limits();
    let mut q = [0.0; 6];
    for i in 0..6 {
        // stay inside the limits, away from the insertion's lower end (too close to the RCM)
        let (a, b) = if i == 2 {
            (0.08, hi[i])
        } else {
            (0.8 * lo[i], 0.8 * hi[i])
        };
        q[i] = rng.gen_range(a..b);
    }
    q
}

fn benches(c: &mut Criterion) {
    let psm = psm();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let samples: Vec<JointPositions> = (0..256).map(|_| random_q(&psm, &mut rng)).collect();
    let goals: Vec<_> = samples.iter().map(|q| psm.fk(q)).collect();

    let mut i = 0;
    c.bench_function("fk", |b| {
        b.iter(|| {
            i = (i + 1) % samples.len();
            black_box(psm.fk(black_box(&samples[i])))
        })
    });
    let mut i = 0;
    c.bench_function("ik_warm", |b| {
        b.iter(|| {
            i = (i + 1) % samples.len();
            let mut seed = samples[i];
            for s in seed.iter_mut() {
                *s += 0.01; // a control period's worth away from the answer
            }
            black_box(psm.ik(&goals[i], &seed).ok())
        })
    });
    let mut i = 0;
    let cold = [0.0, 0.0, 0.12, 0.0, 0.0, 0.0];
    c.bench_function("ik_cold", |b| {
        b.iter(|| {
            i = (i + 1) % samples.len();
            black_box(psm.ik(&goals[i], &cold).ok())
        })
    });
    // Each goal seeded with the joints of an unrelated random pose: what `parsurg kin ik` meets
    // when each line starts from the previous line's answer.
    let far_seeds: Vec<JointPositions> = (0..samples.len())
        .map(|k| samples[(k + samples.len() / 2) % samples.len()])
        .collect();
    let mut i = 0;
    c.bench_function("ik_far", |b| {
        b.iter(|| {
            i = (i + 1) % samples.len();
            black_box(psm.ik(&goals[i], &far_seeds[i]).ok())
        })
    });
}

criterion_group!(kinematics, benches);
criterion_main!(kinematics);
