# One image for every swarm process: router, supervisor, agent and dashboard.
# Build from the repository root:  podman build -f deploy/Dockerfile -t localhost/swarm:latest .
# The base image is made locally by deploy/build-base-image.sh (no registry is needed); with a
# registry, `--build-arg BASE=docker.io/library/python:3.11-slim-bookworm` works as well.
ARG BASE=localhost/swarm-base:bookworm
FROM ${BASE}
WORKDIR /opt/swarm
COPY pyproject.toml README.md ./
COPY swarm ./swarm
COPY agents ./agents
COPY deploy ./deploy
RUN python3 -m venv /opt/venv && /opt/venv/bin/pip install --no-cache-dir -q . \
    && mkdir -p /data
ENV PATH=/opt/venv/bin:$PATH PYTHONUNBUFFERED=1
# Agents and tools connect to the router as clients; see deploy/zenoh/*.json5.
ENV SWARM_ZENOH_CONFIG=/opt/swarm/deploy/zenoh/client.json5
ENTRYPOINT ["swarm"]
CMD ["--help"]
