#!/usr/bin/env bash
# The main job. Until the experiment suite exists (issue: experiments) it runs what exists:
# the PSM kinematics check from the foundation.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=target/release/parsurg
echo "PSM1 tool tip at q = (0, 0, 0.12 m, 0, 0, 0), RCM frame:"
printf '0,0,0.12,0,0,0\n' | "$bin" kin fk --arm PSM1
