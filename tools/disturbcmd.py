"""``stepcmd --disturb``: a gust or a fault flown over MAVLink against a vehicle holding still, graded.

The ground side of :mod:`tools.rejection` (the disturbances, the spec and the grading
are that module's): the same two flights as its offline ones, commanded the way a
ground station commands PX4.

* **A fault** (``UNIT:TYPE[:INSTANCE[:THRUST]]``): in OFFBOARD, the level hover
  setpoint streamed (the paper's four laws holding it) for :data:`tools.rejection.SETTLE_S`
  of vehicle time; then ``SYS_FAILURE_EN`` 1 (set before, restored after) and
  MAV_CMD_INJECT_FAILURE (unit, type, instance; a motor's ``wrong`` thrust through
  ``SYS_FAIL_MOT_WRG``); with ``--clear-after S`` its ``ok`` once S vehicle seconds have
  passed (the time the vehicle's log shows between the two is what is reported: a
  ground station cannot time the clearing to the tick). Graded from the vehicle's own
  loop record (:mod:`tools.logfetch`), fetched after the window: each axis's deviation
  from its setpoint from the first tick whose ``failures`` flags show the fault. A fault
  still active at the end of the window is cleared before landing.
* **A gust** (``gust:N:E:DUR``): in HOLD (after take-off), ``SIM_WIND_GST_T0`` set
  :data:`GUST_LEAD_S` of vehicle time ahead, then the peak and, last, its length (the
  gust is off until its length is set; restored after). The vehicle must have a drag
  (``AF_KDV`` > 0, read when the vehicle is made: ``fcu --params FILE``); the gust must
  not have started before its parameters were all confirmed (else a usage error: a
  slower ``--speedup``). Graded from LOCAL_POSITION_NED (the loop record holds the axes,
  not the position): the horizontal and vertical distance from the position at T0.

The result's lines are :func:`tools.rejection.grade_deviations`' against the shipped spec
of the disturbance's kind or ``--spec FILE`` (a rejection spec, :mod:`tools.rejection`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from tools.rejection import (
    AXIS_QUANTITIES,
    POSITION_QUANTITIES,
    SETTLE_S,
    Disturbance,
    FaultHit,
    Gust,
    Rejection,
    RejectionSpec,
    axis_deviations,
    grade_deviations,
    position_deviations,
)

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    from tools.ground import GroundLink
    from tools.logfetch import LoopRecord


class HoldSession(Protocol):
    """What the flights need of a ground session (:class:`tools.stepcmd.Session`)."""

    link: GroundLink
    hold: list[float]
    wall_per_sim: float

    def set_param(self, name: str, value: float) -> None:
        """Set a parameter, restored when the session closes."""

    def stream(self, sp: Sequence[float]) -> None:
        """Stream the attitude and altitude setpoint ``sp`` (and keep streaming it)."""

    def fetch_record(self, since_s: float, until_s: float) -> LoopRecord | None:
        """The vehicle's loop record of ``[since_s, until_s]`` (s), or None without one."""

#: A gust's start is set this far ahead of the vehicle's clock, s (its parameters take a
#: few round trips to set; a lockstep vehicle runs on meanwhile).
GUST_LEAD_S = 3.0
#: The vehicle's log is fetched from this long before the fault to as long after the window, s.
LOG_MARGIN_S = 0.2


@dataclass(frozen=True)
class DisturbResult:
    """One graded disturbance.

    Attributes
    ----------
    what : str
        The disturbance as flown (a cleared fault with the length the vehicle logged).
    law : str
        The law flown (``FCU_LAW`` label, "?" if unknown).
    t0_s : float
        Vehicle time of the disturbance's start, s.
    source : str
        What was graded: ``"vehicle log"`` or ``"telemetry"``.
    lines : list of (str, bool, str, Rejection)
        :func:`tools.rejection.grade_deviations`' lines.
    """

    what: str
    law: str
    t0_s: float
    source: str
    lines: list[tuple[str, bool, str, Rejection]]

    @property
    def passed(self) -> bool:
        """Every spec line passed."""
        return all(ok for _, ok, _, _ in self.lines)

    def to_json(self) -> dict[str, Any]:
        """The lines with their metrics (nan as null) and the verdict."""
        def num(v: float) -> float | None:
            return v if math.isfinite(v) else None
        return {"disturbance": self.what, "law": self.law, "t0_s": self.t0_s, "source": self.source,
                "spec": [{"name": n, "passed": ok, "detail": d, "peak": num(r.peak),
                          "peak_t_s": num(r.peak_t_s), "recovery_s": num(r.recovery_s)}
                         for n, ok, d, r in self.lines],
                "passed": self.passed}

    def print(self) -> None:
        """The result on stdout, as ``python -m tools.rejection`` prints it."""
        print(f"{self.what}, law {self.law}, from t = {self.t0_s:.3f} s")
        print(f"  graded from the {self.source}")
        for name, ok, detail, _ in self.lines:
            print(f"  [{'pass' if ok else 'FAIL'}] {name}: {detail}")
        print(f"  verdict: {'PASS' if self.passed else 'FAIL'}")


def preflight(link: GroundLink, disturbance: Disturbance) -> None:
    """Refuse, before arming, a disturbance the vehicle cannot feel (a gust without a drag).

    Raises
    ------
    tools.ground.GroundError
        ``AF_KDV`` is 0 (or unknown) for a gust.
    """
    from tools.ground import GroundError  # pymavlink: imported once the arguments are checked

    if isinstance(disturbance, Gust) and link.get_number("AF_KDV") <= 0.0:
        raise GroundError("the vehicle has no drag (AF_KDV 0): a gust cannot push it; start it with "
                          "AF_KDV > 0 (fcu --params FILE, read when the vehicle is made)")


def fly(session: HoldSession, disturbance: Disturbance, spec: RejectionSpec, law: str, *,
        progress: Callable[[str], None]) -> DisturbResult:
    """Fly ``disturbance`` on the prepared (armed, airborne) vehicle of ``session`` and grade it;
    ``progress`` gets the warnings (a line each).

    Raises
    ------
    tools.ground.GroundError
        A refused command or parameter, a vehicle without what the flight needs (a loop
        record for a fault, a drag for a gust), a timeout.
    """
    if isinstance(disturbance, Gust):
        spec.check_measured(POSITION_QUANTITIES, "a gust's HOLD flight")
        return _gust(session, disturbance, spec, law)
    spec.check_measured(AXIS_QUANTITIES, "a fault's hover hold")
    return _fault(session, disturbance, spec, law, progress)


def _stream_until(session: HoldSession, t_s: float, what: str) -> None:
    """Stream the session's hold setpoint (it goes on streaming it while the link pumps) until
    the vehicle's clock reaches ``t_s`` (s); :class:`tools.ground.GroundError` naming ``what``
    if it does not within four times the wall time that should take, plus 30 s."""
    link = session.link
    session.stream(session.hold)
    link.wait(lambda: link.t.sim_s >= t_s, what=what,
              wall_timeout_s=max(t_s - link.t.sim_s, 0.0) * session.wall_per_sim * 4 + 30.0)


def _inject(link: GroundLink, hit: FaultHit, ftype: int) -> None:
    from tools.ground import mav  # pymavlink: imported once the arguments are checked

    kind = "ok" if ftype == 0 else hit.fault.type.label
    link.require(mav.MAV_CMD_INJECT_FAILURE, int(hit.fault.unit), ftype, hit.fault.instance,
                 what=f"MAV_CMD_INJECT_FAILURE ({hit.fault.unit.label} {kind})")


def _fault(session: HoldSession, hit: FaultHit, spec: RejectionSpec, law: str,
           progress: Callable[[str], None]) -> DisturbResult:
    from fcu.faults import RECORDED_UNITS, FailureType, FailureUnit
    from tools.gaps import find_gaps
    from tools.ground import GroundError

    link = session.link
    session.set_param("SYS_FAILURE_EN", 1)
    f = hit.fault
    if f.unit is FailureUnit.MOTOR and f.type is FailureType.WRONG and f.thrust is not None:
        session.set_param("SYS_FAIL_MOT_WRG", f.thrust)
    _stream_until(session, link.t.sim_s + SETTLE_S, "the hold before the fault")
    t_cmd = link.t.sim_s
    _inject(link, hit, int(hit.fault.type))
    cleared = False
    try:
        if hit.clear_after_s is not None:
            _stream_until(session, t_cmd + hit.clear_after_s, "the fault's length")
            _inject(link, hit, int(FailureType.OK))
            cleared = True
        _stream_until(session, t_cmd + spec.window_s + LOG_MARGIN_S, "the window")
    finally:
        if not cleared:
            try:
                _inject(link, hit, int(FailureType.OK))
            except GroundError as exc:
                progress(f"warning: the fault could not be cleared: {exc}")
    record = session.fetch_record(t_cmd - LOG_MARGIN_S, t_cmd + spec.window_s + 2 * LOG_MARGIN_S)
    if record is None:
        raise GroundError("a fault is graded from the vehicle's loop record, and this vehicle has none")
    t = record.t_s
    bit = 1 << RECORDED_UNITS.index(f.unit)
    on = (record.failures & bit) != 0
    hits = np.flatnonzero(on & (t >= t_cmd - LOG_MARGIN_S))
    if hits.size == 0:
        raise GroundError(f"the vehicle's log shows no {f.unit.label} fault in force after t = {t_cmd:.3f} s")
    t0 = float(t[hits[0]])
    what = f.text
    if hit.clear_after_s is not None:
        off = np.flatnonzero(~on & (t > t0))
        what += f" for {float(t[off[0]]) - t0:.3f} s" if off.size else " (not cleared in the log's span)"
    keep = (t >= t0 - 1e-6) & (t <= t0 + spec.window_s + 1e-6)
    lost = find_gaps(t[keep])
    if lost.missing or t[keep][-1] < t0 + spec.window_s - 0.01:
        raise GroundError(f"the vehicle's log of the window misses ticks: {lost.describe()}")
    run = axis_deviations(t[keep], record.y[keep] - record.setpoint[keep])
    return DisturbResult(what, law, t0, "vehicle log", grade_deviations(run, spec))


def _gust(session: HoldSession, gust: Gust, spec: RejectionSpec, law: str) -> DisturbResult:
    from tools.ground import PX4_HOLD, GroundError, custom_mode

    link = session.link
    preflight(link, gust)
    samples: list[tuple[float, float, float, float]] = []

    def record(msg: Any) -> None:
        if msg.get_type() == "LOCAL_POSITION_NED":
            samples.append((msg.time_boot_ms / 1000.0, msg.x, msg.y, msg.z))
    link.on_sample = record
    try:
        link.wait_sim(SETTLE_S, wall_timeout_s=SETTLE_S * session.wall_per_sim * 4 + 30.0)
        t0 = link.t.sim_s + GUST_LEAD_S
        session.set_param("SIM_WIND_GST_DUR", 0.0)  # off while the others change
        session.set_param("SIM_WIND_GST_T0", t0)
        session.set_param("SIM_WIND_GST_N", gust.north_mps)
        session.set_param("SIM_WIND_GST_E", gust.east_mps)
        session.set_param("SIM_WIND_GST_DUR", gust.duration_s)
        if link.t.sim_s >= t0:
            raise GroundError(f"the gust's parameters were confirmed at t = {link.t.sim_s:.3f} s, after its "
                              f"start at {t0:.3f} s: fly the vehicle slower (--speedup)")
        link.wait(lambda: link.t.sim_s >= t0 + spec.window_s + 0.1,
                  wall_timeout_s=(GUST_LEAD_S + spec.window_s) * session.wall_per_sim * 4 + 30.0,
                  what=f"{spec.window_s:g} s after the gust")
    finally:
        link.on_sample = None
    if link.t.custom_mode != custom_mode(PX4_HOLD):
        raise GroundError(f"the vehicle left HOLD during the gust (custom_mode 0x{link.t.custom_mode:08x})")
    data = np.array(sorted({s[0]: s for s in samples}.values()))
    if data.size == 0:
        raise GroundError("no LOCAL_POSITION_NED received during the gust")
    before = np.flatnonzero(data[:, 0] <= t0 + 1e-6)
    if before.size == 0:
        raise GroundError("no LOCAL_POSITION_NED received before the gust's start")
    rows = data[before[-1]:]
    rows = rows[rows[:, 0] <= t0 + spec.window_s + 1e-6]
    if rows.shape[0] < 3:
        raise GroundError(f"only {rows.shape[0]} positions received in the window: telemetry too slow?")
    # NED with z turned up: the deviations are distances, the horizontal axes' order does not matter.
    xyz = np.column_stack([rows[:, 1], rows[:, 2], -rows[:, 3]])
    t = np.concatenate([[t0], rows[1:, 0]])
    return DisturbResult(gust.text, law, t0, "telemetry", grade_deviations(position_deviations(t, xyz), spec))
