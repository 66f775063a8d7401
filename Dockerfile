# teleop-live: the live lab (simulation + viser dashboard) in one container.
#   docker build -t teleop-live .
#   docker run --rm -p 8080:8080 teleop-live        # then open http://127.0.0.1:8080
# Inside the container the dashboard binds 0.0.0.0 so the published port reaches it; the
# simulation's Zenoh peer still listens on the container's loopback (tcp/127.0.0.1:7447).
# To reach it from outside, run the halves separately with a routed config
# (web_config/zenoh/router.json5) and publish 7447.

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
ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1
COPY --from=wheel /dist /dist
RUN pip install /dist/teleop_live-*.whl && rm -rf /dist
WORKDIR /work

EXPOSE 8080 7447
CMD ["teleop-live", "serve", "--host", "0.0.0.0"]
