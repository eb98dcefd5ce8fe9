# reachplan: the planning service, built-in robots included.
#   docker build -t reachplan .
#   docker run -p 8000:8000 -v reachplan-data:/data reachplan
# Settings are environment variables (REACHPLAN_WORKERS, REACHPLAN_JOB_TIMEOUT_S, ...; see
# service/settings.py). Every package version is pinned by constraints.txt.
FROM python:3.11.11-slim-bookworm

# NUMBA_CACHE_DIR: the compiled kernels, made by the install step and readable (and, for a
# different CPU, rewritable) by the service's user; the installed package itself is not.
ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    NUMBA_CACHE_DIR=/opt/reachplan-cache/numba

WORKDIR /src
COPY pyproject.toml constraints.txt README.md ./
COPY core ./core
COPY robots ./robots
COPY service ./service
COPY scripts/install-service ./scripts/install-service
RUN ./scripts/install-service /opt/reachplan /src

RUN useradd --system --uid 10001 --home-dir /data --shell /usr/sbin/nologin reachplan \
    && mkdir -p /data /opt/reachplan-cache \
    && chown reachplan /data \
    && chown -R reachplan /opt/reachplan-cache
USER 10001
WORKDIR /data

ENV PATH=/opt/reachplan/bin:$PATH \
    REACHPLAN_HOST=0.0.0.0 \
    REACHPLAN_PORT=8000 \
    REACHPLAN_WORKERS=2 \
    REACHPLAN_DATA_DIR=/data
VOLUME ["/data"]
EXPOSE 8000

HEALTHCHECK --interval=15s --timeout=5s --start-period=60s --retries=3 \
    CMD ["python", "-c", "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:' + os.environ['REACHPLAN_PORT'] + '/healthz', timeout=4)"]

# SIGTERM: in-flight requests finish (up to the job limit), then the workers stop.
STOPSIGNAL SIGTERM
CMD ["reachplan", "serve"]
