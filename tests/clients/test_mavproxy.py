"""MAVProxy 1.8 scripted through its console, flying the emulator over loopback UDP.

MAVProxy runs as a real interactive process on a pseudo-terminal (pexpect): it reads
commands from its console (``--non-interactive`` and ``--daemon`` would ignore stdin) and
we read what it prints. ``HOME`` is a temporary folder, so no user ``mavinit.scr`` runs,
and ``--no-state`` keeps logs off the disk. All the default modules load, as for a user.

MAVProxy cannot stream offboard setpoints by itself, so a small pymavlink sender on the
emulator's second link streams SET_ATTITUDE_TARGET (and, for the altitude step,
SET_POSITION_TARGET_LOCAL_NED z) at 20 Hz while every mode change, arming, take-off and
landing goes through MAVProxy's console, and every check reads MAVProxy's own view
(``status MSG``, ``param show``/``param fetch``, COMMAND_ACK lines).

MAVProxy 1.8.75 quirks met here (client side, not the emulator's):

* ``mode NAME`` with a PX4 autopilot fails before sending anything: ``cmd_mode``
  (``MAVProxy/modules/mavproxy_mode.py``) passes the ``(base_mode, main, sub)`` tuple of
  pymavlink's ``px4_map`` to ``master.set_mode(modenum)``, which puts the tuple into
  COMMAND_LONG param1 (``pymavlink/mavutil.py`` ``set_mode_px4``) and MAVProxy prints
  ``ERROR in command ['LOITER']: required argument is not a float``. :meth:`MavProxy.mode`
  tries ``mode NAME`` first and, on exactly that error, sends the same request with
  ``long DO_SET_MODE 1 MAIN SUB`` (PX4's base mode, main mode and sub mode; docs/mavlink.md).
* ``land`` sends MAV_CMD_DO_LAND_START ("go to the mission's landing sequence"), which PX4
  acts on only with a planned mission landing (its navigator warns "planned mission landing
  not available") and the emulator answers UNSUPPORTED; we land with ``long NAV_LAND`` or
  the LAND mode instead.
* The "Mode X" announcement is rate-limited to one per 2 s, so modes are checked in
  ``status HEARTBEAT`` (custom_mode), never from the announcement.
"""

from __future__ import annotations

import io
import math
import os
import re
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

pexpect = pytest.importorskip("pexpect", reason="pexpect (PyPI) is needed to drive MAVProxy's console")
pytest.importorskip("MAVProxy", reason="MAVProxy (PyPI 'MAVProxy' 1.8.x) is not installed")

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from tests.clients.conftest import EmulatorProcess, StartEmulator  # noqa: E402

mav = mavutil.mavlink
#: PX4 custom_mode (main << 16 | sub << 24) and the (main, sub) pair DO_SET_MODE takes.
PX4_MODES: dict[str, tuple[int, int]] = {
    "OFFBOARD": (6, 0), "LOITER": (4, 3), "TAKEOFF": (4, 2), "LAND": (4, 6), "STABILIZED": (7, 0),
}
STEP_RAD = math.radians(10.0)
MAVPROXY_PX4_MODE_BUG = "required argument is not a float"
#: z position only: every POSITION_TARGET_TYPEMASK bit set except Z_IGNORE (4).
Z_ONLY_TYPEMASK = 0b1101_1111_1011


def custom_mode(name: str) -> int:
    main, sub = PX4_MODES[name]
    return main << 16 | sub << 24


class MavProxy:
    """A MAVProxy console on a pty: send a line, expect what it prints, read ``status`` fields."""

    def __init__(self, port: int, home: Path) -> None:
        self.transcript = io.StringIO()
        self.mode_fallbacks: list[str] = []
        self.child = pexpect.spawn(
            sys.executable, ["-m", "MAVProxy.mavproxy", f"--master=udpin:127.0.0.1:{port}", "--no-state"],
            cwd=str(home), env=dict(os.environ, HOME=str(home)), encoding="utf-8", codec_errors="replace",
            timeout=10, dimensions=(50, 400))
        self.child.logfile_read = self.transcript

    def close(self) -> None:
        if self.child.isalive():
            self.child.sendeof()  # console EOF: MAVProxy's input loop stops it
            try:
                self.child.expect(pexpect.EOF, timeout=5)
            except pexpect.TIMEOUT:
                pass
        self.child.close(force=True)

    def tail(self, n: int = 3000) -> str:
        return self.transcript.getvalue()[-n:]

    def expect(self, patterns: str | list[str], timeout_s: float, what: str) -> int:
        """Index of the first of ``patterns`` MAVProxy prints within ``timeout_s``; fails otherwise."""
        try:
            return int(self.child.expect(patterns, timeout=timeout_s))
        except (pexpect.TIMEOUT, pexpect.EOF) as exc:
            pytest.fail(f"MAVProxy: no {what} within {timeout_s} s ({type(exc).__name__}); "
                        f"console tail:\n{self.tail()}")

    def command(self, line: str) -> None:
        self.child.sendline(line)

    def ack(self, command_name: str, timeout_s: float = 5.0) -> str:
        """The result MAVProxy prints for the COMMAND_ACK of ``command_name``."""
        self.expect(rf"Got COMMAND_ACK: {command_name}: (\w+)", timeout_s, f"COMMAND_ACK for {command_name}")
        return str(self.child.match.group(1))

    def status(self, msg_type: str) -> dict[str, float]:
        """The numeric fields of the last ``msg_type`` MAVProxy received (``status MSG``)."""
        self.command(f"status {msg_type}")
        self.expect(rf"\d+: {msg_type} \{{([^}}]*)\}}", 3.0, f"'status {msg_type}' output")
        fields: dict[str, float] = {}
        for name, value in re.findall(r"(\w+) : ([^,]+)", self.child.match.group(1)):
            try:
                fields[name] = float(value)
            except ValueError:
                pass
        return fields

    def wait_status(self, msg_type: str, ok: Callable[[dict[str, float]], bool], timeout_s: float,
                    what: str) -> dict[str, float]:
        """Poll ``status msg_type`` (every 0.2 s) until ``ok`` holds."""
        deadline = time.monotonic() + timeout_s
        last: dict[str, float] = {}
        while time.monotonic() < deadline:
            last = self.status(msg_type)
            if ok(last):
                return last
            time.sleep(0.2)
        pytest.fail(f"MAVProxy: no {what} within {timeout_s} s (last {msg_type}: {last}); "
                    f"console tail:\n{self.tail()}")

    def wait_mode(self, name: str, timeout_s: float = 5.0) -> dict[str, float]:
        return self.wait_status("HEARTBEAT", lambda hb: hb.get("custom_mode") == custom_mode(name),
                                timeout_s, f"HEARTBEAT in {name}")

    def wait_armed(self, armed: bool, timeout_s: float) -> None:
        def ok(hb: dict[str, float]) -> bool:
            return bool(int(hb.get("base_mode", 0)) & mav.MAV_MODE_FLAG_SAFETY_ARMED) == armed

        self.wait_status("HEARTBEAT", ok, timeout_s, "armed HEARTBEAT" if armed else "disarmed HEARTBEAT")

    def mode(self, name: str) -> str:
        """``mode NAME`` (``long DO_SET_MODE`` if MAVProxy hits its PX4 mode bug); the ACK's result."""
        self.command(f"mode {name}")
        ack_re = r"Got COMMAND_ACK: DO_SET_MODE: (\w+)"
        if self.expect([ack_re, re.escape(MAVPROXY_PX4_MODE_BUG)], 5.0, f"reply to 'mode {name}'") == 1:
            self.mode_fallbacks.append(name)
            main, sub = PX4_MODES[name]
            self.command(f"long DO_SET_MODE 1 {main} {sub}")
            self.expect(ack_re, 5.0, f"COMMAND_ACK for DO_SET_MODE {name}")
        return str(self.child.match.group(1))

    def param_show(self, name: str) -> float:
        self.command(f"param show {name}")
        self.expect(rf"{name} {{2,}}(\S+)", 3.0, f"'param show {name}' output")
        return float(self.child.match.group(1))

    def param_fetch(self, name: str) -> float:
        """Read one parameter again from the vehicle (PARAM_REQUEST_READ) and return what came back."""
        self.command(f"param fetch {name}")
        self.expect(rf"{name} = (\S+)", 5.0, f"PARAM_VALUE for {name}")
        return float(self.child.match.group(1))

    def wait_param(self, name: str, value: float, timeout_s: float = 5.0) -> None:
        """``param fetch`` until the vehicle reports ``value`` (a ``param set`` is asynchronous)."""
        deadline = time.monotonic() + timeout_s
        got = self.param_fetch(name)
        while not math.isclose(got, value, rel_tol=1e-6) and time.monotonic() < deadline:
            time.sleep(0.2)
            got = self.param_fetch(name)
        assert got == pytest.approx(value), f"{name} is {got} on the vehicle, set to {value}"

    def roll(self) -> float:
        return self.status("ATTITUDE")["roll"]


class SetpointStreamer:
    """A pymavlink offboard sender: SET_ATTITUDE_TARGET (and z, when set) at 20 Hz on its own link."""

    def __init__(self, port: int) -> None:
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=254,
                                               source_component=mav.MAV_COMP_ID_ONBOARD_COMPUTER)
        self.roll_rad = 0.0
        self.z_ned_m: float | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="setpoints", daemon=True)

    def start(self) -> None:
        # udpin learns where the emulator is from its first datagram.
        assert self.conn.wait_heartbeat(timeout=10), "setpoint link: no HEARTBEAT from the emulator"
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self.conn.close()

    def _run(self) -> None:
        t0 = time.monotonic()
        while not self._stop.wait(0.05):
            boot_ms = int((time.monotonic() - t0) * 1e3)
            r = self.roll_rad
            q = [math.cos(r / 2), math.sin(r / 2), 0.0, 0.0]
            # Rates and thrust ignored: the altitude is the z law's, on the z target below.
            self.conn.mav.set_attitude_target_send(boot_ms, 1, 1, 0b0100_0111, q, 0.0, 0.0, 0.0, 0.5)
            if self.z_ned_m is not None:
                self.conn.mav.set_position_target_local_ned_send(
                    boot_ms, 1, 1, mav.MAV_FRAME_LOCAL_NED, Z_ONLY_TYPEMASK,
                    0.0, 0.0, self.z_ned_m, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            while self.conn.recv_msg() is not None:  # keep the socket drained
                pass


@pytest.fixture
def session(emulator: StartEmulator, tmp_path: Path, request: pytest.FixtureRequest
            ) -> Iterator[tuple[EmulatorProcess, MavProxy, SetpointStreamer]]:
    """Emulator (plant from the test's ``plant`` parameter), MAVProxy on link 1, setpoints on link 2."""
    emu = emulator(request.param, 2)
    console = MavProxy(emu.ports[0], tmp_path)
    streamer = SetpointStreamer(emu.ports[1])
    try:
        yield emu, console, streamer
    finally:
        streamer.stop()
        console.close()


def connect(console: MavProxy) -> int:
    """Wait for MAVProxy to see the vehicle and download its parameters; their count."""
    console.expect(r"Detected vehicle 1:1", 20.0, "vehicle detection")
    console.expect(r"Received (\d+) parameters", 20.0, "parameter download")
    return int(console.child.match.group(1))


def offboard_roll_step(console: MavProxy, streamer: SetpointStreamer) -> None:
    """Stream level setpoints, enter OFFBOARD through MAVProxy, step the roll 10° and check it follows."""
    streamer.start()
    time.sleep(0.3)  # a few setpoints in: PX4 refuses OFFBOARD without a fresh one
    assert console.mode("OFFBOARD") == "ACCEPTED"
    console.wait_mode("OFFBOARD")
    streamer.roll_rad = STEP_RAD
    console.wait_status("ATTITUDE", lambda a: abs(a["roll"] - STEP_RAD) < 0.01, 5.0, "roll at 10°")
    time.sleep(0.5)
    assert console.roll() == pytest.approx(STEP_RAD, abs=0.01)  # and it stays there


@pytest.mark.parametrize("session", ["paper"], indirect=True)
def test_paper_plant_attitude_params_offboard_step_hold_land(
        session: tuple[EmulatorProcess, MavProxy, SetpointStreamer]) -> None:
    emu, console, streamer = session
    n_params = connect(console)
    assert n_params > 50

    # Attitude, as MAVProxy keeps it: level and disarmed.
    attitude = console.status("ATTITUDE")
    assert abs(attitude["roll"]) < 0.01 and abs(attitude["pitch"]) < 0.01
    hb = console.status("HEARTBEAT")
    assert (hb["type"], hb["autopilot"]) == (mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4)

    # Parameters: an INT32 (bytewise, PX4 style) and a float, set and read back from the vehicle.
    assert console.param_show("FCU_LAW") == 5
    console.command("param set FCU_LAW 2")
    console.wait_param("FCU_LAW", 2)
    assert console.param_show("FCU_LAW") == 2
    console.command("param set MIS_TAKEOFF_ALT 3.5")
    console.wait_param("MIS_TAKEOFF_ALT", 3.5)

    console.command("arm throttle")
    assert console.ack("COMPONENT_ARM_DISARM") == "ACCEPTED"
    console.wait_armed(True, 5.0)

    # OFFBOARD without any setpoint is refused, as PX4 does.
    console.command("long DO_SET_MODE 1 6 0")
    assert console.ack("DO_SET_MODE") != "ACCEPTED"

    offboard_roll_step(console, streamer)
    assert console.mode("LOITER") == "ACCEPTED"  # HOLD levels the vehicle
    console.wait_mode("LOITER")
    console.wait_status("ATTITUDE", lambda a: abs(a["roll"]) < 0.01, 5.0, "level attitude in HOLD")
    streamer.stop()

    # AUTO.LAND: the paper plant has no ground, so it touches down (and disarms) at once.
    assert console.mode("LAND") == "ACCEPTED"
    console.wait_armed(False, 10.0)
    emu.assert_healthy()


@pytest.mark.parametrize("session", ["nonlinear"], indirect=True)
def test_nonlinear_plant_takeoff_offboard_steps_hold_land(
        session: tuple[EmulatorProcess, MavProxy, SetpointStreamer]) -> None:
    emu, console, streamer = session
    connect(console)
    landed = console.status("EXTENDED_SYS_STATE")
    assert landed["landed_state"] == mav.MAV_LANDED_STATE_ON_GROUND

    console.command("arm throttle")
    assert console.ack("COMPONENT_ARM_DISARM") == "ACCEPTED"
    console.wait_armed(True, 5.0)
    console.command("takeoff 2")  # NAV_TAKEOFF, param7 = 2 m
    assert console.ack("NAV_TAKEOFF") == "ACCEPTED"
    console.wait_status("LOCAL_POSITION_NED", lambda p: p["z"] < -1.8, 15.0, "altitude 2 m (z < -1.8)")
    console.wait_mode("LOITER", 10.0)  # the take-off ends in HOLD
    assert console.status("EXTENDED_SYS_STATE")["landed_state"] == mav.MAV_LANDED_STATE_IN_AIR

    offboard_roll_step(console, streamer)
    # Altitude step through SET_POSITION_TARGET_LOCAL_NED z (NED: 1 m up is z − 1), level again.
    streamer.roll_rad = 0.0
    streamer.z_ned_m = -3.0
    console.wait_status("LOCAL_POSITION_NED", lambda p: abs(p["z"] + 3.0) < 0.1, 15.0, "altitude 3 m")
    console.wait_status("ATTITUDE", lambda a: abs(a["roll"]) < 0.02, 5.0, "level attitude")

    assert console.mode("LOITER") == "ACCEPTED"
    console.wait_mode("LOITER")
    streamer.stop()
    time.sleep(1.5)  # HOLD does not need setpoints: no failsafe once they stop
    hb = console.status("HEARTBEAT")
    assert hb["custom_mode"] == custom_mode("LOITER")
    assert console.status("LOCAL_POSITION_NED")["z"] == pytest.approx(-3.0, abs=0.2)

    console.command("long NAV_LAND")
    assert console.ack("NAV_LAND") == "ACCEPTED"
    console.wait_mode("LAND")
    console.wait_armed(False, 25.0)
    assert console.status("EXTENDED_SYS_STATE")["landed_state"] == mav.MAV_LANDED_STATE_ON_GROUND
    assert console.status("LOCAL_POSITION_NED")["z"] == pytest.approx(0.0, abs=0.1)
    emu.assert_healthy()

