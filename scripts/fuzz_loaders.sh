#!/usr/bin/env bash
# The loaders' property tests (tests/loaders_fuzz.rs) for about SECONDS each instead of CI's
# fixed number of cases: random and mutated model files, configurations and states CSVs must
# load or give an error, never panic, never ask for memory beyond the bound.
# Usage: scripts/fuzz_loaders.sh [SECONDS]   (default 3600; a failure prints its seed, replay it
# with AUV_DGM_FUZZ_SEED=S cargo test --release --test loaders_fuzz)
set -euo pipefail
cd "$(dirname "$0")/.."
AUV_DGM_FUZZ_SECONDS="${1:-3600}" cargo test --release --test loaders_fuzz -- --nocapture --test-threads 3
