//! `parsurg log record|dump|export`: record a live LCM bus into an event log (like `lcm-logger`), print
//! a log as one JSON line per event (`log_dump.rs`), or export it as one CSV per channel
//! (`log_export.rs`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use anyhow::Context as _;
use clap::Subcommand;
use parsurg::bus::{msg, LcmMessage};
use parsurg::bus::{EventLogError, EventLogWriter, Lcm, TransportError};
use parsurg::trial::channels::{ACK, CLOCK, TRIAL};
use parsurg::trial::logger::Stamping;
use parsurg::trial::run_filter::RunFilter;
use parsurg::trial::wake::{FrameSleeper, Wake};

/// How often the recorder pushes events to disk (as `lcm-logger --flush-interval`'s default).
const FLUSH_INTERVAL: Duration = Duration::from_millis(100);

#[derive(Subcommand)]
pub enum LogCommand {
    /// Records every message on the bus into an LCM event log until Ctrl-C (flushed every 100 ms)
    Record {
        /// The bus (default: $LCM_DEFAULT_URL, else udpm://239.255.76.67:7667?ttl=0)
        #[arg(long)]
        url: Option<String>,
        /// The log file to write (overwritten)
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
        /// Only channels matching this POSIX extended regex (whole name)
        #[arg(long, value_name = "REGEX", default_value = ".*")]
        channels: String,
        /// Join a lockstep trial as this peer (e.g. `logger`, listed in `parsurg sim --peers`): acknowledge
        /// `sim/clock` once everything before it is written — each tick with a stereo frame and each
        /// whole second of sim time (`--lockstep every-tick`: every tick), so the sim never runs more
        /// than a frame or a second ahead of the log — and
        /// stamp events with sim time as the sim's own log does (else: receive time, as lcm-logger); the
        /// recording ends with the trial (`sim/trial`). liblcm's self-test traffic (LCM_SELF_TEST) is
        /// never recorded
        #[arg(long, value_name = "NAME")]
        ack_as: Option<String>,
        /// With --ack-as: the trial's run id (hex): follow only this run, not the first join tick
        /// heard (`parsurg sim --run-id` gives the sim the same)
        #[arg(long, value_name = "HEX", value_parser = parsurg::trial::run_filter::parse_run_id, requires = "ack_as")]
        run_id: Option<i64>,
    },
    /// Writes a PNG per logged stereo pair (ECM/stereo), left and right: DIR/NNNNN_tSECONDS_left.png, …
    Frames {
        /// An LCM event log holding ECM/stereo messages (e.g. `parsurg run … --log F --frame-rate-hz 5`)
        file: PathBuf,
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
    /// Writes an MP4 (OpenCV VideoWriter, mp4v) of the left eye at --fps frames per second of sim
    /// time, overlaid with the sim time, each arm's operating state, the detections and collisions
    Video {
        /// An LCM event log holding ECM/stereo messages
        file: PathBuf,
        #[arg(long, value_name = "FILE.mp4")]
        out: PathBuf,
        /// Frames per second of sim time (and of the video, so it plays at sim speed)
        #[arg(long, default_value_t = 5.0)]
        fps: f64,
    },
    /// Prints each event as {"utime":..,"channel":"..","type":"parsurg.x_t","fields":{..}}; exit 1 if
    /// any event could not be decoded (unknown type, bad message) or the log has bytes that are not
    /// events (each skipped stretch is reported on stderr with its offset, and reading goes on)
    Dump {
        /// An LCM event log (parsurg's, lcm-logger's, or any other)
        file: PathBuf,
        /// Only channels matching this regular expression (whole name), e.g. `PSM[12]/measured_js`
        #[arg(long, value_name = "REGEX")]
        channels: Option<String>,
        /// Print stereo frames' pixels in full (by default each image's `data` is summarised as
        /// {"bytes":N,"crc32":"0x…"}, zlib's CRC-32)
        #[arg(long)]
        frames: bool,
    },
    /// Writes one CSV file per channel into DIR (columns `utime`, then the message's fields; arrays
    /// spread as name_0, name_1…; nested structs flattened with dots), and DIR/channels.csv listing them
    Export {
        /// An LCM event log
        file: PathBuf,
        /// The folder to write (created if missing; files of the same name are overwritten)
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Only channels matching this regular expression (whole name)
        #[arg(long, value_name = "REGEX")]
        channels: Option<String>,
    },
    /// Draws a trial's log as one lane per arm over sim time: its states, motions and other actions,
    /// waits for and holds of resources, collisions (SVG or PNG, by the extension of --out)
    Timeline {
        /// A trial's event log (`parsurg run ... --log FILE`)
        file: PathBuf,
        /// The figure to write: FILE.svg or FILE.png
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
    },
}

pub fn run(ctx: &super::Context, cmd: LogCommand) -> anyhow::Result<ExitCode> {
    match cmd {
        LogCommand::Record {
            url,
            out,
            channels,
            ack_as,
            run_id,
        } => run_record(ctx, url, &out, &channels, ack_as, run_id),
        LogCommand::Dump {
            file,
            channels,
            frames,
        } => super::log_dump::dump(&file, channels.as_deref(), frames),
        LogCommand::Export {
            file,
            out,
            channels,
        } => super::log_export::export(&file, &out, channels.as_deref()),
        LogCommand::Timeline { file, out } => super::log_timeline::run(&file, &out),
        LogCommand::Frames { file, out } => {
            let n = super::log_video::frames(&file, &out)?;
            eprintln!(
                "parsurg log frames: {n} stereo pairs into {}",
                out.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        LogCommand::Video { file, out, fps } => {
            let n = super::log_video::video(&file, &out, fps)?;
            eprintln!(
                "parsurg log video: {n} frames at {fps} fps into {}",
                out.display()
            );
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// `log record`: into `out` from `url` (default: liblcm's), as the lockstep peer `ack_as` if given.
pub(crate) fn run_record(
    ctx: &super::Context,
    url: Option<String>,
    out: &Path,
    channels: &str,
    ack_as: Option<String>,
    run_id: Option<i64>,
) -> anyhow::Result<ExitCode> {
    let url = url.unwrap_or_else(parsurg::bus::default_url);
    let sleeper = FrameSleeper::new(ctx.lockstep).acking_repeats();
    let peer = ack_as.map(|name| (name, sleeper));
    record(&url, out, channels, peer, run_id)
}

/// Records `url` into `out`; `peer`: as the lockstep peer of that name, acknowledging the ticks its
/// sleeper says (frames and whole seconds, or every tick); of run `run_id` if given, else of the first
/// join tick heard.
fn record(
    url: &str,
    out: &Path,
    channels: &str,
    peer: Option<(String, FrameSleeper)>,
    run_id: Option<i64>,
) -> anyhow::Result<ExitCode> {
    let (ack_as, sleeper) = match peer {
        Some((name, sleeper)) => (Some(name), sleeper),
        None => (None, FrameSleeper::default()),
    };
    let ack_as = ack_as.as_deref();
    let stop = Arc::new(AtomicBool::new(false));
    let on_signal = Arc::clone(&stop);
    ctrlc::set_handler(move || on_signal.store(true, Ordering::SeqCst))
        .context("installing the Ctrl-C handler")?;

    let bus = Lcm::new(url)?;
    let shared = Shared {
        writer: Arc::new(Mutex::new(EventLogWriter::create(out)?)),
        failure: Arc::default(),
        clock: Arc::default(),
        trial_over: Arc::new(AtomicBool::new(false)),
    };
    let acking = ack_as.is_some();
    shared.subscribe(&bus, channels, acking, sleeper, run_id)?;
    eprintln!(
        "parsurg log record: recording `{channels}` on {url} into {}; {} stops",
        out.display(),
        if acking {
            "the trial's end or Ctrl-C"
        } else {
            "Ctrl-C"
        }
    );

    let outcome = shared.record_until_stopped(&bus, url, ack_as, &stop)?;
    if outcome.is_ok() {
        shared.take_what_is_on_the_way(&bus);
    }
    drop(bus); // frees the handler and its share of the writer
    let writer = Arc::into_inner(shared.writer)
        .expect("the handler is gone")
        .into_inner()
        .unwrap_or_else(PoisonError::into_inner);
    let count = writer.events_written();
    writer.close()?;
    outcome?;
    eprintln!("parsurg log record: {count} events in {}", out.display());
    Ok(ExitCode::SUCCESS)
}

/// What the recorder's bus handler shares with its loop.
struct Shared {
    writer: Arc<Mutex<EventLogWriter>>,
    /// The handler's first write error, for the loop to end the recording with.
    failure: Arc<Mutex<Option<EventLogError>>>,
    /// The last `sim/clock` of the run followed that wakes the recorder, written and not yet
    /// acknowledged, with the wake to say (lockstep peer only).
    clock: Arc<Mutex<Option<(msg::ClockTick, Wake)>>>,
    /// A lockstep peer leaves when it hears the trial's end, as the other peers do.
    trial_over: Arc<AtomicBool>,
}

impl Shared {
    /// Subscribes the handler that writes every message on `channels`, stamped (sim time for a
    /// lockstep peer, else receive time), and, `acking`, follows the run's ticks and its end.
    fn subscribe(
        &self,
        bus: &Lcm,
        channels: &str,
        acking: bool,
        mut sleeper: FrameSleeper,
        run_id: Option<i64>,
    ) -> anyhow::Result<()> {
        let (sink, failed) = (Arc::clone(&self.writer), Arc::clone(&self.failure));
        // A lockstep peer follows its `--run-id`, else the run of the first join tick it hears;
        // other runs' ticks, ticks out of order and summaries of other runs (or bytes that are not
        // one) are recorded but not acted on.
        let mut filter = RunFilter::new("logger", run_id);
        let heard_clock = Arc::clone(&self.clock);
        let mut stamping = if acking {
            Stamping::sim_time()
        } else {
            Stamping::Received
        };
        let heard_end = Arc::clone(&self.trial_over);
        let subscription = bus.subscribe(channels, move |m| {
            if acking && m.channel == TRIAL {
                if let Ok(summary) = msg::TrialSummary::decode(m.data) {
                    if filter.admit_summary(m.channel, &summary) {
                        heard_end.store(true, Ordering::SeqCst);
                    }
                }
            }
            if acking && m.channel == CLOCK {
                if let Ok(tick) = msg::ClockTick::decode(m.data) {
                    if filter.admit_tick(m.channel, &tick) {
                        stamping.follow_run(tick.run_id);
                        if let Some(wake) = sleeper.at_clock(&tick) {
                            *heard_clock.lock().unwrap_or_else(PoisonError::into_inner) =
                                Some((tick, wake));
                        }
                    }
                }
            } else if acking {
                sleeper.heard(m.channel);
            }
            let Some(stamp) = stamping.stamp(m.channel, m.data, m.recv_utime) else {
                return;
            };
            let mut w = sink.lock().unwrap_or_else(PoisonError::into_inner);
            if let Err(e) = w.write(stamp, m.channel, m.data) {
                failed
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner)
                    .get_or_insert(e);
            }
        })?;
        // No limit on what liblcm queues for the recorder: a burst heard while it writes a stereo
        // frame would otherwise be dropped past liblcm's default of 30 messages.
        bus.set_queue_capacity(subscription, 0)?;
        Ok(())
    }

    /// Handles the bus until Ctrl-C, the trial's end or a failure, acknowledging the ticks heard
    /// as `ack_as` and flushing the log every [`FLUSH_INTERVAL`]. `Ok(outcome)`: how the recording
    /// ended (a bus or write failure is returned once the log is closed); `Err`: an ack that could
    /// not be published or a flush that failed, which ends the command at once.
    fn record_until_stopped(
        &self,
        bus: &Lcm,
        url: &str,
        ack_as: Option<&str>,
        stop: &AtomicBool,
    ) -> anyhow::Result<anyhow::Result<()>> {
        let mut last_flush = Instant::now();
        Ok(loop {
            if stop.load(Ordering::SeqCst) || self.trial_over.load(Ordering::SeqCst) {
                break Ok(());
            }
            match bus.handle_timeout(FLUSH_INTERVAL) {
                Ok(_) => {
                    let heard = self
                        .clock
                        .lock()
                        .unwrap_or_else(PoisonError::into_inner)
                        .take();
                    if let (Some(peer), Some((tick, wake))) = (ack_as, heard) {
                        let ack = parsurg::trial::convert::clock_ack(&tick, peer, &wake);
                        bus.publish(ACK, &ack.encode())?;
                    }
                }
                // Ctrl-C interrupts liblcm's select(): that -1 is the stop, not a failure.
                Err(TransportError::Handle { .. }) if stop.load(Ordering::SeqCst) => break Ok(()),
                // A file:// bus in read mode ends with its log: the recording is complete.
                Err(TransportError::Handle { .. }) if url.starts_with("file://") => break Ok(()),
                Err(e) => break Err(anyhow::Error::from(e)),
            }
            if let Some(e) = self
                .failure
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .take()
            {
                break Err(e.into());
            }
            if last_flush.elapsed() >= FLUSH_INTERVAL {
                self.writer
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner)
                    .flush()?;
                last_flush = Instant::now();
            }
        })
    }

    /// Messages already received (a recorder lags a busy bus) belong to the recording: takes them
    /// before closing, for at most a second. After the trial's end, also what its last senders
    /// still have on the way (20 ms of quiet: the sim sends `sim/trial` only after the last acks,
    /// which follow every peer's messages).
    fn take_what_is_on_the_way(&self, bus: &Lcm) {
        let quiet = if self.trial_over.load(Ordering::SeqCst) {
            Duration::from_millis(20)
        } else {
            Duration::ZERO
        };
        let until = Instant::now() + Duration::from_secs(1);
        while Instant::now() < until && matches!(bus.handle_timeout(quiet), Ok(true)) {}
    }
}
