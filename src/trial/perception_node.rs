//! Perception on the bus: each `ECM/stereo` frame pair becomes one `perception/detections` list; each
//! `sim/clock` is acknowledged once every frame before it has been answered.

use super::sim_node::{ACK, CLOCK, DETECTIONS, STEREO};
use crate::bus::{msg, LcmMessage};

/// Patterns perception listens to.
pub const PERCEPTION_INPUTS: &[&str] = &["ECM/stereo", "sim/clock"];
/// Perception's name in acks.
pub const PEER: &str = "perception";

/// One object found in a stereo pair.
#[derive(Debug, Clone, PartialEq)]
pub struct Found {
    pub label: String,
    pub position_camera_m: [f64; 3],
    pub position_world_m: [f64; 3],
    pub left_px: [f64; 2],
    pub right_px: [f64; 2],
    pub area_px: f64,
}

/// What turns a BGR stereo pair into detections (the OpenCV pipeline in `camera`).
pub trait Perceive {
    fn perceive(
        &mut self,
        width: u32,
        height: u32,
        left_bgr: &[u8],
        right_bgr: &[u8],
    ) -> Result<Vec<Found>, String>;
}

/// The perception component's bus side.
pub struct PerceptionNode<P: Perceive> {
    perception: P,
    pub bad_messages: u64,
    pub frames: u64,
}

impl<P: Perceive> PerceptionNode<P> {
    pub fn new(perception: P) -> Self {
        Self {
            perception,
            bad_messages: 0,
            frames: 0,
        }
    }

    /// Takes one message and publishes what it calls for (detections, or the tick's ack).
    pub fn handle(&mut self, channel: &str, data: &[u8], publish: &mut dyn FnMut(&str, Vec<u8>)) {
        match channel {
            STEREO => match self.answer(data) {
                Ok(list) => publish(DETECTIONS, list.encode()),
                Err(reason) => {
                    self.bad_messages += 1;
                    tracing::warn!(%reason, "perception dropped a frame");
                }
            },
            CLOCK => match msg::ClockTick::decode(data) {
                Ok(tick) => {
                    let ack = msg::ClockAck {
                        utime: tick.utime,
                        tick: tick.tick,
                        peer: PEER.into(),
                    };
                    publish(ACK, ack.encode());
                }
                Err(e) => {
                    self.bad_messages += 1;
                    tracing::warn!(reason = %e, "perception dropped a clock tick");
                }
            },
            _ => self.bad_messages += 1,
        }
    }

    fn answer(&mut self, data: &[u8]) -> Result<msg::DetectionList, String> {
        let frame = msg::StereoFrame::decode(data).map_err(|e| e.to_string())?;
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
            .perceive(l.width as u32, l.height as u32, &l.data, &r.data)?;
        self.frames += 1;
        Ok(msg::DetectionList {
            utime: frame.utime,
            frame_utime: frame.utime,
            num_detections: found.len() as i32,
            detections: found
                .into_iter()
                .map(|f| msg::Detection {
                    label: f.label,
                    position_camera_m: f.position_camera_m,
                    position_world_m: f.position_world_m,
                    pixel_left: f.left_px,
                    pixel_right: f.right_px,
                    area_px2: f.area_px,
                })
                .collect(),
        })
    }
}
