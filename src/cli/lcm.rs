//! `parsurg lcm samples|cpp-headers|python|echo`: a log with one sample of every type, lcm-gen's C++
//! headers for lab code, lcm-gen's Python modules (to read logs with PyPI `lcm`), and a stand-in arm that
//! answers `move_jp` with `measured_js` (to check lab code's wiring).

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context as _;
use clap::Subcommand;
use parsurg::bus::msg::{JointCommand, JointState};
use parsurg::bus::{lcm_tools, registry, EventLogWriter, Inbox, Lcm, Publisher};

#[derive(Subcommand)]
pub enum LcmCommand {
    /// Writes an event log holding one fully populated message of every parsurg type, each on a
    /// channel named after its type (e.g. `parsurg.joint_state_t`), for checking other decoders
    Samples {
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
    },
    /// Writes lcm-gen's C++ headers for every parsurg type into DIR/parsurg/ (compile lab code with
    /// `-I DIR -llcm`)
    CppHeaders {
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// The .lcm files (default: $PARSURG_LCM_TYPES, else the source tree's lcm_types/)
        #[arg(long, value_name = "DIR")]
        types: Option<PathBuf>,
    },
    /// Writes lcm-gen's Python modules for every parsurg type into DIR/parsurg/ (a package: put DIR on
    /// sys.path, then `from parsurg import trial_summary_t`; needs PyPI `lcm` to run)
    Python {
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// The .lcm files (default: $PARSURG_LCM_TYPES, else the source tree's lcm_types/)
        #[arg(long, value_name = "DIR")]
        types: Option<PathBuf>,
    },
    /// A stand-in arm: answers each `PSMn/move_jp` (and `PSMn/jaw/move_jp`) joint_command_t with a
    /// `PSMn/measured_js` (`PSMn/jaw/measured_js`) joint_state_t at the goal, until Ctrl-C or --count
    Echo {
        /// The bus (default: $LCM_DEFAULT_URL, else udpm://239.255.76.67:7667?ttl=0)
        #[arg(long)]
        url: Option<String>,
        /// Exit after answering this many commands
        #[arg(long)]
        count: Option<u64>,
    },
}

pub fn run(cmd: LcmCommand) -> anyhow::Result<ExitCode> {
    match cmd {
        LcmCommand::Samples { out } => samples(&out),
        LcmCommand::CppHeaders { out, types } => {
            let types = types.unwrap_or_else(lcm_tools::lcm_types_dir);
            let headers = lcm_tools::cpp_headers(&types, &out)?;
            for h in &headers {
                outln!("{}", h.display())?;
            }
            eprintln!(
                "parsurg lcm cpp-headers: {} headers; compile with -I {} -llcm",
                headers.len(),
                out.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        LcmCommand::Python { out, types } => {
            let types = types.unwrap_or_else(lcm_tools::lcm_types_dir);
            lcm_tools::python_modules(&types, &out)?;
            let package = out.join("parsurg");
            let mut modules: Vec<PathBuf> = std::fs::read_dir(&package)
                .with_context(|| format!("reading {}", package.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "py"))
                .collect();
            modules.sort();
            for m in &modules {
                println!("{}", m.display());
            }
            eprintln!(
                "parsurg lcm python: {} type modules in {}; put {} on sys.path (PyPI `lcm` needed)",
                modules
                    .iter()
                    .filter(|m| !m.ends_with("__init__.py"))
                    .count(),
                package.display(),
                out.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        LcmCommand::Echo { url, count } => {
            let url = url.unwrap_or_else(parsurg::bus::default_url);
            echo(&url, count)
        }
    }
}

fn samples(out: &std::path::Path) -> anyhow::Result<ExitCode> {
    let mut log = EventLogWriter::create(out)?;
    for (i, info) in registry::all().iter().enumerate() {
        // 1 ms apart, so that lcm-logplayer replays them in order at any speed.
        let utime = 1000 * i as i64;
        log.write(utime, info.type_name, &(info.sample)())?;
    }
    let n = log.events_written();
    log.close()?;
    eprintln!(
        "parsurg lcm samples: {n} messages (one per type) in {}",
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// Joint names of a PSM with the Large Needle Driver, from models/dvrk/kinematic/PSM.json and
/// models/dvrk/tool/LARGE_NEEDLE_DRIVER_400006.json.
const PSM_JOINTS: [&str; 6] = [
    "yaw",
    "pitch",
    "insertion",
    "roll",
    "wrist_pitch",
    "wrist_yaw",
];

fn echo(url: &str, count: Option<u64>) -> anyhow::Result<ExitCode> {
    let stop = Arc::new(AtomicBool::new(false));
    let on_signal = Arc::clone(&stop);
    ctrlc::set_handler(move || on_signal.store(true, Ordering::SeqCst))
        .context("installing the Ctrl-C handler")?;
    let bus = Arc::new(Lcm::new(url)?);
    let commands = Inbox::<JointCommand>::new(Arc::clone(&bus), "PSM[0-9]+(/jaw)?/move_jp")?;
    eprintln!("parsurg lcm echo: answering PSMn/move_jp and PSMn/jaw/move_jp on {url}");
    let mut answered = 0_u64;
    while !stop.load(Ordering::SeqCst) && count.is_none_or(|c| answered < c) {
        match bus.handle_timeout(Duration::from_millis(100)) {
            // Ctrl-C interrupts liblcm's select(): that -1 is the stop, not a failure.
            Err(parsurg::bus::TransportError::Handle { .. }) if stop.load(Ordering::SeqCst) => {
                break
            }
            other => other?,
        };
        for delivered in commands.drain() {
            let arm = delivered
                .channel
                .strip_suffix("/move_jp")
                .expect("the pattern ends in /move_jp");
            let cmd = delivered.message;
            let names: Vec<String> = if arm.ends_with("/jaw") {
                vec!["jaw".to_owned()]
            } else if cmd.position.len() == PSM_JOINTS.len() {
                PSM_JOINTS.iter().map(|s| (*s).to_owned()).collect()
            } else {
                (0..cmd.position.len())
                    .map(|i| format!("joint_{i}"))
                    .collect()
            };
            let state = JointState {
                utime: cmd.utime,
                num_joints: cmd.num_joints,
                name: names,
                velocity: vec![0.0; cmd.position.len()],
                effort: vec![0.0; cmd.position.len()],
                position: cmd.position,
            };
            Publisher::<JointState>::new(Arc::clone(&bus), &format!("{arm}/measured_js"))?
                .publish(&state)?;
            answered += 1;
            if count.is_some_and(|c| answered >= c) {
                break;
            }
        }
    }
    let dropped = commands.counts().dropped();
    eprintln!("parsurg lcm echo: answered {answered} commands, dropped {dropped} bad ones");
    Ok(ExitCode::SUCCESS)
}
