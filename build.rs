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

fn main() {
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
