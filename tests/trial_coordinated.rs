//! Motion coordination in real trials (sim, renderer, OpenCV perception, executive over memq://):
//! the `coordinated` debridement plan never collides on seeds 1..20 and still moves both arms at
//! once; a plan whose reservations can never be granted ends as a deadlock naming arms and motions.

use std::path::{Path, PathBuf};

use parsurg::bus::{msg, EventLogReader, LcmMessage};
use parsurg::experiment::TrialResult;
use parsurg::trial::{run_in_process, TrialConfig};
use parsurg::world::collision::CollisionResponse;

const SEEDS: std::ops::RangeInclusive<u64> = 1..=20;
/// Threads the seeds run on (CI has two cores; cargo runs tests side by side too).
const THREADS: u64 = 2;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn config(plan: &Path, seed: u64, log: Option<PathBuf>) -> TrialConfig {
    TrialConfig {
        scene: root().join("models/scenes/debridement.toml"),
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

fn exec_events(log: &Path) -> Vec<msg::ExecEvent> {
    EventLogReader::open(log)
        .expect("the log opens")
        .map(|e| e.expect("the log reads"))
        .filter(|e| e.channel == "exec/event")
        .map(|e| msg::ExecEvent::decode(&e.data).expect("exec/event decodes"))
        .collect()
}

#[test]
fn the_coordinated_plan_never_collides_on_seeds_1_to_20() {
    let plan = root().join("models/plans/coordinated.scxml");
    let dir = tempfile::tempdir().unwrap();
    let trials: Vec<(TrialResult, Vec<msg::ExecEvent>)> =
        crate::support::on_seeds(SEEDS, THREADS, |seed| {
            let log = dir.path().join(format!("{seed}.lcmlog"));
            let s = run_in_process(&config(&plan, seed, Some(log.clone())))
                .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
            let events = exec_events(&log);
            std::fs::remove_file(&log).ok();
            (s, events)
        });
    assert_eq!(trials.len(), 20);
    let mut held = 0;
    for (s, events) in &trials {
        assert!(s.success, "seed {}: {:?}", s.seed, s.failure);
        assert_eq!(s.pieces_in_bowl, s.pieces_total, "{s:?}");
        assert_eq!(s.collisions, 0, "seed {}: {s:?}", s.seed);
        // Still two arms in parallel, not one at a time.
        assert_eq!(s.max_concurrent_moving_arms, 2, "{s:?}");
        assert!(events
            .iter()
            .any(|e| e.kind == msg::ExecEvent::COORDINATE && e.target_state == "PSM1 PSM2"));
        // Every held command is sent later, in order, for the same action.
        for h in events
            .iter()
            .filter(|e| e.kind == msg::ExecEvent::MOTION_HELD)
        {
            held += 1;
            let sent = events.iter().find(|e| {
                e.kind == msg::ExecEvent::MOTION_SENT
                    && e.source_state == h.source_state
                    && e.utime > h.utime
            });
            assert!(sent.is_some(), "seed {}: {h:?} never sent", s.seed);
        }
    }
    // The coordination did something: on these layouts the arms do meet, and at least once one
    // made way for the other (the plan's yield="clear_of_bowl": out of a waits-for cycle, or
    // stepping aside for a motion it kept blocked).
    assert!(held >= 20, "only {held} motions held over 20 trials");
    let made_way = |what: &str| {
        trials
            .iter()
            .flat_map(|(_, events)| events)
            .filter(|e| e.kind == msg::ExecEvent::MOTION_HELD && e.event.contains(what))
            .count()
    };
    let (yields, asides) = (made_way("yields: `move"), made_way("steps aside: `move"));
    eprintln!("{held} motions held, {yields} yields, {asides} steps aside over seeds 1..20");
    assert!(yields + asides >= 1, "no arm made way on seeds 1..20");
}

/// PSM1 moves over the bowl and waits there until PSM2 is over it too; PSM2 moves over the bowl.
/// Each leaves for home afterwards, so no arm can finish at the bowl (the static check passes), but
/// PSM2's reservation waits for PSM1 to leave, which waits for PSM2: nothing can ever happen.
const STALL: &str = r#"<scxml xmlns="http://www.w3.org/2005/07/scxml" xmlns:ps="https://parsurg.dev/scxml"
    version="1.0" datamodel="null" name="stall" ps:task="debridement" initial="task">
  <state id="task" initial="survey">
    <transition event="PSM1.fault PSM2.fault look.fault" target="failed"/>
    <state id="survey">
      <onentry><ps:look/></onentry>
      <transition event="look.done" target="arms"/>
    </state>
    <parallel id="arms">
      <onentry><ps:coordinate arms="PSM1 PSM2"/></onentry>
      <transition event="done.state.arms" target="done"/>
      <state id="PSM1" initial="PSM1_go">
        <state id="PSM1_go">
          <onentry><ps:move arm="PSM1" to="above_bowl"/></onentry>
          <transition event="PSM1.arrived" target="PSM1_wait"/>
        </state>
        <state id="PSM1_wait">
          <transition cond="In(PSM2_there)" target="PSM1_leave"/>
        </state>
        <state id="PSM1_leave">
          <onentry><ps:move arm="PSM1" to="home"/></onentry>
          <transition event="PSM1.arrived" target="PSM1_end"/>
        </state>
        <final id="PSM1_end"/>
      </state>
      <state id="PSM2" initial="PSM2_later">
        <state id="PSM2_later">
          <transition cond="In(PSM1_wait)" target="PSM2_go"/>
        </state>
        <state id="PSM2_go">
          <onentry><ps:move arm="PSM2" to="above_bowl"/></onentry>
          <transition event="PSM2.arrived" target="PSM2_there"/>
        </state>
        <state id="PSM2_there">
          <onentry><ps:move arm="PSM2" to="home"/></onentry>
          <transition event="PSM2.arrived" target="PSM2_end"/>
        </state>
        <final id="PSM2_end"/>
      </state>
    </parallel>
  </state>
  <final id="done"/>
  <final id="failed"/>
</scxml>
"#;

#[test]
fn reservations_that_can_never_be_granted_end_the_run_as_a_deadlock() {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("stall.scxml");
    std::fs::write(&plan, STALL).unwrap();
    let check = std::process::Command::new(env!("CARGO_BIN_EXE_parsurg"))
        .args(["plan", "check"])
        .arg(&plan)
        .output()
        .unwrap();
    assert!(check.status.success(), "{check:?}");
    let log = dir.path().join("stall.lcmlog");
    let s = run_in_process(&config(&plan, 1, Some(log.clone()))).unwrap();
    assert!(!s.success);
    let failure = s.failure.clone().unwrap_or_default();
    assert!(
        failure.contains(
            "deadlock: PSM2's `move PSM2 above_bowl` waits for PSM1 (holding after `move PSM1 above_bowl`)"
        ),
        "{failure}"
    );
    // Ended at once, not at the sim's time limit: the last exec/event is the run's deadlock.
    let events = exec_events(&log);
    let last = events.last().unwrap();
    assert_eq!(last.kind, msg::ExecEvent::RUN_DEADLOCK, "{last:?}");
    assert!(last.utime < 10_000_000, "{last:?}");
    let held = events
        .iter()
        .find(|e| e.kind == msg::ExecEvent::MOTION_HELD)
        .expect("PSM2's move is held");
    assert_eq!(held.arm, "PSM2");
    assert!(held.event.contains("blocked by PSM1"), "{held:?}");
}
