# teleop-live: the live lab (simulation + viser dashboard) in one container (docs/docker.md).
#   docker build -t teleop-live .                   # or: podman build -t teleop-live .
#   docker run --rm -p 8080:8080 teleop-live        # then open http://127.0.0.1:8080
# Inside the container the dashboard binds 0.0.0.0 so the published port reaches it; the
# simulation's Zenoh peer still listens on the container's loopback (tcp/127.0.0.1:7447).
# The split deployment (a router, the two nodes, the dashboard) runs from this same image,
# one container each, with other commands: docs/docker.md. It runs as the user `teleop`
# (uid 10001), not root. .ci/image_check.py builds this file unedited but for its FROM lines
# and runs what it makes.

# Stage 1: build the wheel. It carries urdf/ and web_config/ inside the package
# (teleop_live.urdf, teleop_live.web_config; see pyproject.toml), so nothing is read from
# the source tree at run time.
FROM python:3.11-slim AS wheel
ENV PIP_NO_CACHE_DIR=1
WORKDIR /src
COPY pyproject.toml README.md ./
COPY teleop_live ./teleop_live
COPY urdf ./urdf
COPY web_config ./web_config
RUN pip wheel --no-deps -w /dist .

# Stage 2: install the wheel, not editable; no source tree in the image.
FROM python:3.11-slim
# What the dependencies' wheels load from the system and a slim base lacks: pinocchio's
# wheel (the `pin` package) links the system's OpenMP runtime, libgomp.so.1.
RUN apt-get update \
    && apt-get install -y --no-install-recommends libgomp1 \
    && rm -rf /var/lib/apt/lists/*
ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1
COPY --from=wheel /dist /dist
RUN pip install /dist/teleop_live-*.whl && rm -rf /dist

# A user of its own; the installed package (root's) stays read-only to it. numba would
# keep its compile cache beside the package's sources, which this user cannot write, so the
# cache goes to a folder of the user's (NUMBA_CACHE_DIR), warmed here for the default law:
# a container starts compiled instead of compiling for ~40 s of CPU on its first run. (A
# host whose CPU differs from the build's compiles again, in the background, as on a cold
# cache.) Give `docker run --user` another uid only with a writable NUMBA_CACHE_DIR.
RUN useradd --create-home --uid 10001 --user-group --shell /bin/sh teleop
ENV HOME=/home/teleop \
    NUMBA_CACHE_DIR=/home/teleop/.cache/numba
USER teleop
WORKDIR /home/teleop
RUN python -m teleop_live.engine.kernel proposed

# The dashboard's page answers: what `docker ps` shows as healthy (no curl in a slim base).
HEALTHCHECK --interval=30s --timeout=5s --start-period=60s --retries=3 \
    CMD ["python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8080/', timeout=4)"]

EXPOSE 8080 7447
CMD ["teleop-live", "serve", "--host", "0.0.0.0"]
