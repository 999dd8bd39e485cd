# Stealthnav on several processes: PostgreSQL, Redis, two API processes behind nginx.
#
#   STEALTHNAV_ADMIN_TOKEN=$(openssl rand -hex 24) docker compose up --build
#   open http://127.0.0.1:8080
#
# Every API process runs the image's entry point with the same settings; each keeps a data
# dir of its own (caches it rebuilds); what they share lives in PostgreSQL and Redis. The
# admin token is given, so that every process accepts the same one. The API processes are
# reached only through the proxy; Prometheus scrapes each of them at /api/metrics.
x-api: &api
  build: .
  image: stealthnav:latest
  command: ["serve", "--host", "0.0.0.0", "--port", "8000", "--data-dir", "/data"]
  environment:
    DATABASE_URL: postgresql+psycopg://postgres@db:5432/stealthnav
    REDIS_URL: redis://redis:6379/0
    STEALTHNAV_ADMIN_TOKEN: ${STEALTHNAV_ADMIN_TOKEN:?set STEALTHNAV_ADMIN_TOKEN, the admin token every process shares}
    STEALTHNAV_LOG_FORMAT: json
  depends_on:
    db:
      condition: service_healthy
    redis:
      condition: service_healthy
  restart: unless-stopped

services:
  db:
    image: postgres:15
    environment:
      POSTGRES_DB: stealthnav
      POSTGRES_HOST_AUTH_METHOD: trust
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "postgres", "-d", "stealthnav"]
      interval: 5s
      retries: 20
    restart: unless-stopped
  redis:
    image: redis:7-alpine
    command: ["redis-server", "--save", "", "--appendonly", "no"]
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      retries: 20
    restart: unless-stopped
  api1:
    <<: *api
    volumes:
      - api1data:/data
  api2:
    <<: *api
    volumes:
      - api2data:/data
  proxy:
    image: nginx:1.27-alpine
    volumes:
      - ./deploy/nginx.conf:/etc/nginx/conf.d/default.conf:ro
      # Where the API processes are and where the proxy listens (deploy/nginx.conf includes both).
      - ./deploy/nginx.d:/etc/nginx/stealthnav:ro
    ports:
      - "127.0.0.1:8080:80"
    depends_on: [api1, api2]
    restart: unless-stopped

volumes:
  pgdata:
  api1data:
  api2data:
