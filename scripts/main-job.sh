#!/usr/bin/env bash
# The main job: the paper's experiment suite (debridement Cases I, II, III and the HCSM in both readings,
# again with stop:1; MTS Cases A, B and the parallel plan), 20 paired randomized trials each, in-process,
# into results/.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=target/release/parsurg
start=$(date +%s.%N)
"$bin" experiment paper --trials 20 --seed 1 --out results
end=$(date +%s.%N)
echo
cat results/report.md
echo
echo "wall time: $(echo "$end - $start" | bc) s"
