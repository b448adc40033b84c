# teachbot with its database on a named volume and Vosk models mounted
# read-only. From the repository's top folder:
#
#   docker compose -f docker/compose.yaml up --build
#
# then open http://127.0.0.1:8080/. English is served by PocketSphinx and
# Korean by the model built into the image. To add Spanish (or any language
# with a vocabulary), unpack a Vosk model from https://alphacephei.com/vosk/models
# into docker/models/ and uncomment the command below.
services:
  teachbot:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: teachbot
    ports:
      - "127.0.0.1:8080:8080"
    # Both are passed on from the environment compose runs in, and left
    # unset when it has none. (Not `${TEACHBOT_ADMIN_KEY:-}`: podman-compose
    # 1.0 does not substitute an empty default and would pass that text on
    # as the admin key.)
    environment:
      # Set before exposing the port beyond localhost: creating a session
      # then needs this key (header X-Admin-Key, or the page's key field).
      TEACHBOT_ADMIN_KEY:
      # Other origins whose pages may open the sockets, comma-separated.
      TEACHBOT_ALLOWED_ORIGINS:
    # command: ["--vosk-model", "es=/models/vosk-model-small-es-0.42"]
    volumes:
      - teachbot-data:/data
      - ./models:/models:ro
    healthcheck:
      test: ["CMD", "curl", "-fsS", "http://127.0.0.1:8080/healthz"]
      interval: 15s
      timeout: 3s
      start_period: 20s
      retries: 3
    restart: unless-stopped
    stop_grace_period: 10s

volumes:
  teachbot-data:
