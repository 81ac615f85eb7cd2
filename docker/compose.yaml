# Grade one closed-loop step against the paper's specification with no hardware: the emulator
# (paper plant, real time) listens for MAVLink on port 14550 of the compose network, `stepcmd`
# connects to it (emulator:14550), commands a 10° roll step with the PD law, grades the response
# against the paper's §4 specification, lands, and writes a JUnit report (and JSON, CSV, PNG) to
# out/ at the repository root.
#
#   install -d -m 1777 out        # the containers run as uid 10001: the report folder must be writable
#   docker compose -f docker/compose.yaml up --build --exit-code-from grade
#   podman-compose -f docker/compose.yaml up --abort-on-container-exit --exit-code-from grade
#
# The exit code is stepcmd's: 0 the step meets the spec, 1 it does not, 2 usage/connection error.
# `--exit-code-from` implies `--abort-on-container-exit` in docker compose (podman-compose needs it
# spelled out), so the emulator is stopped as soon as grading ends.
#
# Variables: FCU_IMAGE (image name); BASE and EXTRAS (build args, see the Dockerfile); FCU_OUT
# (report folder); FCU_AXIS (roll|pitch|yaw|z); FCU_LAW (pid|pd|lqr|plqr|pdlqr|pd2lqr, default pd:
# with the default gains PD meets the spec on roll, pitch and yaw, PD2-LQR overshoots on roll);
# FCU_SPEEDUP (default 1, real time).
# The services talk over the project's own bridge network (no published ports, nothing on the
# host's network). That link is not loopback, so the emulator must either require MAVLink 2
# signing on it or be told --allow-unsigned-remote; stepcmd does not sign, and the network is
# private to these two containers, so the emulator allows it (docs/mavlink.md, Remote links).
# Podman with CNI networking resolves service names only with the dnsname plugin
# (golang-github-containernetworking-plugin-dnsname on Debian; .ci/podman_grade installs it).
name: fcu-grade

x-image: &image
  image: ${FCU_IMAGE:-localhost/fcu-emulator:latest}
  build:
    context: ..
    dockerfile: docker/Dockerfile
    args:
      BASE: ${BASE:-python:3.11-slim}
      EXTRAS: ${EXTRAS-plot,dask}

services:
  emulator:
    <<: *image
    # --duration bounds a run that nobody stops (the grading normally stops it after a few seconds).
    command:
      - --plant=paper
      - --law=${FCU_LAW:-pd}
      - --speedup=${FCU_SPEEDUP:-1}
      - --duration=900
      - --mavlink=udpin:0.0.0.0:14550
      - --allow-unsigned-remote
      - --verbose
    stop_signal: SIGTERM
    stop_grace_period: 5s

  grade:
    <<: *image
    depends_on:
      - emulator
    entrypoint: ["stepcmd"]
    command:
      - --axis=${FCU_AXIS:-roll}
      - --law=${FCU_LAW:-pd}
      - --connect=udpout:emulator:14550
      - --spec=paper
      - --timeout=60
      - --junit=/out/junit.xml
      - --json=/out/step.json
      - --csv=/out/step.csv
      - --plot=/out/step.png
    volumes:
      - ${FCU_OUT:-../out}:/out
