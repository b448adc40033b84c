#!/usr/bin/env bash
# Idempotent set-up for a fresh Debian machine that has only the Rust
# toolchain: system packages, rustfmt and clippy, and the download cache.
# A second run checks everything, installs nothing and needs no network.
set -euo pipefail

# Debian packages teachbot needs. To add one, add one line here.
SYSTEM_PACKAGES=(
    pkg-config        # lets -sys crates find system libraries
    fonts-dejavu-core # DejaVu Sans for the text of the experiment figures
    espeak-ng         # text-to-speech: spoken teacher commands
    sox               # audio conversion and resampling
    libsqlite3-dev    # SQLite headers and library
)

# Rust components the CI gate uses (cargo fmt, cargo clippy).
RUST_COMPONENTS=(rustfmt clippy)

CACHE_DIR="${TEACHBOT_CACHE:-$HOME/.cache/teachbot}"

log() { printf 'setup: %s\n' "$*"; }

# Root runs apt-get directly; anyone else goes through sudo.
as_root() {
    if [ "$(id -u)" -eq 0 ]; then
        "$@"
    else
        sudo "$@"
    fi
}

missing_packages=()
for package in "${SYSTEM_PACKAGES[@]}"; do
    # `dpkg -s` also succeeds for removed packages whose config files
    # remain, so check the status line too.
    if ! dpkg -s "$package" 2>/dev/null | grep -q '^Status: install ok installed$'; then
        missing_packages+=("$package")
    fi
done
if [ "${#missing_packages[@]}" -gt 0 ]; then
    log "installing ${missing_packages[*]}"
    as_root apt-get update
    as_root env DEBIAN_FRONTEND=noninteractive \
        apt-get install -y --no-install-recommends "${missing_packages[@]}"
else
    log "system packages present: ${SYSTEM_PACKAGES[*]}"
fi

for component in "${RUST_COMPONENTS[@]}"; do
    # The rustfmt component provides `cargo fmt`; clippy provides `cargo clippy`.
    case "$component" in
        rustfmt) cargo_subcommand=fmt ;;
        *) cargo_subcommand="$component" ;;
    esac
    if cargo "$cargo_subcommand" --version >/dev/null 2>&1; then
        log "rust component present: $component"
    else
        log "adding rust component $component"
        if ! command -v rustup >/dev/null 2>&1; then
            log "rustup not found; install the $component component by hand"
            exit 1
        fi
        rustup component add "$component"
    fi
done

if [ ! -d "$CACHE_DIR" ]; then
    log "creating cache $CACHE_DIR"
fi
mkdir -p "$CACHE_DIR"
