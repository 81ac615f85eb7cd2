# A Dask cluster from the project image, running a small Monte-Carlo campaign across containers:
# a scheduler, FCU_WORKERS workers (default 2, one single-threaded worker process each) and a
# client that waits for them and runs `fcu-mc --scheduler tcp://scheduler:8786`, which writes its
# report to out/ at the repository root (campaign.json, campaign.md). Every flight is a task run
# by a worker container; the report is the same, bit for bit, as the same command with
# `--workers 0` (serially, in one process) or on local workers (docs/cluster.md).
#
#   install -d -m 1777 out        # the containers run as uid 10001: the report folder must be writable
#   docker compose -f docker/compose.cluster.yaml up --build --exit-code-from campaign
#   podman-compose -f docker/compose.cluster.yaml up --abort-on-container-exit --exit-code-from campaign
#
# The exit code is the campaign's (fcu-mc: 0 done, 2 usage error or no cluster). `--exit-code-from`
# implies `--abort-on-container-exit` in docker compose (podman-compose needs it spelled out), so
# the scheduler and the workers stop when the campaign ends.
#
# Variables: FCU_IMAGE (image name; docker/compose.yaml builds the same one); BASE and EXTRAS
# (build args, see the Dockerfile: the workers need the `dask` extra, in the default); FCU_OUT
# (report folder); FCU_WORKERS (worker containers, default 2, and how many the client waits for).
# The services talk over the project's own bridge network; nothing is published on the host.
# Podman with CNI networking resolves service names only with the dnsname plugin
# (golang-github-containernetworking-plugin-dnsname on Debian; .ci/podman_grade installs it).
# Workers on other machines join with `dask worker tcp://SCHEDULER_HOST:8786` from the same
# image (same Python and package versions as the client), once port 8786 is published.
name: fcu-cluster

# OpenBLAS picks its kernels by CPU unless OPENBLAS_CORETYPE names one, and two kernels can
# differ in the last bit of a result (SciPy's Riccati solver, behind every LQR design): the
# containers take the variable from the shell when it is set there, so that a run here gives
# the same results as a run on the host in the same shell (docs/cluster.md, Determinism).
x-image: &image
  image: ${FCU_IMAGE:-localhost/fcu-emulator:latest}
  build:
    context: ..
    dockerfile: docker/Dockerfile
    args:
      BASE: ${BASE:-python:3.11-slim}
      EXTRAS: ${EXTRAS-plot,dask}

services:
  scheduler:
    <<: *image
    entrypoint: ["dask", "scheduler"]
    environment:
      - OPENBLAS_CORETYPE
    command: ["--port=8786", "--no-dashboard"]
    stop_grace_period: 5s

  worker:
    <<: *image
    depends_on:
      - scheduler
    # One worker with one thread per container: a flight is pure Python and holds the GIL.
    # --no-nanny: the worker is the container's process (no supervising process, which here only
    # slowed start and stop); --death-timeout: a worker whose scheduler is gone stops. The DASK_
    # settings are tools.dispatch.WORKER_CONFIG, as the local workers have them: no profiler, slow
    # ticks (their CPU would come out of the flights').
    entrypoint: ["dask", "worker"]
    environment:
      - OPENBLAS_CORETYPE
      - DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False
      - DASK_DISTRIBUTED__ADMIN__TICK__INTERVAL=1s
      - DASK_DISTRIBUTED__WORKER__MEMORY__MONITOR_INTERVAL=1s
    command: ["tcp://scheduler:8786", "--nthreads=1", "--no-nanny", "--no-dashboard",
              "--death-timeout=60"]
    scale: ${FCU_WORKERS:-2}
    stop_grace_period: 5s

  campaign:
    <<: *image
    depends_on:
      - scheduler
      - worker
    # Wait until FCU_WORKERS workers have joined (so that the flights spread over all of them),
    # then run fcu-mc with the arguments of `command` (the campaign: plant, laws, axes, N, seed).
    environment:
      - FCU_WORKERS=${FCU_WORKERS:-2}
      - OPENBLAS_CORETYPE
    entrypoint:
      - sh
      - -c
      - |
        python -c '
        import os, sys
        from distributed import Client
        n = int(os.environ["FCU_WORKERS"])
        try:
            with Client("tcp://scheduler:8786", timeout=60, set_as_default=False) as client:
                client.wait_for_workers(n, timeout=120)
        except (OSError, TimeoutError) as exc:
            print(f"cluster: error: {n} workers did not join tcp://scheduler:8786: {exc}", file=sys.stderr)
            sys.exit(2)
        print(f"cluster: {n} workers joined tcp://scheduler:8786", file=sys.stderr)
        ' && exec fcu-mc "$$@"
      - fcu-mc
    command:
      - --scheduler=tcp://scheduler:8786
      - --plant=nonlinear
      - --laws=PD,LQR
      - --axes=roll,z
      - --draws=8
      - --seed=7
      - --json=/out/campaign.json
      - --markdown=/out/campaign.md
      - --progress
    volumes:
      - ${FCU_OUT:-../out}:/out
