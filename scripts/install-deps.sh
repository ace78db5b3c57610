#!/usr/bin/env bash
# Installs every Debian package parsurg needs, and the PyPI `lcm` package used by interop tests.
# Idempotent: installs only what is missing. As root it runs apt-get; otherwise it prints the one line to run.
set -euo pipefail

PKGS=(
  build-essential pkg-config clang libclang-dev      # C++ bridges (cxx) and the opencv crate's binding generator
  liborocos-kdl-dev libeigen3-dev                    # PSM kinematics (KDL)
  libbullet-dev                                      # contacts and rigid bodies
  libopencv-dev                                      # perception (HSV, contours, triangulation)
  liblcm-dev liblcm-bin liblcm-java libglib2.0-dev   # the bus: liblcm, lcm-gen, lcm.jar, lcm tools
  libjchart2d-java default-jdk-headless              # lcm-spy and the Java interop test
  python3 graphviz xvfb bc x11-utils                    # plan export rendering, headless lcm-spy check (Xvfb, xwininfo)
  fonts-dejavu-core                                  # text in the experiment plots (DejaVuSans.ttf)
)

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

# PyPI `lcm` (the real Python side of the interop tests; Debian ships no python3-lcm).
if ! python3 -c 'import lcm' 2>/dev/null; then
  echo "install-deps: pip install lcm"
  python3 -m pip install --quiet lcm
fi
echo "install-deps: all present"
