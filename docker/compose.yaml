# exemplar on PostgreSQL + pgvector: two API replicas, two job workers, the embedded LLM server
# and the database with its data in a named volume. docker/smoke.sh builds the images and runs
# the whole stack once (README, "Containers"). By hand, from the repository root:
#
#   make image                                     # or: docker build -f docker/Dockerfile -t exemplar .
#   export EXEMPLAR_DB_PASSWORD=$(openssl rand -hex 16)
#   docker compose -f docker/compose.yaml up -d    # podman: podman-compose -f docker/compose.yaml up -d
#
# Secrets come from the environment only: EXEMPLAR_DB_PASSWORD (required), EXEMPLAR_LLM_API_KEY.
# Another LLM: EXEMPLAR_LLM_BASE_URL=https://host/v1 (with EXEMPLAR_LLM_MODEL) and leave the
# `llm` service out: `up -d db api worker`.
# The API replicas answer on this project's network as http://api:8000 (the service name
# resolves to both); no host port is published, since two replicas cannot share one. Put a
# proxy on the network, or publish one with a single replica (`--scale api=1` and a `ports:`
# override).
#
# Traces (optional): the `tracing` profile adds Jaeger, and OTEL_EXPORTER_OTLP_ENDPOINT turns
# the API's and the workers' OpenTelemetry export on (unset: off, nothing set up). One command,
# then open http://127.0.0.1:16686 (service exemplar-api; a /v1/solve's trace holds its job):
#
#   OTEL_EXPORTER_OTLP_ENDPOINT=http://jaeger:4318 docker compose -f docker/compose.yaml --profile tracing up -d
#
# Any other OTLP/HTTP collector (Tempo, an OpenTelemetry Collector, Phoenix, Langfuse) works the
# same way: point OTEL_EXPORTER_OTLP_ENDPOINT (and OTEL_EXPORTER_OTLP_HEADERS) at it.
name: exemplar

x-podman:
  in_pod: false  # podman-compose: each container its own network namespace (both APIs use :8000)

x-app: &app
  image: ${EXEMPLAR_IMAGE:-exemplar:latest}
  environment:
    EXEMPLAR_DATABASE_URL: postgresql+psycopg://exemplar:${EXEMPLAR_DB_PASSWORD:?set EXEMPLAR_DB_PASSWORD}@db:5432/exemplar
    EXEMPLAR_LLM_BASE_URL: ${EXEMPLAR_LLM_BASE_URL:-http://llm:8080/v1}
    EXEMPLAR_LLM_MODEL: ${EXEMPLAR_LLM_MODEL:-gemma-3-270m}
    EXEMPLAR_LLM_API_KEY: ${EXEMPLAR_LLM_API_KEY:-}
    EXEMPLAR_LLM_DIALECT: ${EXEMPLAR_LLM_DIALECT:-}
    EXEMPLAR_LLM_MAX_CONCURRENCY: ${EXEMPLAR_LLM_MAX_CONCURRENCY:-2}
    EXEMPLAR_SANDBOX_ISOLATION: ${EXEMPLAR_SANDBOX_ISOLATION:-auto}
    EXEMPLAR_WORKER_SHUTDOWN_GRACE_S: ${EXEMPLAR_WORKER_SHUTDOWN_GRACE_S:-10}
    EXEMPLAR_JOB_RETENTION_DAYS: ${EXEMPLAR_JOB_RETENTION_DAYS:-30}
    EXEMPLAR_JOB_RETRY_BACKOFF_S: ${EXEMPLAR_JOB_RETRY_BACKOFF_S:-5}
    OTEL_EXPORTER_OTLP_ENDPOINT: ${OTEL_EXPORTER_OTLP_ENDPOINT:-}
    OTEL_TRACES_SAMPLER: ${OTEL_TRACES_SAMPLER:-parentbased_always_on}
    OTEL_PYTHON_FASTAPI_EXCLUDED_URLS: ${OTEL_PYTHON_FASTAPI_EXCLUDED_URLS:-healthz,readyz,metrics}
  # The sandbox's bubblewrap mounts a fresh /proc for its own PID namespace; the kernel allows
  # that only where the container's /proc is not partly masked. This unmasks /proc (no
  # capability, no --privileged; the service runs as a non-root user). podman also takes the
  # narrower unmask=/proc/* (docker/smoke.sh uses it). Docker's default seccomp profile also
  # refuses the user namespaces bubblewrap makes: /readyz's sandbox check says what happened.
  security_opt:
    - ${EXEMPLAR_PROC_SECURITY_OPT:-systempaths=unconfined}
  depends_on:
    db:
      condition: service_healthy
  restart: unless-stopped

services:
  db:
    # Elsewhere the published pgvector image; here (no registry) docker/db/Dockerfile's build.
    image: ${EXEMPLAR_DB_IMAGE:-pgvector/pgvector:pg16}
    environment:
      POSTGRES_USER: exemplar
      POSTGRES_DB: exemplar
      POSTGRES_PASSWORD: ${EXEMPLAR_DB_PASSWORD:?set EXEMPLAR_DB_PASSWORD}
    volumes:
      - db-data:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -h 127.0.0.1 -U exemplar -d exemplar"]
      interval: 5s
      timeout: 5s
      retries: 12
      start_period: 30s
    stop_grace_period: 60s
    restart: unless-stopped

  llm:
    image: ${EXEMPLAR_IMAGE:-exemplar:latest}
    command: ["llm-server", "--host", "0.0.0.0", "--port", "8080"]
    environment:
      EXEMPLAR_LLM_EMBEDDED_THREADS: ${EXEMPLAR_LLM_EMBEDDED_THREADS:-2}
    expose: ["8080"]
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8080/v1/models', timeout=4)"]
      interval: 10s
      timeout: 5s
      retries: 12
      start_period: 120s
    restart: unless-stopped

  api:
    <<: *app
    command: ["serve"]
    deploy:
      mode: replicated
      replicas: 2
    expose: ["8000"]
    # The image's HEALTHCHECK: GET /readyz (database, embedder, LLM, sandbox).
    stop_grace_period: 30s

  worker:
    <<: *app
    command: ["worker"]
    deploy:
      mode: replicated
      replicas: 2
    healthcheck:
      disable: true  # no HTTP port; the API's /readyz lists the workers seen lately
    # SIGTERM: running jobs get EXEMPLAR_WORKER_SHUTDOWN_GRACE_S to finish, then go back to the
    # queue for another worker; the stop timeout leaves room for both.
    stop_grace_period: 30s

  jaeger:
    # Only with `--profile tracing`: receives OTLP on 4318 (HTTP) and 4317 (gRPC), keeps traces
    # in memory, serves its UI on the host's 127.0.0.1:16686.
    profiles: ["tracing"]
    image: ${EXEMPLAR_JAEGER_IMAGE:-jaegertracing/jaeger:2.13.0}
    command: ["--set", "receivers.otlp.protocols.http.endpoint=0.0.0.0:4318",
              "--set", "receivers.otlp.protocols.grpc.endpoint=0.0.0.0:4317"]
    expose: ["4317", "4318"]
    ports: ["127.0.0.1:16686:16686"]
    restart: unless-stopped

volumes:
  db-data:
