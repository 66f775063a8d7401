# teleop-live: the live lab (simulation + viser dashboard) in one container.
#   docker build -t teleop-live .
#   docker run --rm -p 8080:8080 teleop-live        # then open http://127.0.0.1:8080
# Inside the container the dashboard binds 0.0.0.0 so the published port reaches it; the
# simulation's Zenoh peer still listens on the container's loopback (tcp/127.0.0.1:7447).
# To reach it from outside, run the halves separately with a routed config
# (web_config/zenoh/router.json5) and publish 7447.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1

WORKDIR /app
COPY . /app
# Editable on purpose: the package reads web_config/ (presets, Zenoh configs) and urdf/ from
# the tree next to it (teleop_live/scenario.py, teleop_live/live/bus.py); a plain
# `pip install .` would copy teleop_live/ alone into site-packages and lose them.
RUN pip install -e .

EXPOSE 8080 7447
CMD ["teleop-live", "serve", "--host", "0.0.0.0"]
