# Example GitHub Actions workflow: build the emulator image and grade a step in CI, no hardware.
# Copy to .github/workflows/step-grade.yml to use it. It runs docker/compose.yaml: the emulator
# (paper plant, real time) and `stepcmd`, which commands a 10° roll step over MAVLink on the
# runner's loopback, grades it against the paper's §4 specification and writes a JUnit report.
# The job fails when the step misses the spec (stepcmd exits 1) or cannot connect (exit 2).
#
# On a machine without Docker but with Podman (Debian), `.ci/podman_grade` does the same.
name: step-grade

on:
  push:
  pull_request:
  workflow_dispatch:

jobs:
  grade:
    runs-on: ubuntu-latest  # the two containers talk over the compose project's bridge network
    timeout-minutes: 20
    strategy:
      fail-fast: false
      matrix:
        axis: [roll, pitch, yaw]  # with the default gains PD meets the spec on these three
    env:
      FCU_AXIS: ${{ matrix.axis }}
      FCU_LAW: pd
      FCU_IMAGE: fcu-emulator:ci
      FCU_OUT: ${{ github.workspace }}/out
    steps:
      - uses: actions/checkout@v4

      # The containers run as uid 10001 and write the report into the bind-mounted out/.
      - name: Report folder
        run: install -d -m 1777 out

      # BASE defaults to python:3.11-slim from Docker Hub; EXTRAS defaults to dev (the README's
      # install). `EXTRAS: ""` in env gives a smaller image with only the run-time dependencies.
      - name: Build the image
        run: docker compose -f docker/compose.yaml build

      # --exit-code-from implies --abort-on-container-exit: the emulator stops when grading ends,
      # and the step's exit code is the job's.
      - name: Grade a ${{ matrix.axis }} step
        timeout-minutes: 5
        run: docker compose -f docker/compose.yaml up --no-build --exit-code-from grade

      - name: Stop and remove the containers
        if: always()
        run: docker compose -f docker/compose.yaml down --timeout 5

      - name: Upload the report (JUnit, JSON, CSV, plot)
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: step-${{ matrix.axis }}
          path: out/
          if-no-files-found: warn
