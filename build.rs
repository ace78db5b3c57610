//! Builds the thin C++ facades over the Debian C++ libraries (cxx bridges) and links liblcm.
//! Each bridge is one `#[cxx::bridge]` module in `src/` paired with one facade in `cpp/`.

/// (Rust file holding the `#[cxx::bridge]`, C++ facade source, pkg-config names it needs)
const BRIDGES: &[(&str, &str, &[&str])] = &[
    (
        "src/kinematics/kdl_ffi.rs",
        "cpp/kdl_bridge.cc",
        &["orocos-kdl"],
    ),
    (
        "src/world/bullet_ffi.rs",
        "cpp/bullet_bridge.cc",
        &["bullet"],
    ),
];

/// LCM message types: (folder of `.lcm` files, file written into OUT_DIR, fingerprints must be unique).
const LCM_TYPE_SETS: &[(&str, &str, bool)] = &[
    ("lcm_types", "lcm_parsurg.rs", true),
    ("tests/lcm", "lcm_golden.rs", false),
];

#[allow(dead_code, unused_imports)]
#[path = "src/bus/codegen/mod.rs"]
mod lcm_codegen;

/// Generates the Rust LCM types (`src/bus/msg.rs` includes them), byte-identical to lcm-gen 1.3.1.
fn generate_lcm_types() {
    let out_dir =
        std::path::PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    for (dir, file, unique) in LCM_TYPE_SETS {
        let files = lcm_codegen::lcm_files(std::path::Path::new(dir))
            .unwrap_or_else(|e| panic!("LCM types: {e}"));
        let source =
            lcm_codegen::generate(&files, *unique).unwrap_or_else(|e| panic!("LCM types: {e}"));
        std::fs::write(out_dir.join(file), source)
            .unwrap_or_else(|e| panic!("cannot write {file} into OUT_DIR: {e}"));
        println!("cargo:rerun-if-changed={dir}");
    }
    println!("cargo:rerun-if-changed=src/bus/codegen");
}

fn main() {
    generate_lcm_types();
    let mut includes = Vec::new();
    for (_, _, libs) in BRIDGES {
        for lib in *libs {
            let found = pkg_config::Config::new().probe(lib).unwrap_or_else(|e| {
                panic!(
                    "pkg-config could not find `{lib}` ({e}); run `bash scripts/install-deps.sh` \
                     to install the Debian packages parsurg needs"
                )
            });
            includes.extend(found.include_paths);
        }
    }
    let mut build = cxx_build::bridges(BRIDGES.iter().map(|(rs, _, _)| *rs));
    build
        .files(BRIDGES.iter().map(|(_, cc, _)| *cc))
        .includes(&includes)
        .include("cpp")
        .std("c++17")
        .flag_if_supported("-Wno-deprecated-copy")
        .flag_if_supported("-Wno-ignored-attributes")
        .warnings(false);
    build.compile("parsurg_bridges");

    for (rs, cc, _) in BRIDGES {
        println!("cargo:rerun-if-changed={rs}");
        println!("cargo:rerun-if-changed={cc}");
        println!("cargo:rerun-if-changed={}", cc.replace(".cc", ".h"));
    }
}
