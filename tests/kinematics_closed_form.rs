//! `Psm::ik` (closed-form seed refined by KDL) against `Psm::ik_iterative` (KDL alone, the path IK
//! took before the closed form): same answers on 10,000 random reachable poses, warm and far seeded.

use parsurg::kinematics::{JointPositions, Psm};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn psm1() -> Psm {
    Psm::load(&parsurg::models::arm_file(
        &parsurg::models::models_dir(None),
        "PSM1",
    ))
    .expect("PSM1 loads")
}

/// Joints anywhere inside the limits, the insertion past the last 20 mm before the cannula (where
/// the tip would sit within a few mm of the RCM).
fn random_q(psm: &Psm, rng: &mut impl Rng) -> JointPositions {
    let (lo, hi) = psm.limits();
    std::array::from_fn(|i| {
        if i == 2 {
            rng.gen_range(0.02..=hi[i])
        } else {
            rng.gen_range(lo[i]..=hi[i])
        }
    })
}

/// How a closed-form-seeded answer compares with KDL alone's on one pose.
#[derive(Default, Debug)]
struct Tally {
    /// within 1e-9 of KDL alone's answer, joint by joint
    equal: usize,
    /// the same solution, apart by no more than KDL alone's own miss of the goal explains
    within_kdl_miss: usize,
    /// roll a 2π turn apart: the closed form's nearer the seed's roll, as the dVRK chooses
    roll_turn: usize,
    /// KDL alone found no answer
    kdl_failed: usize,
}

#[test]
fn closed_form_seeded_ik_equals_kdl_alone_on_10000_random_reachable_poses() {
    use std::f64::consts::TAU;
    let psm = psm1();
    assert!(psm.has_closed_form_ik(), "the Classic PSM has the shape");
    let (lo, hi) = psm.limits();
    let mut rng = ChaCha8Rng::seed_from_u64(16);
    let mut tally = [Tally::default(), Tally::default()];
    let (mut worst_reach, mut worst_equal) = (0.0f64, 0.0f64);
    let mut previous = random_q(&psm, &mut rng);
    for n in 0..10_000 {
        let q = random_q(&psm, &mut rng);
        let goal = psm.fk(&q);
        // even poses: a control period's worth away; odd ones: the previous, unrelated pose's joints
        let far = n % 2;
        let seed: JointPositions = if far == 0 {
            std::array::from_fn(|i| (q[i] + rng.gen_range(-0.01..0.01)).clamp(lo[i], hi[i]))
        } else {
            previous
        };
        previous = q;
        let new = psm
            .ik(&goal, &seed)
            .unwrap_or_else(|e| panic!("pose {n}, q = {q:?}, seed {seed:?}: {e}"));
        let (pe, oe) = psm.pose_error(&new, &goal);
        assert!(
            pe <= 1e-9 && oe <= 1e-9,
            "pose {n}: misses the goal by {pe:e} m, {oe:e} rad"
        );
        worst_reach = worst_reach.max(pe).max(oe);
        let t = &mut tally[far];
        let Ok(mut old) = psm.ik_iterative(&goal, &seed) else {
            t.kdl_failed += 1;
            continue;
        };
        if (new[3] - old[3]).abs() > std::f64::consts::PI {
            assert!(
                (new[3] - seed[3]).abs() < (old[3] - seed[3]).abs(),
                "pose {n}: roll {} is not the turn nearest the seed's {} (KDL alone: {})",
                new[3],
                seed[3],
                old[3]
            );
            old[3] += TAU * ((new[3] - old[3]) / TAU).round();
            t.roll_turn += 1;
        }
        let apart: f64 = (0..6)
            .map(|i| (new[i] - old[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        let apart_max = (0..6).map(|i| (new[i] - old[i]).abs()).fold(0.0, f64::max);
        if apart_max <= 1e-9 {
            t.equal += 1;
            worst_equal = worst_equal.max(apart_max);
            continue;
        }
        // KDL alone stops once it is within its tolerance (its Levenberg–Marquardt fallback weighs
        // rotation by 1/100): joints may then differ by up to its miss over the Jacobian's least
        // singular value. More than that would be another solution.
        let (old_pe, old_oe) = psm.pose_error(&old, &goal);
        let sigma_min = psm.jacobian(&new).singular_values().min();
        let explained = 2.0 * (old_pe + old_oe) / sigma_min + 1e-9;
        assert!(
            apart <= explained,
            "pose {n}, q = {q:?}, seed {seed:?}: {new:?} vs KDL alone {old:?}, {apart:e} apart, \
             KDL alone misses by {old_pe:e} m, {old_oe:e} rad"
        );
        t.within_kdl_miss += 1;
    }
    eprintln!(
        "warm seeds: {:?}\nfar seeds: {:?}\nworst miss of the goal {worst_reach:e}; \
         equal ones at most {worst_equal:e} apart",
        tally[0], tally[1]
    );
}
