# teachbot scaled out: two instances that share one PostgreSQL database,
# behind nginx with the shipped docker/nginx/teachbot.conf. From the
# repository's top folder, with the image built first (compose.yaml builds
# it; this file only names it):
#
#   docker build -f docker/Dockerfile -t teachbot .
#   TEACHBOT_PG_PASSWORD=$(openssl rand -hex 16) \
#     docker compose -f docker/compose.scale.yaml up -d
#
# then open http://127.0.0.1:8080/. On a machine without Docker,
# scripts/container-check.sh runs this file with podman-compose and checks
# it (docs/operations.md, "Containers, scaled out").
#
# The services are named teachbot-1 and teachbot-2 because those are the
# names docker/nginx/teachbot.conf gives its upstream servers: inside the
# compose network each service's name resolves to its container, so nginx
# mounts the shipped file unchanged.

# What both instances share. `command` is the flags after `teachbot serve`.
x-teachbot: &teachbot
  image: teachbot
  # Docker Compose waits for PostgreSQL's health check; podman-compose 1.0
  # reads only the order (scripts/container-check.sh waits itself).
  depends_on:
    postgres:
      condition: service_healthy
  # Both are passed on from the environment compose runs in, and left unset
  # when it has none. (Not `${TEACHBOT_ADMIN_KEY:-}`: podman-compose 1.0
  # does not substitute an empty default and passes the text on as it is.)
  environment:
    # Set before exposing the port beyond localhost: creating a session
    # then needs this key (header X-Admin-Key, or the page's key field).
    TEACHBOT_ADMIN_KEY:
    # Other origins whose pages may open the sockets, comma-separated.
    TEACHBOT_ALLOWED_ORIGINS:
  healthcheck:
    test: ["CMD", "curl", "-fsS", "http://127.0.0.1:8080/healthz"]
    interval: 15s
    timeout: 3s
    start_period: 20s
    retries: 3
  restart: unless-stopped
  stop_grace_period: 10s

services:
  postgres:
    image: docker.io/library/postgres:15-bookworm
    environment:
      POSTGRES_USER: teachbot
      POSTGRES_PASSWORD: ${TEACHBOT_PG_PASSWORD:?set TEACHBOT_PG_PASSWORD, the database password}
      POSTGRES_DB: teachbot
    # No port is published: only the instances, on the compose network,
    # reach the database.
    volumes:
      - postgres-data:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "--host=127.0.0.1", "--username=teachbot", "--dbname=teachbot"]
      interval: 5s
      timeout: 3s
      retries: 10
    restart: unless-stopped

  # --advertise-url is the URL the other instance reaches this one at: its
  # name as the owner of the sessions it runs, and where the other redirects
  # (307) requests for them.
  teachbot-1:
    <<: *teachbot
    command: ["--db", "postgres://teachbot:${TEACHBOT_PG_PASSWORD:?set TEACHBOT_PG_PASSWORD}@postgres:5432/teachbot",
              "--advertise-url", "http://teachbot-1:8080"]
    # The instance's working folder. With the database in PostgreSQL nothing
    # is kept here but what the server caches.
    volumes:
      - teachbot-1-data:/data

  teachbot-2:
    <<: *teachbot
    command: ["--db", "postgres://teachbot:${TEACHBOT_PG_PASSWORD:?set TEACHBOT_PG_PASSWORD}@postgres:5432/teachbot",
              "--advertise-url", "http://teachbot-2:8080"]
    volumes:
      - teachbot-2-data:/data

  nginx:
    image: docker.io/library/nginx:1.22
    # nginx resolves its upstreams' names at start, so it starts after them.
    depends_on:
      teachbot-1:
        condition: service_healthy
      teachbot-2:
        condition: service_healthy
    ports:
      - "127.0.0.1:${TEACHBOT_SCALE_PORT:-8080}:8080"
    volumes:
      - ./nginx/teachbot.conf:/etc/nginx/conf.d/teachbot.conf:ro
    restart: unless-stopped

volumes:
  postgres-data:
  teachbot-1-data:
  teachbot-2-data:
