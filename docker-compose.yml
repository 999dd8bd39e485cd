# Stealthnav with PostgreSQL: several API processes share one database.
services:
  db:
    image: postgres:15
    environment:
      POSTGRES_DB: stealthnav
      POSTGRES_HOST_AUTH_METHOD: trust
    volumes:
      - pgdata:/var/lib/postgresql/data
  api:
    build: .
    command: stealthnav serve --host 0.0.0.0 --port 8000 --data-dir /data
    environment:
      DATABASE_URL: postgresql+psycopg://postgres@db:5432/stealthnav
    ports:
      - "127.0.0.1:8000:8000"
    volumes:
      - appdata:/data
    depends_on: [db]
volumes:
  pgdata:
  appdata:
