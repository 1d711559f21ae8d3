# swarm on containers: a Zenoh router, the supervisor, six robot agents and the dashboard.
# Works with Docker Compose and podman-compose alike (see README "Deploy").
#   podman build -f deploy/Dockerfile -t localhost/swarm:latest .     (after deploy/build-base-image.sh)
#   podman-compose -f deploy/docker-compose.yml up -d                   (or: docker compose ...)
# To change N, edit the scenario (SWARM_SCENARIO, default the 6-robot demo) and keep one agent
# service per robot id 1..N: copy an agent block and change its service name and SWARM_ID.
# Ports are published on 127.0.0.1 only: the router (17447) and the web viewer (9090, 9876).

x-swarm: &swarm
  image: localhost/swarm:latest
  init: true
  restart: on-failure
  environment: &env
    SWARM_ZENOH_CONFIG: /opt/swarm/deploy/zenoh/client.json5
    SWARM_CONNECT: tcp/router:7447
    SWARM_FORMATION: demo
    SWARM_SCENARIO: demo-switching
  depends_on:
    - router

services:
  router:
    image: localhost/swarm:latest
    init: true
    restart: on-failure
    command: ["router", "--zenoh-config", "/opt/swarm/deploy/zenoh/router.json5"]
    environment:
      SWARM_ZENOH_CONFIG: ""
    ports:
      - "127.0.0.1:17447:7447"
    healthcheck:
      test: "python3 -c \"import socket; socket.create_connection(('127.0.0.1', 7447), 1)\""
      interval: 2s
      timeout: 2s
      retries: 15

  supervisor:
    <<: *swarm
    command: ["supervisor", "--mode", "realtime", "--duration", "${SWARM_DURATION:-120}", "--out", "/data/run",
              "--join-timeout", "120"]
    volumes:
      - swarm-data:/data

  dashboard:
    <<: *swarm
    command: ["dashboard", "--serve", "--bind", "0.0.0.0", "--save", "/data/dashboard.rrd"]
    ports:
      - "127.0.0.1:9090:9090"
      - "127.0.0.1:9876:9876"
    volumes:
      - swarm-data:/data

  agent-1:
    <<: *swarm
    command: ["agent"]
    environment: {<<: *env, SWARM_ID: "1"}
  agent-2:
    <<: *swarm
    command: ["agent"]
    environment: {<<: *env, SWARM_ID: "2"}
  agent-3:
    <<: *swarm
    command: ["agent"]
    environment: {<<: *env, SWARM_ID: "3"}
  agent-4:
    <<: *swarm
    command: ["agent"]
    environment: {<<: *env, SWARM_ID: "4"}
  agent-5:
    <<: *swarm
    command: ["agent"]
    environment: {<<: *env, SWARM_ID: "5"}
  agent-6:
    <<: *swarm
    command: ["agent"]
    environment: {<<: *env, SWARM_ID: "6"}

volumes:
  swarm-data: {}
