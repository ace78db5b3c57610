//! Golden interop tests against the real other side: lcm-gen 1.3.1 generates C++ and Python for every
//! `.lcm` file at test time; fingerprints and bytes must match Rust's both ways, for every type.

use crate::support::python;

use parsurg::bus::{msg::golden, registry, TypeInfo};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// Mutually recursive types: lcm-gen 1.3.1's C++ headers for them include each other and do not
/// compile (checked below), so only its Python side is compared for these.
const NOT_IN_CPP: &[&str] = &[
    "golden.ext.link_t",
    "golden.ring_t",
    "golden.same_a_t",
    "golden.same_b_t",
];

/// Types with a dimension written in hex: lcm-gen 1.3.1's Python pastes the text into a `struct`
/// format and cannot decode them (checked below); its fingerprint is still compared.
const NOT_IN_PYTHON_CODEC: &[&str] = &["golden.hex_dims_t"];

/// What lcm-gen's C++ and Python code did with every type, computed once for all tests.
struct Interop {
    dir: tempfile::TempDir,
    types: Vec<&'static TypeInfo>,
    cpp_headers: usize,
    cpp_hashes: BTreeMap<String, u64>,
    cpp_log: String,
    py_hashes: BTreeMap<String, u64>,
    py_errors: Vec<String>,
}

fn manifest_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn lcm_files(dir: &str) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(manifest_dir().join(dir))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "lcm"))
        .collect();
    files.sort();
    files
}

fn run(cmd: &mut Command) -> String {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{cmd:?} failed: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn interop() -> &'static Interop {
    static INTEROP: OnceLock<Interop> = OnceLock::new();
    INTEROP.get_or_init(|| {
        // Debian's liblcm-bin; PyPI's `lcm` puts a newer lcm-gen first on some PATHs.
        let lcm_gen =
            std::env::var("PARSURG_LCM_GEN").unwrap_or_else(|_| "/usr/bin/lcm-gen".into());
        let version = run(Command::new(&lcm_gen).arg("--version"));
        assert!(
            version.contains("1.3.1"),
            "{lcm_gen} is not lcm-gen 1.3.1: {version}"
        );

        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        for sub in [
            "rust",
            "cpp_out",
            "py_out",
            "py_authored",
            "cpp_authored_out",
        ] {
            std::fs::create_dir(d.join(sub)).unwrap();
        }
        let mut files = lcm_files("lcm_types");
        files.extend(lcm_files("tests/lcm"));
        run(Command::new(&lcm_gen)
            .args(["-x", "-p", "--cpp-hpath"])
            .arg(d.join("cpp"))
            .arg("--ppath")
            .arg(d.join("py"))
            .args(&files));

        let types: Vec<&'static TypeInfo> =
            registry::all().iter().chain(golden::REGISTRY).collect();
        let mut names = String::new();
        let (mut headers, mut type_list) = (String::new(), String::new());
        for t in &types {
            std::fs::write(
                d.join("rust").join(format!("{}.bin", t.type_name)),
                (t.sample)(),
            )
            .unwrap();
            names.push_str(t.type_name);
            names.push('\n');
            if NOT_IN_CPP.contains(&t.type_name) {
                continue;
            }
            headers.push_str(&format!(
                "#include \"{}.hpp\"\n",
                t.type_name.replace('.', "/")
            ));
            type_list.push_str(&format!(
                "LCM_TYPE({}, \"{}\")\n",
                t.type_name.replace('.', "::"),
                t.type_name
            ));
        }
        std::fs::write(d.join("types.txt"), names).unwrap();
        std::fs::write(d.join("headers.inc"), headers).unwrap();
        std::fs::write(d.join("types.inc"), type_list).unwrap();

        // Python: fingerprints, Rust samples decoded and re-encoded, and messages of its own.
        let py_report = run(python::python()
            .arg(manifest_dir().join("tests/lcm_interop/roundtrip.py"))
            .args([
                d.join("py"),
                d.join("types.txt"),
                d.join("rust"),
                d.join("py_out"),
                d.join("py_authored"),
            ]));
        let mut py_hashes = BTreeMap::new();
        let mut py_errors = Vec::new();
        for line in py_report.lines() {
            let v: Value = serde_json::from_str(line).unwrap();
            let name = v["type"].as_str().unwrap().to_owned();
            let fp = u64::from_str_radix(v["fingerprint"].as_str().unwrap(), 16).unwrap();
            match (v.get("error"), NOT_IN_PYTHON_CODEC.contains(&name.as_str())) {
                (Some(e), false) => py_errors.push(format!("{name}: {e}")),
                (None, true) => py_errors.push(format!("{name}: Python decodes it now: test it")),
                _ => {}
            }
            py_hashes.insert(name, fp);
        }

        // C++: one program for every type, built with g++ against liblcm's headers. lcm-gen 1.3.1
        // initialises float and double consts in the class (`static const double X = 1.5;`), which
        // g++ accepts only with -fpermissive.
        let exe = d.join("roundtrip");
        run(Command::new("g++")
            .args(["-std=c++11", "-O0", "-w", "-fpermissive", "-I"])
            .arg(d)
            .arg("-I")
            .arg(d.join("cpp"))
            .arg(manifest_dir().join("tests/lcm_interop/roundtrip.cc"))
            .arg("-o")
            .arg(&exe));
        let mut cpp_log = run(Command::new(&exe)
            .arg(d.join("rust"))
            .arg(d.join("cpp_out")));
        cpp_log += &run(Command::new(&exe)
            .arg(d.join("py_authored"))
            .arg(d.join("cpp_authored_out")));
        let cpp_hashes = cpp_log
            .lines()
            .filter_map(|l| l.strip_prefix("hash "))
            .map(|l| {
                let (name, hash) = l.split_once(' ').unwrap();
                (name.to_owned(), u64::from_str_radix(hash, 16).unwrap())
            })
            .collect();
        for name in NOT_IN_CPP {
            let tu = d.join("recursive.cc");
            std::fs::write(
                &tu,
                format!("#include \"{}.hpp\"\n", name.replace('.', "/")),
            )
            .unwrap();
            let status = Command::new("g++")
                .args(["-std=c++11", "-fsyntax-only", "-w", "-I"])
                .arg(d.join("cpp"))
                .arg(&tu)
                .stderr(std::process::Stdio::null())
                .status()
                .unwrap();
            assert!(
                !status.success(),
                "lcm-gen's C++ for {name} compiles now: test it"
            );
        }
        let cpp_headers = count_files(&d.join("cpp"), "hpp");
        Interop {
            dir,
            types,
            cpp_headers,
            cpp_hashes,
            cpp_log,
            py_hashes,
            py_errors,
        }
    })
}

fn count_files(dir: &Path, ext: &str) -> usize {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .map(|p| {
            if p.is_dir() {
                count_files(&p, ext)
            } else {
                usize::from(p.extension().is_some_and(|e| e == ext))
            }
        })
        .sum()
}

fn read(set: &str, t: &TypeInfo) -> Vec<u8> {
    let path = interop()
        .dir
        .path()
        .join(set)
        .join(format!("{}.bin", t.type_name));
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn every_lcm_type_is_generated_in_rust() {
    let i = interop();
    assert_eq!(
        i.cpp_headers,
        i.types.len(),
        "lcm-gen made {} C++ classes",
        i.cpp_headers
    );
    assert!(
        registry::all().len() >= 17,
        "parsurg has {} types",
        registry::all().len()
    );
}

#[test]
fn fingerprints_equal_lcm_gen_cpp_and_python() {
    let i = interop();
    let mut wrong = Vec::new();
    for t in &i.types {
        let cpp = match NOT_IN_CPP.contains(&t.type_name) {
            true => Some(t.fingerprint),
            false => i.cpp_hashes.get(t.type_name).copied(),
        };
        let py = i.py_hashes.get(t.type_name).copied();
        if cpp != Some(t.fingerprint) || py != Some(t.fingerprint) {
            wrong.push(format!(
                "{}: rust {:#018x} cpp {cpp:x?} python {py:x?}",
                t.type_name, t.fingerprint
            ));
        }
    }
    assert!(
        wrong.is_empty(),
        "fingerprint mismatches:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn cpp_and_python_decode_rust_messages_and_reencode_the_same_bytes() {
    let i = interop();
    assert!(i.py_errors.is_empty(), "Python failed: {:?}", i.py_errors);
    assert!(!i.cpp_log.contains("error"), "C++ failed:\n{}", i.cpp_log);
    let mut wrong = Vec::new();
    for t in &i.types {
        let rust = read("rust", t);
        for side in ["cpp_out", "py_out"] {
            if (side == "cpp_out" && NOT_IN_CPP.contains(&t.type_name))
                || (side == "py_out" && NOT_IN_PYTHON_CODEC.contains(&t.type_name))
            {
                continue;
            }
            if read(side, t) != rust {
                wrong.push(format!("{side} {}", t.type_name));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "bytes differ after the round trip:\n{}",
        wrong.join("\n")
    );
}

/// Does a sample hold a value Python's mutation changes (float, string or boolean)?
fn has_mutable(v: &Value) -> bool {
    match v {
        Value::String(_) | Value::Bool(_) => true,
        Value::Number(n) => n.is_f64(),
        Value::Array(a) => a.iter().any(has_mutable),
        Value::Object(o) => o.values().any(has_mutable),
        Value::Null => false,
    }
}

#[test]
fn rust_and_cpp_decode_python_authored_messages_and_reencode_the_same_bytes() {
    let i = interop();
    let mut wrong = Vec::new();
    for t in &i.types {
        if NOT_IN_PYTHON_CODEC.contains(&t.type_name) {
            continue;
        }
        let py = read("py_authored", t);
        match (t.reencode)(&py) {
            Ok(bytes) if bytes == py => {}
            Ok(_) => wrong.push(format!("rust re-encodes {} differently", t.type_name)),
            Err(e) => wrong.push(format!("rust cannot decode {}: {e}", t.type_name)),
        }
        if !NOT_IN_CPP.contains(&t.type_name) && read("cpp_authored_out", t) != py {
            wrong.push(format!("cpp re-encodes {} differently", t.type_name));
        }
        let sample = (t.decode_json)(&(t.sample)()).unwrap();
        let authored = (t.decode_json)(&py).unwrap_or(Value::Null);
        if has_mutable(&sample) && sample == authored {
            wrong.push(format!("python did not change {}", t.type_name));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}
