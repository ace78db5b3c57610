#!/usr/bin/env bash
# Installs what parsurg needs on Debian 12; idempotent: installs only what is missing.
#   install-deps.sh         the Debian packages that building and `make run` need (no Python)
#   install-deps.sh --test  also those the tests need, and the tests' Python venv `.venv/`
# As root it runs apt-get; otherwise it prints the one line to run. Crates come through cargo.
set -euo pipefail
cd "$(dirname "$0")/.."

with_tests=0
case "${1:-}" in
  "") ;;
  --test) with_tests=1 ;;
  *) echo "usage: $0 [--test]" >&2; exit 2 ;;
esac

PKGS=(
  build-essential pkg-config clang libclang-dev      # C++ bridges (cxx) and the opencv crate's binding generator
  liborocos-kdl-dev libeigen3-dev                    # PSM kinematics (KDL)
  libbullet-dev                                      # contacts and rigid bodies
  libopencv-dev                                      # perception (HSV, contours, triangulation)
  liblcm-dev liblcm-bin libglib2.0-dev               # the bus: liblcm (its pkg-config needs glib), lcm-gen, lcm tools
  bc                                                 # the main job's wall time
  fonts-dejavu-core                                  # text in the experiment plots (DejaVuSans.ttf)
)
TEST_PKGS=(
  python3-venv                                       # the venv for PyPI `lcm` (Debian's python3 refuses pip: PEP 668)
  liblcm-java libjchart2d-java default-jdk-headless  # lcm-spy and the Java interop test
  graphviz xvfb x11-utils                            # plan export rendering, headless lcm-spy check (Xvfb, xwininfo)
  parallel slurm-wlm munge                           # the README's GNU parallel and Slurm recipes (tests/cluster.rs)
)
if [ "$with_tests" -eq 1 ]; then
  PKGS+=("${TEST_PKGS[@]}")
fi

missing=()
for p in "${PKGS[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ "${#missing[@]}" -gt 0 ]; then
  if [ "$(id -u)" -eq 0 ]; then
    echo "install-deps: installing ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends "${missing[@]}"
  else
    echo "install-deps: missing Debian packages; run as root:" >&2
    echo "  apt-get install -y ${missing[*]}" >&2
    exit 1
  fi
fi

if ! command -v cargo >/dev/null; then
  echo "install-deps: cargo is missing; install Rust with rustup (https://rustup.rs), then run this again" >&2
  exit 1
fi

# The tests' Python: PyPI `lcm` (Debian ships no python3-lcm) in a venv of Debian's own python3, made
# again only when scripts/requirements-test.txt changed since it was filled.
if [ "$with_tests" -eq 1 ]; then
  req=scripts/requirements-test.txt
  stamp=.venv/requirements-test.txt
  if [ ! -x .venv/bin/python ] || ! cmp -s "$req" "$stamp"; then
    echo "install-deps: Python venv .venv/ with $(grep -v '^#' "$req" | paste -sd' ')"
    rm -rf .venv
    /usr/bin/python3 -m venv .venv
    .venv/bin/python -m pip install --quiet --disable-pip-version-check -r "$req"
    cp "$req" "$stamp"
  fi
fi
echo "install-deps: all present"
