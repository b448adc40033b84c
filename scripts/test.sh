#!/usr/bin/env bash
# Runs every test of the workspace, after the set-up for testing (serving
# plus the browsers, speech synthesis and lint tools). Release mode because
# the end-to-end experiment tests are compute-heavy. Extra arguments go to
# `cargo test`, e.g. `scripts/test.sh experiment::plots`.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

bash scripts/setup.sh test
cargo test --workspace --release "$@"
