#!/bin/sh
# The part of the official postgres image's entrypoint that
# docker/compose.scale.yaml relies on. Started as root, it gives the data
# folder to the postgres user and runs itself again as that user. An empty
# $PGDATA is initialised with the superuser POSTGRES_USER (default postgres)
# whose password is POSTGRES_PASSWORD (required), and the database
# POSTGRES_DB (default: the user's name). Every TCP connection then needs
# the password (scram-sha-256), from localhost too; only the container's
# own Unix socket is trusted, as in the official image. Any other command
# than `postgres ...` is run as it is.
set -eu

if [ "${1:-}" != postgres ]; then
    exec "$@"
fi

if [ "$(id -u)" = 0 ]; then
    mkdir -p "$PGDATA" /var/run/postgresql
    chown postgres:postgres "$PGDATA" /var/run/postgresql
    chmod 700 "$PGDATA"
    exec setpriv --reuid=postgres --regid=postgres --init-groups "$0" "$@"
fi

if [ ! -s "$PGDATA/PG_VERSION" ]; then
    if [ -z "${POSTGRES_PASSWORD:-}" ]; then
        echo "docker-entrypoint.sh: POSTGRES_PASSWORD is required to initialise $PGDATA" >&2
        exit 1
    fi
    user="${POSTGRES_USER:-postgres}"
    database="${POSTGRES_DB:-$user}"
    password_file="$(mktemp)"
    printf '%s\n' "$POSTGRES_PASSWORD" > "$password_file"
    initdb --pgdata="$PGDATA" --username="$user" --pwfile="$password_file" \
           --encoding=UTF8 --locale=C.UTF-8 \
           --auth-local=trust --auth-host=scram-sha-256
    rm -f "$password_file"
    printf "listen_addresses = '*'\n" >> "$PGDATA/postgresql.conf"
    # Connections from other containers arrive from the network's addresses,
    # which initdb's pg_hba.conf (localhost only) does not name.
    printf 'host all all all scram-sha-256\n' >> "$PGDATA/pg_hba.conf"
    if [ "$database" != postgres ]; then
        # A server on the socket only, so no client reaches it half made.
        pg_ctl --pgdata="$PGDATA" --wait --options="-c listen_addresses=''" start
        psql --set=ON_ERROR_STOP=1 --username="$user" --dbname=postgres \
             --set=database="$database" <<'SQL'
CREATE DATABASE :"database";
SQL
        pg_ctl --pgdata="$PGDATA" --wait --mode=fast stop
    fi
    echo "docker-entrypoint.sh: initialised $PGDATA (user $user, database $database)"
fi

exec "$@"
