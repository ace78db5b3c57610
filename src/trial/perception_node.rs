//! Perception on the bus: each `ECM/stereo` frame pair becomes one `perception/detections` list; a
//! `sim/clock` is acknowledged once every frame before it has been answered — every tick, or
//! (sleeping) only the ticks with a frame, and at least once every `WAKE_MAX_SLEEP_US`.

use super::channels::{Message, ACK, DETECTIONS, STEREO};
use super::convert;
use super::wake::{FrameSleeper, LockstepMode};
use crate::bus::{msg, LcmMessage};
use crate::camera::Detection;

/// Perception's name in acks.
pub const PEER: &str = "perception";

/// What turns a BGR stereo pair into detections (the OpenCV pipeline in `camera`).
pub trait Perceive {
    fn perceive(
        &mut self,
        width: u32,
        height: u32,
        left_bgr: &[u8],
        right_bgr: &[u8],
    ) -> Result<Vec<Detection>, crate::camera::CameraError>;
}

/// The perception component's bus side.
pub struct PerceptionNode<P: Perceive> {
    perception: P,
    pub bad_messages: u64,
    pub frames: u64,
    /// Which ticks it acknowledges.
    lockstep: FrameSleeper,
}

impl<P: Perceive> PerceptionNode<P> {
    pub fn new(perception: P) -> Self {
        Self {
            perception,
            bad_messages: 0,
            frames: 0,
            lockstep: FrameSleeper::default(),
        }
    }

    /// Sleeps between frames (the default), or acks every tick.
    pub fn set_lockstep(&mut self, mode: LockstepMode) {
        self.lockstep = FrameSleeper::new(mode);
    }

    /// Takes one message and publishes what it calls for (detections, or the tick's ack).
    pub fn handle(&mut self, message: &Message, publish: &mut dyn FnMut(&str, Vec<u8>)) {
        match message {
            Message::Stereo(frame) => {
                self.lockstep.heard(STEREO);
                match self.answer(frame) {
                    Ok(list) => publish(DETECTIONS, list.encode()),
                    Err(reason) => {
                        self.bad_messages += 1;
                        tracing::warn!(%reason, "perception dropped a frame");
                    }
                }
            }
            Message::Clock(tick) => {
                if let Some(wake) = self.lockstep.at_clock(tick) {
                    let ack = convert::clock_ack(tick, PEER, &wake);
                    publish(ACK, ack.encode());
                }
            }
            _ => self.bad_messages += 1,
        }
    }

    fn answer(&mut self, frame: &msg::StereoFrame) -> Result<msg::DetectionList, String> {
        let (l, r) = (&frame.left, &frame.right);
        if l.width != r.width || l.height != r.height {
            return Err(format!(
                "left {}x{} and right {}x{} differ in size",
                l.width, l.height, r.width, r.height
            ));
        }
        for eye in [l, r] {
            if eye.pixel_format != "bgr8"
                || eye.row_stride != eye.width * 3
                || eye.data.len() as i64 != i64::from(eye.row_stride) * i64::from(eye.height)
            {
                return Err(format!(
                    "image is not packed bgr8 of {}x{} (format `{}`, stride {}, {} bytes)",
                    eye.width,
                    eye.height,
                    eye.pixel_format,
                    eye.row_stride,
                    eye.data.len()
                ));
            }
        }
        let found = self
            .perception
            .perceive(l.width as u32, l.height as u32, &l.data, &r.data)
            .map_err(|e| e.to_string())?;
        self.frames += 1;
        Ok(convert::detection_list(frame.utime, found))
    }
}
