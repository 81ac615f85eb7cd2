"""``stepcmd``: command a step over MAVLink and grade the response against a specification.

::

    stepcmd --axis roll|pitch|yaw|z [--amplitude A] [--law L] [--connect URL] [--duration S]
            [--spec paper|FILE] [--json FILE] [--csv FILE] [--plot FILE.png] [--junit FILE] [--tlog FILE]
            [--timeout S] [--target-system N] [--all] [--quiet|--progress] [--version]
            [--spawn [EMULATOR ARGS...]]
    stepcmd --disturb gust[:N[:E[:DUR]]]|UNIT:TYPE[:INSTANCE[:THRUST]] [--clear-after S] [--law L]
            [--spec FILE] [--json FILE] [--junit FILE] [--connect URL] ... [--spawn ...]

``--connect`` defaults to ``udpin:127.0.0.1:14540``, the API port PX4 SITL and ``fcu``
send to; MAVSDK's ``udpin://``, ``udpout://`` and ``udp://[HOST]:PORT`` are accepted
(:func:`tools.ground.parse_url`). Every argument and output path is checked before
connecting (exit 2). With ``--all`` the outputs are rewritten after each step.
``--tlog FILE`` records every MAVLink message sent and received, as MAVProxy's telemetry
logs (``mavlogdump.py FILE``, MAVExplorer).

Works against this project's emulator and, as far as the protocol allows, any
PX4-style autopilot. The sequence (progress on stderr):

1. wait for a HEARTBEAT (``--timeout``, exit 2 without one); send GCS heartbeats;
2. switch ``FCU_LAW`` if ``--law`` is given (restored at the end); stretch
   ``COM_OF_LOSS_T`` and disable the link-loss action ``NAV_DLL_ACT`` for the run
   (restored at the end) so a lockstep (``--speedup max``) vehicle, whose clock runs far
   ahead of this tool's wall-clock streaming, does not fail over to HOLD;
3. raise the graded stream (ATTITUDE or LOCAL_POSITION_NED) to 250 Hz;
4. arm if disarmed; take off (MAV_CMD_NAV_TAKEOFF) if the vehicle reports itself on the
   ground after arming (the nonlinear plant);
5. stream the pre-step setpoint (level, current heading and altitude), enter OFFBOARD,
   hold until the graded signal is at rest (:func:`at_rest`);
6. step the setpoint by ``--amplitude`` and record ``--duration`` vehicle seconds; the
   step instant is the vehicle's own: the ``value`` of its NAMED_VALUE_INT ``SP_TIME_MS``
   (the time the active setpoint took effect) sent after the first ATTITUDE_TARGET /
   POSITION_TARGET_LOCAL_NED echoing the new setpoint; an autopilot without it (PX4) is
   taken to have stepped at that echo's ``time_boot_ms``, at most one echo period late
   (:func:`_step_time`); the telemetry samples missing
   from the step window are counted and printed (:func:`find_gaps`);
7. fetch the vehicle's own loop-rate record of the step window over the log protocol
   (:mod:`tools.logfetch`) and grade that, so the grade does not depend on which
   telemetry datagrams arrived; a vehicle without one (any other autopilot) is graded
   from the telemetry received, and the output says which;
8. HOLD; land and disarm if this tool armed; restore the parameters changed.

Over a lossy link every command and parameter change is retried and verified
(:class:`tools.ground.GroundLink`: COMMAND_ACK with a rising ``confirmation``, PARAM_SET
until the PARAM_VALUE echo matches), and landing is idempotent: a vehicle already
landing, or landed and disarmed when a retried NAV_LAND arrives, has landed.

``--disturb`` grades disturbance rejection instead of a step (:mod:`tools.disturbcmd`):
a fault injected with MAV_CMD_INJECT_FAILURE while the paper's laws hold the hover in
OFFBOARD, or a gust (``SIM_WIND_GST_*``) in HOLD; graded by :mod:`tools.rejection`
against its shipped spec of the disturbance's kind or ``--spec FILE`` (a rejection spec).

Grading (:mod:`tools.grading`): the response relative to its value at the step instant
(the last sample at or before it), a step of ``amplitude``. Angles are graded in
MAVLink's FRD frame in rad (``--amplitude`` is in degrees), z in metres up. Exit codes:
0 every spec line passed, 1 a spec line failed, 2 usage or connection error (one line
on stderr).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import json
import math
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Any
from xml.etree import ElementTree as ET

from fcu.atomicfile import write_atomic
from fcu.laws import Law
from plant.axes import AXES
from plant.errors import EmulatorError
from tools import cli
from tools.gaps import Gaps, find_gaps

# numpy (with the grading, tools.grading, and the tables, tools.paper_tables), pymavlink
# (tools.ground, tools.logfetch, mavlink_bridge) and SciPy (fcu.simulate) are imported inside
# the functions that use them, once the arguments are checked: --help and usage errors answer
# without loading them (docs/architecture.md, "Start-up and imports").
if TYPE_CHECKING:
    import numpy as np

    from tools.grading import SpecCheck, StepMetrics, StepSpec
    from tools.ground import GroundLink
    from tools.logfetch import LoopRecord
    from tools.rejection import RejectionSpec

GRADED_RATE_HZ = 250.0
SETPOINT_RATE_HZ = 50.0
#: Permission bits of the result files (--json, --csv, --junit), as a umask of 022 gives.
OUTPUT_MODE = 0o644
#: Pre-step hold: at rest when, over the last STEADY_S of vehicle time, every graded
#: sample is within STEADY_TOL of the setpoint and they span at most REST_TOL (both
#: fractions of the amplitude). REST_TOL bounds the drift carried into the step to
#: ~7e-5 of the step per second, below what the first samples of the response rise by
#: (the spec's lower bound 0 on the first 0.5 s tolerates no dip at all).
STEADY_TOL = 0.002
REST_TOL = 2e-5
STEADY_S = 0.3
MAX_HOLD_S = 10.0


class GradeSource(Enum):
    """Where a graded response came from (the value is what the output says)."""

    LOG = "vehicle log"  #: the vehicle's own loop-rate record (:mod:`tools.logfetch`)
    TELEMETRY = "telemetry"  #: the telemetry samples received


@dataclass(frozen=True)
class StepResult:
    """One graded step.

    Attributes
    ----------
    axis, law : str
        What was stepped and with which law (``FCU_LAW`` label, or "?" if unknown).
    amplitude : float
        Step size, rad (attitude, FRD) or m (z, up).
    t_step_s : float
        Vehicle time of the step, s.
    t_s, y, setpoint : ndarray
        Samples from the step on: time since the step (s), response and setpoint
        relative to the pre-step value.
    metrics : StepMetrics
    checks : list of SpecCheck
    source : GradeSource
        What was graded: the vehicle's loop record or the telemetry received.
    telemetry_gaps : Gaps or None
        The samples telemetry lost in the step window (None: not counted).
    """

    axis: str
    law: str
    amplitude: float
    t_step_s: float
    t_s: np.ndarray
    y: np.ndarray
    setpoint: np.ndarray
    metrics: StepMetrics
    checks: list[SpecCheck]
    source: GradeSource = GradeSource.TELEMETRY
    telemetry_gaps: Gaps | None = None

    @property
    def passed(self) -> bool:
        """Every spec line passed."""
        return all(c.passed for c in self.checks)

    def to_json(self) -> dict[str, Any]:
        """Metrics under the names of ``paper-tables --json`` plus the spec verdicts."""
        out: dict[str, Any] = {"axis": self.axis, "law": self.law, "amplitude": self.amplitude,
                               "unit": "m" if self.axis == "z" else "rad", "t_step_s": self.t_step_s}
        out.update({k: (v if math.isfinite(v) else None) for k, v in self.metrics.as_dict().items()})
        out["spec"] = [{"name": c.name, "passed": c.passed, "detail": c.detail,
                        "t_violation_s": c.t_violation_s, "value": c.value} for c in self.checks]
        out["passed"] = self.passed
        out["source"] = self.source.value
        if self.telemetry_gaps is not None:
            out["telemetry_gaps"] = self.telemetry_gaps.to_json()
        return out


#: Wall seconds a refused NAV_LAND waits for the heartbeat to show the vehicle landed
#: (three heartbeats in real time).
LAND_CONFIRM_S = 3.0
#: Wall seconds allowed for fetching a step's loop record from the vehicle.
LOG_FETCH_TIMEOUT_S = 60.0
#: The loop record is fetched from this long before the step (the step instant the
#: setpoint echo gave is when it took effect, to the ms) to as long after the window, s.
LOG_BEFORE_S = 0.05


class Recorder:
    """Collects graded samples and setpoint echoes (vehicle time) during a step."""

    def __init__(self, axis: str) -> None:
        self.axis = axis
        self.samples: list[tuple[float, float]] = []
        self.echoes: list[tuple[float, float]] = []
        self.marks: list[tuple[float, float]] = []  # (sent, the active setpoint's start), vehicle s
        self.active = False

    def __call__(self, msg: Any) -> None:
        """pymavlink message callback (see :class:`tools.ground.GroundLink`)."""
        if not self.active:
            return
        from mavlink_bridge.frames import euler_from_quaternion  # pymavlink: see the imports above
        from mavlink_bridge.telemetry import SETPOINT_TIME_NAME

        kind = msg.get_type()
        t = msg.time_boot_ms / 1000.0
        if kind == "NAMED_VALUE_INT":
            if msg.name == SETPOINT_TIME_NAME:
                self.marks.append((t, (msg.value % 2**32) / 1000.0))
        elif self.axis == "z":
            if kind == "LOCAL_POSITION_NED":
                self.samples.append((t, -msg.z))
            elif kind == "POSITION_TARGET_LOCAL_NED":
                self.echoes.append((t, -msg.z))
        elif kind == "ATTITUDE":
            self.samples.append((t, getattr(msg, self.axis)))
        elif kind == "ATTITUDE_TARGET":
            r, p, y = euler_from_quaternion(tuple(msg.q))
            self.echoes.append((t, {"roll": r, "pitch": p, "yaw": y}[self.axis]))


#: The tool's name in its messages: as started (``fcu-step`` or ``stepcmd``).
PROG = cli.prog("stepcmd", "fcu-step")


def _progress(text: str) -> None:
    sys.stderr.write(f"{PROG}: {text}\n")
    sys.stderr.flush()


class Session:
    """A connected vehicle prepared for steps (arming, modes, parameters restored on close)."""

    def __init__(self, link: GroundLink, *, wall_per_sim: float = 1.0) -> None:
        """``wall_per_sim``: wall seconds per vehicle second to allow for (1 = real time)."""
        self.link = link
        self.restore: dict[str, float] = {}
        self.armed_by_us = False
        self.hold = [0.0, 0.0, 0.0, 0.0]  # roll, pitch, yaw (FRD rad), z up (m)
        self.wall_per_sim = wall_per_sim
        self._streaming: list[float] | None = None  # the setpoint kept streamed (None: none)
        self._streamed_at = -math.inf  # wall time of the last stream
        self.has_log = True  # until the vehicle shows it has no loop record
        link.keepalive = self._keepalive

    def set_param(self, name: str, value: float) -> None:
        """Set a parameter, remembering the old value for :meth:`close`."""
        if name not in self.restore:
            self.restore[name] = self.link.get_number(name)
        self.link.set_number(name, value)

    def prepare(self, axis: str) -> None:
        """Streams, failsafe settings, arming and take-off (once per session)."""
        # pymavlink: see the imports above
        from tools.ground import HEARTBEAT_WAIT_S, PX4_HOLD, PX4_TAKEOFF, GroundError, custom_mode, mav

        link = self.link
        for name, value in (("COM_OF_LOSS_T", 60.0), ("NAV_DLL_ACT", 0)):
            try:
                self.set_param(name, value)
            except GroundError as exc:
                _progress(f"warning: {exc}")
        link.set_interval(mav.MAVLINK_MSG_ID_ATTITUDE, GRADED_RATE_HZ)
        link.set_interval(mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, GRADED_RATE_HZ)
        link.pump(0.2)
        if not link.t.armed:
            _progress("arming")
            link.require(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1, what="arm", done=lambda: link.t.armed)
            link.wait(lambda: link.t.armed, wall_timeout_s=HEARTBEAT_WAIT_S, what="armed heartbeat")
            self.armed_by_us = True
            link.pump(0.3)
        if link.t.landed_state == mav.MAV_LANDED_STATE_ON_GROUND:
            _progress("on the ground: taking off")
            # A retry after a lost ACK must not start a second take-off from higher up:
            # the take-off mode or the vehicle leaving the ground shows the first took.
            left_ground = (mav.MAV_LANDED_STATE_TAKEOFF, mav.MAV_LANDED_STATE_IN_AIR)
            link.require(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, math.nan,
                         what="takeoff", done=lambda: link.t.custom_mode == custom_mode(PX4_TAKEOFF)
                         or link.t.landed_state in left_ground, resend_after_heartbeat=True)
            link.wait(lambda: link.t.custom_mode == custom_mode(PX4_HOLD)
                      and link.t.landed_state == mav.MAV_LANDED_STATE_IN_AIR,
                      wall_timeout_s=60.0 * self.wall_per_sim + 30.0, what="takeoff to complete")
            link.wait_sim(1.0, wall_timeout_s=30.0)
        self.hold = [0.0, 0.0, link.t.yaw, link.t.z_up_m]

    def stream(self, sp: Sequence[float]) -> None:
        """Send the attitude and altitude setpoints now, and keep streaming them at
        :data:`SETPOINT_RATE_HZ` during every later wait (until the next call or :meth:`close`)."""
        self._streaming = list(sp)
        self._streamed_at = time.monotonic()
        self.link.send_attitude(sp[0], sp[1], sp[2])
        self.link.send_z(sp[3])

    def _keepalive(self) -> None:
        if self._streaming is not None and time.monotonic() - self._streamed_at >= 1.0 / SETPOINT_RATE_HZ:
            self.stream(self._streaming)

    def offboard(self) -> None:
        """Stream the hold setpoint, then enter OFFBOARD (PX4 wants setpoints first)."""
        from tools.ground import PX4_OFFBOARD  # pymavlink: see the imports above

        for _ in range(10):
            self.stream(self.hold)
            self.link.pump(1.0 / SETPOINT_RATE_HZ)
        self.link.set_mode(*PX4_OFFBOARD, what="OFFBOARD")

    def step(self, axis: str, amplitude: float, duration_s: float, law_label: str,
             spec: StepSpec) -> StepResult:
        """Hold until at rest, step, record and grade (the vehicle is in OFFBOARD)."""
        from tools.ground import PX4_OFFBOARD, GroundError, custom_mode  # pymavlink: see the imports above

        link = self.link
        i = AXES.index(axis)
        before = list(self.hold)
        _progress(f"holding the pre-step setpoint until {axis} is at rest")
        link.catch_up()  # judge rest on fresh samples, not on a lockstep backlog
        # Every graded sample (not the polled latest value): in lockstep one poll spans
        # many vehicle samples.
        recorder = Recorder(axis)
        link.on_sample = recorder
        recorder.active = True
        start = link.t.sim_s
        deadline = time.monotonic() + MAX_HOLD_S * self.wall_per_sim + 30.0
        while link.t.sim_s - start < MAX_HOLD_S and time.monotonic() < deadline:
            self.stream(before)
            link.pump(1.0 / SETPOINT_RATE_HZ)
            if at_rest(recorder.samples, before[i], amplitude):
                break
        else:
            _progress(f"warning: {axis} not at rest after {MAX_HOLD_S:g} s; stepping anyway")
        if recorder.samples:  # keep the last STEADY_S: the value at the step comes from them
            t_end = recorder.samples[-1][0]
            recorder.samples = [s for s in recorder.samples if s[0] >= t_end - STEADY_S]
        recorder.echoes = []  # the hold's first echoes may still carry the previous step
        recorder.marks = []
        after = list(before)
        after[i] += amplitude
        _progress(f"step {axis} {amplitude:+.4g} {'m' if axis == 'z' else 'rad'}; recording {duration_s:g} s")
        t_cmd = link.t.sim_s
        wall_deadline = time.monotonic() + duration_s * self.wall_per_sim * 4 + 30.0
        last_pct = -1
        offboard = custom_mode(PX4_OFFBOARD)
        while True:
            self.stream(after)
            link.pump(1.0 / SETPOINT_RATE_HZ)
            if link.t.custom_mode != offboard:
                raise GroundError(f"the vehicle left OFFBOARD during the {axis} step (custom_mode "
                                  f"0x{link.t.custom_mode:08x}): were its setpoints streamed fast enough?")
            t_step = _step_time(recorder.echoes, before[i], after[i], recorder.marks)
            elapsed = (recorder.samples[-1][0] - t_step) if (t_step is not None and recorder.samples) else 0.0
            pct = int(100 * min(max(elapsed, 0.0) / duration_s, 1.0))
            if pct // 25 != last_pct // 25:
                _progress(f"recording {pct} %")
                last_pct = pct
            if t_step is not None and elapsed >= duration_s:
                break
            if time.monotonic() > wall_deadline:
                seen = "not seen" if t_step is None else "seen"
                raise GroundError(f"recording {duration_s:g} s of {axis} timed out "
                                  f"(step {seen} since t = {t_cmd:.3f} s)")
        recorder.active = False
        link.on_sample = None
        self.hold = before
        assert t_step is not None
        # Duplicated or reordered datagrams: each sample time once, in order.
        window = sorted({t for t, _ in recorder.samples if t_step <= t <= t_step + duration_s})
        gaps = find_gaps(window, 1.0 / GRADED_RATE_HZ, span=(t_step, t_step + duration_s))
        _progress(f"telemetry in the step window: {gaps.describe()}")
        # The vehicle's own loop record does not depend on which datagrams arrived.
        record = self.fetch_record(t_step - LOG_BEFORE_S, t_step + duration_s + LOG_BEFORE_S)
        if record is not None:
            result = grade_record(axis, law_label, amplitude, before[i], after[i], record, record.t_s[0],
                                  duration_s, spec)
        else:
            result = grade(axis, law_label, amplitude, t_step, before[i], recorder.samples, duration_s, spec)
        return dataclasses.replace(result, telemetry_gaps=gaps)

    def fetch_record(self, since_s: float, until_s: float) -> LoopRecord | None:
        """The vehicle's loop record of ``[since_s, until_s]``, or None (said why) to grade telemetry.

        A vehicle without one is asked once per session.
        """
        from tools.ground import GroundError  # pymavlink: see the imports above
        from tools.logfetch import NoLog, fetch_record

        if not self.has_log:
            return None
        try:
            record = fetch_record(self.link, since_s, until_s,
                                  wall_timeout_s=LOG_FETCH_TIMEOUT_S * self.wall_per_sim)
        except NoLog as exc:
            self.has_log = False
            _progress(f"the vehicle has no loop record ({exc}): grading the telemetry received")
            return None
        except GroundError as exc:
            _progress(f"warning: {exc}: grading the telemetry received")
            return None
        d = record.download
        _progress(f"vehicle log: {record.t_s.size} ticks from t = {record.t_s[0]:.3f} s "
                  f"({d.nbytes} bytes in {d.requests} requests, {d.chunks} chunks, {d.wall_s:.2f} s)")
        return record

    def close(self) -> None:
        """HOLD, land and disarm if we armed, restore parameters (best effort, reported)."""
        from tools.ground import PX4_HOLD, GroundError  # pymavlink: see the imports above

        link = self.link
        try:
            link.set_mode(*PX4_HOLD, what="HOLD")
            self._streaming = None  # out of OFFBOARD: setpoints no longer needed
            if self.armed_by_us:
                _progress("landing")
                self.land()
                link.wait(lambda: not link.t.armed, wall_timeout_s=60.0 * self.wall_per_sim + 30.0,
                          what="disarm after landing")
        except GroundError as exc:
            _progress(f"warning: {exc}")
        for name, value in self.restore.items():
            try:
                link.set_number(name, value)
            except GroundError as exc:
                _progress(f"warning: could not restore {name}: {exc}")

    def land(self) -> None:
        """NAV_LAND, idempotent: landing or already landed (disarmed) counts as done.

        After a lost ACK the retried NAV_LAND may reach a vehicle that has already
        landed and disarmed, which refuses a landing; that refusal is the success.
        """
        from tools.ground import PX4_LAND, GroundError, custom_mode, mav  # pymavlink: see the imports above

        link = self.link

        def landing_or_landed() -> bool:
            return link.t.custom_mode == custom_mode(PX4_LAND) or not link.t.armed
        result = link.command(mav.MAV_CMD_NAV_LAND, done=landing_or_landed)
        if result == mav.MAV_RESULT_ACCEPTED:
            return
        try:  # refused: the disarm may be on its way in the next heartbeats
            link.wait(landing_or_landed, wall_timeout_s=LAND_CONFIRM_S, what="landed")
        except GroundError:
            raise link.refused("land", result) from None


def at_rest(samples: Sequence[tuple[float, float]], target: float, amplitude: float) -> bool:
    """Whether the last :data:`STEADY_S` s of ``(t_s, value)`` samples are at rest at ``target``.

    At rest: the samples cover at least STEADY_S of vehicle time and, over the last
    STEADY_S, each is within ``STEADY_TOL·|amplitude|`` of ``target`` and together they
    span at most ``REST_TOL·|amplitude|`` (values and amplitude in rad or m).
    """
    if not samples or samples[-1][0] - samples[0][0] < STEADY_S:
        return False
    t_end = samples[-1][0]
    recent = [v for t, v in samples if t >= t_end - STEADY_S]
    scale = max(abs(amplitude), 1e-3)
    return (max(abs(v - target) for v in recent) <= STEADY_TOL * scale
            and max(recent) - min(recent) <= REST_TOL * scale)


def _step_time(echoes: Sequence[tuple[float, float]], before: float, after: float,
               marks: Sequence[tuple[float, float]] = ()) -> float | None:
    """Vehicle time of the step to ``after``, or None while no echo carries it.

    ``echoes`` are (time sent, setpoint) of the vehicle's setpoint echoes, ``marks``
    (time sent, time the active setpoint took effect) of its ``SP_TIME_MS`` values, s.
    A mark sent at or after the first echo of the new setpoint, naming a time at or
    before it, gives the step instant exactly (the setpoint stays ``after`` from then
    on); without one the step is put at that echo, which is sent at most one echo
    period after the vehicle stepped.
    """
    tol = 1e-4 * max(abs(after - before), 1e-6)
    for t, v in echoes:
        if abs(v - after) <= tol + 1e-6:
            exact = [start for sent, start in marks if sent >= t and start <= t]
            return exact[0] if exact else t
    return None


def grade(axis: str, law: str, amplitude: float, t_step: float, y0: float,
          samples: Sequence[tuple[float, float]], duration_s: float, spec: StepSpec) -> StepResult:
    """Grade the samples recorded from ``t_step`` on (``duration_s`` of them).

    The response is taken relative to the vehicle's own value at the step: the last
    sample at or before ``t_step`` (``y0``, the pre-step setpoint, only if none was
    recorded), so a residual of the pre-step hold (for example 0.4 mm left of a
    previous step or law switch) is not graded as an undershoot of the new step: the
    spec's lower bound 0 on the first 0.5 s tolerates none.
    """
    import numpy as np  # numpy and pymavlink: see the imports above

    from tools.grading import check_spec, step_metrics
    from tools.ground import GroundError

    data = sorted({t: v for t, v in samples}.items())
    t = np.array([s[0] for s in data])
    y = np.array([s[1] for s in data])
    if axis == "yaw":
        y = np.unwrap(y)
    pre = np.flatnonzero(t <= t_step + 1e-9)
    if pre.size:
        y0 = float(y[pre[-1]])
    keep = (t >= t_step - 1e-9) & (t <= t_step + duration_s + 1e-9)
    t, y = t[keep] - t_step, y[keep] - y0
    if t.size < 3:
        raise GroundError(f"only {t.size} samples of {axis} after the step: telemetry too slow?")
    metrics = step_metrics(t, y, reference=amplitude, t_step=0.0)
    checks = check_spec(t, y, metrics, spec)
    return StepResult(axis, law, amplitude, t_step, t, y, np.full_like(t, amplitude), metrics, checks)


def grade_record(axis: str, law: str, amplitude: float, before: float, after: float, record: LoopRecord,
                 since_s: float, duration_s: float, spec: StepSpec) -> StepResult:
    """Grade a step from the vehicle's loop record (every tick, :mod:`tools.logfetch`).

    The step instant is the first tick at or after ``since_s`` whose setpoint is
    ``after`` (``before`` and ``after`` in MAVLink's frame: FRD rad, z m up); then as
    :func:`grade`.

    Raises
    ------
    GroundError
        The record holds no tick with the new setpoint, or ticks are missing.
    """
    import numpy as np  # numpy and pymavlink: see the imports above

    from mavlink_bridge.frames import frd_euler_from_paper
    from tools.ground import GroundError

    i = AXES.index(axis)
    # MAVLink's FRD angles from the paper's (FLU), and z up: roll, −pitch, −yaw, z.
    sign = (*frd_euler_from_paper(1.0, 1.0, 1.0), 1.0)[i]
    t = record.t_s
    sp, y = sign * record.setpoint[:, i], sign * record.y[:, i]
    tol = 1e-4 * max(abs(after - before), 1e-6) + 1e-6  # the record holds float32
    hits = np.flatnonzero((t >= since_s) & (np.abs(sp - after) <= tol))
    if hits.size == 0:
        raise GroundError(f"the {axis} step to {after:.6g} is not in the vehicle's log "
                          f"(t = {t[0]:.3f}..{t[-1]:.3f} s)")
    t_step = float(t[hits[0]])
    window = (t >= t_step) & (t <= t_step + duration_s + 1e-9)
    lost = find_gaps(t[window])
    if lost.missing:
        raise GroundError(f"the vehicle's log of the step misses ticks: {lost.describe()}")
    result = grade(axis, law, amplitude, t_step, before, list(zip(t.tolist(), y.tolist(), strict=True)),
                   duration_s, spec)
    return dataclasses.replace(result, source=GradeSource.LOG)


# ------------------------------------------------------------------------ outputs
def print_result(r: StepResult) -> None:
    """The metrics table and the spec lines on stdout."""
    from tools.grading import METRIC_KEYS  # numpy: see the imports above

    unit = "m" if r.axis == "z" else "rad"
    print(f"{r.axis} step {r.amplitude:+.5g} {unit}, law {r.law}, step at t = {r.t_step_s:.3f} s")
    print(f"  graded from the {r.source.value}" + (" (the vehicle has no loop record)"
                                                     if r.source is GradeSource.TELEMETRY else ""))
    m = r.metrics.as_dict()
    for key in METRIC_KEYS:
        print(f"  {key:20s} {m[key]:.6g}")
    for c in r.checks:
        print(f"  [{'pass' if c.passed else 'FAIL'}] {c.name}: {c.detail}")
    print(f"  verdict: {'PASS' if r.passed else 'FAIL'}")


def csv_text(results: Sequence[StepResult]) -> str:
    """One row per sample: axis, law, time since the step (s), setpoint and response."""
    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(["axis", "law", "t_s", "setpoint", "response"])
    for r in results:
        for t, sp, y in zip(r.t_s, r.setpoint, r.y, strict=True):
            w.writerow([r.axis, r.law, f"{t:.6f}", f"{sp:.9g}", f"{y:.9g}"])
    return buf.getvalue()


def junit_xml(results: Sequence[StepResult]) -> bytes:
    """JUnit XML (UTF-8, with its declaration): one test case per graded step; failures carry
    the failed spec lines."""
    return _junit([(f"stepcmd.{r.axis}", f"{r.axis} {r.law}", f"{r.t_s[-1]:.3f}",
                    [f"{c.name}: {c.detail}" for c in r.checks if not c.passed], r.to_json())
                   for r in results])


def _junit(cases: Sequence[tuple[str, str, str | None, list[str], dict[str, Any]]]) -> bytes:
    """A JUnit suite of ``(classname, name, time in s or None, failed lines, JSON)`` test cases."""
    suite = ET.Element("testsuite", name="stepcmd", tests=str(len(cases)),
                       failures=str(sum(bool(failed) for _, _, _, failed, _ in cases)))
    for classname, name, time_s, failed, data in cases:
        case = ET.SubElement(suite, "testcase", classname=classname, name=name)
        if time_s is not None:
            case.set("time", time_s)
        if failed:
            ET.SubElement(case, "failure", message="; ".join(failed)).text = "\n".join(failed)
        ET.SubElement(case, "system-out").text = json.dumps(data)
    return ET.tostring(suite, encoding="utf-8", xml_declaration=True)


def write_plot(results: Sequence[StepResult], path: Path, spec: StepSpec) -> None:
    """PNG of the graded responses, normalised to the step, with the setpoint and the spec's
    envelope: one panel per axis stepped (:func:`tools.plots.step_results_figure`)."""
    from tools import plots  # matplotlib only when a plot is asked for

    plots.write_step_results(results, path, spec)


def _paper_style(results: Sequence[StepResult]) -> str:
    import numpy as np  # numpy and SciPy: see the imports above

    from fcu.simulate import StepRun
    from tools import paper_tables as pt
    from tools.grading import step_metrics

    cells: dict[str, dict[Law, pt.Cell]] = {}
    for r in results:
        run = StepRun(r.t_s, r.y / r.amplitude, np.zeros_like(r.t_s), 1.0)
        m = step_metrics(r.t_s, r.y / r.amplitude, reference=1.0)
        cells.setdefault(r.axis, {})[Law.parse(r.law)] = pt.Cell(run, m)
    complete = {a: row for a, row in cells.items() if len(row) == len(Law)}
    if len(complete) != len(AXES):
        return ""
    ordered = {a: {law: complete[a][law] for law in pt.PAPER_ORDER} for a in AXES}
    return pt.format_tables(ordered, title="Graded over MAVLink (normalised to a unit step)")


# ------------------------------------------------------------------------ main
#: The URL ``stepcmd`` listens on without ``--connect`` (or ``--spawn``): the API port, where
#: PX4 SITL (and ``fcu``) send to MAVSDK and scripts; 14550 is the ground station's.
DEFAULT_CONNECT = "udpin:127.0.0.1:14540"


def _system_id(text: str) -> int:
    """``--target-system``: a MAVLink system id, 1..255."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if not 1 <= n <= 255:
        raise argparse.ArgumentTypeError(f"must be 1..255, got {n}")
    return n


def _parser() -> argparse.ArgumentParser:
    p = cli.Parser(
        prog=PROG, description=__doc__.split("\n\n")[0],
        epilog="Everything after --spawn goes to the spawned fcu (e.g. --spawn --plant nonlinear "
               "--speedup max); stepcmd then listens on a free loopback port the fcu sends to, "
               "or on --connect's port if given.")
    p.add_argument("--version", action="version", version=f"%(prog)s {cli.version()}")
    p.add_argument("--axis", choices=AXES, help="axis to step (required unless --all)")
    p.add_argument("--amplitude", type=float,
                   help="step size: degrees for attitude (default 10), m for z (1)")
    p.add_argument("--law", help="switch FCU_LAW to this law first (pid|pd|lqr|plqr|pdlqr|pd2lqr); "
                                 "restored after")
    p.add_argument("--connect", metavar="URL",
                   help=f"MAVLink connection (default {DEFAULT_CONNECT}, the API port): udpin:HOST:PORT, "
                        "udpout:HOST:PORT, tcp:HOST:PORT, or MAVSDK's udpin://HOST:PORT, "
                        "udpout://HOST:PORT, udp://[HOST]:PORT (listen; no HOST: every interface)")
    p.add_argument("--target-system", type=_system_id, metavar="N",
                   help="grade vehicle N (1..255; default: the first autopilot heard)")
    p.add_argument("--duration", type=float, default=3.0, metavar="S", help="recording after the step, s (3)")
    p.add_argument("--spec", default="paper",
                   help="paper, or a YAML of your own bands (the paper's spec schema); with --disturb a "
                        "rejection spec YAML (default: the shipped one of the disturbance's kind)")
    p.add_argument("--disturb", metavar="WHAT",
                   help="grade the rejection of a gust (gust[:N[:E[:DUR]]], m/s from north, from east, s) in "
                        "HOLD or of a fault (UNIT:TYPE[:INSTANCE[:THRUST]], e.g. motor:wrong:1:0.5) in the "
                        "hover hold, instead of a step")
    p.add_argument("--clear-after", type=float, metavar="S",
                   help="with a --disturb fault: clear it after S vehicle seconds (default: held)")
    p.add_argument("--json", type=Path, metavar="FILE", help="write the metrics and spec checks as JSON")
    p.add_argument("--csv", type=Path, metavar="FILE",
                   help="write the response samples (axis,law,t_s,setpoint,response)")
    p.add_argument("--plot", type=Path, metavar="FILE.png",
                   help="draw the responses, one panel per axis stepped (needs the plot extra)")
    p.add_argument("--junit", type=Path, metavar="FILE", help="write a JUnit XML report, a test case a step")
    p.add_argument("--tlog", type=Path, metavar="FILE",
                   help="record every MAVLink message sent and received in FILE (a MAVProxy-style "
                        ".tlog: mavlogdump.py, MAVExplorer)")
    p.add_argument("--timeout", type=float, default=10.0, metavar="S", help="heartbeat wait, wall s (10)")
    p.add_argument("--all", action="store_true",
                   help="every axis x law (switching FCU_LAW); paper-style tables; --json/--csv/--junit "
                        "rewritten after each step")
    cli.add_progress_options(p, "--all's step k of N, elapsed, ETA")
    p.add_argument("--spawn", nargs=argparse.REMAINDER, metavar="FCU ARGS",
                   help="start an emulator (python -m fcu) for the run, with every argument that follows")
    return p


def _check_args(args: argparse.Namespace) -> None:
    """Every argument checked before connecting or spawning (:class:`cli.UsageError`)."""
    if args.disturb is not None:
        given = [o for o, v in (("--axis", args.axis), ("--all", args.all or None),
                                ("--amplitude", args.amplitude), ("--csv", args.csv), ("--plot", args.plot))
                 if v is not None]
        if given:
            raise cli.UsageError(f"{', '.join(given)}: for a step, not with --disturb")
        from tools.rejection import parse_disturbance

        args.disturbance = parse_disturbance(args.disturb, args.clear_after)
    elif args.clear_after is not None:
        raise cli.UsageError("--clear-after needs a --disturb fault")
    if args.disturb is None and not args.all and args.axis is None:
        raise cli.UsageError("--axis is required (or --all, or --disturb)")
    if args.amplitude is not None and not (math.isfinite(args.amplitude) and args.amplitude != 0.0):
        raise cli.UsageError(f"--amplitude must be a finite non-zero number, got {args.amplitude!r}")
    if not (math.isfinite(args.duration) and 0.1 <= args.duration <= 600):
        raise cli.UsageError(f"--duration must be 0.1..600 s, got {args.duration!r}")
    if not (math.isfinite(args.timeout) and 0.0 < args.timeout <= 3600):
        raise cli.UsageError(f"--timeout must be over 0 and at most 3600 s, got {args.timeout!r}")
    for option in ("json", "csv", "plot", "junit", "tlog"):
        path = getattr(args, option)
        if path is not None:
            cli.check_output(path, f"--{option}")
    if args.plot is not None:
        cli.require_module("matplotlib", "--plot", "plot")


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _spawn(emulator_args: Sequence[str], connect: str | None) -> tuple[subprocess.Popen[bytes], str]:
    """Start ``python -m fcu`` sending to a free loopback port; return it and our URL."""
    port = _free_port()
    url = connect or f"udpin:127.0.0.1:{port}"
    if connect is not None:
        port = int(connect.rsplit(":", 1)[1])
    cmd = [sys.executable, "-m", "fcu", "--mavlink", f"udpout:127.0.0.1:{port}", *emulator_args]
    _progress(f"spawning: {' '.join(cmd[1:])}")
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE), url


def stop_spawned(proc: subprocess.Popen[bytes]) -> str:
    """Stop a spawned ``fcu`` as Ctrl-C does (SIGINT; killed after 15 s) and return its stderr."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
    return err


def write_results(results: Sequence[StepResult], args: argparse.Namespace) -> None:
    """``--json``, ``--csv`` and ``--junit`` of the steps graded so far, each file replaced whole
    and atomically (:func:`fcu.atomicfile.write_atomic`: never half-written, nothing left behind)."""
    if not results:
        return
    if args.json:
        graded = [a for a in AXES if any(r.axis == a for r in results)]
        data: Any = results[0].to_json() if not args.all else {
            a: {r.law: r.to_json() for r in results if r.axis == a} for a in graded}
        text = json.dumps(data, indent=2, allow_nan=False) + "\n"
        write_atomic(args.json, text.encode(), OUTPUT_MODE)
    if args.csv:
        write_atomic(args.csv, csv_text(results).encode(), OUTPUT_MODE)
    if args.junit:
        write_atomic(args.junit, junit_xml(results), OUTPUT_MODE)


def step_progress(k: int, n: int, what: str, passed: bool, elapsed_s: float) -> str:
    """The ``--all`` line after step ``k`` of ``n`` (:func:`tools.cli.progress_line`).

    Examples
    --------
    >>> step_progress(6, 24, "roll PID", True, 60.0)
    'step 6 of 24 (roll PID): PASS; elapsed 1m00s, ETA 3m00s'
    """
    return cli.progress_line("step", k, n, what, "PASS" if passed else "FAIL", elapsed_s)


def _disturb(session: Session, args: argparse.Namespace, law: Law | None, spec: RejectionSpec) -> int:
    """``--disturb``: prepare, fly and grade (:mod:`tools.disturbcmd`), land; return the exit code."""
    from tools import disturbcmd
    from tools.rejection import FaultHit

    disturbcmd.preflight(session.link, args.disturbance)
    try:
        session.prepare("roll")
        if law is not None and args.law:
            session.set_param("FCU_LAW", int(law))
        if isinstance(args.disturbance, FaultHit):
            session.offboard()
        result = disturbcmd.fly(session, args.disturbance, spec, law.label if law is not None else "?",
                                progress=_progress)
    finally:
        session.close()
    result.print()
    if args.json:
        write_atomic(args.json, (json.dumps(result.to_json(), indent=2, allow_nan=False) + "\n").encode(),
                     OUTPUT_MODE)
    if args.junit:
        failed = [f"{n}: {d}" for n, ok, d, _ in result.lines if not ok]
        write_atomic(args.junit, _junit([("stepcmd.disturb", f"{result.what} {result.law}", None, failed,
                                          result.to_json())]), OUTPUT_MODE)
    return 0 if result.passed else 1


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point; returns the exit code (0 pass, 1 spec failed, 2 error)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    spawn_args: list[str] | None = None
    if "--spawn" in argv:  # everything after it is the emulator's, even --help
        i = argv.index("--spawn")
        argv, spawn_args = argv[:i], argv[i + 1:]
    proc: subprocess.Popen[bytes] | None = None
    link: GroundLink | None = None
    try:
        args = _parser().parse_args(argv)
        _check_args(args)
        laws = [Law.parse(args.law)] if args.law else []
        # numpy and pymavlink: after the arguments (see the imports above)
        from tools import paper_tables as pt
        from tools.grading import load_spec
        from tools.ground import GroundError, GroundLink, parse_url

        if args.disturb is None:
            spec = load_spec(args.spec)
        else:
            from tools.rejection import default_spec, load_rejection_spec

            rejection_spec = default_spec(args.disturbance) if args.spec == "paper" \
                else load_rejection_spec(args.spec)

        connect = parse_url(args.connect) if args.connect is not None else None
        if connect is not None and connect.startswith("udpin:0.0.0.0:"):
            _progress(f"listening on every interface ({connect}): any host can reach this run")
        if spawn_args is not None:
            proc, url = _spawn(spawn_args, connect)
        else:
            url = connect or DEFAULT_CONNECT
        link = GroundLink(url, target_system=args.target_system, tlog=args.tlog)
        _progress(f"waiting for a heartbeat on {url}")
        spawned = proc

        def exited() -> str | None:
            if spawned is None or spawned.poll() is None:
                return None
            err = stop_spawned(spawned).strip().splitlines()
            return f"the spawned emulator exited: {err[-1] if err else spawned.returncode}"
        link.wait_heartbeat(args.timeout, abort=exited)
        _progress(f"connected to system {link.target_system}")
        session = Session(link)
        results: list[StepResult] = []
        try:
            original_law = Law(int(link.get_number("FCU_LAW")))
        except (GroundError, ValueError):
            original_law = None
        if args.disturb is not None:
            return _disturb(session, args, laws[0] if laws else original_law, rejection_spec)
        if args.all:
            if original_law is None:
                raise GroundError("--all needs the FCU_LAW parameter (this project's emulator)")
            plan: list[tuple[str, Law | None]] = [(axis, law) for axis in AXES for law in pt.PAPER_ORDER]
        else:
            plan = [(args.axis, laws[0] if laws else original_law)]
        started = time.monotonic()
        report = _progress if cli.progress_reporter(args) is not None else None  # prefixed with our name
        try:
            session.prepare(plan[0][0])
            session.offboard()
            current = original_law
            for k, (axis, law) in enumerate(plan, 1):
                if law is not None and law is not current:
                    session.set_param("FCU_LAW", int(law))
                    current = law
                amp = args.amplitude if args.amplitude is not None else (1.0 if axis == "z" else 10.0)
                amplitude = amp if axis == "z" else math.radians(amp)
                label = law.label if law is not None else "?"
                results.append(session.step(axis, amplitude, args.duration, label, spec))
                if not args.all:
                    print_result(results[-1])
                else:
                    write_results(results, args)  # an interrupted run keeps what it graded
                    if report is not None:
                        report(step_progress(k, len(plan), f"{axis} {label}", results[-1].passed,
                                             time.monotonic() - started))
        finally:
            session.close()
        if args.all:
            table = _paper_style(results)
            print(table)
            print(f"{sum(r.passed for r in results)} of {len(results)} steps passed the spec")
        write_results(results, args)
        if args.plot:
            write_plot(results, args.plot, spec)
        return 0 if all(r.passed for r in results) else 1
    except (cli.UsageError, EmulatorError, OSError, ValueError) as exc:
        return cli.fail(PROG, exc)
    except KeyboardInterrupt:  # Ctrl-C: the vehicle was landed and restored by Session.close
        _progress("interrupted" + (" (the steps graded so far are written)" if "--all" in argv else ""))
        return 130
    finally:
        if link is not None:
            _progress(f"link: {link.stats.describe()}")
            link.close()
        if proc is not None:
            err = stop_spawned(proc)
            if proc.returncode not in (0, None) and err:
                sys.stderr.write(f"{PROG}: emulator: {err.strip().splitlines()[-1]}\n")


if __name__ == "__main__":
    raise SystemExit(main())
