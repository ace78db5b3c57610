#!/usr/bin/env bash
# Soak: one long experiment (by default 500 debridement layouts × 2 plans = 1,000 in-process trials)
# in one parsurg process, its memory read from /proc/PID/status: VmHWM (peak resident set so far) and
# VmRSS (resident now) after the first 20 trials, after the last trial, and at the last sample before
# the process exits (after the report and plots are written). Memory that grows per trial shows as a
# VmRSS at the end well above the one after 20 trials.
#
#   scripts/soak.sh [PARSURG_BINARY]      (default target/release/parsurg)
#   TRIALS=500 PLANS=hcsm,case3_parallel JOBS=2 SEED=1 OUT=DIR scripts/soak.sh
set -euo pipefail

bin=${1:-target/release/parsurg}
trials=${TRIALS:-500}
plans=${PLANS:-hcsm,case3_parallel}
jobs=${JOBS:-2}
seed=${SEED:-1}
out=${OUT:-$(mktemp -d -t parsurg-soak.XXXXXX)}
[ -x "$bin" ] || { echo "soak: no parsurg binary at $bin (cargo build --release)" >&2; exit 2; }
mkdir -p "$out"
n_plans=$(tr ',' '\n' <<<"$plans" | wc -l)
total=$((trials * n_plans))
first=20

echo "soak: $total trials ($trials layouts × $plans, --jobs $jobs, seed $seed) into $out/results"
started=$(date +%s)
"$bin" experiment debridement --trials "$trials" --plans "$plans" --jobs "$jobs" --seed "$seed" \
    --out "$out/results" >"$out/stdout.txt" 2>"$out/progress.txt" &
pid=$!

# VmHWM and VmRSS of the experiment, in kB, or nothing once it has exited.
mem() { awk '/^VmHWM|^VmRSS/ { printf "%s %s ", $1, $2 }' "/proc/$pid/status" 2>/dev/null || true; }
trials_done() { grep -c '^\[[0-9]*/' "$out/progress.txt" 2>/dev/null || true; }

at_first="" at_last="" last=""
while kill -0 "$pid" 2>/dev/null; do
    sample=$(mem)
    [ -n "$sample" ] || break
    last=$sample
    done_now=$(trials_done)
    if [ -z "$at_first" ] && [ "${done_now:-0}" -ge "$first" ]; then at_first="$sample (at $done_now trials)"; fi
    if [ -z "$at_last" ] && [ "${done_now:-0}" -ge "$total" ]; then at_last="$sample (at $done_now trials)"; fi
    sleep 0.5
done
status=0
wait "$pid" || status=$?
took=$(($(date +%s) - started))
echo "soak: exit $status after ${took} s wall; $(trials_done) trials reported"
echo "soak: after $first trials:  ${at_first:-not reached}"
echo "soak: after all trials:  ${at_last:-not reached}"
echo "soak: last sample:       ${last:-none}"
grep -c 'FAILED' "$out/progress.txt" | sed 's/^/soak: trials failed: /' || true
exit "$status"
