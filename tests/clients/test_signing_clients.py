"""MAVLink 2 signing with real clients, against ``python -m fcu --signing-key FILE`` over UDP.

pymavlink (``mavutil`` with ``setup_signing``) and MAVProxy's ``signing`` module as the
ground station; a raw socket as the stranger who sends unsigned, wrongly signed and
replayed frames (1 000 of each) and must never be obeyed. Every link here is a loopback
link, or ``udpin:0.0.0.0`` with a loopback peer (a remote link is allowed only when it
requires signing, or with ``--allow-unsigned-remote``).
"""

from __future__ import annotations

import hashlib
import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav

from tests.clients.conftest import REPO, EmulatorProcess, StartEmulator, free_udp_ports

PASSPHRASE = "correct-horse-battery-staple"
KEY = hashlib.sha256(PASSPHRASE.encode()).digest()  # MAVProxy's `signing key PASS`
OTHER_KEY = hashlib.sha256(b"a stranger's key").digest()
ARM = mav.MAV_CMD_COMPONENT_ARM_DISARM
TRIES = 1000


def key_file(tmp_path: Path) -> Path:
    path = tmp_path / "signing.key"
    path.write_bytes(KEY)
    path.chmod(0o600)
    return path


def signed_client(port: int, key: bytes | None, *, direction: str = "udpin") -> mavutil.mavfile:
    """A pymavlink ground station on ``port`` (signing with ``key`` if given) that has heard the vehicle."""
    conn = mavutil.mavlink_connection(f"{direction}:127.0.0.1:{port}", source_system=255,
                                      source_component=190)
    if key is not None:
        conn.setup_signing(key, sign_outgoing=True)
    deadline = time.monotonic() + 15.0
    while time.monotonic() < deadline:
        if direction == "udpout":  # the vehicle's udpin learns us from a valid frame (once it listens)
            conn.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        if conn.wait_heartbeat(timeout=0.5):
            return conn
    pytest.fail("no HEARTBEAT from the emulator")


def armed(conn: mavutil.mavfile) -> bool:
    hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=3)
    assert hb is not None, "no HEARTBEAT"
    return bool(hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)


def wait_armed(conn: mavutil.mavfile, value: bool, timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if armed(conn) == value:
            return True
    return False


def command_ack(conn: mavutil.mavfile, command: int, *params: float, timeout_s: float = 3.0) -> int | None:
    p = (list(params) + [0.0] * 7)[:7]
    conn.mav.command_long_send(1, 1, command, 0, *p)
    ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=timeout_s,
                          condition=f"COMMAND_ACK.command=={command}")
    return None if ack is None else int(ack.result)


def read_param(conn: mavutil.mavfile, name: str) -> float:
    for _ in range(5):
        conn.mav.param_request_read_send(1, 1, name.encode(), -1)
        msg = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=1.0,
                              condition=f"PARAM_VALUE.param_id=='{name}'")
        if msg is not None:
            return float(msg.param_value)
    pytest.fail(f"no PARAM_VALUE for {name}")


class Stranger:
    """A raw UDP socket that sends frames to the vehicle's port and records what comes back."""

    def __init__(self, vehicle: tuple[str, int]) -> None:
        self.vehicle = vehicle
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.parser = mav.MAVLink(None)
        self.parser.robust_parsing = True
        self.seen: list[mav.MAVLink_message] = []

    def send_many(self, frame: bytes | list[bytes], n: int) -> None:
        frames = frame if isinstance(frame, list) else [frame]
        for i in range(n):
            self.sock.sendto(frames[i % len(frames)], self.vehicle)
            if i % 50 == 49:
                time.sleep(0.005)  # ~10 k datagrams/s: well under the input budget, nothing shed
                self.drain()
        time.sleep(0.3)
        self.drain()

    def drain(self) -> None:
        while True:
            try:
                data = self.sock.recv(65535)
            except BlockingIOError:
                return
            self.seen += [m for m in self.parser.parse_buffer(data) or [] if m.get_type() != "BAD_DATA"]

    def replies(self, kind: str) -> list[mav.MAVLink_message]:
        return [m for m in self.seen if m.get_type() == kind]

    def close(self) -> None:
        self.sock.close()


def packer(key: bytes | None, link_id: int = 7) -> mav.MAVLink:
    m = mav.MAVLink(None, 255, 190)
    if key is not None:
        m.signing.secret_key, m.signing.sign_outgoing, m.signing.link_id = key, True, link_id
        m.signing.timestamp = int((time.time() - 1420070400) * 1e5)
    return m


def frame(m: mav.MAVLink, msg: mav.MAVLink_message) -> bytes:
    data = bytes(msg.pack(m))
    m.seq = (m.seq + 1) % 256
    return data


def arm_msg(value: int) -> mav.MAVLink_command_long_message:
    """ARM (1), or a forced DISARM (0: the paper plant counts as flying once armed)."""
    return mav.MAVLink_command_long_message(1, 1, ARM, 0, value, 0 if value else 21196, 0, 0, 0, 0, 0)


@pytest.fixture
def signed_vehicle(emulator: StartEmulator,
                   tmp_path: Path) -> Iterator[tuple[EmulatorProcess, mavutil.mavfile]]:
    """fcu with a key file, its one link requiring signing, and a signing pymavlink ground station."""
    emu = emulator("paper", 1, "--signing-key", str(key_file(tmp_path)))
    conn = signed_client(emu.ports[0], KEY)
    try:
        yield emu, conn
    finally:
        conn.close()


def test_pymavlink_with_the_key_arms_and_sets_parameters(
        signed_vehicle: tuple[EmulatorProcess, mavutil.mavfile]) -> None:
    emu, conn = signed_vehicle
    assert conn.mav.signing.goodsig_count > 0  # the vehicle's frames verify with the key
    assert command_ack(conn, ARM, 1) == mav.MAV_RESULT_ACCEPTED
    assert wait_armed(conn, True)
    conn.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 3.5, mav.MAV_PARAM_TYPE_REAL32)
    assert read_param(conn, "MIS_TAKEOFF_ALT") == pytest.approx(3.5)
    emu.assert_healthy()


def test_unsigned_wrongly_signed_and_replayed_commands_are_never_obeyed(
        signed_vehicle: tuple[EmulatorProcess, mavutil.mavfile]) -> None:
    emu, conn = signed_vehicle
    (vehicle,) = conn.clients  # where the vehicle sends from (its udpout socket)
    stranger = Stranger(vehicle)
    try:
        unsigned, wrong = packer(None), packer(OTHER_KEY)
        stranger.send_many([frame(unsigned, arm_msg(1)) for _ in range(10)], TRIES)
        stranger.send_many([frame(wrong, arm_msg(1)) for _ in range(10)], TRIES)
        assert stranger.replies("COMMAND_ACK") == []
        assert not armed(conn)
        # A signed ARM and DISARM heard on the wire, then the ARM replayed.
        recorder = packer(KEY)
        arm, disarm = frame(recorder, arm_msg(1)), frame(recorder, arm_msg(0))
        stranger.send_many([arm, disarm], 2)
        assert [a.result for a in stranger.replies("COMMAND_ACK")] == [mav.MAV_RESULT_ACCEPTED] * 2
        stranger.send_many(arm, TRIES)
        assert len(stranger.replies("COMMAND_ACK")) == 2
        assert not armed(conn)
        # The ground station with the key is still obeyed.
        assert command_ack(conn, ARM, 1) == mav.MAV_RESULT_ACCEPTED
    finally:
        stranger.close()
    emu.assert_healthy()


def test_a_restart_is_not_a_replay_window(emulator: StartEmulator, tmp_path: Path) -> None:
    key = key_file(tmp_path)
    recorder = packer(KEY)
    recorded = frame(recorder, mav.MAVLink_param_set_message(1, 1, b"MIS_TAKEOFF_ALT", 3.5,
                                                             mav.MAV_PARAM_TYPE_REAL32))
    first = emulator("paper", 1, "--signing-key", str(key))
    conn = signed_client(first.ports[0], KEY)
    (vehicle,) = conn.clients
    stranger = Stranger(vehicle)
    stranger.send_many(recorded, 1)
    assert [m.param_value for m in stranger.replies("PARAM_VALUE")] == [3.5]
    stranger.close()
    conn.close()
    time.sleep(2.0)  # the saver writes the state within a second of a change
    first.proc.kill()  # no clean exit: only what the saver wrote survives
    first.proc.wait(timeout=10)
    second = emulator("paper", 1, "--signing-key", str(key))
    conn = signed_client(second.ports[0], KEY)
    (vehicle,) = conn.clients
    stranger = Stranger(vehicle)
    try:
        stranger.send_many(recorded, 100)
        assert stranger.replies("PARAM_VALUE") == []
        assert read_param(conn, "MIS_TAKEOFF_ALT") == pytest.approx(2.5)  # the default: not replayed
        assert command_ack(conn, ARM, 1) == mav.MAV_RESULT_ACCEPTED  # a live ground station still is
    finally:
        stranger.close()
        conn.close()
    second.assert_healthy()


def test_mavproxy_signing_setup_on_a_trusted_link_writes_the_key(emulator: StartEmulator,
                                                                 tmp_path: Path) -> None:
    pytest.importorskip("pexpect", reason="pexpect (PyPI) is needed to drive MAVProxy's console")
    pytest.importorskip("MAVProxy", reason="MAVProxy (PyPI 'MAVProxy' 1.8.x) is not installed")
    from tests.clients.test_mavproxy import MavProxy

    (port,) = free_udp_ports(1)
    key = tmp_path / "new.key"  # no key yet
    emu = emulator("paper", 0, "--signing-key", str(key), "--mavlink", f"udpout:127.0.0.1:{port},unsigned")
    console = MavProxy(port, tmp_path)
    try:
        console.expect(r"Detected vehicle 1:1", 20.0, "vehicle detection")
        console.command(f"signing setup {PASSPHRASE}")
        console.expect(r"signing key set", 10.0, "the vehicle's confirmation")
        assert key.read_bytes() == KEY
        console.command("arm throttle")
        assert console.ack("COMPONENT_ARM_DISARM") == "ACCEPTED"
    finally:
        console.close()
    emu.assert_healthy()


def test_udpin_on_every_interface_is_allowed_when_it_requires_signing(
        emulator: StartEmulator, tmp_path: Path) -> None:
    (port,) = free_udp_ports(1)
    emu = emulator("paper", 0, "--signing-key", str(key_file(tmp_path)), "--mavlink", f"udpin:0.0.0.0:{port}")
    conn = signed_client(port, KEY, direction="udpout")
    try:
        assert command_ack(conn, ARM, 1) == mav.MAV_RESULT_ACCEPTED
    finally:
        conn.close()
    emu.assert_healthy()


def run_fcu(*args: str, timeout_s: float = 20.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "fcu", "--duration", "0.5", *args], cwd=REPO,
                          timeout=timeout_s, capture_output=True, text=True, stdin=subprocess.DEVNULL)


def test_a_remote_link_without_signing_is_refused_naming_the_flags() -> None:
    (port,) = free_udp_ports(1)
    done = run_fcu("--mavlink", f"udpin:0.0.0.0:{port}")
    assert done.returncode == 2
    assert "--allow-unsigned-remote" in done.stderr and "--signing-key" in done.stderr
    assert "allow_remote=True" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr


def test_bad_signing_options_are_one_line_errors(tmp_path: Path) -> None:
    (port,) = free_udp_ports(1)
    bad = tmp_path / "bad.key"
    bad.write_bytes(b"not a key")
    cases = {
        ("--mavlink", f"udpout:127.0.0.1:{port},signed"): "needs --signing-key",
        ("--mavlink", f"udpout:127.0.0.1:{port},sometimes"): "DEVICE,signed",
        ("--signing-key", str(bad)): "expected 32 bytes",
        ("--signing-key", str(tmp_path / "no" / "such" / "key")): "does not exist",
    }
    for args, text in cases.items():
        done = run_fcu(*args)
        assert done.returncode == 2, done.stderr
        assert text in done.stderr
        assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr


def test_udpout_to_another_host_runs_when_signed_and_is_refused_unsigned(tmp_path: Path) -> None:
    remote = "udpout:192.0.2.1:14550"  # TEST-NET-1: nobody there, sends are counted, never fatal
    done = run_fcu("--signing-key", str(key_file(tmp_path)), "--mavlink", remote)
    assert done.returncode == 0, done.stderr
    done = run_fcu("--mavlink", remote)
    assert done.returncode == 2 and "--allow-unsigned-remote" in done.stderr


def test_allow_unsigned_remote_opens_it_with_a_warning(emulator: StartEmulator) -> None:
    (port,) = free_udp_ports(1)
    emu = emulator("paper", 0, "--allow-unsigned-remote", "--mavlink", f"udpin:0.0.0.0:{port}")
    conn = signed_client(port, None, direction="udpout")
    try:
        assert command_ack(conn, ARM, 1) == mav.MAV_RESULT_ACCEPTED
    finally:
        conn.close()
    assert emu.wait_log("--allow-unsigned-remote", 5.0)
    warnings = [line for line in emu.log().splitlines() if "accepts unsigned" in line]
    assert len(warnings) == 1


# ----------------------------------------------------------------------------- MAVProxy
@pytest.fixture
def mavproxy_signed(emulator: StartEmulator, tmp_path: Path) -> Iterator[tuple[EmulatorProcess, Any]]:
    pytest.importorskip("pexpect", reason="pexpect (PyPI) is needed to drive MAVProxy's console")
    pytest.importorskip("MAVProxy", reason="MAVProxy (PyPI 'MAVProxy' 1.8.x) is not installed")
    from tests.clients.test_mavproxy import MavProxy

    emu = emulator("paper", 1, "--signing-key", str(key_file(tmp_path)))
    console = MavProxy(emu.ports[0], tmp_path)
    try:
        yield emu, console
    finally:
        console.close()


def test_mavproxy_without_the_key_cannot_arm_or_set_parameters_and_with_it_can(
        mavproxy_signed: tuple[EmulatorProcess, Any]) -> None:
    emu, console = mavproxy_signed
    console.expect(r"Detected vehicle 1:1", 20.0, "vehicle detection")  # our signed telemetry reads fine
    # Without the key: nothing MAVProxy sends is obeyed (its parameter download gets nothing either).
    console.command("arm throttle")
    console.expect(r"Signing: unsigned message refused", 5.0, "the vehicle's refusal")
    time.sleep(1.0)
    console.wait_armed(False, 1.0)
    assert "Got COMMAND_ACK: COMPONENT_ARM_DISARM" not in console.tail(100_000)
    # With the key (MAVProxy derives it from the passphrase: SHA-256).
    console.command(f"signing key {PASSPHRASE}")
    console.expect(r"Setup signing key", 5.0, "signing key set")
    console.command("arm throttle")
    assert console.ack("COMPONENT_ARM_DISARM") == "ACCEPTED"
    console.wait_armed(True, 5.0)
    console.command("param fetch")
    console.expect(r"Received \d+ parameters", 20.0, "parameter download")
    console.command("param set MIS_TAKEOFF_ALT 3.5")
    console.wait_param("MIS_TAKEOFF_ALT", 3.5)
    # Key dropped again: a parameter change and a forced disarm are refused.
    console.command("signing disable")
    console.expect(r"Disabled signing", 5.0, "signing disabled")
    console.command("param set MIS_TAKEOFF_ALT 4.5")
    console.command("disarm force")
    time.sleep(1.5)
    console.wait_armed(True, 1.0)
    console.command(f"signing key {PASSPHRASE}")
    console.expect(r"Setup signing key", 5.0, "signing key set")
    assert console.param_fetch("MIS_TAKEOFF_ALT") == pytest.approx(3.5)
    emu.assert_healthy()


# ----------------------------------------------------------------------------- MAVSDK
def test_mavsdk_which_cannot_sign_works_on_an_unsigned_loopback_link_of_a_signing_vehicle(
        emulator: StartEmulator, tmp_path: Path) -> None:
    pytest.importorskip("mavsdk", minversion="4", reason="MAVSDK 4.x (PyPI 'mavsdk>=4') is not installed")
    from tests.clients.test_mavsdk import connect, run

    (port,) = free_udp_ports(1)
    emu = emulator("paper", 0, "--signing-key", str(key_file(tmp_path)), "--mavlink",
                   f"udpout:127.0.0.1:{port},unsigned")

    async def scenario() -> None:
        async with connect(port) as drone:  # it reads our signed frames without the key
            await drone.action.arm()

    run(scenario())
    assert emu.wait_log("armed", 5.0)
    emu.assert_healthy()


def test_mavsdk_style_link_urls_are_taken_and_others_refused_with_the_forms() -> None:
    """``udpin://`` and ``udpout://`` are pymavlink's forms; ``udp://:PORT`` listens on every
    interface, so the non-loopback rule applies; anything else names the accepted forms."""
    (port,) = free_udp_ports(1)
    assert run_fcu("--mavlink", f"udpin://127.0.0.1:{port}").returncode == 0
    assert run_fcu("--mavlink", f"udpout://127.0.0.1:{port}").returncode == 0
    done = run_fcu("--mavlink", f"udp://:{port}")
    assert done.returncode == 2 and f"udpin:0.0.0.0:{port}: not a loopback address" in done.stderr
    done = run_fcu("--mavlink", "foo:bar")
    assert done.returncode == 2 and "expected one of udpin:HOST:PORT" in done.stderr
    assert "udp://" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr
