#!/usr/bin/env bash
# Runs teachbot's main job, after the set-up for serving (no test tools):
# the training service on http://127.0.0.1:8080/ with its database in
# data/teachbot.db. Extra arguments go to `teachbot serve`, e.g.
# `scripts/run.sh --addr 0.0.0.0:8080`.
# The Table 2 experiment is `cargo run --release -- experiment` (see README).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

bash scripts/setup.sh serve
cargo run --release -p teachbot -- serve "$@"
