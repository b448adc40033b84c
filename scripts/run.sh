#!/usr/bin/env bash
# Runs teachbot's main job, after the set-up: the Table 2 experiment on the
# four built-in worlds and three learning modes, written to out/experiment.
# Extra arguments go to `teachbot experiment` and override the defaults,
# e.g. `scripts/run.sh --seeds 1`.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

bash scripts/setup.sh
cargo run --release -p teachbot -- experiment \
    --world t1,t2,t3,t4 --mode rl,rl-f,rl-t-f --seeds 5 --out out/experiment "$@"
