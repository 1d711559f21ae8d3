# One image for every swarm process: router, supervisor, agent and dashboard.
# Build from the repository root:  podman build -f deploy/Dockerfile -t localhost/swarm:latest .
# The base image is made locally by deploy/build-base-image.sh (no registry is needed); with a
# registry, `--build-arg BASE=docker.io/library/python:3.11-slim-bookworm` works as well.
ARG BASE=localhost/swarm-base:bookworm
FROM ${BASE}
WORKDIR /opt/swarm
# The dependencies first, in a layer of their own: it depends on pyproject.toml alone, so a change
# to the code rebuilds only the small layer below (seconds instead of minutes).
COPY pyproject.toml README.md ./
RUN python3 -m venv /opt/venv \
    && /opt/venv/bin/python -c "import tomllib; print(*tomllib.load(open('pyproject.toml', 'rb'))['project']['dependencies'], sep='\n')" > /tmp/requirements.txt \
    && /opt/venv/bin/pip install --no-cache-dir -q -r /tmp/requirements.txt
COPY swarm ./swarm
COPY agents ./agents
COPY deploy ./deploy
RUN /opt/venv/bin/pip install --no-cache-dir -q --no-deps . && mkdir -p /data
ENV PATH=/opt/venv/bin:$PATH PYTHONUNBUFFERED=1
# Agents and tools connect to the router as clients; see deploy/zenoh/*.json5.
ENV SWARM_ZENOH_CONFIG=/opt/swarm/deploy/zenoh/client.json5
ENTRYPOINT ["swarm"]
CMD ["--help"]
