# fcu-emulator image: the emulator (`fcu`) and the ground tools, for CI without hardware.
#
#   docker build -f docker/Dockerfile -t fcu-emulator .            # from the repository root
#   docker run --rm --network=host fcu-emulator --speedup 1         # `fcu`, the emulator, real time
#   docker run --rm --network=host --entrypoint stepcmd fcu-emulator --axis roll --law pd
#
# BASE is overridable so that machines without a registry build from a local image with the same
# Python (Debian bookworm's python3 is 3.11, like python:3.11-slim), e.g.
#   podman build --build-arg BASE=localhost/pybase:bookworm --network=none ...
# Offline build: put wheels of every dependency (and the build requirements: setuptools, the build
# backend, and mypy, whose mypyc compiles the plant step where the build stage has a C compiler and
# Python's headers; a slim or debootstrap base has neither, and the image flies the source) in
# docker/wheels/ (git-ignored; `.ci/podman_grade` fills it with the host's `pip download`); the
# build then installs with `pip install --no-index --find-links` and needs no network at all.
# EXTRAS=plot,dask (default): the run-time dependencies, matplotlib for stepcmd's --plot and Dask
# for the campaigns' workers and scheduler (docker/compose.cluster.yaml; no pytest, mypy, ruff,
# MAVProxy/OpenCV, MAVSDK); `--build-arg EXTRAS=` drops both, `--build-arg EXTRAS=plot` keeps only
# matplotlib, and `--build-arg EXTRAS=dev` installs what the README installs (the test suite's tools).
ARG BASE=python:3.11-slim

# --- build stage: the whole context (filtered by Dockerfile.dockerignore) lives only here ------------
FROM ${BASE} AS build
ARG EXTRAS=plot,dask
ENV PIP_DISABLE_PIP_VERSION_CHECK=1 PIP_NO_CACHE_DIR=1 PYTHONDONTWRITEBYTECODE=1
COPY . /src
# A virtual environment, not the system site-packages: Debian's python3 is "externally managed"
# (PEP 668) and refuses a system-wide pip install; the venv also copies cleanly to the final stage.
#
# `pip install /src[plot,dask]` is the README's `pip install -e .[dev]` without `-e` and with only the
# extras the image needs: the same package, built into a wheel and installed into site-packages. An editable install would leave the venv
# pointing at /src, which does not exist in the final stage; the wheel also proves that the package
# data (gain sets, airframe YAML) is declared and shipped, not picked up from a source checkout.
# Stale build/ and *.egg-info from a developer's tree would leak into the wheel: drop them first.
# The versions are the tested ones, constraints.txt (as .ci/run installs them; offline, the wheels
# in docker/wheels must be those versions: `.ci/podman_grade` downloads them with the same file).
RUN set -eu; \
    rm -rf /src/build /src/*.egg-info; \
    python3 -m venv /opt/fcu; \
    project="/src${EXTRAS:+[$EXTRAS]}"; \
    if ls /src/docker/wheels/*.whl >/dev/null 2>&1; then \
        echo "installing $project offline from docker/wheels/"; \
        /opt/fcu/bin/pip install --no-index --find-links=/src/docker/wheels -c /src/constraints.txt "$project"; \
    else \
        echo "installing $project from the package index"; \
        /opt/fcu/bin/pip install -c /src/constraints.txt "$project"; \
    fi; \
    for tool in fcu stepcmd fcu-mc; do /opt/fcu/bin/$tool --help >/dev/null; done; \
    if [ -x /opt/fcu/bin/dask ]; then /opt/fcu/bin/dask --version; fi

# --- run stage: the base image plus the venv; no compilers, no sources, no network needed ------------
FROM ${BASE}
ENV PATH=/opt/fcu/bin:$PATH VIRTUAL_ENV=/opt/fcu \
    PYTHONUNBUFFERED=1 PYTHONDONTWRITEBYTECODE=1 MPLBACKEND=Agg
COPY --from=build /opt/fcu /opt/fcu
# Non-root (uid/gid 10001): a bind-mounted output folder (/out, for stepcmd's --junit, --json, --plot)
# must be writable by that uid, e.g. `install -d -m 1777 out` (see docker/compose.yaml).
RUN groupadd --gid 10001 fcu \
    && useradd --uid 10001 --gid fcu --create-home --home-dir /home/fcu --shell /usr/sbin/nologin fcu \
    && install -d -o fcu -g fcu /out
USER fcu
WORKDIR /home/fcu
# MAVLink is UDP on 127.0.0.1 by default (udpout 14550 and 14540): run with --network=host, or
# pass --mavlink URLs that reach the ground station from the container's own network (a
# non-loopback link needs --signing-key, or --allow-unsigned-remote: docs/mavlink.md).
EXPOSE 14550/udp 14540/udp
# Arguments after the image name go to the emulator; other tools: --entrypoint fcu-step|fcu-tune|fcu-tables|
# fcu-mc (or the aliases stepcmd|paper-tables), and `dask scheduler` / `dask worker` (docker/compose.cluster.yaml).
ENTRYPOINT ["fcu"]
CMD ["--plant", "paper", "--speedup", "1"]
