//! `parsurg spy`: lcm-spy with every parsurg type known — builds (or reuses) the Java types jar from
//! `lcm_types/` in the user's cache folder (`lcm_tools::cache_root`), then replaces this process with
//! `java … lcm.spy.Spy -l URL`. Without a display it says how to get one instead of starting Java.

use std::os::unix::process::CommandExt as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Args;
use parsurg::bus::lcm_tools;

#[derive(Args)]
pub struct SpyArgs {
    /// The bus (default: $LCM_DEFAULT_URL, else udpm://239.255.76.67:7667?ttl=0)
    #[arg(long)]
    url: Option<String>,
    /// The .lcm files (default: $PARSURG_LCM_TYPES, else the source tree's lcm_types/)
    #[arg(long, value_name = "DIR")]
    types: Option<PathBuf>,
    /// Only build the types jar and print its path (for a CLASSPATH of your own)
    #[arg(long)]
    print_jar: bool,
}

pub fn run(args: SpyArgs) -> anyhow::Result<ExitCode> {
    if !args.print_jar {
        check_display()?;
    }
    let types = args.types.unwrap_or_else(lcm_tools::lcm_types_dir);
    let jar = lcm_tools::java_types_jar(&types, &lcm_tools::cache_root())
        .context("building the Java types jar for lcm-spy")?;
    if args.print_jar {
        outln!("{}", jar.display())?;
        return Ok(ExitCode::SUCCESS);
    }
    let url = args.url.unwrap_or_else(parsurg::bus::default_url);
    for needed in [lcm_tools::LCM_JAR, lcm_tools::JCHART2D_JAR] {
        anyhow::ensure!(
            std::path::Path::new(needed).is_file(),
            "`{needed}` is missing (packages liblcm-java, libjchart2d-java); run `bash scripts/install-deps.sh`"
        );
    }
    warn_if_frames_drop(&url);
    let mut command = lcm_tools::spy_command(&url, &jar);
    eprintln!("parsurg spy: {}", format!("{command:?}").replace('"', ""));
    // exec only returns on failure; on success lcm-spy *is* this process (signals reach it directly).
    let error = command.exec();
    Err(anyhow::anyhow!(
        "cannot start java for lcm-spy: {error} (package default-jdk-headless)"
    ))
}

/// Java's LCM (lcm-spy's) cannot raise its UDP receive buffer: it gets `net.core.rmem_default`, and a
/// 640×480 stereo pair (1,843,200 bytes of pixels, 29 fragments) arrives whole only if that holds it.
fn warn_if_frames_drop(url: &str) {
    const STEREO_PAIR_BYTES: u64 = 2 * 640 * 480 * 3;
    if !url.starts_with("udpm://") {
        return;
    }
    let default = std::fs::read_to_string("/proc/sys/net/core/rmem_default")
        .ok()
        .and_then(|s| s.trim().parse::<u64>().ok());
    if let Some(bytes) = default.filter(|b| *b < 2 * STEREO_PAIR_BYTES) {
        eprintln!(
            "parsurg spy: warning: net.core.rmem_default is {bytes} bytes, so lcm-spy drops ECM/stereo \
             frames (every other channel shows); fix: sudo sysctl -w net.core.rmem_default=4194304"
        );
    }
}

/// lcm-spy is a Swing window: without an X display Java only prints a `HeadlessException` trace.
fn check_display() -> anyhow::Result<()> {
    let display = std::env::var_os("DISPLAY").filter(|d| !d.is_empty());
    anyhow::ensure!(
        display.is_some(),
        "lcm-spy needs a display and DISPLAY is not set: run it in a desktop session, over `ssh -X`, \
         or under a virtual display: `xvfb-run -a parsurg spy …` (Debian package xvfb)"
    );
    Ok(())
}
