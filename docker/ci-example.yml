# Example GitHub Actions workflow: build the emulator image and grade a step in CI, no hardware.
# Copy to .github/workflows/step-grade.yml to use it. It runs docker/compose.yaml: the emulator
# (paper plant, real time) and `stepcmd`, which commands a 10° roll step over MAVLink on the
# runner's loopback, grades it against the paper's §4 specification and writes a JUnit report.
# The job fails when the step misses the spec (stepcmd exits 1) or cannot connect (exit 2).
# The `cluster` job runs docker/compose.cluster.yaml: a small campaign on a Dask cluster.
#
# On a machine without Docker but with Podman (Debian), `.ci/podman_grade` does both.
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

      # BASE defaults to python:3.11-slim from Docker Hub; EXTRAS defaults to plot,dask (the
      # step's figure, the cluster's Dask). `EXTRAS: ""` in env gives a smaller image with only
      # the run-time dependencies.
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

  # A small Monte-Carlo campaign on a Dask cluster of containers (docker/compose.cluster.yaml):
  # a scheduler, two workers and an `fcu-mc --scheduler` client, all from the same image. The
  # job fails when the campaign cannot run (fcu-mc exits 2); its report is uploaded.
  cluster:
    runs-on: ubuntu-latest
    timeout-minutes: 20
    env:
      FCU_IMAGE: fcu-emulator:ci
      FCU_OUT: ${{ github.workspace }}/out
    steps:
      - uses: actions/checkout@v4

      - name: Report folder
        run: install -d -m 1777 out

      - name: Build the image
        run: docker compose -f docker/compose.cluster.yaml build

      - name: Run the campaign on the cluster
        timeout-minutes: 5
        run: docker compose -f docker/compose.cluster.yaml up --no-build --exit-code-from campaign

      - name: Stop and remove the containers
        if: always()
        run: docker compose -f docker/compose.cluster.yaml down --timeout 5

      - name: Upload the report (JSON, Markdown)
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: cluster-campaign
          path: out/
          if-no-files-found: warn
