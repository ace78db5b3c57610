//! The trial's channel table, the one place the wiring names its channels: each channel's name, its
//! message type, which component publishes it and which listen. Every node's inbox subscribes with the
//! patterns the table gives it and decodes by the table into [`Message`]; the logger hears everything.

use crate::bus::msg;
use crate::bus::{DecodeError, Incoming, LcmMessage};

pub const CLOCK: &str = "sim/clock";
pub const ACK: &str = "sim/ack";
pub const COLLISION: &str = "sim/collision";
pub const TRIAL: &str = "sim/trial";
pub const GROUND_TRUTH: &str = "sim/ground_truth";
pub const CAPTURE: &str = "ECM/capture";
pub const STEREO: &str = "ECM/stereo";
pub const DETECTIONS: &str = "perception/detections";
pub const EXEC_EVENT: &str = "exec/event";
/// liblcm's own traffic (its multicast self-test), never part of a trial.
pub const LCM_SELF_TEST: &str = "LCM_SELF_TEST";

/// A component on the trial's bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Component {
    Sim,
    Executive,
    Perception,
    /// An event-log recorder (`parsurg log record --ack-as`): hears every channel, acks each tick.
    Logger,
}

/// The per-arm channels, `{arm}/{verb}` (CRTK names).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArmVerb {
    MoveCp,
    ServoCp,
    MoveJp,
    ServoJp,
    JawMoveJp,
    MeasuredJs,
    MeasuredCp,
    SetpointCp,
    JawMeasuredJs,
    OperatingState,
}

impl ArmVerb {
    pub fn as_str(self) -> &'static str {
        match self {
            ArmVerb::MoveCp => "move_cp",
            ArmVerb::ServoCp => "servo_cp",
            ArmVerb::MoveJp => "move_jp",
            ArmVerb::ServoJp => "servo_jp",
            ArmVerb::JawMoveJp => "jaw/move_jp",
            ArmVerb::MeasuredJs => "measured_js",
            ArmVerb::MeasuredCp => "measured_cp",
            ArmVerb::SetpointCp => "setpoint_cp",
            ArmVerb::JawMeasuredJs => "jaw/measured_js",
            ArmVerb::OperatingState => "operating_state",
        }
    }

    /// The channel of this verb for `arm` (`PSM1/move_cp`).
    pub fn channel(self, arm: &str) -> String {
        format!("{arm}/{}", self.as_str())
    }
}

/// One message of the trial, decoded by its channel.
#[derive(Debug, Clone, PartialEq)]
pub enum Message {
    Clock(msg::ClockTick),
    Ack(msg::ClockAck),
    Capture(msg::CaptureRequest),
    Stereo(msg::StereoFrame),
    Detections(msg::DetectionList),
    ExecEvent(msg::ExecEvent),
    Trial(msg::TrialSummary),
    Collision(msg::Collision),
    GroundTruth(msg::ObjectPoses),
    Arm { arm: String, message: ArmMessage },
}

/// A message on one arm's channel.
#[derive(Debug, Clone, PartialEq)]
pub enum ArmMessage {
    MoveCp(msg::CartesianCommand),
    ServoCp(msg::CartesianCommand),
    MoveJp(msg::JointCommand),
    ServoJp(msg::JointCommand),
    JawMoveJp(msg::JointCommand),
    MeasuredJs(msg::JointState),
    MeasuredCp(msg::CartesianState),
    SetpointCp(msg::CartesianState),
    JawMeasuredJs(msg::JointState),
    OperatingState(msg::OperatingState),
}

impl ArmMessage {
    /// The verb of the channel it goes on.
    pub fn verb(&self) -> ArmVerb {
        match self {
            ArmMessage::MoveCp(_) => ArmVerb::MoveCp,
            ArmMessage::ServoCp(_) => ArmVerb::ServoCp,
            ArmMessage::MoveJp(_) => ArmVerb::MoveJp,
            ArmMessage::ServoJp(_) => ArmVerb::ServoJp,
            ArmMessage::JawMoveJp(_) => ArmVerb::JawMoveJp,
            ArmMessage::MeasuredJs(_) => ArmVerb::MeasuredJs,
            ArmMessage::MeasuredCp(_) => ArmVerb::MeasuredCp,
            ArmMessage::SetpointCp(_) => ArmVerb::SetpointCp,
            ArmMessage::JawMeasuredJs(_) => ArmVerb::JawMeasuredJs,
            ArmMessage::OperatingState(_) => ArmVerb::OperatingState,
        }
    }

    pub fn encode(&self) -> Vec<u8> {
        match self {
            ArmMessage::MoveCp(m) | ArmMessage::ServoCp(m) => m.encode(),
            ArmMessage::MoveJp(m) | ArmMessage::ServoJp(m) | ArmMessage::JawMoveJp(m) => m.encode(),
            ArmMessage::MeasuredJs(m) | ArmMessage::JawMeasuredJs(m) => m.encode(),
            ArmMessage::MeasuredCp(m) | ArmMessage::SetpointCp(m) => m.encode(),
            ArmMessage::OperatingState(m) => m.encode(),
        }
    }
}

/// Which channel(s) a row names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Name {
    /// One channel.
    Fixed(&'static str),
    /// The channel of this verb for every arm of the scene (`PSM1/…`, `PSM2/…`).
    PerArm(ArmVerb),
}

type Decode = fn(Option<&str>, &[u8]) -> Result<Message, DecodeError>;

/// One row of the table.
pub struct Channel {
    pub name: Name,
    /// The generated type's name (`parsurg.clock_tick_t`).
    pub type_name: &'static str,
    /// Who publishes it.
    pub publishers: &'static [Component],
    /// Who subscribes (besides the logger, which hears every channel).
    pub listeners: &'static [Component],
    decode: Decode,
}

impl Channel {
    /// The POSIX extended regex a listener subscribes with (over whole channel names).
    pub fn pattern(&self) -> String {
        match self.name {
            Name::Fixed(name) => name.to_owned(),
            Name::PerArm(verb) => format!("{ARM_PATTERN}/{}", verb.as_str()),
        }
    }
}

/// The arm part of a per-arm channel.
const ARM_PATTERN: &str = "PSM[0-9]+";

use Component::{Executive, Logger, Perception, Sim};

macro_rules! row {
    ($name:expr, $ty:ty, [$($publisher:expr),*], [$($listener:expr),*], $decode:expr) => {
        Channel {
            name: $name,
            type_name: <$ty>::TYPE_NAME,
            publishers: &[$($publisher),*],
            listeners: &[$($listener),*],
            decode: $decode,
        }
    };
}

macro_rules! arm_row {
    ($verb:ident, $ty:ty, $publisher:expr, [$($listener:expr),*]) => {
        row!(Name::PerArm(ArmVerb::$verb), $ty, [$publisher], [$($listener),*], |arm, data| {
            Ok(Message::Arm {
                arm: arm.unwrap_or_default().to_owned(),
                message: ArmMessage::$verb(<$ty>::decode(data)?),
            })
        })
    };
}

/// Every channel of a trial, in the order the sim publishes a tick (then the others').
pub static CHANNELS: &[Channel] = &[
    arm_row!(MeasuredJs, msg::JointState, Sim, [Executive]),
    arm_row!(MeasuredCp, msg::CartesianState, Sim, [Executive]),
    arm_row!(SetpointCp, msg::CartesianState, Sim, []),
    arm_row!(JawMeasuredJs, msg::JointState, Sim, [Executive]),
    arm_row!(OperatingState, msg::OperatingState, Sim, [Executive]),
    row!(
        Name::Fixed(COLLISION),
        msg::Collision,
        [Sim],
        [],
        |_, d| Ok(Message::Collision(msg::Collision::decode(d)?))
    ),
    row!(
        Name::Fixed(GROUND_TRUTH),
        msg::ObjectPoses,
        [Sim],
        [],
        |_, d| Ok(Message::GroundTruth(msg::ObjectPoses::decode(d)?))
    ),
    row!(
        Name::Fixed(STEREO),
        msg::StereoFrame,
        [Sim],
        [Perception],
        |_, d| Ok(Message::Stereo(msg::StereoFrame::decode(d)?))
    ),
    row!(
        Name::Fixed(CLOCK),
        msg::ClockTick,
        [Sim],
        [Executive, Perception],
        |_, d| Ok(Message::Clock(msg::ClockTick::decode(d)?))
    ),
    row!(
        Name::Fixed(TRIAL),
        msg::TrialSummary,
        [Sim],
        [Executive, Perception],
        |_, d| Ok(Message::Trial(msg::TrialSummary::decode(d)?))
    ),
    arm_row!(MoveCp, msg::CartesianCommand, Executive, [Sim]),
    arm_row!(ServoCp, msg::CartesianCommand, Executive, [Sim]),
    arm_row!(MoveJp, msg::JointCommand, Executive, [Sim]),
    arm_row!(ServoJp, msg::JointCommand, Executive, [Sim]),
    arm_row!(JawMoveJp, msg::JointCommand, Executive, [Sim]),
    row!(
        Name::Fixed(CAPTURE),
        msg::CaptureRequest,
        [Executive],
        [Sim],
        |_, d| Ok(Message::Capture(msg::CaptureRequest::decode(d)?))
    ),
    row!(
        Name::Fixed(EXEC_EVENT),
        msg::ExecEvent,
        [Executive],
        [Sim],
        |_, d| Ok(Message::ExecEvent(msg::ExecEvent::decode(d)?))
    ),
    row!(
        Name::Fixed(DETECTIONS),
        msg::DetectionList,
        [Perception],
        [Executive],
        |_, d| Ok(Message::Detections(msg::DetectionList::decode(d)?))
    ),
    row!(
        Name::Fixed(ACK),
        msg::ClockAck,
        [Executive, Perception, Logger],
        [Sim],
        |_, d| Ok(Message::Ack(msg::ClockAck::decode(d)?))
    ),
];

/// The row of `channel` and, for a per-arm channel, the arm.
pub fn lookup(channel: &str) -> Option<(&'static Channel, Option<&str>)> {
    if let Some(row) = CHANNELS
        .iter()
        .find(|c| matches!(c.name, Name::Fixed(name) if name == channel))
    {
        return Some((row, None));
    }
    let (arm, verb) = channel.split_once('/')?;
    let digits = arm.strip_prefix("PSM")?;
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    CHANNELS
        .iter()
        .find(|c| matches!(c.name, Name::PerArm(v) if v.as_str() == verb))
        .map(|row| (row, Some(arm)))
}

/// The patterns `component` subscribes with, in table order (the `sim/trial` that ends a peer is its
/// own inbox; see [`PEER_END`]).
pub fn inputs(component: Component) -> Vec<String> {
    CHANNELS
        .iter()
        .filter(|c| c.listeners.contains(&component) && !matches!(c.name, Name::Fixed(TRIAL)))
        .map(Channel::pattern)
        .collect()
}

/// What ends a peer process: the sim's `sim/trial`.
pub const PEER_END: &str = TRIAL;

impl Incoming for Message {
    const NAME: &'static str = "a trial message";

    fn decode_from(channel: &str, data: &[u8]) -> Result<Self, DecodeError> {
        let (row, arm) = lookup(channel).ok_or_else(|| DecodeError::UnwiredChannel {
            channel: channel.to_owned(),
        })?;
        (row.decode)(arm, data)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bus::registry;

    #[test]
    fn every_channel_decodes_its_own_type_and_names_a_registered_one() {
        for row in CHANNELS {
            let info = registry::by_name(row.type_name)
                .unwrap_or_else(|| panic!("{} is not a registered type", row.type_name));
            let channel = match row.name {
                Name::Fixed(name) => name.to_owned(),
                Name::PerArm(verb) => verb.channel("PSM2"),
            };
            let (found, arm) = lookup(&channel).unwrap();
            assert!(std::ptr::eq(found, row), "{channel}");
            assert_eq!(arm.is_some(), matches!(row.name, Name::PerArm(_)));
            let message = Message::decode_from(&channel, &(info.sample)()).unwrap();
            if let Message::Arm { arm, .. } = &message {
                assert_eq!(arm, "PSM2");
            }
            // Another type's bytes do not decode on this channel.
            let other = registry::all()
                .iter()
                .find(|t| t.type_name != row.type_name)
                .unwrap();
            assert!(Message::decode_from(&channel, &(other.sample)()).is_err());
        }
        assert!(lookup("PSMx/move_cp").is_none());
        assert!(lookup("PSM1/fly").is_none());
        assert!(matches!(
            Message::decode_from("LCM_SELF_TEST", &[]),
            Err(DecodeError::UnwiredChannel { .. })
        ));
    }

    #[test]
    fn the_nodes_listen_to_what_the_others_publish() {
        for component in [Component::Sim, Component::Executive, Component::Perception] {
            for row in CHANNELS.iter().filter(|c| c.listeners.contains(&component)) {
                assert!(
                    !row.publishers.contains(&component),
                    "{:?} hears itself",
                    row.name
                );
            }
        }
        assert_eq!(inputs(Component::Perception), ["ECM/stereo", "sim/clock"]);
    }
}
