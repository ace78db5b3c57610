//! The README's cluster recipes, run as printed there (only `--trials 20` made `--trials 2` to keep
//! the time down): the GNU parallel line (Debian `parallel`), and the Slurm job array with its
//! dependent merge on a one-node Slurm this test starts as root (Debian `munge`, `slurmctld`,
//! `slurmd`, private ports and folders) and stops after. Each merged report must equal the unsharded
//! run's: report.md, summary.json, the figures, and trials.csv but for wall times.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

const TRIALS: &str = "--trials 2";

/// The body of the README's fenced block whose first line starts with `first`; `--trials 20` (which
/// it must hold if `runs_trials`) made `--trials 2`.
fn readme_block(first: &str, runs_trials: bool) -> String {
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    let mut lines = readme.lines();
    while let Some(l) = lines.next() {
        if l.starts_with("```") {
            let body: Vec<&str> = lines
                .by_ref()
                .take_while(|l| !l.starts_with("```"))
                .collect();
            if body.first().is_some_and(|b| b.starts_with(first)) {
                let text = body.join("\n") + "\n";
                assert!(
                    !runs_trials || text.contains("--trials 20"),
                    "README.md's block `{first}…` no longer runs `--trials 20`: update this test"
                );
                return text.replace("--trials 20", TRIALS);
            }
        }
    }
    panic!("README.md has no code block starting with `{first}`")
}

fn parsurg_dir() -> PathBuf {
    Path::new(env!("CARGO_BIN_EXE_parsurg"))
        .parent()
        .unwrap()
        .to_owned()
}

/// PATH with this build's parsurg first (the recipes call `parsurg`).
fn path() -> String {
    format!(
        "{}:{}",
        parsurg_dir().display(),
        std::env::var("PATH").unwrap_or_default()
    )
}

fn sh(dir: &Path, script: &str, env: &[(&str, &str)]) -> String {
    let out = Command::new("bash")
        .args(["-euo", "pipefail", "-c", script])
        .current_dir(dir)
        .env("PATH", path())
        .envs(env.iter().copied())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "`{script}` failed ({}):\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The unsharded run the merged ones must equal, made once.
fn unsharded() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir =
            Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("cluster-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        sh(
            &dir,
            &format!("parsurg experiment paper {TRIALS} --seed 1 --jobs 2 --out whole"),
            &[],
        );
        dir.join("whole")
    })
}

/// The rows of `trials.csv` with their wall_time_s zeroed.
fn trials_without_wall_time(dir: &Path) -> Vec<String> {
    parsurg::experiment::trials::read_csv(&dir.join("trials.csv"))
        .unwrap()
        .into_iter()
        .map(|mut row| {
            row.wall_time_s = 0.0;
            format!("{row:?}")
        })
        .collect()
}

fn assert_same_report(merged: &Path) {
    let whole = unsharded();
    let mut names = vec!["report.md".to_owned(), "summary.json".to_owned()];
    for entry in std::fs::read_dir(whole).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        if name.ends_with(".png") || name.ends_with(".svg") {
            names.push(name);
        }
    }
    assert!(names.len() > 2, "the unsharded run drew its figures");
    for name in names {
        let (a, b) = (
            std::fs::read(whole.join(&name)).unwrap(),
            std::fs::read(merged.join(&name))
                .unwrap_or_else(|e| panic!("{}: {e}", merged.join(&name).display())),
        );
        assert!(
            a == b,
            "{name} differs between {} and {}",
            whole.display(),
            merged.display()
        );
    }
    assert_eq!(
        trials_without_wall_time(whole),
        trials_without_wall_time(merged)
    );
}

#[test]
fn the_readme_gnu_parallel_line_merges_into_the_unsharded_report() {
    let dir = tempfile::tempdir().unwrap();
    let line = readme_block("seq 1 8 | parallel", true);
    // GNU parallel's citation notice is a one-time prompt of its own, not part of the recipe.
    let home = dir.path().join("home");
    std::fs::create_dir_all(home.join(".parallel")).unwrap();
    std::fs::write(home.join(".parallel/will-cite"), "").unwrap();
    sh(dir.path(), &line, &[("HOME", home.to_str().unwrap())]);
    let shards: Vec<_> = std::fs::read_dir(dir.path().join("shards"))
        .unwrap()
        .collect();
    assert_eq!(shards.len(), 8, "eight shard folders");
    assert_same_report(&dir.path().join("results"));
}

/// A child process stopped (SIGTERM, then waited for) when dropped.
struct Daemon {
    name: &'static str,
    child: Child,
}

impl Drop for Daemon {
    fn drop(&mut self) {
        if let Ok(pid) = i32::try_from(self.child.id()) {
            // SAFETY: signalling a child this test started and has not reaped.
            unsafe { libc::kill(pid, libc::SIGTERM) };
        }
        let deadline = Instant::now() + Duration::from_secs(10);
        while matches!(self.child.try_wait(), Ok(None)) && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(50));
        }
        if matches!(self.child.try_wait(), Ok(None)) {
            eprintln!("{} did not stop on SIGTERM: killed", self.name);
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Starts a daemon in the foreground, its output in `log_dir/NAME.out`.
fn start(name: &'static str, log_dir: &Path, command: &mut Command) -> Daemon {
    let log = std::fs::File::create(log_dir.join(format!("{name}.out"))).unwrap();
    let child = command
        .stdout(Stdio::null())
        .stderr(log)
        .spawn()
        .unwrap_or_else(|e| {
            panic!("cannot start {name} ({e}): run scripts/install-deps.sh --test")
        });
    Daemon { name, child }
}

fn free_tcp_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn id_of(user: &str, flag: &str) -> u32 {
    let out = Command::new("id").args([flag, user]).output().unwrap();
    assert!(out.status.success(), "no user `{user}` (package munge)");
    String::from_utf8_lossy(&out.stdout).trim().parse().unwrap()
}

/// A one-node Slurm in `dir`: munged (as user munge, its own key and socket), slurmctld and slurmd
/// (as root), on free ports; `slurm.conf` in `dir`. Stopped when dropped (slurmd, slurmctld, munged).
struct OneNodeSlurm {
    conf: PathBuf,
    _daemons: Vec<Daemon>,
}

impl OneNodeSlurm {
    fn start(dir: &Path) -> Self {
        use std::os::unix::fs::PermissionsExt as _;
        let (uid, gid) = (id_of("munge", "-u"), id_of("munge", "-g"));
        let (run, key_dir) = (dir.join("run"), dir.join("munge"));
        for d in [
            &run,
            &key_dir,
            &dir.join("state"),
            &dir.join("spool"),
            &dir.join("log"),
        ] {
            std::fs::create_dir_all(d).unwrap();
        }
        // munged checks that its socket's folders are reachable by all and its key private to it.
        std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o755)).unwrap();
        std::fs::set_permissions(&run, std::fs::Permissions::from_mode(0o755)).unwrap();
        std::fs::set_permissions(&key_dir, std::fs::Permissions::from_mode(0o700)).unwrap();
        let key = key_dir.join("munge.key");
        let mut bytes = vec![0_u8; 1024];
        use std::io::Read as _;
        std::fs::File::open("/dev/urandom")
            .unwrap()
            .read_exact(&mut bytes)
            .unwrap();
        std::fs::write(&key, bytes).unwrap();
        std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o600)).unwrap();
        for p in [&run, &key_dir, &key] {
            std::os::unix::fs::chown(p, Some(uid), Some(gid)).unwrap();
        }
        let socket = run.join("munge.socket");
        let log_dir = dir.join("log");
        let mut daemons = vec![start(
            "munged",
            &log_dir,
            Command::new("setpriv")
                .arg(format!("--reuid={uid}"))
                .arg(format!("--regid={gid}"))
                .args(["--clear-groups", "/usr/sbin/munged", "--foreground"])
                .arg(format!("--socket={}", socket.display()))
                .arg(format!("--key-file={}", key.display()))
                .arg(format!("--pid-file={}", run.join("munged.pid").display()))
                .arg(format!(
                    "--log-file={}",
                    key_dir.join("munged.log").display()
                ))
                .arg(format!(
                    "--seed-file={}",
                    key_dir.join("munged.seed").display()
                )),
        )];
        wait_for("munged's socket", Duration::from_secs(10), || {
            socket.exists()
        });

        let host = String::from_utf8(Command::new("hostname").arg("-s").output().unwrap().stdout)
            .unwrap()
            .trim()
            .to_owned();
        let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
        let conf = dir.join("slurm.conf");
        let d = dir.display();
        std::fs::write(
            &conf,
            format!(
                "ClusterName=parsurgtest\nSlurmctldHost={host}\nSlurmctldPort={}\nSlurmdPort={}\n\
                 SlurmUser=root\nSlurmdUser=root\nAuthType=auth/munge\nCredType=cred/munge\n\
                 AuthInfo=socket={}\nStateSaveLocation={d}/state\nSlurmdSpoolDir={d}/spool\n\
                 SlurmctldPidFile={d}/run/slurmctld.pid\nSlurmdPidFile={d}/run/slurmd.pid\n\
                 SlurmctldLogFile={d}/log/slurmctld.log\nSlurmdLogFile={d}/log/slurmd.log\n\
                 ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\n\
                 JobAcctGatherType=jobacct_gather/none\nAccountingStorageType=accounting_storage/none\n\
                 JobCompType=jobcomp/none\nSchedulerType=sched/builtin\nSelectType=select/cons_tres\n\
                 SelectTypeParameters=CR_CPU\nMpiDefault=none\nReturnToService=2\n\
                 DependencyParameters=kill_invalid_depend\n\
                 NodeName={host} CPUs={cpus} State=UNKNOWN\n\
                 PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP\n",
                free_tcp_port(),
                free_tcp_port(),
                socket.display()
            ),
        )
        .unwrap();
        for (name, exe) in [
            ("slurmctld", "/usr/sbin/slurmctld"),
            ("slurmd", "/usr/sbin/slurmd"),
        ] {
            daemons.push(start(
                name,
                &log_dir,
                Command::new(exe).arg("-D").arg("-f").arg(&conf),
            ));
        }
        let slurm = Self {
            conf,
            _daemons: daemons,
        };
        wait_for(
            "the node to be idle (sinfo)",
            Duration::from_secs(60),
            || slurm.run(&["sinfo", "-h", "-o", "%T"]).trim() == "idle",
        );
        slurm
    }

    fn run(&self, args: &[&str]) -> String {
        let out = Command::new(args[0])
            .args(&args[1..])
            .env("SLURM_CONF", &self.conf)
            .output()
            .unwrap();
        String::from_utf8_lossy(&out.stdout).into_owned()
    }
}

fn wait_for(what: &str, timeout: Duration, mut done: impl FnMut() -> bool) {
    let deadline = Instant::now() + timeout;
    while !done() {
        assert!(Instant::now() < deadline, "waited {timeout:?} for {what}");
        std::thread::sleep(Duration::from_millis(200));
    }
}

#[test]
fn the_readme_slurm_job_array_merges_into_the_unsharded_report() {
    // SAFETY: geteuid has no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    assert!(
        root,
        "this test starts munged, slurmctld and slurmd, which needs root (as `make test` on a \
         fresh machine runs); as another user run the rest with `cargo test -- --skip slurm`"
    );
    let dir = tempfile::tempdir().unwrap();
    let slurm = OneNodeSlurm::start(&dir.path().join("slurm"));
    let work = dir.path().join("work");
    std::fs::create_dir_all(&work).unwrap();
    std::fs::write(
        work.join("paper-shards.sbatch"),
        readme_block("#!/bin/bash", true),
    )
    .unwrap();
    let submit = readme_block("mkdir -p logs", false);
    let conf = slurm.conf.to_str().unwrap().to_owned();
    sh(&work, &submit, &[("SLURM_CONF", &conf)]);
    // The array (8 tasks) and the merge that waits for it: done when the queue is empty.
    let logs = || {
        std::fs::read_dir(work.join("logs"))
            .map(|d| {
                d.filter_map(Result::ok)
                    .map(|e| {
                        format!(
                            "{}:\n{}",
                            e.path().display(),
                            std::fs::read_to_string(e.path()).unwrap_or_default()
                        )
                    })
                    .collect::<Vec<_>>()
                    .join("\n")
            })
            .unwrap_or_default()
    };
    let deadline = Instant::now() + Duration::from_secs(900);
    while !slurm.run(&["squeue", "-h"]).trim().is_empty() {
        assert!(
            Instant::now() < deadline,
            "the Slurm jobs did not finish in 15 min:\n{}\n{}",
            slurm.run(&["squeue"]),
            logs()
        );
        std::thread::sleep(Duration::from_millis(500));
    }
    assert!(
        work.join("results/report.md").is_file(),
        "no merged report; job logs:\n{}",
        logs()
    );
    let shards: Vec<_> = std::fs::read_dir(work.join("shards")).unwrap().collect();
    assert_eq!(shards.len(), 8, "eight shard folders, one per array task");
    assert_same_report(&work.join("results"));
}
