//! The sim on the bus: applies arm commands and capture requests that arrived, and each control
//! period publishes the arm channels (CRTK names), new collisions, ground truth, rendered frames and
//! `sim/clock`.

use std::collections::{BTreeMap, BTreeSet};

use super::channels::{ArmVerb, Message, ACK, CAPTURE, CLOCK, COLLISION, GROUND_TRUTH, STEREO};
use super::convert::{self, ExecEventKind};
use super::run_filter::{format_run_id, new_run_id, reason, Ignored};
use super::summary::RunEnd;
use super::wake::{TickFacts, Wake};
use crate::arm_api::OperatingState;
use crate::bus::LcmMessage;
use crate::world::sim::{Sim, SimError, CONTROL_PERIOD_UTIME};

/// `request_utime` of a frame the sim streams at its configured rate rather than for a capture request.
pub const STREAMED_FRAME: i64 = -1;

/// A renderer of the sim's visual shapes into a stereo pair of BGR images (the endoscope).
pub trait Endoscope {
    /// (width, height, left BGR, right BGR)
    fn render(&mut self, sim: &Sim) -> (u32, u32, Vec<u8>, Vec<u8>);
}

/// Why the sim cannot use a message it heard (counted and warned about, never fatal).
#[derive(Debug, thiserror::Error)]
enum Unusable {
    #[error("exec/event of unknown kind {0}")]
    ExecEventKind(i8),
    #[error("no arm `{0}` in this scene")]
    NoSuchArm(String),
    #[error(transparent)]
    BadCommand(#[from] convert::BadArmCommand),
    /// A message on an arm channel that carries no command (`message` as Rust shows it).
    #[error("{arm}: not a command: {message}")]
    NotACommand { arm: String, message: String },
    #[error(transparent)]
    Refused(#[from] SimError),
    /// The message as Rust shows it.
    #[error("unexpected message {0}")]
    Unexpected(String),
}

/// What one message did to the sim.
#[derive(Debug, Clone, PartialEq)]
pub enum Input {
    /// A peer acknowledged `tick` and waits for `wake` next.
    Ack {
        tick: i64,
        peer: String,
        wake: Wake,
    },
    RunEnded {
        end: RunEnd,
        reason: String,
    },
    None,
}

/// One arm's state channels (CRTK names).
struct ArmChannels {
    measured_js: String,
    measured_cp: String,
    setpoint_cp: String,
    jaw_measured_js: String,
    operating_state: String,
}

impl ArmChannels {
    fn new(arm: &str) -> Self {
        Self {
            measured_js: ArmVerb::MeasuredJs.channel(arm),
            measured_cp: ArmVerb::MeasuredCp.channel(arm),
            setpoint_cp: ArmVerb::SetpointCp.channel(arm),
            jaw_measured_js: ArmVerb::JawMeasuredJs.channel(arm),
            operating_state: ArmVerb::OperatingState.channel(arm),
        }
    }
}

/// A `--frame-rate-hz` the sim cannot stream at.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("frame rate {hz} Hz: must be more than 0 and at most the {control_hz} Hz control rate")]
pub struct FrameRateError {
    pub hz: f64,
    pub control_hz: f64,
}

/// The sim component's bus side.
pub struct SimNode<E: Endoscope> {
    pub sim: Sim,
    endoscope: E,
    arm_names: Vec<String>,
    /// Per arm, its state channels in publishing order (named once, not every tick).
    arm_channels: Vec<ArmChannels>,
    command_ids: BTreeMap<String, i64>,
    capture_pending: Option<i64>,
    /// Stream a frame pair every this many control periods (besides those asked for), if set.
    frame_period_ticks: Option<i64>,
    published_collisions: usize,
    pub tick: i64,
    /// Messages that could not be decoded or named an unknown arm (counted, dropped).
    pub bad_messages: u64,
    /// Most arms moving at one tick so far: busy with a motion, or with joints (jaw included) other
    /// than at the tick before (a streamed `servo_cp` path leaves the arm idle between setpoints).
    pub max_concurrent_moving_arms: usize,
    /// Each arm's joints and jaw as published at the tick before.
    last_joints: Vec<Option<[f64; 7]>>,
    /// Ticks published again because an ack did not come (lost message or slow peer).
    pub republished_ticks: u64,
    /// Ticks at which the sim waited for at least one peer's ack, and the wall time it waited.
    pub ticks_waited: u64,
    pub ack_wait: std::time::Duration,
    /// The plan named by the executive's `exec/event`s (for a sim that was not told it).
    pub plan_heard: Option<String>,
    /// The executive's active states as its `enter`/`exit` events tell them, in entry order.
    pub exec_active_states: Vec<String>,
    /// This trial's run id (drawn from the OS; carried by its clock, acks and summary).
    pub run_id: i64,
    /// Who may ask for a capture: the lockstep peers (at most one request each per tick).
    capture_peers: BTreeSet<String>,
    /// Who asked for a capture at this tick.
    captured_this_tick: BTreeSet<String>,
    /// Messages of other runs, stale or past the per-tick limits (counted, ignored).
    pub ignored: Ignored,
    /// Each arm's operating state as published at this tick: (command_id, busy).
    tick_arm_states: Vec<(i64, bool)>,
    /// What each lockstep peer waits for, from its last ack the sim waited for (none yet: the next
    /// tick).
    peer_wakes: BTreeMap<String, Wake>,
}

impl<E: Endoscope> SimNode<E> {
    pub fn new(sim: Sim, endoscope: E) -> Self {
        let arm_names: Vec<String> = sim.arm_names().iter().map(|s| s.to_string()).collect();
        let arm_channels = arm_names.iter().map(|a| ArmChannels::new(a)).collect();
        let last_joints = vec![None; arm_names.len()];
        Self {
            sim,
            endoscope,
            arm_names,
            arm_channels,
            command_ids: BTreeMap::new(),
            capture_pending: None,
            frame_period_ticks: None,
            published_collisions: 0,
            tick: 0,
            bad_messages: 0,
            max_concurrent_moving_arms: 0,
            last_joints,
            republished_ticks: 0,
            ticks_waited: 0,
            ack_wait: std::time::Duration::ZERO,
            plan_heard: None,
            exec_active_states: Vec::new(),
            run_id: new_run_id(),
            capture_peers: BTreeSet::new(),
            captured_this_tick: BTreeSet::new(),
            ignored: Ignored::default(),
            tick_arm_states: Vec::new(),
            peer_wakes: BTreeMap::new(),
        }
    }

    /// What the tick just published shows a peer's wake can depend on: its time, each arm's
    /// operating state, and `channels`, those it was published on.
    pub fn tick_facts<'a>(&'a self, channels: Vec<&'a str>) -> TickFacts<'a> {
        TickFacts {
            utime: self.sim.utime(),
            arms: self
                .arm_names
                .iter()
                .zip(&self.tick_arm_states)
                .map(|(name, &(id, busy))| (name.as_str(), id, busy))
                .collect(),
            channels,
        }
    }

    /// The peers of `peers` that the tick of `facts` wakes (whose ack the sim waits for).
    pub fn peers_due(&self, peers: &BTreeSet<String>, facts: &TickFacts<'_>) -> BTreeSet<String> {
        peers
            .iter()
            .filter(|p| self.peer_wakes.get(*p).is_none_or(|w| w.due(facts)))
            .cloned()
            .collect()
    }

    /// Takes what `peer` waits for next, from the ack the sim waited for.
    pub fn set_wake(&mut self, peer: &str, wake: Wake) {
        self.peer_wakes.insert(peer.to_owned(), wake);
    }

    /// The peers whose capture requests are taken (one each per tick; others are ignored).
    pub fn set_capture_peers(&mut self, peers: &BTreeSet<String>) {
        self.capture_peers = peers.clone();
    }

    /// Streams a stereo pair on `ECM/stereo` at `hz` (rounded to whole control periods, at most one a
    /// period), besides the pairs captures ask for; streamed pairs carry `request_utime` = -1.
    pub fn set_frame_rate_hz(&mut self, hz: f64) -> Result<(), FrameRateError> {
        let control_hz = 1e6 / CONTROL_PERIOD_UTIME as f64;
        if !(hz.is_finite() && hz > 0.0 && hz <= control_hz) {
            return Err(FrameRateError { hz, control_hz });
        }
        self.frame_period_ticks = Some((control_hz / hz).round().max(1.0) as i64);
        Ok(())
    }

    pub fn arm_names(&self) -> &[String] {
        &self.arm_names
    }

    /// Takes one message from the bus.
    pub fn handle(&mut self, message: &Message) -> Input {
        match self.try_handle(message) {
            Ok(input) => input,
            Err(unusable) => {
                self.bad_messages += 1;
                let channel = match message {
                    Message::Arm { arm, message } => message.verb().channel(arm),
                    Message::Capture(_) => CAPTURE.to_owned(),
                    Message::ExecEvent(_) => super::channels::EXEC_EVENT.to_owned(),
                    _ => "?".to_owned(),
                };
                self.ignored
                    .count("sim", &channel, reason::UNUSABLE, &unusable.to_string());
                Input::None
            }
        }
    }

    fn try_handle(&mut self, message: &Message) -> Result<Input, Unusable> {
        match message {
            Message::Ack(ack) if ack.run_id != self.run_id => {
                let detail = format!("{} of run {}", ack.peer, format_run_id(ack.run_id));
                self.ignored.count("sim", ACK, reason::OTHER_RUN, &detail);
                Ok(Input::None)
            }
            Message::Ack(ack) => {
                // If in doubt, wake: an ack that cannot say what it waits for asks for every tick.
                let wake = Wake::from_ack(ack).unwrap_or_else(|detail| {
                    let detail = format!("{}: {detail}", ack.peer);
                    self.ignored
                        .count("sim", ACK, reason::UNKNOWN_WAKE, &detail);
                    Wake::NextTick
                });
                Ok(Input::Ack {
                    tick: ack.tick,
                    peer: ack.peer.clone(),
                    wake,
                })
            }
            Message::Capture(req) => {
                self.capture(req);
                Ok(Input::None)
            }
            Message::ExecEvent(ev) => {
                if self.plan_heard.is_none() && !ev.plan.is_empty() {
                    self.plan_heard = Some(ev.plan.clone());
                }
                match convert::exec_event_kind(ev) {
                    ExecEventKind::Enter => {
                        if !self.exec_active_states.contains(&ev.target_state) {
                            self.exec_active_states.push(ev.target_state.clone());
                        }
                    }
                    ExecEventKind::Exit => {
                        self.exec_active_states.retain(|s| *s != ev.source_state)
                    }
                    ExecEventKind::RunEnd(end) => {
                        return Ok(Input::RunEnded {
                            end,
                            reason: ev.reason.clone(),
                        })
                    }
                    ExecEventKind::Other => {}
                    ExecEventKind::Unknown(kind) => return Err(Unusable::ExecEventKind(kind)),
                }
                Ok(Input::None)
            }
            Message::Arm { arm, message } => {
                if !self.arm_names.iter().any(|a| a == arm) {
                    return Err(Unusable::NoSuchArm(arm.clone()));
                }
                let (command_id, command) =
                    convert::arm_command_from_msg(message)?.ok_or_else(|| {
                        Unusable::NotACommand {
                            arm: arm.clone(),
                            message: format!("{message:?}"),
                        }
                    })?;
                self.sim.command(arm, command)?;
                self.command_ids.insert(arm.to_owned(), command_id);
                Ok(Input::None)
            }
            other => Err(Unusable::Unexpected(format!("{other:?}"))),
        }
    }

    /// Takes a capture request from a peer, for the current tick, the first of that peer this tick.
    fn capture(&mut self, req: &crate::bus::msg::CaptureRequest) {
        let why = if !self.capture_peers.contains(&req.requester) {
            reason::CAPTURE_NOT_A_PEER
        } else if req.utime != self.sim.utime() {
            reason::CAPTURE_STALE
        } else if !self.captured_this_tick.insert(req.requester.clone()) {
            reason::CAPTURE_OVER_LIMIT
        } else {
            self.capture_pending = Some(req.utime);
            return;
        };
        let detail = format!("`{}` at {} µs", req.requester, req.utime);
        self.ignored.count("sim", CAPTURE, why, &detail);
    }

    /// Publishes this control period's messages; `sim/clock` goes last, so a peer that has it has the
    /// whole tick.
    pub fn publish_tick(&mut self, publish: &mut dyn FnMut(&str, Vec<u8>)) {
        let utime = self.sim.utime();
        let mut moving = 0;
        self.tick_arm_states.clear();
        for (i, (name, channels)) in self.arm_names.iter().zip(&self.arm_channels).enumerate() {
            let state = self.sim.arm_state(i);
            let q = &state.measured_js;
            let joints = [q[0], q[1], q[2], q[3], q[4], q[5], state.jaw_measured_rad];
            let moved = self.last_joints[i].is_some_and(|last| last != joints);
            self.last_joints[i] = Some(joints);
            if moved || state.operating_state == OperatingState::Busy {
                moving += 1;
            }
            let id = self.command_ids.get(name).copied().unwrap_or(0);
            self.tick_arm_states
                .push((id, state.operating_state == OperatingState::Busy));
            let names = &convert::JOINT_NAMES;
            publish(
                &channels.measured_js,
                convert::joint_state(utime, names, &state.measured_js).encode(),
            );
            publish(
                &channels.measured_cp,
                convert::cartesian_state(utime, "world", name, &state.measured_cp).encode(),
            );
            publish(
                &channels.setpoint_cp,
                convert::cartesian_state(utime, "world", name, &state.setpoint_cp).encode(),
            );
            publish(
                &channels.jaw_measured_js,
                convert::joint_state(utime, &["jaw"], &[state.jaw_measured_rad]).encode(),
            );
            publish(
                &channels.operating_state,
                convert::operating_state(utime, &state, id).encode(),
            );
        }
        self.max_concurrent_moving_arms = self.max_concurrent_moving_arms.max(moving);
        let episodes = self.sim.collisions();
        for (k, c) in episodes.iter().enumerate().skip(self.published_collisions) {
            publish(COLLISION, convert::collision(k, c).encode());
        }
        self.published_collisions = episodes.len();
        publish(
            GROUND_TRUTH,
            convert::object_poses(utime, &self.sim).encode(),
        );
        let streamed = self
            .frame_period_ticks
            .is_some_and(|period| self.tick % period == 0)
            .then_some(STREAMED_FRAME);
        if let Some(request_utime) = self.capture_pending.take().or(streamed) {
            let (width, height, left, right) = self.endoscope.render(&self.sim);
            let frame = convert::stereo_frame(utime, request_utime, (width, height), left, right);
            publish(STEREO, frame.encode());
        }
        let clock = convert::clock_tick(utime, self.tick, false, self.run_id);
        publish(CLOCK, clock.encode());
        self.captured_this_tick.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bus::msg;
    use crate::trial::channels::ArmMessage;
    use crate::world::{SceneConfig, SimOptions};

    /// Counts renders; the frames are blank (the rate, not the picture, is under test).
    struct CountingEndoscope(usize);

    impl Endoscope for CountingEndoscope {
        fn render(&mut self, _sim: &Sim) -> (u32, u32, Vec<u8>, Vec<u8>) {
            self.0 += 1;
            (2, 1, vec![0; 6], vec![0; 6])
        }
    }

    fn node() -> SimNode<CountingEndoscope> {
        let models = crate::models::models_dir(None);
        let layout = SceneConfig::load(&models.join("scenes/debridement.toml"))
            .unwrap()
            .layout(1)
            .unwrap();
        let mut node = SimNode::new(
            Sim::new(&layout, SimOptions::default()).unwrap(),
            CountingEndoscope(0),
        );
        node.set_capture_peers(&["executive".to_owned()].into());
        node
    }

    /// A capture request of the executive for the sim's current tick.
    fn capture(n: &SimNode<CountingEndoscope>, requester: &str) -> Message {
        Message::Capture(msg::CaptureRequest {
            utime: n.sim.utime(),
            requester: requester.into(),
        })
    }

    /// Publishes `ticks` control periods; returns the `request_utime` of every frame sent.
    fn frames(node: &mut SimNode<CountingEndoscope>, ticks: i64) -> Vec<i64> {
        let mut sent = Vec::new();
        for _ in 0..ticks {
            node.publish_tick(&mut |channel, bytes| {
                if channel == STEREO {
                    sent.push(msg::StereoFrame::decode(&bytes).unwrap().request_utime);
                }
            });
            node.tick += 1;
        }
        sent
    }

    /// What the sim cannot use is counted, and the warning says why in these words.
    #[test]
    fn unusable_messages_are_counted_saying_why() {
        let mut n = node();
        let arm = |arm: &str, message| Message::Arm {
            arm: arm.into(),
            message,
        };
        let cases = [
            (
                arm("PSM7", ArmMessage::MoveJp(msg::JointCommand::default())),
                "no arm `PSM7` in this scene",
            ),
            (
                arm("PSM1", ArmMessage::MoveJp(msg::JointCommand::default())),
                "move_jp needs 6 joints, got 0",
            ),
            (
                arm("PSM1", ArmMessage::MeasuredJs(msg::JointState::default())),
                "PSM1: not a command: MeasuredJs(JointState {",
            ),
            (
                Message::ExecEvent(msg::ExecEvent {
                    kind: 99,
                    ..Default::default()
                }),
                "exec/event of unknown kind 99",
            ),
            (
                Message::Clock(msg::ClockTick::default()),
                "unexpected message Clock(ClockTick {",
            ),
        ];
        for (message, why) in &cases {
            let err = n.try_handle(message).unwrap_err().to_string();
            assert!(err.starts_with(why), "{err}");
            assert_eq!(n.handle(message), Input::None);
        }
        assert_eq!(n.ignored.of(reason::UNUSABLE), cases.len() as u64);
        assert_eq!(n.bad_messages, cases.len() as u64);
    }

    #[test]
    fn frames_go_out_only_when_asked_unless_a_rate_is_set() {
        let mut n = node();
        assert!(frames(&mut n, 50).is_empty());
        n.handle(&capture(&n, "executive"));
        assert_eq!(frames(&mut n, 50), vec![n.sim.utime()]);
    }

    #[test]
    fn captures_are_limited_to_one_per_peer_per_tick_and_acks_to_the_run() {
        let mut n = node();
        n.sim.step().unwrap();
        for _ in 0..100 {
            n.handle(&capture(&n, "executive"));
        }
        n.handle(&capture(&n, "flooder"));
        n.handle(&Message::Capture(msg::CaptureRequest {
            utime: 0,
            requester: "executive".into(),
        }));
        let other_run = msg::ClockAck {
            tick: 0,
            peer: "executive".into(),
            run_id: n.run_id.wrapping_add(1),
            ..Default::default()
        };
        assert_eq!(n.handle(&Message::Ack(other_run)), Input::None);
        assert_eq!(frames(&mut n, 3), vec![n.sim.utime()], "one frame");
        assert_eq!(n.ignored.of(reason::CAPTURE_OVER_LIMIT), 99);
        assert_eq!(n.ignored.of(reason::CAPTURE_NOT_A_PEER), 1);
        assert_eq!(n.ignored.of(reason::CAPTURE_STALE), 1);
        assert_eq!(n.ignored.of(reason::OTHER_RUN), 1);
        // The limit is per tick: the next tick takes a request again.
        n.handle(&capture(&n, "executive"));
        assert_eq!(frames(&mut n, 1).len(), 1);
    }

    #[test]
    fn the_sim_waits_for_a_sleeping_peer_only_at_the_ticks_that_wake_it() {
        use crate::trial::wake::WakeOn;
        let mut n = node();
        let peers: BTreeSet<String> = ["executive".into(), "perception".into()].into();
        // Publishes a tick; returns who it wakes.
        let tick = |n: &mut SimNode<CountingEndoscope>| {
            let mut channels = Vec::new();
            n.publish_tick(&mut |channel, _| channels.push(channel.to_owned()));
            let channels = channels.iter().map(String::as_str).collect();
            let due = n.peers_due(&peers, &n.tick_facts(channels));
            n.sim.step().unwrap();
            n.tick += 1;
            due
        };
        assert_eq!(tick(&mut n), peers, "no ack yet: every peer, every tick");
        // The executive moves PSM1 (command 7) and sleeps until it is done; perception until a frame.
        let goal = n.sim.arm_state(0).measured_js;
        let mut goal = [goal[0], goal[1], goal[2], goal[3], goal[4], goal[5]];
        goal[0] += 0.05;
        n.sim
            .command("PSM1", crate::arm_api::ArmCommand::MoveJp(goal))
            .unwrap();
        n.command_ids.insert("PSM1".into(), 7);
        let exec_wake = WakeOn {
            at_utime: 5_000_000,
            arms: vec![("PSM1".into(), 7)],
            channels: Vec::new(),
        };
        n.set_wake("executive", Wake::On(exec_wake));
        let frames = WakeOn {
            at_utime: 5_000_000,
            arms: Vec::new(),
            channels: vec![STEREO.into()],
        };
        n.set_wake("perception", Wake::On(frames));
        let mut woken = Vec::new();
        for _ in 0..200 {
            let due = tick(&mut n);
            if due.contains("executive") {
                // Its ack of that tick: now only a deadline.
                let later = WakeOn {
                    at_utime: 5_000_000,
                    ..WakeOn::default()
                };
                n.set_wake("executive", Wake::On(later));
            }
            if !due.is_empty() {
                woken.push((n.tick - 1, due));
            }
        }
        // PSM1's move of 0.05 rad ends within the 200 ticks; nothing else wakes anyone.
        assert_eq!(woken.len(), 1, "{woken:?}");
        assert_eq!(woken[0].1, ["executive".to_owned()].into());
        assert!(
            n.sim.arm_state(0).operating_state != OperatingState::Busy,
            "the move ended"
        );
        // A capture wakes perception at the frame's tick.
        n.handle(&capture(&n, "executive"));
        assert_eq!(tick(&mut n), ["perception".to_owned()].into());
    }

    #[test]
    fn a_configured_rate_streams_frames_and_captures_still_get_theirs() {
        let mut n = node();
        n.set_frame_rate_hz(10.0).unwrap();
        let sent = frames(&mut n, 100);
        assert_eq!(sent, vec![STREAMED_FRAME; 10]);
        n.handle(&capture(&n, "executive"));
        // The asked-for frame goes out at once; the stream goes on at its own ticks.
        let sent = frames(&mut n, 20);
        assert_eq!(sent[0], n.sim.utime());
        assert_eq!(sent.iter().filter(|&&r| r == STREAMED_FRAME).count(), 1);
        assert_eq!(n.endoscope.0, 12);
        for bad in [0.0, -1.0, f64::NAN, 1000.0] {
            assert!(n.set_frame_rate_hz(bad).is_err(), "{bad} Hz accepted");
        }
    }
}
