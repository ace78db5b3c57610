//! Perception on the bus: each `ECM/stereo` frame pair becomes one `perception/detections` list; a
//! `sim/clock` is acknowledged once every frame before it has been answered — every tick, or
//! (sleeping) only the ticks with a frame, and at least once every `WAKE_MAX_SLEEP_US`.

use super::channels::{Message, ACK, DETECTIONS, STEREO};
use super::convert;
use super::wake::{FrameSleeper, LockstepMode};
use crate::bus::{msg, LcmMessage};
use crate::camera::{CameraError, Detection};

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

/// Why perception dropped a frame (warned about, never fatal).
#[derive(Debug, thiserror::Error)]
enum BadFrame {
    #[error("left {}x{} and right {}x{} differ in size", left.0, left.1, right.0, right.1)]
    SizesDiffer { left: (i32, i32), right: (i32, i32) },
    #[error(
        "image is not packed bgr8 of {width}x{height} (format `{pixel_format}`, stride {row_stride}, {bytes} bytes)"
    )]
    NotPackedBgr8 {
        width: i32,
        height: i32,
        pixel_format: String,
        row_stride: i32,
        bytes: usize,
    },
    #[error(transparent)]
    Perception(#[from] CameraError),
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

    fn answer(&mut self, frame: &msg::StereoFrame) -> Result<msg::DetectionList, BadFrame> {
        let (l, r) = (&frame.left, &frame.right);
        if l.width != r.width || l.height != r.height {
            return Err(BadFrame::SizesDiffer {
                left: (l.width, l.height),
                right: (r.width, r.height),
            });
        }
        for eye in [l, r] {
            if eye.pixel_format != "bgr8"
                || eye.row_stride != eye.width * 3
                || eye.data.len() as i64 != i64::from(eye.row_stride) * i64::from(eye.height)
            {
                return Err(BadFrame::NotPackedBgr8 {
                    width: eye.width,
                    height: eye.height,
                    pixel_format: eye.pixel_format.clone(),
                    row_stride: eye.row_stride,
                    bytes: eye.data.len(),
                });
            }
        }
        let found = self
            .perception
            .perceive(l.width as u32, l.height as u32, &l.data, &r.data)?;
        self.frames += 1;
        Ok(convert::detection_list(frame.utime, found))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Perception that must not be reached: the frames under test are refused before it.
    struct Unreached;

    impl Perceive for Unreached {
        fn perceive(
            &mut self,
            _: u32,
            _: u32,
            _: &[u8],
            _: &[u8],
        ) -> Result<Vec<Detection>, crate::camera::CameraError> {
            panic!("a bad frame reached perception")
        }
    }

    fn image(width: i32, height: i32, pixel_format: &str, bytes: usize) -> msg::Image {
        msg::Image {
            width,
            height,
            row_stride: width * 3,
            pixel_format: pixel_format.into(),
            size: bytes as i32,
            data: vec![0; bytes],
        }
    }

    /// A frame perception cannot read is dropped and counted, and the warning says why.
    #[test]
    fn bad_frames_are_dropped_saying_why() {
        let mut node = PerceptionNode::new(Unreached);
        for (left, right, why) in [
            (
                image(4, 2, "bgr8", 24),
                image(4, 3, "bgr8", 36),
                "left 4x2 and right 4x3 differ in size",
            ),
            (
                image(4, 2, "rgb8", 24),
                image(4, 2, "bgr8", 24),
                "image is not packed bgr8 of 4x2 (format `rgb8`, stride 12, 24 bytes)",
            ),
            (
                image(4, 2, "bgr8", 24),
                image(4, 2, "bgr8", 23),
                "image is not packed bgr8 of 4x2 (format `bgr8`, stride 12, 23 bytes)",
            ),
        ] {
            let frame = msg::StereoFrame {
                left,
                right,
                ..Default::default()
            };
            assert_eq!(node.answer(&frame).unwrap_err().to_string(), why);
            let mut published = 0;
            node.handle(&Message::Stereo(frame), &mut |_, _| published += 1);
            assert_eq!(published, 0);
        }
        assert_eq!((node.bad_messages, node.frames), (3, 0));
    }
}
