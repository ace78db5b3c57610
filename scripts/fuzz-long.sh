#!/usr/bin/env bash
# A long run of the property tests over hostile input (decoders, log reader, plan, scene, camera,
# perception and dVRK arm loaders):
# CASES per property (default 200000), release build. Seeds stay fixed; raise CASES to go further.
set -euo pipefail
cd "$(dirname "$0")/.."
PARSURG_FUZZ_CASES="${1:-200000}" nice cargo test --release --test bus fuzz_props -- --nocapture 2>&1 | grep -E "^fuzz |test result"
