#!/usr/bin/env bash
# Builds teachbot's image with Debian's podman and checks the scaled-out
# deployment of docker/compose.scale.yaml (PostgreSQL, two instances, nginx)
# end to end, on a machine with no Docker engine and no Docker Hub:
#
#   scripts/container-check.sh            build, bring up, drive, kill, tear down
#   scripts/container-check.sh --keep     leave the deployment running at the end
#   scripts/container-check.sh --no-build reuse the teachbot image if it exists
#
# In order: installs podman, podman-compose and the rest with apt-get if they
# are missing; configures podman for this machine; makes local stand-ins for
# the official base images once (docker/standins/README.md); builds the
# image; brings the compose file up; checks PostgreSQL's password login,
# each instance's health and database, and nginx; drives sessions through
# nginx by REST; kills one instance and checks what still answers; restarts
# the other and brings the killed one back, checking what the shared store
# kept; prints the figures; and tears everything down (`podman-compose down
# -v`). It exits non-zero if any check fails. docs/operations.md,
# "Containers, scaled out", describes it.
#
# Run as root (podman runs rootful here). Downloads are cached under
# ~/.cache/teachbot/container-check (TEACHBOT_CACHE moves ~/.cache/teachbot),
# and the last run's container logs, nginx's access log and the figures are
# kept in its last-run/.
# Environment: TEACHBOT_SCALE_PORT (nginx's port on 127.0.0.1, default 8080),
# TEACHBOT_CHECK_SESSIONS (sessions driven before the kill, default 6).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

usage() {
    sed -n '5,7s/^#  *//p' "${BASH_SOURCE[0]}"
}

KEEP=0
BUILD=1
for arg in "$@"; do
    case "$arg" in
        --keep) KEEP=1 ;;
        --no-build) BUILD=0 ;;
        -h | --help)
            usage
            exit 0
            ;;
        *)
            usage >&2
            exit 2
            ;;
    esac
done

if [ "$(id -u)" -ne 0 ]; then
    printf 'container-check: run as root (podman runs rootful here)\n' >&2
    exit 2
fi

CACHE_DIR="${TEACHBOT_CACHE:-$HOME/.cache/teachbot}/container-check"
PROJECT=teachbot-scale
COMPOSE_FILE=docker/compose.scale.yaml
COMPOSE=(podman-compose --project-name "$PROJECT" --file "$COMPOSE_FILE")
export TEACHBOT_SCALE_PORT="${TEACHBOT_SCALE_PORT:-8080}"
BASE_URL="http://127.0.0.1:$TEACHBOT_SCALE_PORT"
N_SESSIONS="${TEACHBOT_CHECK_SESSIONS:-6}"

# The official images' names: docker/Dockerfile and the compose file name
# them, and the stand-ins take the same names so neither file changes.
DEBIAN_IMAGE=docker.io/library/debian:bookworm-slim
RUST_IMAGE=docker.io/library/rust:1-slim-bookworm
POSTGRES_IMAGE=docker.io/library/postgres:15-bookworm
NGINX_IMAGE=docker.io/library/nginx:1.22
TEACHBOT_IMAGE=localhost/teachbot:latest

# A fresh database password and admin key for every run, so nothing secret
# is written into the repository; the compose file reads both.
TEACHBOT_PG_PASSWORD="$(head -c 16 /dev/urandom | od -An -tx1 | tr -d ' \n')"
TEACHBOT_ADMIN_KEY="$(head -c 16 /dev/urandom | od -An -tx1 | tr -d ' \n')"
export TEACHBOT_PG_PASSWORD TEACHBOT_ADMIN_KEY

WORK="$(mktemp -d)"
SCRIPT_START_S="$(date +%s)"
# Set once the deployment exists: teardown() removes it only then.
COMPOSE_STARTED=0
COMPOSE_LOG="$WORK/compose.log"

log() { printf 'container-check: %s\n' "$*"; }
die() {
    printf 'container-check: FATAL: %s\n' "$*" >&2
    exit 1
}

# Checks record their outcome and the script goes on, so one run reports
# every failure; the exit status says whether any failed.
CHECKS_PASSED=0
CHECKS_FAILED=0
FAILED_CHECKS=()
check() { # check DESCRIPTION COMMAND...
    local description="$1"
    shift
    if "$@"; then
        CHECKS_PASSED=$((CHECKS_PASSED + 1))
        LAST_CHECK_PASSED=1
        log "ok: $description"
    else
        CHECKS_FAILED=$((CHECKS_FAILED + 1))
        FAILED_CHECKS+=("$description")
        LAST_CHECK_PASSED=0
        log "FAILED: $description"
    fi
}

# A check the rest cannot go without: the run stops when it fails.
require() { # require DESCRIPTION COMMAND...
    check "$@"
    if [ "$LAST_CHECK_PASSED" = 0 ]; then
        die "cannot go on without: $1"
    fi
}

# Figures, printed together at the end in the order they were measured.
FIGURES=()
figure() { FIGURES+=("$*"); }

seconds_since() { # seconds_since START_NS: elapsed seconds, one decimal
    local now_ns
    now_ns="$(date +%s%N)"
    awk -v a="$1" -v b="$now_ns" 'BEGIN { printf "%.1f", (b - a) / 1e9 }'
}

# podman-compose's output goes to a log, shown when something fails.
compose() { "${COMPOSE[@]}" "$@" >>"$COMPOSE_LOG" 2>&1; }

# The run's logs and figures, kept after the teardown for a look later.
LAST_RUN_DIR="$CACHE_DIR/last-run"
save_last_run() {
    rm -rf "$LAST_RUN_DIR"
    mkdir -p "$LAST_RUN_DIR"
    printf '%s\n' "${FIGURES[@]}" >"$LAST_RUN_DIR/figures.txt"
    cp "$COMPOSE_LOG" "$LAST_RUN_DIR/podman-compose.log" 2>/dev/null || true
    local service container
    for service in postgres teachbot-1 teachbot-2 nginx; do
        container="$(container_of "$service" 2>/dev/null || true)"
        if [ -n "$container" ]; then
            podman logs "$container" >"$LAST_RUN_DIR/$service.log" 2>&1 || true
        fi
    done
    if [ -n "${NGINX_CONTAINER:-}" ]; then
        podman exec "$NGINX_CONTAINER" cat /var/log/nginx/teachbot-access.log \
            >"$LAST_RUN_DIR/nginx-access.log" 2>/dev/null || true
    fi
}

container_of() { # container_of SERVICE: its container's name
    podman ps -a --filter "label=io.podman.compose.project=$PROJECT" \
        --filter "label=com.docker.compose.service=$1" --format '{{.Names}}' | head -n 1
}

teardown() {
    local status=$?
    save_last_run
    if [ "$status" -ne 0 ] || [ "$CHECKS_FAILED" -gt 0 ]; then
        log "the last lines of each container's log:"
        for service in postgres teachbot-1 teachbot-2 nginx; do
            local container
            container="$(container_of "$service" 2>/dev/null || true)"
            if [ -n "$container" ]; then
                printf -- '--- %s (%s)\n' "$service" "$container"
                podman logs --tail 15 "$container" 2>&1 || true
            fi
        done
        printf -- '--- podman-compose\n'
        tail -n 30 "$COMPOSE_LOG" 2>/dev/null || true
    fi
    if [ "$COMPOSE_STARTED" = 0 ]; then
        :
    elif [ "$KEEP" = 1 ]; then
        log "left running (--keep): $BASE_URL/; admin key $TEACHBOT_ADMIN_KEY;" \
            "stop with TEACHBOT_PG_PASSWORD=x ${COMPOSE[*]} down -v"
    else
        log "tearing down (podman-compose down -v)"
        "${COMPOSE[@]}" down -v >>"$COMPOSE_LOG" 2>&1 || log "podman-compose down failed, see $COMPOSE_LOG"
        # podman-compose 1.0 leaves the network it made.
        podman network rm "${PROJECT}_default" >/dev/null 2>&1 || true
    fi
    rm -rf "$WORK"
    exit "$status"
}

trap teardown EXIT

# ---------------------------------------------------------------------------
# 1. What this needs, installed only when missing.

PACKAGES=(
    podman         # builds and runs the containers (Debian's, 4.3)
    runc           # the OCI runtime; Debian's default, crun, fails here ("cgroups in hybrid mode not supported")
    podman-compose # runs docker/compose.scale.yaml
    netavark       # podman's network backend: a bridge for the compose network
    aardvark-dns   # resolves service names (postgres, teachbot-1, ...) inside that network
    iptables       # netavark's NAT, which publishes nginx's port on 127.0.0.1
    mmdebstrap     # makes the Debian base image from Debian's mirror
    curl           # drives the sessions through nginx
    jq             # reads the answers
)
missing_packages=()
for package in "${PACKAGES[@]}"; do
    # The status, not mere presence: a removed package whose config files
    # remain is known to dpkg too. (Not `dpkg -s | grep -q`: grep's early
    # exit can kill dpkg with SIGPIPE, and pipefail then calls it missing.)
    if [ "$(dpkg-query -W -f='${Status}' "$package" 2>/dev/null || true)" != "install ok installed" ]; then
        missing_packages+=("$package")
    fi
done
if [ "${#missing_packages[@]}" -gt 0 ]; then
    log "installing ${missing_packages[*]}"
    apt-get update
    # Naming runc keeps apt from choosing crun for podman's "crun | runc".
    # The machine is shared: wait for another apt run to finish, not fail.
    DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
        -o DPkg::Lock::Timeout=600 "${missing_packages[@]}"
else
    log "packages present: ${PACKAGES[*]}"
fi

# ---------------------------------------------------------------------------
# 2. podman's configuration for this machine, in a drop-in file of its own
# so the change is one file to read or remove.

PODMAN_DROP_IN=/etc/containers/containers.conf.d/50-teachbot-container-check.conf
PODMAN_DROP_IN_TEXT='# Written by teachbot scripts/container-check.sh.
[containers]
# podman raises the containers'"'"' rlimits by default (nofile, nproc), which
# this machine does not permit: start them with the limits they inherit.
default_ulimits = []

[engine]
# crun fails on this machine'"'"'s cgroups ("cgroups in hybrid mode not supported").
runtime = "runc"

[network]
network_backend = "netavark"'
if [ "$(cat "$PODMAN_DROP_IN" 2>/dev/null || true)" != "$PODMAN_DROP_IN_TEXT" ]; then
    log "writing $PODMAN_DROP_IN: runtime runc, default_ulimits = [], network backend netavark"
    mkdir -p "$(dirname "$PODMAN_DROP_IN")"
    printf '%s\n' "$PODMAN_DROP_IN_TEXT" >"$PODMAN_DROP_IN"
else
    log "podman configured already ($PODMAN_DROP_IN)"
fi

# ---------------------------------------------------------------------------
# 3. Stand-ins for the official base images, made once. Docker Hub is out of
# reach, Debian's mirror (plain HTTP, signed) is not. `--format docker`
# keeps HEALTHCHECK, STOPSIGNAL and the rest of a Dockerfile's metadata,
# which podman's default OCI format drops.

BUILD_FLAGS=(--format docker)
mkdir -p "$CACHE_DIR"

if podman image exists "$DEBIAN_IMAGE"; then
    log "stand-in present: $DEBIAN_IMAGE"
else
    DEBIAN_TARBALL="$CACHE_DIR/debian-bookworm-minbase-ca.tar"
    if [ ! -f "$DEBIAN_TARBALL" ]; then
        log "making $DEBIAN_TARBALL with mmdebstrap (minbase, bookworm, ca-certificates)"
        # The official image's sources (bookworm, its updates, security).
        # One package more than the official image: ca-certificates. With
        # the host's certificates mounted read-only over /etc/ssl/certs, the
        # package's post-install script cannot write its bundle there, so
        # installing it inside a build (docker/Dockerfile's runtime stage
        # does, and pip's dependencies do) fails; already installed, it is
        # left alone, and the images keep Debian's own bundle.
        # policy-rc.d keeps packages from starting services inside an
        # image, as in the official image. ($1 is mmdebstrap's, not ours.)
        # shellcheck disable=SC2016
        mmdebstrap --variant=minbase --format=tar --include=ca-certificates \
            --customize-hook='printf "#!/bin/sh\nexit 101\n" >"$1/usr/sbin/policy-rc.d" && chmod 755 "$1/usr/sbin/policy-rc.d"' \
            bookworm "$DEBIAN_TARBALL.partial" \
            "deb http://deb.debian.org/debian bookworm main" \
            "deb http://deb.debian.org/debian bookworm-updates main" \
            "deb http://deb.debian.org/debian-security bookworm-security main"
        mv "$DEBIAN_TARBALL.partial" "$DEBIAN_TARBALL"
    fi
    log "importing $DEBIAN_TARBALL as $DEBIAN_IMAGE"
    podman import --change 'CMD ["bash"]' \
        --change 'ENV PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin' \
        "$DEBIAN_TARBALL" "$DEBIAN_IMAGE"
fi

if podman image exists "$RUST_IMAGE"; then
    log "stand-in present: $RUST_IMAGE"
else
    sysroot="$(rustc --print sysroot)" || die "no Rust toolchain on the host (rustc --print sysroot)"
    log "building $RUST_IMAGE with the host's toolchain ($sysroot, $(rustc --version))"
    podman build "${BUILD_FLAGS[@]}" --volume "$sysroot:/host-toolchain:ro" \
        --label "teachbot.standin.rustc=$(rustc --version)" \
        -t "$RUST_IMAGE" -f docker/standins/rust/Containerfile docker/standins/rust
fi

for standin in postgres:"$POSTGRES_IMAGE" nginx:"$NGINX_IMAGE"; do
    folder="${standin%%:*}"
    image="${standin#*:}"
    if podman image exists "$image"; then
        log "stand-in present: $image"
    else
        log "building $image from docker/standins/$folder"
        podman build "${BUILD_FLAGS[@]}" -t "$image" \
            -f "docker/standins/$folder/Containerfile" "docker/standins/$folder"
    fi
done

# ---------------------------------------------------------------------------
# 4. The teachbot image. Its build reaches crates.io and PyPI over TLS
# through a certificate that only the host trusts, hence the host's
# certificates mounted (read-only) into its build steps. The stand-ins need
# no such mount, and must not have it: packages whose post-install scripts
# write under /etc/ssl/certs (ssl-cert, for PostgreSQL) fail under it.

if [ "$BUILD" = 0 ] && podman image exists "$TEACHBOT_IMAGE"; then
    log "reusing $TEACHBOT_IMAGE (--no-build)"
    figure "build: skipped (--no-build)"
else
    log "building $TEACHBOT_IMAGE from docker/Dockerfile at $(git rev-parse --short HEAD)"
    build_start_ns="$(date +%s%N)"
    podman build "${BUILD_FLAGS[@]}" --volume /etc/ssl/certs:/etc/ssl/certs:ro \
        -f docker/Dockerfile -t "$TEACHBOT_IMAGE" .
    figure "build: $(seconds_since "$build_start_ns") s (podman build --format docker, commit $(git rev-parse --short HEAD))"
fi
image_size_bytes="$(podman image inspect --format '{{.Size}}' "$TEACHBOT_IMAGE")"
figure "image size: $((image_size_bytes / 1000000)) MB"
has_healthcheck() { podman image inspect "$TEACHBOT_IMAGE" | jq -e '.[0].Healthcheck.Test | length > 0' >/dev/null; }
check "the image keeps its HEALTHCHECK" has_healthcheck

# ---------------------------------------------------------------------------
# 5. Up, one tier at a time: PostgreSQL before the instances (which connect
# at start), the instances before nginx (which resolves its upstream names
# at start). podman-compose 1.0 starts dependencies in order but does not
# wait for them to be ready.

# A deployment left by an earlier --keep (or a killed run) would hold the
# names and the port.
if [ -n "$(podman ps -aq --filter "label=io.podman.compose.project=$PROJECT")" ]; then
    log "removing the earlier $PROJECT deployment"
    compose down -v || true
fi
COMPOSE_STARTED=1

wait_until() { # wait_until TIMEOUT_S COMMAND...: true once COMMAND succeeds
    local timeout_s="$1"
    shift
    local deadline=$((SECONDS + timeout_s))
    until "$@" >/dev/null 2>&1; do
        if [ "$SECONDS" -ge "$deadline" ]; then
            return 1
        fi
        sleep 0.5
    done
}

running() { # running SERVICE: its container is running
    local container
    container="$(container_of "$1")"
    [ -n "$container" ] && [ "$(podman inspect --format '{{.State.Running}}' "$container")" = true ]
}

up_start_ns="$(date +%s%N)"
log "starting postgres"
compose up -d postgres
POSTGRES_CONTAINER="$(container_of postgres)"
[ -n "$POSTGRES_CONTAINER" ] || die "podman-compose made no postgres container (see above)"
NETWORK="$(podman inspect --format '{{range $name, $net := .NetworkSettings.Networks}}{{$name}}{{end}}' "$POSTGRES_CONTAINER")"

pg_ready() { podman exec "$POSTGRES_CONTAINER" pg_isready --host=127.0.0.1 --username=teachbot --dbname=teachbot; }
require "postgres accepts connections within 60 s" wait_until 60 pg_ready
figure "postgres ready: $(seconds_since "$up_start_ns") s after up (initdb on an empty volume included)"

# psql from another container on the compose network, by the service's
# name, as the instances connect: the right password logs in, a wrong one
# does not.
psql_on_network() { # psql_on_network PASSWORD SQL
    podman run --rm --network "$NETWORK" --env "PGPASSWORD=$1" "$POSTGRES_IMAGE" \
        psql --host=postgres --username=teachbot --dbname=teachbot --no-psqlrc --tuples-only --no-align \
        --command="$2"
}
psql_logs_in() { [ "$(psql_on_network "$TEACHBOT_PG_PASSWORD" 'SELECT current_user' 2>&1)" = teachbot ]; }
psql_refuses_wrong_password() {
    local answer
    if answer="$(psql_on_network wrong-password 'SELECT 1' 2>&1)"; then
        return 1
    fi
    grep -q 'password authentication failed' <<<"$answer"
}
require "psql over the network logs in with the password" psql_logs_in
check "psql over the network is refused with a wrong password" psql_refuses_wrong_password

instances_start_ns="$(date +%s%N)"
log "starting teachbot-1 and teachbot-2"
compose up -d teachbot-1 teachbot-2
# Run by hand: podman schedules an image's health checks with systemd
# timers, and this machine runs no systemd, so nothing else runs them.
healthy() { podman healthcheck run "$1"; }
# /healthz names the instance's database and whether it answered just now.
stores_in_postgres() {
    podman exec "$1" curl -fsS http://127.0.0.1:8080/healthz |
        jq -e '.database.backend == "postgres" and .database.reachable == true' >/dev/null
}
for service in teachbot-1 teachbot-2; do
    container="$(container_of "$service")"
    require "$service passes its image's health check within 120 s" wait_until 120 healthy "$container"
    figure "$service healthy: $(seconds_since "$instances_start_ns") s after the instances' up"
    check "$service stores in PostgreSQL, and reaches it (its /healthz)" stores_in_postgres "$container"
done

log "starting nginx"
compose up -d nginx
NGINX_CONTAINER="$(container_of nginx)"
require "nginx is running" running nginx
healthz_through_nginx() { curl -fsS --max-time 5 "$BASE_URL/healthz"; }
require "/healthz answers through nginx within 30 s" wait_until 30 healthz_through_nginx
figure "time to healthy: $(seconds_since "$up_start_ns") s from the first up to /healthz through nginx"

# The instances' addresses on the compose network, which nginx's access log
# names (upstream="ADDR:8080").
declare -A INSTANCE_OF_ADDRESS=()
for service in teachbot-1 teachbot-2; do
    address="$(podman inspect --format '{{range .NetworkSettings.Networks}}{{.IPAddress}}{{end}}' "$(container_of "$service")")"
    INSTANCE_OF_ADDRESS["$address:8080"]="$service"
done

# ---------------------------------------------------------------------------
# 6. Requests through nginx. Every one is counted by its status.

REQUESTS_SENT=0
declare -A REQUESTS_BY_STATUS=()
SEND_ADMIN_KEY=1
http() { # http METHOD PATH [JSON_BODY] [TOKEN]: sets HTTP_STATUS, HTTP_BODY, HTTP_TIME_S, HTTP_LOCATION
    local method="$1" path="$2" body="${3:-}" token="${4:-}" answer
    local args=(-sS -X "$method" -o "$WORK/body" -w '%{http_code} %{time_total} %{redirect_url}' --max-time 60)
    if [ -n "$body" ]; then
        args+=(-H 'content-type: application/json' --data "$body")
    fi
    if [ -n "$token" ]; then
        args+=(-H "authorization: Bearer $token")
    fi
    if [ "$SEND_ADMIN_KEY" = 1 ]; then
        args+=(-H "x-admin-key: $TEACHBOT_ADMIN_KEY")
    fi
    : >"$WORK/body"
    answer="$(curl "${args[@]}" "$BASE_URL$path" 2>/dev/null || true)"
    HTTP_STATUS=000
    HTTP_TIME_S=0
    HTTP_LOCATION=""
    if [ -n "$answer" ]; then
        read -r HTTP_STATUS HTTP_TIME_S HTTP_LOCATION <<<"$answer"
    fi
    HTTP_BODY="$(cat "$WORK/body")"
    # A redirect's answer is its Location: where the session's owner is.
    if [ -n "$HTTP_LOCATION" ]; then HTTP_BODY="${HTTP_BODY:+$HTTP_BODY }(Location: $HTTP_LOCATION)"; fi
    REQUESTS_SENT=$((REQUESTS_SENT + 1))
    REQUESTS_BY_STATUS["$HTTP_STATUS"]=$((${REQUESTS_BY_STATUS["$HTTP_STATUS"]:-0} + 1))
}
status_is() { [ "$HTTP_STATUS" = "$1" ]; }

SEND_ADMIN_KEY=0
http POST /api/sessions '{"world": "t1", "language": "en"}'
SEND_ADMIN_KEY=1
check "a session without the admin key is refused (401 admin_key_required)" \
    test "$HTTP_STATUS:$(jq -r '.error.code' <<<"$HTTP_BODY" 2>/dev/null)" = 401:admin_key_required

ACCESS_LOG="$WORK/access.log"
read_access_log() { podman exec "$NGINX_CONTAINER" cat /var/log/nginx/teachbot-access.log >"$ACCESS_LOG"; }

declare -A TOKEN_OF=()
declare -A CREATOR_OF=()
SESSION_IDS=()
# POST /api/sessions goes round-robin, so the instance that makes a session
# need not be the one its id hashes to: nginx's last line for that route
# says which made it.
new_session() { # new_session SEED: appends to SESSION_IDS, or returns 1
    http POST /api/sessions "{\"world\": \"t1\", \"language\": \"en\", \"params\": {\"seed\": $1}}"
    status_is 201 || return 1
    local id upstream
    id="$(jq -r .id <<<"$HTTP_BODY")"
    TOKEN_OF["$id"]="$(jq -r .token <<<"$HTTP_BODY")"
    SESSION_IDS+=("$id")
    read_access_log
    upstream="$(grep -F '"POST /api/sessions HTTP/' "$ACCESS_LOG" | tail -n 1 | sed -n 's/.* upstream="\([^"]*\)".*/\1/p')"
    CREATOR_OF["$id"]="${INSTANCE_OF_ADDRESS[$upstream]:-$upstream}"
}

# A learning episode as fast as the CPU allows, waited for: true once the
# session's episode N has ended.
episode_ended() { # episode_ended ID N
    http GET "/api/sessions/$1/episodes" "" "${TOKEN_OF[$1]}"
    status_is 200 && [ "$(jq -r --argjson n "$2" '.[] | select(.number == $n) | .status' <<<"$HTTP_BODY")" = ended ]
}

# Teaches one session by transcripts, as docs/api.md's first session does:
# a trace driven by "go forward" and stopped, then a learning episode.
teach() { # teach ID
    local id="$1" token="${TOKEN_OF[$1]}"
    http GET "/api/sessions/$id" "" "$token"
    status_is 200 || return 1
    http POST "/api/sessions/$id/episodes" '{"mode": "trace"}' "$token"
    status_is 201 || return 1
    http POST "/api/sessions/$id/utterances" '{"text": "go forward"}' "$token"
    status_is 200 || return 1
    [ "$(jq -r .applied <<<"$HTTP_BODY")" = true ] || return 1
    sleep 1
    http POST "/api/sessions/$id/episodes/current/stop" "" "$token"
    [ "${HTTP_STATUS:0:1}" = 2 ] || return 1
    http POST "/api/sessions/$id/episodes" '{"mode": "learn", "speed": 0, "max_steps": 400}' "$token"
    status_is 201 || return 1
    wait_until 60 episode_ended "$id" 2
}

# Which instance served a session: the upstream of its requests in nginx's
# access log, or "several: ..." if they did not all go to one.
declare -A INSTANCE_OF_SESSION=()
note_instance_of() { # note_instance_of ID
    local upstreams
    read_access_log
    mapfile -t upstreams < <(grep -F "session=\"$1\"" "$ACCESS_LOG" | sed -n 's/.* upstream="\([^"]*\)".*/\1/p' | sort -u)
    if [ "${#upstreams[@]}" -eq 1 ] && [ -n "${INSTANCE_OF_ADDRESS[${upstreams[0]}]:-}" ]; then
        INSTANCE_OF_SESSION["$1"]="${INSTANCE_OF_ADDRESS[${upstreams[0]}]}"
    else
        INSTANCE_OF_SESSION["$1"]="several: ${upstreams[*]}"
    fi
}
count_on() { # count_on SERVICE: the sessions it served
    local id n=0
    for id in "${SESSION_IDS[@]}"; do
        if [ "${INSTANCE_OF_SESSION[$id]}" = "$1" ]; then n=$((n + 1)); fi
    done
    printf '%s' "$n"
}

# N_SESSIONS sessions, and more (up to three times as many) while one
# instance has none: the kill below needs sessions on both. Where a session
# lands depends on the hash of its random id.
drive_start_ns="$(date +%s%N)"
TAUGHT_SESSIONS=()
declare -A IS_TAUGHT=()
sessions_tried=0
sessions_taught=0
while [ "$sessions_tried" -lt $((3 * N_SESSIONS)) ]; do
    if [ "$sessions_taught" -ge "$N_SESSIONS" ] && [ "$(count_on teachbot-1)" -gt 0 ] && [ "$(count_on teachbot-2)" -gt 0 ]; then
        break
    fi
    sessions_tried=$((sessions_tried + 1))
    if new_session "$sessions_tried" && teach "${SESSION_IDS[-1]}"; then
        sessions_taught=$((sessions_taught + 1))
        note_instance_of "${SESSION_IDS[-1]}"
        TAUGHT_SESSIONS+=("${SESSION_IDS[-1]}")
        IS_TAUGHT["${SESSION_IDS[-1]}"]=1
    elif [ "${#SESSION_IDS[@]}" -gt 0 ] && [ -n "${CREATOR_OF[${SESSION_IDS[-1]}]:-}" ]; then
        id="${SESSION_IDS[-1]}"
        note_instance_of "$id"
        log "session $sessions_tried (${id:0:8}, made on ${CREATOR_OF[$id]}, served by ${INSTANCE_OF_SESSION[$id]}): $HTTP_STATUS $HTTP_BODY"
    else
        log "session $sessions_tried: $HTTP_STATUS $HTTP_BODY"
    fi
done
check "every session made through nginx was taught (a trace, then learning): $sessions_taught of $sessions_tried" \
    test "$sessions_taught" -eq "$sessions_tried"
figure "sessions taught before the kill: $sessions_taught of $sessions_tried in $(seconds_since "$drive_start_ns") s"
sessions_on_one_instance=$(($(count_on teachbot-1) + $(count_on teachbot-2)))
check "every session's requests went to one instance" test "$sessions_on_one_instance" -eq "${#SESSION_IDS[@]}"
made_elsewhere=0
for id in "${SESSION_IDS[@]}"; do
    if [ "${CREATOR_OF[$id]}" != "${INSTANCE_OF_SESSION[$id]}" ]; then made_elsewhere=$((made_elsewhere + 1)); fi
done
figure "sessions by instance: teachbot-1 $(count_on teachbot-1), teachbot-2 $(count_on teachbot-2); $made_elsewhere of ${#SESSION_IDS[@]} made by the other instance (POST /api/sessions goes round-robin)"
require "sessions on both instances" test "$(count_on teachbot-1)" -gt 0 -a "$(count_on teachbot-2)" -gt 0

# ---------------------------------------------------------------------------
# 7. Kill teachbot-1 (SIGKILL) while every session taught runs a real-time
# learning episode, then see what answers; then restart teachbot-2 and bring
# teachbot-1 back.

# The sessions that were taught; one that never answered has nothing to lose.
SESSIONS_AT_KILL=("${TAUGHT_SESSIONS[@]}")
for id in "${SESSIONS_AT_KILL[@]}"; do
    http POST "/api/sessions/$id/episodes" '{"mode": "learn", "speed": 1}' "${TOKEN_OF[$id]}"
done
sleep 2
KILLED_CONTAINER="$(container_of teachbot-1)"
log "killing teachbot-1 ($KILLED_CONTAINER)"
podman kill "$KILLED_CONTAINER" >/dev/null
kill_ns="$(date +%s%N)"
check "teachbot-1 is dead after podman kill" wait_until 10 bash -c "! podman inspect --format '{{.State.Running}}' '$KILLED_CONTAINER' | grep -q true"
sleep 1
check "teachbot-1 stays down (podman restarts no killed container)" bash -c "! podman inspect --format '{{.State.Running}}' '$KILLED_CONTAINER' | grep -q true"

# How long teachbot-1's sessions are out of reach: a session's lease names
# the instance that runs it, and teachbot-2 takes one over only once it has
# expired. One of them is asked every 0.5 s until it answers 200.
orphan=""
for id in "${SESSIONS_AT_KILL[@]}"; do
    if [ "${INSTANCE_OF_SESSION[$id]}" = teachbot-1 ]; then
        orphan="$id"
        break
    fi
done
takeover_answers=()
takeover_s=""
while [ -n "$orphan" ]; do
    http GET "/api/sessions/$orphan" "" "${TOKEN_OF[$orphan]}"
    takeover_answers+=("$HTTP_STATUS")
    if status_is 200; then
        takeover_s="$(seconds_since "$kill_ns")"
        break
    fi
    if awk -v t="$(seconds_since "$kill_ns")" 'BEGIN { exit !(t > 60) }'; then break; fi
    sleep 0.5
done
if [ -n "$orphan" ]; then
    answers="$(printf '%s\n' "${takeover_answers[@]}" | uniq -c | awk '{ printf "%s%s x%s", sep, $2, $1; sep = ", " }')"
    outcome="no 200 within 60 s"
    if [ -n "$takeover_s" ]; then outcome="200 after $takeover_s s"; fi
    figure "after the kill, session ${orphan:0:8} (of teachbot-1) through nginx: $outcome; its answers in order: $answers"
    check "a session of teachbot-1 answers through nginx within 60 s of the kill" test -n "$takeover_s"
fi

# /healthz goes round-robin, so about every other request is sent to the
# dead instance first. How long those take says how nginx notices: a refused
# connection is instant, a vanished address waits for the connect to fail.
healthz_ok=0
healthz_slow=()
for _ in $(seq 1 30); do
    sent_at_s="$(seconds_since "$kill_ns")"
    http GET /healthz
    if status_is 200; then healthz_ok=$((healthz_ok + 1)); fi
    if awk -v t="$HTTP_TIME_S" 'BEGIN { exit !(t > 1) }'; then
        healthz_slow+=("sent at +${sent_at_s} s took $(printf '%.1f' "$HTTP_TIME_S") s")
    fi
    sleep 0.5
done
check "/healthz through nginx answers 200 after the kill (30 of 30)" test "$healthz_ok" -eq 30
slow_text=""
if [ "${#healthz_slow[@]}" -gt 0 ]; then
    slow_text="$(printf '; %s' "${healthz_slow[@]}")"
    slow_text=":${slow_text#;}"
fi
figure "after the kill: /healthz $healthz_ok of 30 answered 200 (one every 0.5 s), ${#healthz_slow[@]} took over 1 s$slow_text"

# Every session as it answers now, the ones never taught too.
declare -A AFTER_KILL=()
declare -A EPISODES_AFTER_KILL=()
declare -A PHASE_AFTER_KILL=()
for id in "${SESSION_IDS[@]}"; do
    token="${TOKEN_OF[$id]}"
    http GET "/api/sessions/$id" "" "$token"
    session_status="$HTTP_STATUS"
    PHASE_AFTER_KILL["$id"]="$(jq -r '.phase // empty' <<<"$HTTP_BODY" 2>/dev/null || true)"
    http GET "/api/sessions/$id/episodes" "" "$token"
    EPISODES_AFTER_KILL["$id"]="$(jq -r 'if type == "array" then [.[] | "\(.number):\(.mode):\(.status)"] | join(",") else empty end' <<<"$HTTP_BODY" 2>/dev/null || true)"
    AFTER_KILL["$id"]="GET session $session_status (phase ${PHASE_AFTER_KILL[$id]:-none}), GET episodes $HTTP_STATUS [${EPISODES_AFTER_KILL[$id]}], in ${HTTP_TIME_S} s"
    never_taught=", never taught"
    if [ -n "${IS_TAUGHT[$id]:-}" ]; then never_taught=""; fi
    figure "after the kill, session ${id:0:8} (made on ${CREATOR_OF[$id]}, served by ${INSTANCE_OF_SESSION[$id]}$never_taught): ${AFTER_KILL[$id]}"
done

# The checks, over the sessions that were taught: those on teachbot-2 must
# go on as they were; those of teachbot-1 are what the shared store is for,
# and must answer from teachbot-2 with the episodes they had.
survivors=0
survivors_ok=0
orphans=0
orphans_ok=0
for id in "${SESSIONS_AT_KILL[@]}"; do
    case "${INSTANCE_OF_SESSION[$id]}" in
        teachbot-2)
            survivors=$((survivors + 1))
            if [ "${PHASE_AFTER_KILL[$id]}" = learn ]; then survivors_ok=$((survivors_ok + 1)); fi
            ;;
        teachbot-1)
            orphans=$((orphans + 1))
            case "${EPISODES_AFTER_KILL[$id]}" in "1:trace:ended,2:learn:ended"*) orphans_ok=$((orphans_ok + 1)) ;; esac
            ;;
    esac
done
check "the sessions on teachbot-2 still answer, their episodes running ($survivors_ok of $survivors)" \
    test "$survivors_ok" -eq "$survivors"
check "the sessions of teachbot-1 answer from teachbot-2 with their episodes ($orphans_ok of $orphans)" \
    test "$orphans_ok" -eq "$orphans"

# New work after the kill goes to the surviving instance.
if new_session 100 && teach "${SESSION_IDS[-1]}"; then
    check "a session made after the kill is taught through nginx" true
else
    check "a session made after the kill is taught through nginx ($HTTP_STATUS $HTTP_BODY)" false
fi
figure "after the kill: the checks above took $(seconds_since "$kill_ns") s"

# The real-time episodes would run on until the teardown.
for id in "${SESSIONS_AT_KILL[@]}"; do
    if [ "${INSTANCE_OF_SESSION[$id]}" = teachbot-2 ]; then
        http POST "/api/sessions/$id/episodes/current/stop" "" "${TOKEN_OF[$id]}"
    fi
done

# The shared store itself: every session made, by either instance, and
# every episode, in the one database.
sessions_in_database="$(psql_on_network "$TEACHBOT_PG_PASSWORD" 'SELECT count(*) FROM sessions' 2>&1 || true)"
episodes_in_database="$(psql_on_network "$TEACHBOT_PG_PASSWORD" 'SELECT count(*) FROM episodes' 2>&1 || true)"
check "PostgreSQL holds every session made through nginx, by either instance ($sessions_in_database of ${#SESSION_IDS[@]})" \
    test "$sessions_in_database" = "${#SESSION_IDS[@]}"
figure "in PostgreSQL after the kill: $sessions_in_database sessions, $episodes_in_database episodes"

# An instance knows the sessions it found at its start and those it made
# since; restarted, teachbot-2 finds every session in the database. What
# teachbot-1's sessions answer then, asked of teachbot-2 directly, shows what
# the store kept of them.
survivor="$(container_of teachbot-2)"
address_of() { podman inspect --format '{{range .NetworkSettings.Networks}}{{.IPAddress}}{{end}}' "$1"; }
address_before="$(address_of "$survivor")"
restart_ns="$(date +%s%N)"
podman restart "$survivor" >/dev/null
require "teachbot-2 passes its health check again within 120 s of its restart" wait_until 120 healthy "$survivor"
address_after="$(address_of "$survivor")"
figure "teachbot-2 restarted: healthy after $(seconds_since "$restart_ns") s; its address $address_before before, $address_after after"
INSTANCE_OF_ADDRESS["$address_after:8080"]=teachbot-2

episodes_from() { # episodes_from CONTAINER ID: "N:MODE:STATUS,..." as that instance answers
    podman exec "$1" curl -sS --max-time 10 -H "authorization: Bearer ${TOKEN_OF[$2]}" \
        "http://127.0.0.1:8080/api/sessions/$2/episodes" |
        jq -r 'if type == "array" then [.[] | "\(.number):\(.mode):\(.status)"] | join(",") else .error.code end' 2>/dev/null || true
}
orphans_ok=0
for id in "${SESSIONS_AT_KILL[@]}"; do
    if [ "${INSTANCE_OF_SESSION[$id]}" = teachbot-1 ]; then
        episodes="$(episodes_from "$survivor" "$id")"
        figure "after teachbot-2's restart, session ${id:0:8} (was on teachbot-1), asked of teachbot-2: [$episodes]"
        case "$episodes" in "1:trace:ended,2:learn:ended"*) orphans_ok=$((orphans_ok + 1)) ;; esac
    fi
done
check "restarted, teachbot-2 serves the sessions of teachbot-1 from PostgreSQL ($orphans_ok of $orphans)" \
    test "$orphans_ok" -eq "$orphans"

# nginx resolved both names at its start and keeps those addresses, so the
# restarted teachbot-2 is out of its reach if its address changed; and a
# reload resolves every name again, teachbot-1's too, which no longer
# resolves while its container is down.
if podman exec "$NGINX_CONTAINER" nginx -s reload >"$WORK/reload.log" 2>&1; then
    figure "nginx reload with teachbot-1 down: succeeded"
else
    figure "nginx reload with teachbot-1 down: refused ($(grep -o 'host not found in upstream "[^"]*"' "$WORK/reload.log" | head -n 1 || tail -n 1 "$WORK/reload.log")); nginx runs on with its old addresses"
fi
if wait_until 10 healthz_through_nginx; then
    figure "through nginx after teachbot-2's restart, before teachbot-1 is back: /healthz answers"
else
    figure "through nginx after teachbot-2's restart, before teachbot-1 is back: /healthz does not answer (503)"
fi

# Back to two instances: teachbot-1 again (it loads every session at start),
# then nginx reloaded, and every session that was taught answers through
# nginx from whichever instance its id hashes to.
back_ns="$(date +%s%N)"
podman start "$KILLED_CONTAINER" >/dev/null
require "teachbot-1 passes its health check again within 120 s of its start" wait_until 120 healthy "$KILLED_CONTAINER"
INSTANCE_OF_ADDRESS["$(address_of "$KILLED_CONTAINER"):8080"]=teachbot-1
# nginx resolves the upstreams' names at the reload, so teachbot-1's must
# resolve again first. On this machine the network's DNS sometimes answers
# "not found" for up to a minute after a restarted container is back (seen:
# at once in some runs, 60 s in others), so the name is waited for, and the
# wait is a figure.
resolves_in_nginx() { podman exec "$NGINX_CONTAINER" getent hosts "$1"; }
check "teachbot-1's name resolves in nginx's container within 120 s of its start" \
    wait_until 120 resolves_in_nginx teachbot-1
figure "teachbot-1 back: its name resolves in nginx's container after $(seconds_since "$back_ns") s"
reload_nginx() { podman exec "$NGINX_CONTAINER" nginx -s reload; }
check "nginx reloads once teachbot-1 is back" reload_nginx
check "/healthz answers through nginx again" wait_until 30 healthz_through_nginx
figure "teachbot-1 back and nginx reloaded: $(seconds_since "$back_ns") s"
# A session teachbot-2 took over is still held there when nginx's hash
# sends its requests to teachbot-1 again: teachbot-1 answers 307 to its
# holder and notes that it is wanted, and the holder gives an idle session
# up at its next lease renewal (docs/operations.md, "Handback"). So each
# session is asked as a client told "retry in 2 s" would: again every 2 s
# while it answers 307, for up to 20 s.
sessions_back=0
declare -A ANSWER_BACK=()
for id in "${TAUGHT_SESSIONS[@]}"; do
    asked_ns="$(date +%s%N)"
    redirects=0
    http GET "/api/sessions/$id/episodes" "" "${TOKEN_OF[$id]}"
    while status_is 307 && [ "$redirects" -lt 10 ]; do
        redirects=$((redirects + 1))
        sleep 2
        http GET "/api/sessions/$id/episodes" "" "${TOKEN_OF[$id]}"
    done
    if [ "$redirects" -gt 0 ]; then
        figure "after the recovery, session ${id:0:8} (served by ${INSTANCE_OF_SESSION[$id]} before the kill): $redirects x 307, then $HTTP_STATUS, $(seconds_since "$asked_ns") s after it was first asked"
    fi
    if status_is 200; then
        ANSWER_BACK["$id"]="200 [$(jq -r '[.[] | "\(.number):\(.mode):\(.status)"] | join(",")' <<<"$HTTP_BODY" 2>/dev/null || true)]"
    else
        ANSWER_BACK["$id"]="$HTTP_STATUS $HTTP_BODY"
    fi
    case "${ANSWER_BACK[$id]}" in
        "200 [1:trace:ended,2:learn:ended"*) sessions_back=$((sessions_back + 1)) ;;
        *) figure "after the recovery, session ${id:0:8} (served by ${INSTANCE_OF_SESSION[$id]} before the kill): ${ANSWER_BACK[$id]}" ;;
    esac
done
check "with both instances back, every session taught answers through nginx with its episodes ($sessions_back of ${#TAUGHT_SESSIONS[@]})" \
    test "$sessions_back" -eq "${#TAUGHT_SESSIONS[@]}"
# The episode that ran on teachbot-1 at the kill, as the store kept it,
# asked through nginx (the session is back on teachbot-1 by now, so
# teachbot-2 would answer 307).
for id in "${SESSIONS_AT_KILL[@]}"; do
    if [ "${INSTANCE_OF_SESSION[$id]}" = teachbot-1 ]; then
        http GET "/api/sessions/$id/episodes" "" "${TOKEN_OF[$id]}"
        figure "session ${id:0:8}'s episode 3, running on teachbot-1 at the kill, asked through nginx after the recovery: $(
            jq -r '.[2] | "\(.status) after \(.steps) steps"' <<<"$HTTP_BODY" 2>/dev/null || printf '%s %s' "$HTTP_STATUS" "$HTTP_BODY")"
    fi
done

# ---------------------------------------------------------------------------
# 8. What nginx saw, and the figures.

read_access_log
for address in "${!INSTANCE_OF_ADDRESS[@]}"; do
    served="$(grep -c -F "upstream=\"$address\"" "$ACCESS_LOG" || true)"
    figure "nginx's access log: ${INSTANCE_OF_ADDRESS[$address]} ($address) answered $served requests alone"
done
retried="$(grep -c 'upstream="[^"]*, ' "$ACCESS_LOG" || true)"
figure "nginx's access log: $retried requests tried one instance, then the other"
check "no token or query string in nginx's access log" bash -c "! grep -q -e 'token' -e '?' '$ACCESS_LOG'"

statuses=""
for status in $(printf '%s\n' "${!REQUESTS_BY_STATUS[@]}" | sort); do
    statuses+=" $status: ${REQUESTS_BY_STATUS[$status]},"
done
figure "requests sent through nginx: $REQUESTS_SENT (by status:${statuses%,})"
figure "whole run: $(($(date +%s) - SCRIPT_START_S)) s"

printf '\n'
log "figures:"
for line in "${FIGURES[@]}"; do
    printf '  %s\n' "$line"
done
log "$CHECKS_PASSED checks passed, $CHECKS_FAILED failed"
for description in "${FAILED_CHECKS[@]}"; do
    printf '  failed: %s\n' "$description"
done
[ "$CHECKS_FAILED" -eq 0 ]
