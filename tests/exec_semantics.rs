//! The statechart engine's semantics on small inline plans: document-order conflicts, parallel
//! completion and exit, In() guards, done.state events, locks, deadlock, livelock, determinism.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use parsurg::exec::{
    load_plan_str, ActionId, ExecError, Interpreter, NamedGuard, Outcome, SkillAction, SkillError,
    Skills, Status, TraceStep,
};

/// Records every started action; answers named guards from a table (false when absent).
#[derive(Default)]
struct Recorder {
    started: Vec<(ActionId, String)>,
    guards: BTreeMap<String, bool>,
    refuse: bool,
}

impl Skills for Recorder {
    fn start(&mut self, id: ActionId, action: &SkillAction) -> Result<(), SkillError> {
        self.started.push((id, action.to_string()));
        if self.refuse {
            return Err(SkillError::new("refused by the test"));
        }
        Ok(())
    }
    fn guard(&mut self, guard: &NamedGuard) -> Result<bool, SkillError> {
        Ok(*self.guards.get(&guard.to_string()).unwrap_or(&false))
    }
}

fn plan(body: &str) -> Arc<parsurg::exec::Document> {
    let text = format!(
        r#"<scxml xmlns="http://www.w3.org/2005/07/scxml" xmlns:ps="https://parsurg.dev/scxml">{body}</scxml>"#
    );
    Arc::new(load_plan_str(&text, Path::new("inline.scxml")).unwrap_or_else(|e| panic!("{e}")))
}

fn started(rec: &Recorder) -> Vec<&str> {
    rec.started.iter().map(|(_, s)| s.as_str()).collect()
}

/// Completes the pending action whose display form is `action`.
fn complete(it: &mut Interpreter, rec: &mut Recorder, utime: i64, action: &str, outcome: Outcome) {
    let id = it
        .pending()
        .find(|(_, a)| a.to_string() == action)
        .map(|(id, _)| id)
        .unwrap_or_else(|| panic!("`{action}` is not pending; active {:?}", it.active_states()));
    it.complete(rec, utime, id, outcome).unwrap();
}

#[test]
fn conflicting_transitions_resolve_in_document_order() {
    // Both regions react to PSM1.arrived; r1's transition stays inside r1, r2's leaves the parallel
    // (so it would exit a1 too): their exit sets intersect and the earlier one in document order wins.
    let doc = plan(
        r#"<parallel id="p">
             <state id="r1"><state id="a1"><onentry><ps:move arm="PSM1" to="home"/></onentry>
               <transition event="PSM1.arrived" target="a2"/></state><state id="a2"/></state>
             <state id="r2"><state id="b1"><transition event="PSM1.arrived" target="out"/></state></state>
           </parallel>
           <state id="out"/>"#,
    );
    let mut rec = Recorder::default();
    let mut it = Interpreter::new(doc);
    it.start(&mut rec, 0).unwrap();
    complete(&mut it, &mut rec, 10, "move PSM1 home", Outcome::Done);
    assert_eq!(it.active_states(), ["p", "r1", "a2", "r2", "b1"]);
}

#[test]
fn a_deeper_transition_preempts_its_ancestors_own() {
    let doc = plan(
        r#"<state id="c"><transition event="PSM1" target="y"/>
             <state id="a"><onentry><ps:move arm="PSM1" to="home"/></onentry>
               <transition event="PSM1.arrived" target="x"/></state>
             <state id="x"/></state>
           <state id="y"/>"#,
    );
    let mut rec = Recorder::default();
    let mut it = Interpreter::new(doc);
    it.start(&mut rec, 0).unwrap();
    complete(&mut it, &mut rec, 5, "move PSM1 home", Outcome::Done);
    assert_eq!(it.active_states(), ["c", "x"]);
}

#[test]
fn event_descriptors_match_token_prefixes() {
    let doc = plan(
        r#"<state id="a"><onentry><ps:move arm="PSM1" to="home"/><ps:look/></onentry>
             <transition event="look PSM1" target="b"/></state>
           <state id="b"/>"#,
    );
    let mut rec = Recorder::default();
    let mut it = Interpreter::new(doc);
    it.start(&mut rec, 0).unwrap();
    complete(
        &mut it,
        &mut rec,
        5,
        "move PSM1 home",
        Outcome::Fault("ik".into()),
    );
    assert_eq!(it.active_states(), ["b"]);
}

#[test]
fn a_parallel_state_is_done_when_every_region_is_final() {
    let doc = plan(
        r#"<parallel id="p">
             <transition event="done.state.p" target="end"/>
             <state id="r1"><state id="a"><onentry><ps:jaw arm="PSM1" to="open"/></onentry>
               <transition event="PSM1.opened" target="a_done"/></state><final id="a_done"/></state>
             <state id="r2"><state id="b"><onentry><ps:jaw arm="PSM2" to="open"/></onentry>
               <transition event="PSM2.opened" target="b_done"/></state><final id="b_done"/></state>
           </parallel>
           <final id="end"/>"#,
    );
    let mut rec = Recorder::default();
    let mut it = Interpreter::new(doc);
    it.start(&mut rec, 0).unwrap();
    complete(&mut it, &mut rec, 5, "jaw PSM1 open", Outcome::Done);
    assert_eq!(
        *it.status(),
        Status::Running,
        "one region final is not enough"
    );
    assert_eq!(it.active_states(), ["p", "r1", "a_done", "r2", "b"]);
    complete(&mut it, &mut rec, 7, "jaw PSM2 open", Outcome::Done);
    assert_eq!(
        *it.status(),
        Status::Finished {
            state: "end".into()
        }
    );
    let done: Vec<_> = it
        .trace()
        .iter()
        .filter_map(|e| match &e.step {
            TraceStep::Transition {
                event: Some(ev), ..
            } if ev.starts_with("done.") => Some(ev.clone()),
            _ => None,
        })
        .collect();
    assert_eq!(done, ["done.state.p"]);
}

#[test]
fn leaving_a_parallel_exits_every_region_and_runs_exit_actions() {
    let doc = plan(
        r#"<parallel id="p">
             <onexit><ps:look arm="PSM1"/></onexit>
             <state id="r1"><state id="a"><onentry><ps:move arm="PSM1" to="home"/></onentry>
               <onexit><ps:jaw arm="PSM1" to="open"/></onexit>
               <transition event="PSM1.arrived" target="out"><ps:pick arm="PSM1"/></transition></state></state>
             <state id="r2"><state id="b"><onexit><ps:jaw arm="PSM2" to="open"/></onexit>
               <state id="b_inner"><onexit><ps:jaw arm="PSM2" to="closed"/></onexit></state></state></state>
           </parallel>
           <state id="out"><onentry><ps:look arm="PSM2"/></onentry></state>"#,
    );
    let mut rec = Recorder::default();
    let mut it = Interpreter::new(doc);
    it.start(&mut rec, 0).unwrap();
    complete(&mut it, &mut rec, 3, "move PSM1 home", Outcome::Done);
    assert_eq!(it.active_states(), ["out"]);
    // Exit in reverse document order (innermost and later regions first), then the transition's
    // own actions, then entry.
    assert_eq!(
        started(&rec),
        [
            "move PSM1 home",
            "jaw PSM2 closed",
            "jaw PSM2 open",
            "jaw PSM1 open",
            "look PSM1",
            "pick PSM1",
            "look PSM2"
        ]
    );
    let exits: Vec<_> = it
        .trace()
        .iter()
        .filter_map(|e| match &e.step {
            TraceStep::Exit { state } => Some(state.as_str()),
            _ => None,
        })
        .collect();
    assert_eq!(exits, ["b_inner", "b", "r2", "a", "r1", "p"]);
}

#[test]
fn in_guards_see_the_other_regions() {
    let doc = plan(
        r#"<parallel id="p">
             <state id="r1"><state id="wait"><transition cond="In(b2)" target="go"/></state>
               <state id="go"><onentry><ps:look arm="PSM1"/></onentry></state></state>
             <state id="r2"><state id="b1"><onentry><ps:move arm="PSM2" to="home"/></onentry>
               <transition event="PSM2.arrived" target="b2"/></state>
               <state id="b2"><onentry><ps:move arm="PSM2" to="clear"/></onentry></state></state>
           </parallel>"#,
    );
    let mut rec = Recorder::default();
    let mut it = Interpreter::new(doc);
    it.start(&mut rec, 0).unwrap();
    assert!(it.is_active("wait"));
    complete(&mut it, &mut rec, 4, "move PSM2 home", Outcome::Done);
    assert!(it.is_active("go") && it.is_active("b2"));
    assert_eq!(
        started(&rec),
        ["move PSM2 home", "move PSM2 clear", "look PSM1"]
    );
}

#[test]
fn a_final_child_raises_done_state_of_its_parent_and_named_guards_are_asked() {
    let doc = plan(
        r#"<state id="c">
             <transition event="done.state.c" cond="pieces_left(PSM1) and not bowl_first(PSM2)" target="yes"/>
             <transition event="done.state.c" target="no"/>
             <state id="a"><transition target="a_end"/></state><final id="a_end"/></state>
           <final id="yes"/><final id="no"/>"#,
    );
    for (pieces, first, expected) in [
        (true, false, "yes"),
        (true, true, "no"),
        (false, false, "no"),
    ] {
        let mut rec = Recorder::default();
        rec.guards.insert("pieces_left(PSM1)".into(), pieces);
        rec.guards.insert("bowl_first(PSM2)".into(), first);
        let mut it = Interpreter::new(doc.clone());
        assert_eq!(
            *it.start(&mut rec, 0).unwrap(),
            Status::Finished {
                state: expected.into()
            }
        );
    }
}

#[test]
fn raised_events_are_handled_before_the_next_external_event() {
    let doc = plan(
        r#"<state id="a"><onentry><ps:move arm="PSM1" to="home"/><ps:move arm="PSM2" to="home"/></onentry>
             <transition event="PSM1.arrived" target="b"><raise event="inner"/></transition></state>
           <state id="b"><transition event="inner" target="c"/><transition event="PSM2.arrived" target="wrong"/></state>
           <state id="c"><transition event="PSM2.arrived" target="end"/></state>
           <state id="wrong"/><final id="end"/>"#,
    );
    let mut rec = Recorder::default();
    let mut it = Interpreter::new(doc);
    it.start(&mut rec, 0).unwrap();
    let ids: Vec<(ActionId, Outcome)> = it.pending().map(|(id, _)| (id, Outcome::Done)).collect();
    assert_eq!(
        *it.complete_all(&mut rec, 9, ids).unwrap(),
        Status::Finished {
            state: "end".into()
        }
    );
}

const LOCKS: &str = r#"<parallel id="p">
     <state id="r1"><state id="w1"><onentry><ps:acquire resource="bowl" arm="PSM1"/></onentry>
       <transition event="bowl.granted.PSM1" target="h1"/></state>
       <state id="h1"><onentry><ps:move arm="PSM1" to="above_bowl"/></onentry>
         <transition event="PSM1.arrived" target="f1"><ps:release resource="bowl" arm="PSM1"/></transition></state>
       <final id="f1"/></state>
     <state id="r2"><state id="w2"><onentry><ps:acquire resource="bowl" arm="PSM2"/></onentry>
       <transition event="bowl.granted.PSM2" target="h2"/></state>
       <state id="h2"><onentry><ps:move arm="PSM2" to="above_bowl"/></onentry>
         <transition event="PSM2.arrived" target="f2"><ps:release resource="bowl" arm="PSM2"/></transition></state>
       <final id="f2"/></state>
     <state id="r3"><state id="w3"><onentry><ps:acquire resource="bowl" arm="PSM3"/></onentry>
       <transition event="bowl.granted.PSM3" target="h3"/></state>
       <state id="h3"><onentry><ps:move arm="PSM3" to="above_bowl"/></onentry>
         <transition event="PSM3.arrived" target="f3"><ps:release resource="bowl" arm="PSM3"/></transition></state>
       <final id="f3"/></state>
     <transition event="done.state.p" target="end"/>
   </parallel><final id="end"/>"#;

#[test]
fn locks_queue_in_request_order_and_never_grant_twice() {
    let doc = plan(LOCKS);
    let mut rec = Recorder::default();
    let mut it = Interpreter::new(doc);
    it.start(&mut rec, 0).unwrap();
    assert_eq!(started(&rec), ["move PSM1 above_bowl"]);
    complete(&mut it, &mut rec, 10, "move PSM1 above_bowl", Outcome::Done);
    complete(&mut it, &mut rec, 20, "move PSM2 above_bowl", Outcome::Done);
    complete(&mut it, &mut rec, 30, "move PSM3 above_bowl", Outcome::Done);
    assert_eq!(
        *it.status(),
        Status::Finished {
            state: "end".into()
        }
    );
    let mut holders = 0i32;
    let mut grants = Vec::new();
    for e in it.trace() {
        match &e.step {
            TraceStep::LockGranted { arm, .. } => {
                holders += 1;
                grants.push(arm.to_string());
            }
            TraceStep::LockReleased { .. } => holders -= 1,
            _ => {}
        }
        assert!(holders <= 1, "two holders at {}", e.utime);
    }
    assert_eq!(grants, ["PSM1", "PSM2", "PSM3"]);
}

#[test]
fn asking_twice_for_a_held_lock_stops_the_run() {
    let doc = plan(
        r#"<state id="a"><onentry><ps:acquire resource="bowl" arm="PSM1"/><ps:acquire resource="bowl" arm="PSM1"/></onentry></state>"#,
    );
    let mut rec = Recorder::default();
    let mut it = Interpreter::new(doc);
    let err = it.start(&mut rec, 0).unwrap_err();
    assert!(matches!(err, ExecError::Lock { .. }), "{err}");
    assert!(err.to_string().contains("already holds"), "{err}");
    assert!(matches!(it.status(), Status::Stopped { .. }));
}

#[test]
fn a_plan_that_can_never_finish_is_a_deadlock_naming_the_active_states() {
    // PSM1 holds the bowl and waits for PSM2 to hold it; PSM2 waits for the bowl.
    let doc = plan(
        r#"<parallel id="p">
             <state id="r1"><state id="holding"><onentry><ps:acquire resource="bowl" arm="PSM1"/></onentry>
               <transition cond="holds(bowl, PSM2)" target="after"/></state><final id="after"/></state>
             <state id="r2"><state id="waiting"><onentry><ps:acquire resource="bowl" arm="PSM2"/></onentry>
               <transition event="bowl.granted.PSM2" target="got"/></state><final id="got"/></state>
           </parallel>"#,
    );
    let mut rec = Recorder::default();
    let mut it = Interpreter::new(doc);
    let status = it.start(&mut rec, 0).unwrap().clone();
    assert_eq!(
        status,
        Status::Deadlock {
            active: vec![
                "p".into(),
                "r1".into(),
                "holding".into(),
                "r2".into(),
                "waiting".into()
            ]
        }
    );
    assert!(matches!(
        it.trace().last().unwrap().step,
        TraceStep::Deadlock { .. }
    ));
}

#[test]
fn no_deadlock_while_an_action_is_pending() {
    let doc = plan(
        r#"<state id="a"><onentry><ps:move arm="PSM1" to="home"/></onentry>
             <transition event="PSM1.arrived" target="stuck"/></state><state id="stuck"/>"#,
    );
    let mut rec = Recorder::default();
    let mut it = Interpreter::new(doc);
    assert_eq!(*it.start(&mut rec, 0).unwrap(), Status::Running);
    complete(&mut it, &mut rec, 5, "move PSM1 home", Outcome::Done);
    assert_eq!(
        *it.status(),
        Status::Deadlock {
            active: vec!["stuck".into()]
        }
    );
}

#[test]
fn an_eventless_loop_is_reported_not_spun_forever() {
    let doc = plan(
        r#"<state id="a"><transition target="b"/></state><state id="b"><transition target="a"/></state>"#,
    );
    let mut rec = Recorder::default();
    let err = Interpreter::new(doc).start(&mut rec, 0).unwrap_err();
    assert!(matches!(err, ExecError::Livelock { .. }), "{err}");
}

#[test]
fn a_skill_that_cannot_start_raises_its_fault_event() {
    let doc = plan(
        r#"<state id="a"><onentry><ps:move arm="PSM2" to="needle"/></onentry>
             <transition event="PSM2.fault" target="failed"/></state><final id="failed"/>"#,
    );
    let mut rec = Recorder {
        refuse: true,
        ..Default::default()
    };
    let mut it = Interpreter::new(doc);
    assert_eq!(
        *it.start(&mut rec, 0).unwrap(),
        Status::Finished {
            state: "failed".into()
        }
    );
}

#[test]
fn completions_are_checked() {
    let doc = plan(r#"<state id="a"><onentry><ps:move arm="PSM1" to="home"/></onentry></state>"#);
    let mut rec = Recorder::default();
    let mut it = Interpreter::new(doc);
    it.start(&mut rec, 100).unwrap();
    assert!(matches!(
        it.complete(&mut rec, 100, 99, Outcome::Done),
        Err(ExecError::UnknownAction { id: 99 })
    ));
    let mut it2 = it.clone();
    assert!(matches!(
        it.complete(&mut rec, 100, 1, Outcome::Missed),
        Err(ExecError::BadOutcome { .. })
    ));
    assert!(matches!(
        it2.complete(&mut rec, 50, 1, Outcome::Done),
        Err(ExecError::TimeWentBack { .. })
    ));
}

#[test]
fn targeting_a_state_deep_in_one_region_enters_the_others_by_default() {
    let doc = plan(
        r#"<state id="start"><transition target="x2"/></state>
           <parallel id="p"><state id="r1"><state id="x1"/><state id="x2"/></state>
             <state id="r2" initial="y2"><state id="y1"/><state id="y2"/></state></parallel>"#,
    );
    let mut rec = Recorder::default();
    let mut it = Interpreter::new(doc);
    it.start(&mut rec, 0).unwrap();
    assert_eq!(it.active_states(), ["p", "r1", "x2", "r2", "y2"]);
}

#[test]
fn same_inputs_give_the_same_trace() {
    let run = || {
        let doc = plan(LOCKS);
        let mut rec = Recorder::default();
        let mut it = Interpreter::new(doc);
        it.start(&mut rec, 0).unwrap();
        for (t, a) in [
            (10, "move PSM1 above_bowl"),
            (20, "move PSM2 above_bowl"),
            (30, "move PSM3 above_bowl"),
        ] {
            complete(&mut it, &mut rec, t, a, Outcome::Done);
        }
        serde_json::to_string(it.trace()).unwrap()
    };
    let first = run();
    assert!(first.len() > 500, "{first}");
    assert_eq!(first, run());
}

#[test]
fn an_initial_element_runs_its_actions_on_default_entry_only() {
    let doc = plan(
        r#"<state id="c"><initial><transition target="y"><ps:look arm="PSM1"/></transition></initial>
             <state id="x"/><state id="y"><transition event="PSM1.seen" target="x"/></state></state>"#,
    );
    let mut rec = Recorder::default();
    let mut it = Interpreter::new(doc);
    it.start(&mut rec, 0).unwrap();
    assert_eq!(it.active_states(), ["c", "y"]);
    assert_eq!(started(&rec), ["look PSM1"]);
    complete(&mut it, &mut rec, 1, "look PSM1", Outcome::Done);
    assert_eq!(it.active_states(), ["c", "x"]);
    assert_eq!(
        started(&rec),
        ["look PSM1"],
        "x was entered by a transition, not by default"
    );
}

#[test]
fn an_internal_transition_does_not_exit_its_compound_source() {
    let body = |kind: &str| {
        format!(
            r#"<state id="c"><onexit><ps:look arm="PSM2"/></onexit>
                 <transition event="PSM1.arrived" type="{kind}" target="b"/>
                 <state id="a"><onentry><ps:move arm="PSM1" to="home"/></onentry></state><state id="b"/></state>"#
        )
    };
    for (kind, expected) in [
        ("internal", vec!["move PSM1 home"]),
        ("external", vec!["move PSM1 home", "look PSM2"]),
    ] {
        let mut rec = Recorder::default();
        let mut it = Interpreter::new(plan(&body(kind)));
        it.start(&mut rec, 0).unwrap();
        complete(&mut it, &mut rec, 2, "move PSM1 home", Outcome::Done);
        assert_eq!(it.active_states(), ["c", "b"], "{kind}");
        assert_eq!(started(&rec), expected, "{kind}");
    }
}
