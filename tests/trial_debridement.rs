//! The four debridement plans as real trials (sim, renderer, OpenCV perception, executive over memq://):
//! each succeeds on seeds 1..20, and each trial's LCM log shows the motion pattern its model promises.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use parsurg::bus::Incoming;
use parsurg::bus::{msg, EventLogReader, LcmMessage};
use parsurg::experiment::TrialResult;
use parsurg::trial::channels::{self, Component, Message};
use parsurg::trial::exec_node::{self, ExecNode};
use parsurg::trial::setup::TrialSetup;
use parsurg::trial::{run_in_process, TrialConfig};
use parsurg::world::collision::CollisionResponse;
use parsurg::world::scene::SceneConfig;

const SEEDS: std::ops::RangeInclusive<u64> = 1..=20;
/// Threads the seeds of one plan run on (CI has two cores; cargo runs tests side by side too).
const THREADS: u64 = 2;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn scene_file() -> PathBuf {
    root().join("models/scenes/debridement.toml")
}

fn config(plan: &Path, seed: u64, log: Option<PathBuf>) -> TrialConfig {
    TrialConfig {
        scene: scene_file(),
        plan: plan.to_owned(),
        seed,
        collision_response: CollisionResponse::None,
        url: "memq://".into(),
        log,
        realtime: false,
        frame_rate_hz: None,
        lockstep: Default::default(),
        models: root().join("models"),
    }
}

/// What one trial's log shows, tick by tick.
#[derive(Debug, Default)]
struct LogView {
    /// exec/event messages in log order.
    events: Vec<msg::ExecEvent>,
    /// Per tick (utime): the arms whose controller was busy.
    busy: BTreeMap<i64, BTreeSet<String>>,
    /// Per tick: each arm's tool-tip position (world, m).
    tips: BTreeMap<i64, BTreeMap<String, [f64; 3]>>,
}

fn read_log(path: &Path) -> LogView {
    let mut view = LogView::default();
    for event in EventLogReader::open(path).expect("the log opens") {
        let event = event.expect("the log reads");
        let data = &event.data;
        if event.channel == "exec/event" {
            view.events
                .push(msg::ExecEvent::decode(data).expect("exec/event decodes"));
        } else if let Some(arm) = event.channel.strip_suffix("/operating_state") {
            let s = msg::OperatingState::decode(data).expect("operating_state decodes");
            let tick = view.busy.entry(s.utime).or_default();
            if s.state == msg::OperatingState::BUSY {
                tick.insert(arm.to_owned());
            }
        } else if let Some(arm) = event.channel.strip_suffix("/measured_cp") {
            let s = msg::CartesianState::decode(data).expect("measured_cp decodes");
            view.tips
                .entry(s.utime)
                .or_default()
                .insert(arm.to_owned(), s.pose.position_m);
        }
    }
    view
}

/// One plan's trials on seeds 1..20, each with its log read back; the log files are removed.
fn run_seeds(plan: &str) -> Vec<(TrialResult, LogView)> {
    let plan_file = root().join(format!("models/plans/{plan}.scxml"));
    let dir = tempfile::tempdir().expect("a temp dir");
    crate::support::on_seeds(SEEDS, THREADS, |seed| {
        let log = dir.path().join(format!("{seed}.lcmlog"));
        let summary = run_in_process(&config(&plan_file, seed, Some(log.clone())))
            .unwrap_or_else(|e| panic!("{plan} seed {seed}: {e}"));
        let view = read_log(&log);
        std::fs::remove_file(&log).ok();
        (summary, view)
    })
}

fn assert_all_succeed(plan: &str, trials: &[(TrialResult, LogView)]) {
    let failed: Vec<String> = trials
        .iter()
        .filter(|(s, _)| !s.success)
        .map(|(s, _)| format!("seed {}: {:?}", s.seed, s.failure))
        .collect();
    assert!(failed.is_empty(), "{plan} failed on {failed:?}");
    for (s, _) in trials {
        assert_eq!(s.pieces_in_bowl, s.pieces_total, "{s:?}");
        assert_eq!(s.plan, plan);
    }
}

/// Most arms busy at one tick, from the logged operating states.
fn most_busy(view: &LogView) -> usize {
    view.busy.values().map(BTreeSet::len).max().unwrap_or(0)
}

/// Most arms with a motion action (move, jaw) outstanding at once, from the logged exec/event trace.
fn most_in_motion(view: &LogView) -> usize {
    let mut outstanding: BTreeMap<String, String> = BTreeMap::new();
    let mut most = 0;
    for e in &view.events {
        if e.event == "action_started" {
            let is_motion =
                e.target_state.starts_with("move ") || e.target_state.starts_with("jaw ");
            if is_motion {
                outstanding.insert(e.source_state.clone(), e.arm.clone());
            }
        } else if e.event.starts_with("action_completed") {
            outstanding.remove(&e.source_state);
        }
        let arms: BTreeSet<&String> = outstanding.values().collect();
        most = most.max(arms.len());
    }
    most
}

/// Most arms whose tool tip moved (more than 1 µm) between two logged ticks.
fn most_tips_moving(view: &LogView) -> usize {
    let ticks: Vec<&BTreeMap<String, [f64; 3]>> = view.tips.values().collect();
    ticks
        .windows(2)
        .map(|w| {
            w[1].iter()
                .filter(|(arm, p)| {
                    w[0].get(*arm).is_some_and(|q| {
                        let d: f64 = (0..3).map(|k| (p[k] - q[k]).powi(2)).sum();
                        d.sqrt() > 1e-6
                    })
                })
                .count()
        })
        .max()
        .unwrap_or(0)
}

fn assert_one_arm_at_a_time(plan: &str, trials: &[(TrialResult, LogView)]) {
    for (s, view) in trials {
        assert!(
            !view.events.is_empty(),
            "{plan} seed {}: no exec/event in the log",
            s.seed
        );
        assert_eq!(s.collisions, 0, "{plan} seed {}: {s:?}", s.seed);
        assert_eq!(
            most_busy(view),
            1,
            "{plan} seed {}: arms busy together",
            s.seed
        );
        assert_eq!(
            most_in_motion(view),
            1,
            "{plan} seed {}: trace moves two arms",
            s.seed
        );
        assert_eq!(
            most_tips_moving(view),
            1,
            "{plan} seed {}: two tips moved",
            s.seed
        );
        assert_eq!(s.max_concurrent_moving_arms, 1, "{s:?}");
    }
}

fn assert_both_arms_move_at_once(plan: &str, trials: &[(TrialResult, LogView)]) {
    for (s, view) in trials {
        assert_eq!(
            most_busy(view),
            2,
            "{plan} seed {}: never two arms busy",
            s.seed
        );
        assert_eq!(most_in_motion(view), 2, "{plan} seed {}", s.seed);
        assert_eq!(most_tips_moving(view), 2, "{plan} seed {}", s.seed);
    }
}

#[test]
fn case_i_one_arm_succeeds_on_20_seeds_without_collisions() {
    let trials = run_seeds("case1_one_arm");
    assert_all_succeed("case1_one_arm", &trials);
    assert_one_arm_at_a_time("case1_one_arm", &trials);
    // PSM2 is not in the plan: it never leaves its home.
    for (s, view) in &trials {
        let homes: BTreeSet<[u64; 3]> = view
            .tips
            .values()
            .filter_map(|t| t.get("PSM2"))
            .map(|p| p.map(f64::to_bits))
            .collect();
        assert_eq!(homes.len(), 1, "seed {}: PSM2 moved", s.seed);
    }
}

#[test]
fn case_ii_sequential_succeeds_on_20_seeds_one_arm_at_a_time_without_collisions() {
    let trials = run_seeds("case2_sequential");
    assert_all_succeed("case2_sequential", &trials);
    assert_one_arm_at_a_time("case2_sequential", &trials);
    // Both arms work: PSM1 all its turn, then PSM2.
    for (s, view) in &trials {
        let started: Vec<&str> = view
            .events
            .iter()
            .filter(|e| e.event == "action_started" && !e.arm.is_empty())
            .map(|e| e.arm.as_str())
            .collect();
        let first_psm2 = started.iter().position(|a| *a == "PSM2");
        let last_psm1 = started.iter().rposition(|a| *a == "PSM1");
        assert!(
            matches!((last_psm1, first_psm2), (Some(l), Some(f)) if l < f),
            "seed {}: PSM1's turn and PSM2's interleave",
            s.seed
        );
    }
}

#[test]
fn case_iii_parallel_succeeds_on_20_seeds_moving_both_arms_at_once() {
    let trials = run_seeds("case3_parallel");
    assert_all_succeed("case3_parallel", &trials);
    assert_both_arms_move_at_once("case3_parallel", &trials);
}

#[test]
fn the_hcsm_succeeds_on_20_seeds_moving_both_arms_at_once() {
    let trials = run_seeds("hcsm");
    assert_all_succeed("hcsm", &trials);
    assert_both_arms_move_at_once("hcsm", &trials);
}

/// The HCSM that lets go of the bowl only clear of it (`hcsm` lets go at the drop, so the next arm
/// may come in while the first is still over the bowl).
#[test]
fn hcsm_clear_succeeds_on_20_seeds_moving_both_arms_with_one_at_the_bowl() {
    let trials = run_seeds("hcsm_clear");
    assert_all_succeed("hcsm_clear", &trials);
    assert_both_arms_move_at_once("hcsm_clear", &trials);
    let scene = SceneConfig::load(&scene_file()).expect("the scene loads");
    let bowl = scene.bowl.as_ref().expect("a bowl");
    // Over the bowl: the tool tip inside the rim's circle, where the drop spots are. (Arms going to
    // pieces that lie near the bowl pass within ~4 mm outside the rim without the lock: the lock
    // covers the drop, from the way to the bowl until the arm is clear of it, as in Fig. 4.)
    let over_bowl_m = bowl.top_radius_m;
    for (s, view) in &trials {
        // The lock trace: granted to one arm at a time, released before the other gets it; and the
        // holder after each event time.
        let mut holder: Option<String> = None;
        let mut holders: Vec<(i64, Option<String>)> = Vec::new();
        let mut grants = 0;
        for e in &view.events {
            if e.event.starts_with("lock_granted") {
                assert_eq!(
                    holder, None,
                    "seed {}: bowl granted to {} while held",
                    s.seed, e.arm
                );
                holder = Some(e.arm.clone());
                grants += 1;
            } else if e.event == "lock_released" && holder.as_deref() == Some(e.arm.as_str()) {
                holder = None;
            } else {
                continue;
            }
            holders.push((e.utime, holder.clone()));
        }
        assert_eq!(
            grants, s.pieces_total,
            "seed {}: one grant per drop",
            s.seed
        );
        let holder_at = |utime: i64| {
            holders
                .iter()
                .take_while(|(t, _)| *t <= utime)
                .last()
                .and_then(|(_, h)| h.clone())
        };
        let mut arms_at_bowl = BTreeSet::new();
        for (utime, tips) in &view.tips {
            let over: Vec<&String> = tips
                .iter()
                .filter(|(_, p)| {
                    (p[0] - bowl.position_m[0]).hypot(p[1] - bowl.position_m[1]) < over_bowl_m
                })
                .map(|(arm, _)| arm)
                .collect();
            assert!(
                over.len() <= 1,
                "seed {}: {over:?} over the bowl at {utime}",
                s.seed
            );
            for arm in over {
                assert_eq!(
                    holder_at(*utime).as_ref(),
                    Some(arm),
                    "seed {}: {arm} over the bowl at {utime} without the lock",
                    s.seed
                );
                arms_at_bowl.insert(arm.clone());
            }
        }
        assert_eq!(arms_at_bowl.len(), 2, "seed {}: both arms drop", s.seed);
    }
}

#[test]
fn a_logged_run_replayed_through_a_fresh_executive_gives_its_messages_again() {
    // The executive is a function of what it hears: fed the logged messages on its channels, in log
    // order, a new executive of the same plan and seed publishes exactly what the logged one did.
    let plan = root().join("models/plans/hcsm.scxml");
    let dir = tempfile::tempdir().expect("a temp dir");
    let log = dir.path().join("run.lcmlog");
    run_in_process(&config(&plan, 3, Some(log.clone()))).expect("the trial runs");
    let setup = TrialSetup::load(&scene_file(), 3, Some(&plan)).expect("the setup loads");
    let (name, document) = setup.plan.clone().expect("a plan");
    let mut exec = ExecNode::new(name, document, setup.skills(3).expect("skills"));
    let (mut logged, mut replayed) = (Vec::new(), Vec::new());
    for event in EventLogReader::open(&log).expect("the log opens") {
        let event = event.expect("the log reads");
        let Some((row, _)) = channels::lookup(&event.channel) else {
            continue;
        };
        let message = Message::decode_from(&event.channel, &event.data).expect("decodes");
        let from_exec = match &message {
            Message::Ack(ack) => ack.peer == exec_node::PEER,
            _ => row.publishers == [Component::Executive],
        };
        if from_exec {
            logged.push((event.channel.clone(), event.data.clone()));
        }
        if row.listeners.contains(&Component::Executive) && event.channel != channels::TRIAL {
            exec.handle(&message);
            exec.step(&mut |channel, bytes| replayed.push((channel.to_owned(), bytes)));
        }
    }
    assert!(logged.len() > 100, "{} messages", logged.len());
    assert_eq!(logged.len(), replayed.len());
    for (k, (a, b)) in logged.iter().zip(&replayed).enumerate() {
        assert!(
            a == b,
            "message {k}: logged on {}, replayed on {}",
            a.0,
            b.0
        );
    }
    let last = msg::ExecEvent::decode(
        &logged
            .iter()
            .rev()
            .find(|(c, _)| c == "exec/event")
            .unwrap()
            .1,
    )
    .unwrap();
    assert_eq!(last.kind, msg::ExecEvent::RUN_FINISHED, "{last:?}");
}

#[test]
fn a_plan_that_can_never_finish_is_reported_as_a_deadlock_naming_the_active_states() {
    // PSM1 takes the bowl and waits until PSM2 holds it; PSM2 waits for the bowl.
    let plan = r#"<?xml version="1.0" encoding="UTF-8"?>
<scxml xmlns="http://www.w3.org/2005/07/scxml" xmlns:ps="https://parsurg.dev/scxml"
       version="1.0" datamodel="null" name="stuck" ps:task="debridement" initial="survey">
  <state id="survey">
    <onentry><ps:look/></onentry>
    <transition event="look.done" target="both"/>
  </state>
  <parallel id="both">
    <state id="r1"><state id="holding"><onentry><ps:acquire resource="bowl" arm="PSM1"/></onentry>
      <transition cond="holds(bowl, PSM2)" target="after"/></state><final id="after"/></state>
    <state id="r2"><state id="waiting"><onentry><ps:acquire resource="bowl" arm="PSM2"/></onentry>
      <transition event="bowl.granted.PSM2" target="got"/></state><final id="got"/></state>
    <transition event="done.state.both" target="done"/>
  </parallel>
  <final id="done"/>
</scxml>
"#;
    let dir = tempfile::tempdir().expect("a temp dir");
    let file = dir.path().join("stuck.scxml");
    std::fs::write(&file, plan).unwrap();
    let s = run_in_process(&config(&file, 1, None)).expect("a deadlock is a result, not an error");
    assert!(!s.success, "{s:?}");
    let reason = s.failure.clone().unwrap_or_default();
    assert!(reason.contains("deadlock"), "{reason}");
    for state in ["both", "holding", "waiting"] {
        assert!(reason.contains(state), "{reason} does not name {state}");
    }
    // Stopped at once, not at the timeout.
    assert!(s.completion_time_s < 5.0, "{s:?}");
}
