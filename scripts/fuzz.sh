#!/usr/bin/env bash
# Runs every cargo-fuzz target in fuzz/ for SECONDS each (default 300), one
# after another on one core: the machine is shared and CI has two cores, so
# fuzzing is never part of the test suite.
#
#   scripts/fuzz.sh [SECONDS_PER_TARGET] [TARGET...]
#
# Needs a nightly toolchain (libFuzzer's instrumentation); cargo-fuzz is
# built once into the cache, as scripts/setup.sh does with geckodriver.
# Each run starts from the committed seeds (fuzz/corpus/<target>/) and the
# past findings (fuzz/regressions/<target>/), and grows its own corpus in
# fuzz/work/<target>/ (ignored by git). A crash lands in
# fuzz/artifacts/<target>/: copy it into fuzz/regressions/<target>/ with a
# name that says what broke, fix the bug, and
# `cargo test --release -p teachbot --test fuzz_regressions` replays it.
set -euo pipefail

SECONDS_PER_TARGET="${1:-300}"
shift || true

CACHE_DIR="${TEACHBOT_CACHE:-$HOME/.cache/teachbot}"
CARGO_FUZZ_VERSION=0.13.2
CARGO_FUZZ_ROOT="$CACHE_DIR/cargo-fuzz-$CARGO_FUZZ_VERSION"
REPO_DIR="$(cd "$(dirname "$0")/.." && pwd)"
FUZZ_DIR="$REPO_DIR/fuzz"

log() { printf 'fuzz: %s\n' "$*"; }

if ! [[ "$SECONDS_PER_TARGET" =~ ^[0-9]+$ ]] || [ "$SECONDS_PER_TARGET" -eq 0 ]; then
    echo "usage: scripts/fuzz.sh [SECONDS_PER_TARGET] [TARGET...]" >&2
    exit 2
fi

if ! rustup toolchain list | grep -q '^nightly'; then
    log "no nightly toolchain: run 'rustup toolchain install nightly' (cargo fuzz needs it)"
    exit 1
fi

if [ ! -x "$CARGO_FUZZ_ROOT/bin/cargo-fuzz" ]; then
    log "building cargo-fuzz $CARGO_FUZZ_VERSION from crates.io into $CARGO_FUZZ_ROOT (once)"
    cargo install --quiet --locked cargo-fuzz --version "$CARGO_FUZZ_VERSION" \
        --root "$CARGO_FUZZ_ROOT"
fi
export PATH="$CARGO_FUZZ_ROOT/bin:$PATH"

if [ "$#" -gt 0 ]; then
    targets=("$@")
else
    mapfile -t targets < <(cd "$FUZZ_DIR" && cargo +nightly fuzz list)
fi

cd "$FUZZ_DIR"
failed=()
for target in "${targets[@]}"; do
    work="$FUZZ_DIR/work/$target"
    mkdir -p "$work" "$FUZZ_DIR/regressions/$target"
    log "$target for ${SECONDS_PER_TARGET}s"
    # -a: debug assertions and overflow checks, as in the tests. The first
    # corpus folder is the one libFuzzer writes to; the committed ones are
    # only read. A finding stops this target, not the others.
    if ! cargo +nightly fuzz run -a "$target" \
        "$work" "$FUZZ_DIR/corpus/$target" "$FUZZ_DIR/regressions/$target" \
        -- -max_total_time="$SECONDS_PER_TARGET" -print_final_stats=1; then
        failed+=("$target")
    fi
done
if [ "${#failed[@]}" -gt 0 ]; then
    log "findings in: ${failed[*]} (inputs in fuzz/artifacts/)"
    exit 1
fi
log "done, nothing found: ${targets[*]}"
