//! The README is tested: every `$ COMMAND` line of its code blocks runs, in README order, in one scratch
//! folder (holding links to the repository's `models/`, `cpp/` and `lcm_types/`), with this build's
//! `parsurg` and the tests' venv Python (`.venv/bin`, PyPI `lcm`) first on PATH. The lines shown under
//! a command are what it must print on stdout:
//! - text as shown; `...` in a line stands for any text, a line of only `...` for any lines;
//! - each number to the digits shown: `23.85` matches 23.849999…, `8.0e-7` matches 8.0039e-7, `8`
//!   only 8.
//!
//! A ```` ```python ```` block whose first line is `# NAME.py…` is written to NAME.py there first. A
//! failure names the README line to update (other work moves figures: the message says which).

use crate::support::python;

use std::path::{Path, PathBuf};
use std::process::Command;

use regex::Regex;

/// One `$ ` command with the output lines shown under it.
struct Example {
    /// 1-based README line of the command.
    line: usize,
    command: String,
    /// (README line, text) of each shown output line.
    shown: Vec<(usize, String)>,
}

/// A step of the README in order: a file to write, or a command to run.
enum Step {
    File {
        line: usize,
        name: String,
        text: String,
    },
    Run(Example),
}

fn readme() -> (PathBuf, String) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md");
    let text = std::fs::read_to_string(&path).unwrap();
    (path, text)
}

/// The steps of a README text.
fn steps(text: &str) -> Vec<Step> {
    let mut steps = Vec::new();
    let lines: Vec<&str> = text.lines().collect();
    let mut i = 0;
    while i < lines.len() {
        let Some(info) = lines[i].strip_prefix("```") else {
            i += 1;
            continue;
        };
        let start = i + 1;
        let mut end = start;
        while end < lines.len() && !lines[end].starts_with("```") {
            end += 1;
        }
        let body = &lines[start..end];
        if info.trim() == "python" {
            let name = body
                .first()
                .and_then(|l| l.strip_prefix("# "))
                .and_then(|l| l.split([':', ' ']).next())
                .filter(|n| n.ends_with(".py"));
            if let Some(name) = name {
                steps.push(Step::File {
                    line: start + 1,
                    name: name.to_owned(),
                    text: body.join("\n") + "\n",
                });
            }
        } else {
            let mut current: Option<Example> = None;
            for (k, l) in body.iter().enumerate() {
                let line = start + k + 1;
                if let Some(command) = l.strip_prefix("$ ") {
                    steps.extend(current.take().map(Step::Run));
                    current = Some(Example {
                        line,
                        command: command.to_owned(),
                        shown: Vec::new(),
                    });
                } else if let Some(e) = &mut current {
                    e.shown.push((line, (*l).to_owned()));
                }
            }
            steps.extend(current.map(Step::Run));
        }
        i = end + 1;
    }
    steps
}

const NUMBER: &str = r"-?[0-9]+(?:\.[0-9]+)?(?:[eE][-+]?[0-9]+)?";

/// A shown line as a regex (text literal, `...` any text, each number a capture) and its numbers.
fn pattern(shown: &str) -> (Regex, Vec<String>) {
    // A number stands alone: not part of a name such as PSM1 or fig7 (no letter or `_` before it).
    let number = Regex::new(&format!(r"(^|[^A-Za-z0-9_.])({NUMBER})")).unwrap();
    let mut re = String::from("^");
    let mut numbers = Vec::new();
    for (k, piece) in shown.split("...").enumerate() {
        if k > 0 {
            re.push_str(".*?");
        }
        let mut last = 0;
        for c in number.captures_iter(piece) {
            let m = c.get(2).unwrap();
            re.push_str(&regex::escape(&piece[last..m.start()]));
            re.push_str(&format!("({NUMBER})"));
            numbers.push(m.as_str().to_owned());
            last = m.end();
        }
        re.push_str(&regex::escape(&piece[last..]));
    }
    re.push('$');
    (Regex::new(&re).unwrap(), numbers)
}

/// Whether `printed` is `shown` to the digits shown.
fn same_number(shown: &str, printed: &str) -> bool {
    let Ok(value) = printed.parse::<f64>() else {
        return false;
    };
    let (mantissa, exponent) = match shown.find(['e', 'E']) {
        Some(at) => (&shown[..at], shown[at + 1..].parse::<i32>().unwrap()),
        None => (shown, 0),
    };
    let decimals = match mantissa.find('.') {
        Some(dot) => mantissa.len() - dot - 1,
        None if exponent == 0 => return mantissa.parse::<f64>().ok() == Some(value),
        None => 0,
    };
    let rounded = format!("{:.decimals$}", value / 10f64.powi(exponent));
    // A value that rounds to zero may print as -0.0.
    rounded == mantissa
        || (rounded.trim_start_matches('-') == mantissa && rounded.parse::<f64>() == Ok(0.0))
}

fn line_matches(shown: &str, printed: &str) -> bool {
    let (re, numbers) = pattern(shown);
    re.captures(printed).is_some_and(|c| {
        numbers
            .iter()
            .enumerate()
            .all(|(k, n)| same_number(n, c.get(k + 1).unwrap().as_str()))
    })
}

/// Matches the shown lines against the printed ones (`...` lines: any lines); on a mismatch, the
/// README line that differs (or the last one, for missing output) and what was printed there.
fn compare(shown: &[(usize, String)], printed: &[&str]) -> Result<(), (usize, String)> {
    fn go(shown: &[(usize, String)], printed: &[&str]) -> Result<(), (usize, String)> {
        let Some(((line, first), rest)) = shown.split_first() else {
            return if printed.is_empty() {
                Ok(())
            } else {
                Err((0, format!("more output than shown: {:?}", printed[0])))
            };
        };
        if first.trim() == "..." {
            let mut best = None;
            for skip in 0..=printed.len() {
                match go(rest, &printed[skip..]) {
                    Ok(()) => return Ok(()),
                    Err(e) => best = best.or(Some(e)),
                }
            }
            return Err(best.unwrap_or((*line, "nothing after it".into())));
        }
        match printed.split_first() {
            Some((p, others)) if line_matches(first, p) => go(rest, others),
            Some((p, _)) => Err((*line, format!("printed {p:?}"))),
            None => Err((*line, "printed nothing there".into())),
        }
    }
    go(shown, printed)
}

fn scratch() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    for sub in ["models", "cpp", "lcm_types"] {
        std::os::unix::fs::symlink(repo.join(sub), dir.path().join(sub)).unwrap();
    }
    dir
}

fn path_with_tools() -> String {
    let parsurg = Path::new(env!("CARGO_BIN_EXE_parsurg")).parent().unwrap();
    let venv_bin = python::venv_python().parent().unwrap().to_owned();
    format!(
        "{}:{}:{}",
        venv_bin.display(),
        parsurg.display(),
        std::env::var("PATH").unwrap_or_default()
    )
}

#[test]
fn every_readme_example_prints_what_the_readme_shows() {
    let (path, text) = readme();
    let steps = steps(&text);
    let runs = steps.iter().filter(|s| matches!(s, Step::Run(_))).count();
    assert!(runs >= 15, "only {runs} `$ ` examples found in README.md");
    let dir = scratch();
    let env_path = path_with_tools();
    let mut failures = Vec::new();
    for step in &steps {
        match step {
            Step::File { line, name, text } => {
                std::fs::write(dir.path().join(name), text)
                    .unwrap_or_else(|e| panic!("README.md:{line}: writing {name}: {e}"));
            }
            Step::Run(e) => {
                let out = Command::new("bash")
                    .args(["-c", &e.command])
                    .current_dir(dir.path())
                    .env("PATH", &env_path)
                    .output()
                    .unwrap();
                let stdout = String::from_utf8_lossy(&out.stdout);
                let printed: Vec<&str> = stdout.lines().collect();
                if !out.status.success() {
                    failures.push(format!(
                        "{}:{}: `{}` failed ({}): {}",
                        path.display(),
                        e.line,
                        e.command,
                        out.status,
                        String::from_utf8_lossy(&out.stderr)
                    ));
                } else if !e.shown.is_empty() {
                    if let Err((line, what)) = compare(&e.shown, &printed) {
                        let line = if line == 0 {
                            e.shown.last().unwrap().0
                        } else {
                            line
                        };
                        failures.push(format!(
                            "{}:{line}: update this line: under `$ {}` it shows\n    {}\nbut the command {what}",
                            path.display(),
                            e.command,
                            text.lines().nth(line - 1).unwrap_or_default()
                        ));
                    }
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} README example(s) out of date:\n{}",
        failures.len(),
        failures.join("\n\n")
    );
}

#[test]
fn numbers_match_to_the_digits_shown_and_text_exactly() {
    assert!(line_matches(
        r#"{"completion_time_s":23.85,"collisions":0,...}"#,
        r#"{"completion_time_s":23.849999999,"collisions":0,"x":1}"#
    ));
    assert!(!line_matches(
        r#"{"completion_time_s":23.51,"collisions":0,...}"#,
        r#"{"completion_time_s":23.85,"collisions":0,"x":1}"#
    ));
    assert!(line_matches(
        "[8.0e-7,-0.1135]",
        "[8.003930461805891e-7,-0.11349999999375164]"
    ));
    assert!(line_matches(
        "[0.0,0.022]",
        "[6.346e-7,0.021995967917773612]"
    ));
    assert!(line_matches("x 0.0", "x -0.00001"), "a rounded −0 is 0");
    assert!(!line_matches("x 0.5", "x -0.5"), "the sign counts");
    assert!(!line_matches("PSM1 8/8", "PSM2 8/8"), "names are text");
    assert!(!line_matches("items 8", "items 8.4"), "an integer is exact");
    assert!(!line_matches("a", "a b"), "the whole line");
    let shown = [
        (1, "a".to_owned()),
        (2, "...".to_owned()),
        (3, "z 1.5".to_owned()),
    ];
    assert!(compare(&shown, &["a", "b", "c", "z 1.49"]).is_ok());
    assert_eq!(compare(&shown, &["a", "z 1.6"]).unwrap_err().0, 3);
}
