# Stealthnav's image: the wheel (pages and migrations inside) on a slim Python, run as a user
# of its own. `docker build -t stealthnav .` (or `make image`); docker-compose.yml runs it.

# -- the wheel, built from the sources .dockerignore lets in
FROM python:3.11-slim AS wheel
WORKDIR /src
COPY pyproject.toml setup.py README.md ./
COPY backend backend
COPY viewer viewer
COPY frontend frontend
COPY migrations migrations
RUN pip wheel --no-cache-dir --no-deps --wheel-dir /dist .

# -- the service
FROM python:3.11-slim
ENV PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    STEALTHNAV_DATA_DIR=/data \
    NUMBA_CACHE_DIR=/home/stealthnav/.cache/numba \
    MPLCONFIGDIR=/home/stealthnav/.cache/matplotlib
COPY --from=wheel /dist/ /tmp/dist/
RUN pip install /tmp/dist/stealthnav-*.whl \
    && rm -rf /tmp/dist \
    && useradd --system --uid 10001 --create-home --home-dir /home/stealthnav \
       --shell /usr/sbin/nologin stealthnav \
    && mkdir -p /data \
    && chown stealthnav:stealthnav /data
USER stealthnav
WORKDIR /home/stealthnav
# The data dir: the SQLite file when DATABASE_URL is unset, scene files, caches, the admin token.
VOLUME ["/data"]
EXPOSE 8000
# The demo world and the compiled planner are made at the first start: give it time.
HEALTHCHECK --interval=15s --timeout=5s --start-period=180s --retries=3 \
    CMD ["python", "-c", "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/api/health', timeout=4).status != 200)"]
ENTRYPOINT ["stealthnav"]
CMD ["serve", "--host", "0.0.0.0", "--port", "8000", "--data-dir", "/data"]
