# The four DoReMi services (docs/design.md "Backends"). `docker compose up` starts them; the orchestrator waits
# until the planner, detector and sim report ready. Choose backends with env variables, e.g.
#   PLANNER_BACKEND=hf PLANNER_HF_MODEL=lmsys/vicuna-13b-v1.5 DETECTOR_BACKEND=blip2 docker compose up
#   PLANNER_BACKEND=symbolic docker compose up   # the rule planner the default hf adapter was trained on
# Ports, commands and variables here must agree with the Settings classes
# (tests/foundation/test_compose.py checks that).
#
# Security (docs/design.md "Security"): only the orchestrator is published, on 127.0.0.1 unless
# DOREMI_PUBLISH_HOST says otherwise; the planner, detector and sim sit on an internal network.
# Tokens come from two secret files (never committed; scripts/make-secrets.sh writes fresh ones):
#   secrets/orchestrator_tokens  the task API's clients, 'client:token' a line (ORCH_TOKENS_FILE)
#   secrets/service_tokens       'orchestrator:token': the services accept it, the orchestrator sends it
name: doremi

x-image: &image
  build:
    context: .
    dockerfile: docker/Dockerfile
  image: doremi-service:0.1.0
  restart: unless-stopped

services:
  planner:
    <<: *image
    command: ["python", "-m", "services.common.serve", "services.planner.main:app_factory"]
    environment:
      PLANNER_HOST: 0.0.0.0
      PLANNER_PORT: "8101"
      PLANNER_TOKENS_FILE: /run/secrets/service_tokens
      PLANNER_TRUSTED_HOSTS: planner,127.0.0.1
      PLANNER_BACKEND: ${PLANNER_BACKEND:-hf}
      PLANNER_HF_CACHE_DIR: /cache/planner
      PLANNER_THREADS: ${PLANNER_THREADS:-1}
    networks: [internal]
    secrets: [service_tokens]
    volumes:
      - model-cache:/cache
    healthcheck:
      test: ["CMD", "python", "-c", "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:8101/readyz').status != 200)"]
      interval: 5s
      timeout: 3s
      retries: 60
      start_period: 30s
    # On a GPU host, give the planner a GPU (hf backend with a 13B model):
    # deploy:
    #   resources:
    #     reservations:
    #       devices:
    #         - driver: nvidia
    #           count: 1
    #           capabilities: [gpu]

  detector: &detector
    <<: *image
    command: ["python", "-m", "services.common.serve", "services.detector.main:app_factory"]
    environment: &detector-env
      DETECTOR_HOST: 0.0.0.0
      DETECTOR_PORT: "8102"
      DETECTOR_TOKENS_FILE: /run/secrets/service_tokens
      DETECTOR_TRUSTED_HOSTS: detector,127.0.0.1
      DETECTOR_BACKEND: ${DETECTOR_BACKEND:-compact}
      DETECTOR_THREADS: ${DETECTOR_THREADS:-1}
    networks: [internal]
    secrets: [service_tokens]
    volumes:
      - model-cache:/cache
    healthcheck:
      test: ["CMD", "python", "-c", "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:8102/readyz').status != 200)"]
      interval: 5s
      timeout: 3s
      retries: 60
      start_period: 30s
    # On a GPU host, give the detector a GPU (blip2 backend):
    # deploy:
    #   resources:
    #     reservations:
    #       devices:
    #         - driver: nvidia
    #           count: 1
    #           capabilities: [gpu]

  # A second replica of the detector (same image and settings, no published port): the orchestrator
  # spreads the monitors' requests over the healthy ones (ORCH_DETECTOR_URL lists both). Add more the same way.
  detector-2:
    <<: *detector
    environment:
      <<: *detector-env
      DETECTOR_TRUSTED_HOSTS: detector-2,127.0.0.1
    ports: []

  sim:
    <<: *image
    command: ["python", "-m", "services.common.serve", "services.sim.main:app_factory"]
    environment:
      SIM_HOST: 0.0.0.0
      SIM_PORT: "8103"
      SIM_TOKENS_FILE: /run/secrets/service_tokens
      SIM_TRUSTED_HOSTS: sim,127.0.0.1
      SIM_THREADS: ${SIM_THREADS:-1}
      MUJOCO_GL: ${MUJOCO_GL:-osmesa}
    networks: [internal]
    secrets: [service_tokens]
    healthcheck:
      test: ["CMD", "python", "-c", "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:8103/readyz').status != 200)"]
      interval: 5s
      timeout: 3s
      retries: 30
      start_period: 10s

  orchestrator:
    <<: *image
    command: ["python", "-m", "services.common.serve", "orchestrator.main:app_factory"]
    environment:
      ORCH_HOST: 0.0.0.0
      ORCH_PORT: "8100"
      ORCH_PLANNER_URL: http://planner:8101
      ORCH_DETECTOR_URL: http://detector:8102,http://detector-2:8102
      ORCH_SIM_URL: http://sim:8103
      ORCH_DB_PATH: /data/doremi.sqlite3
      ORCH_TOKENS_FILE: /run/secrets/orchestrator_tokens
      ORCH_SERVICE_TOKEN_FILE: /run/secrets/service_tokens
      ORCH_TRUSTED_HOSTS: ${ORCH_TRUSTED_HOSTS:-localhost,127.0.0.1}
    ports:
      - "${DOREMI_PUBLISH_HOST:-127.0.0.1}:8100:8100"
    networks: [internal, public]
    secrets: [orchestrator_tokens, service_tokens]
    volumes:
      - orchestrator-data:/data
    depends_on:
      planner:
        condition: service_healthy
      detector:
        condition: service_healthy
      detector-2:
        condition: service_healthy
      sim:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-c", "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:8100/readyz').status != 200)"]
      interval: 5s
      timeout: 3s
      retries: 30
      start_period: 10s

volumes:
  orchestrator-data:
  model-cache:

networks:
  # No route off the host: the planner's openai backend needs one (add `public` to its networks).
  internal:
    internal: true
  public:

secrets:
  orchestrator_tokens:
    file: ./secrets/orchestrator_tokens
  service_tokens:
    file: ./secrets/service_tokens
