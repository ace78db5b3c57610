//! Seeing a trial from its log: `parsurg log frames LOG --out DIR` (a PNG per logged stereo pair, left
//! and right) and `parsurg log video LOG --out trial.mp4` (OpenCV's VideoWriter, the left eye at a fixed
//! rate of sim time, with an overlay of the sim time, each arm's operating state and plan state, the detections and a
//! mark on collisions). `parsurg run … --video FILE.mp4` makes its video this way.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Context as _;
use opencv::core::{Mat, Point, Scalar, Size, Vec3b, Vector};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc, videoio};
use parsurg::bus::{msg, EventLogReader, LcmMessage};
use parsurg::trial::channels::{CLOCK, COLLISION, DETECTIONS, EXEC_EVENT, STEREO};

/// How long a collision stays marked on the video, µs of sim time.
const COLLISION_MARK_UTIME: i64 = 500_000;

/// One eye of a stereo message as an owned OpenCV BGR image; a malformed image is an error.
fn eye_mat(eye: &msg::Image, which: &str, utime: i64) -> anyhow::Result<Mat> {
    anyhow::ensure!(
        eye.pixel_format == "bgr8"
            && eye.width > 0
            && eye.height > 0
            && eye.row_stride == eye.width * 3
            && eye.data.len() as i64 == i64::from(eye.row_stride) * i64::from(eye.height),
        "the {which} image of the stereo pair at {utime} µs is not packed bgr8 ({}x{}, format `{}`, \
         stride {}, {} bytes)",
        eye.width,
        eye.height,
        eye.pixel_format,
        eye.row_stride,
        eye.data.len()
    );
    let view = Mat::new_rows_cols_with_bytes::<Vec3b>(eye.height, eye.width, &eye.data)?;
    Ok(view.try_clone()?)
}

fn write_png(path: &Path, image: &Mat) -> anyhow::Result<()> {
    let name = path.to_str().context("a file name that is not UTF-8")?;
    anyhow::ensure!(
        imgcodecs::imwrite(name, image, &Vector::new())?,
        "OpenCV could not write {}",
        path.display()
    );
    Ok(())
}

/// Writes `DIR/NNNNN_tSECONDS_left.png` and `…_right.png` for every `ECM/stereo` message of `log`.
pub fn frames(log: &Path, out: &Path) -> anyhow::Result<usize> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut n = 0;
    for event in EventLogReader::open(log)? {
        let event = event?;
        if event.channel != STEREO {
            continue;
        }
        let pair = msg::StereoFrame::decode(&event.data)
            .with_context(|| format!("{}: a bad {STEREO} message", log.display()))?;
        n += 1;
        let stem = format!("{n:05}_t{:.3}s", pair.utime as f64 * 1e-6);
        for (which, eye) in [("left", &pair.left), ("right", &pair.right)] {
            let image = eye_mat(eye, which, pair.utime)?;
            write_png(&out.join(format!("{stem}_{which}.png")), &image)?;
        }
    }
    Ok(n)
}

/// What the overlay shows, as of the latest `sim/clock`.
#[derive(Default)]
struct Seen {
    utime: i64,
    arms: BTreeMap<String, msg::OperatingState>,
    /// Each arm's plan state: the last state named after it that the executive entered (`exec/event`).
    plan_states: BTreeMap<String, String>,
    detections: Option<msg::DetectionList>,
    collisions: Vec<msg::Collision>,
    left: Option<Mat>,
}

impl Seen {
    fn take(&mut self, channel: &str, data: &[u8]) -> anyhow::Result<()> {
        if channel == CLOCK {
            self.utime = msg::ClockTick::decode(data)?.utime.max(self.utime);
        } else if channel == STEREO {
            let pair = msg::StereoFrame::decode(data)?;
            self.left = Some(eye_mat(&pair.left, "left", pair.utime)?);
        } else if channel == DETECTIONS {
            self.detections = Some(msg::DetectionList::decode(data)?);
        } else if channel == COLLISION {
            self.collisions.push(msg::Collision::decode(data)?);
        } else if channel == EXEC_EVENT {
            let event = msg::ExecEvent::decode(data)?;
            // An arm's states are named after it (`PSM1_pick`), as the timeline reads them too.
            if event.kind == msg::ExecEvent::ENTER {
                if let Some((arm, _)) = event.target_state.split_once('_') {
                    self.plan_states
                        .insert(arm.to_owned(), event.target_state.clone());
                }
            }
        } else if let Some(arm) = channel.strip_suffix("/operating_state") {
            if !arm.contains('/') {
                self.arms
                    .insert(arm.to_owned(), msg::OperatingState::decode(data)?);
            }
        }
        Ok(())
    }

    /// The left eye with the overlay drawn on it.
    fn draw(&self) -> anyhow::Result<Option<Mat>> {
        let Some(left) = &self.left else {
            return Ok(None);
        };
        let mut image = left.try_clone()?;
        let white = Scalar::new(255.0, 255.0, 255.0, 0.0);
        let text = |image: &mut Mat, s: &str, at: (i32, i32), colour: Scalar| {
            // A dark outline keeps the text readable on the tissue.
            for (c, thickness) in [(Scalar::all(0.0), 4), (colour, 1)] {
                imgproc::put_text(
                    image,
                    s,
                    Point::new(at.0, at.1),
                    imgproc::FONT_HERSHEY_SIMPLEX,
                    0.5,
                    c,
                    thickness,
                    imgproc::LINE_AA,
                    false,
                )?;
            }
            Ok::<_, opencv::Error>(())
        };
        text(
            &mut image,
            &format!("t = {:.2} s", self.utime as f64 * 1e-6),
            (10, 20),
            white,
        )?;
        for (k, (arm, s)) in self.arms.iter().enumerate() {
            let (name, colour) = match s.state {
                msg::OperatingState::IDLE => ("IDLE", Scalar::new(0.0, 255.0, 0.0, 0.0)),
                msg::OperatingState::BUSY => ("BUSY", Scalar::new(0.0, 255.0, 255.0, 0.0)),
                _ => ("FAULT", Scalar::new(0.0, 0.0, 255.0, 0.0)),
            };
            let plan_state = self.plan_states.get(arm).map_or("", String::as_str);
            let line = format!("{arm} {name} #{} {plan_state} {}", s.command_id, s.reason);
            text(
                &mut image,
                line.trim_end(),
                (10, 42 + 20 * k as i32),
                colour,
            )?;
        }
        if let Some(list) = &self.detections {
            for d in &list.detections {
                let at = Point::new(
                    d.pixel_left[0].round() as i32,
                    d.pixel_left[1].round() as i32,
                );
                imgproc::circle(&mut image, at, 6, white, 1, imgproc::LINE_AA, 0)?;
                text(&mut image, &d.label, (at.x + 8, at.y - 8), white)?;
            }
        }
        let recent: Vec<&msg::Collision> = self
            .collisions
            .iter()
            .filter(|c| c.utime <= self.utime && self.utime - c.utime < COLLISION_MARK_UTIME)
            .collect();
        if let Some(c) = recent.last() {
            let red = Scalar::new(0.0, 0.0, 255.0, 0.0);
            let size = image.size()?;
            imgproc::rectangle_points(
                &mut image,
                Point::new(2, 2),
                Point::new(size.width - 3, size.height - 3),
                red,
                4,
                imgproc::LINE_8,
                0,
            )?;
            let line = format!("COLLISION {} / {}", c.body_a, c.body_b);
            text(&mut image, &line, (10, size.height - 14), red)?;
        }
        Ok(Some(image))
    }
}

/// Writes the video of `log`: one frame per `1/fps` s of sim time from the first stereo pair on, each
/// the latest left image with the overlay as of that time. Returns the number of frames.
pub fn video(log: &Path, out: &Path, fps: f64) -> anyhow::Result<usize> {
    anyhow::ensure!(
        fps.is_finite() && fps > 0.0,
        "--fps must be a positive number, got {fps}"
    );
    let step_utime = (1e6 / fps).round() as i64;
    let name = out.to_str().context("a file name that is not UTF-8")?;
    let mut writer: Option<videoio::VideoWriter> = None;
    let mut seen = Seen::default();
    let (mut next_utime, mut n) = (None::<i64>, 0);
    for event in EventLogReader::open(log)? {
        let event = event?;
        seen.take(&event.channel, &event.data)
            .with_context(|| format!("{}: a bad {} message", log.display(), event.channel))?;
        if event.channel != CLOCK || seen.left.is_none() {
            continue;
        }
        let next = next_utime.get_or_insert(seen.utime);
        while *next <= seen.utime {
            let Some(frame) = seen.draw()? else { break };
            if writer.is_none() {
                let size = frame.size()?;
                let fourcc = videoio::VideoWriter::fourcc('m', 'p', '4', 'v')?;
                let w = videoio::VideoWriter::new(
                    name,
                    fourcc,
                    fps,
                    Size::new(size.width, size.height),
                    true,
                )?;
                anyhow::ensure!(
                    w.is_opened()?,
                    "OpenCV could not open a video writer for {} (codec mp4v)",
                    out.display()
                );
                writer = Some(w);
            }
            if let Some(w) = writer.as_mut() {
                w.write(&frame)?;
            }
            n += 1;
            *next += step_utime;
        }
    }
    let Some(mut writer) = writer else {
        anyhow::bail!(
            "{} holds no {STEREO} pair after a {CLOCK} tick: nothing to make a video of (log a trial \
             with --frame-rate-hz HZ, or use `parsurg run … --video`)",
            log.display()
        );
    };
    writer.release()?;
    Ok(n)
}
