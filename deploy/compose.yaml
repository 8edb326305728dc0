# arcball-render for a team, as the cluster bed runs it (tests/cluster/bed.py): PostgreSQL, an
# S3 gateway (versitygw over a volume), a Dask scheduler, two API nodes and two workers.
# Untested here: no container engine runs on the development machines (see the README).
#
#   docker compose -f deploy/compose.yaml up --build
#   docker compose -f deploy/compose.yaml exec api-1 arcball-render token create ops --admin
#
# Put a load balancer in front of api-1 and api-2 that routes by GET /readyz.

x-store-env: &store-env
  AWS_ENDPOINT_URL: http://store:7070
  AWS_ACCESS_KEY_ID: ${ARCBALL_S3_KEY:-arcball}
  AWS_SECRET_ACCESS_KEY: ${ARCBALL_S3_SECRET:-change-me-please}
  AWS_DEFAULT_REGION: us-east-1

x-api: &api
  build: ..
  image: arcball-render
  restart: unless-stopped
  depends_on: [db, store, scheduler]
  environment:
    <<: *store-env
    PGPASSWORD: ${ARCBALL_DB_PASSWORD:-change-me-please}
  healthcheck:
    test: ["CMD", "python", "-c", "import urllib.request as u; u.urlopen('http://localhost:8000/healthz')"]
    interval: 10s

x-worker: &worker
  image: arcball-render
  # A Dask worker ends when its scheduler goes away: it is started again to rejoin.
  restart: unless-stopped
  depends_on: [scheduler, store]
  environment:
    <<: *store-env
  command: [
    "dask", "worker", "tcp://scheduler:8786", "--nthreads", "1", "--nworkers", "1",
    "--no-dashboard", "--dashboard-address", ":0", "--local-directory", "/tmp/dask",
    "--preload", "service.jobs.worker_setup",
  ]

services:
  db:
    image: postgres:15
    environment:
      POSTGRES_USER: arcball
      POSTGRES_PASSWORD: ${ARCBALL_DB_PASSWORD:-change-me-please}
      POSTGRES_DB: arcball
    volumes: [db:/var/lib/postgresql/data]

  store:
    image: versity/versitygw:v1.8.0
    command: [
      "--access", "${ARCBALL_S3_KEY:-arcball}", "--secret", "${ARCBALL_S3_SECRET:-change-me-please}",
      "--port", ":7070", "posix", "--nometa", "/buckets",
    ]
    volumes: [buckets:/buckets]

  # The bucket is a folder of the gateway's: made once, before anything writes to it.
  bucket:
    image: busybox
    command: ["mkdir", "-p", "/buckets/arcball"]
    volumes: [buckets:/buckets]

  scheduler:
    image: arcball-render
    command: ["dask", "scheduler", "--port", "8786", "--no-dashboard", "--dashboard-address", ":8787"]

  api-1:
    <<: *api
    command: [
      "arcball-render", "serve", "--host", "0.0.0.0", "--port", "8000", "--data-dir", "/data",
      "--database", "postgresql://arcball@db:5432/arcball", "--store", "s3://arcball/bed",
      "--scheduler", "tcp://scheduler:8786", "--node", "api-1", "--auth", "required",
    ]
    ports: ["8001:8000"]

  api-2:
    <<: *api
    command: [
      "arcball-render", "serve", "--host", "0.0.0.0", "--port", "8000", "--data-dir", "/data",
      "--database", "postgresql://arcball@db:5432/arcball", "--store", "s3://arcball/bed",
      "--scheduler", "tcp://scheduler:8786", "--node", "api-2", "--auth", "required",
    ]
    ports: ["8002:8000"]

  worker-1: *worker
  worker-2: *worker

volumes:
  db:
  buckets:
