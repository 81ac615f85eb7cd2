"""MAVProxy 1.8's mission commands against the emulator: ``wp load``, ``wp list``, ``wp clear``.

``wp load FILE`` uploads a QGC WPL 110 file (MISSION_COUNT, then one MISSION_ITEM_INT per
request); ``wp list`` downloads it (MAVProxy asks for several items at once and sends no
MISSION_ACK at the end) and prints every item; ``wp clear`` sends MISSION_CLEAR_ALL. Each
step is read from MAVProxy's own console (its "Got MISSION_ACK" lines and the listing).
A plan MAVProxy loads whose item the vehicle cannot fly is refused in the MISSION_ACK.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

pytest.importorskip("pexpect", reason="pexpect (PyPI) is needed to drive MAVProxy's console")
pytest.importorskip("MAVProxy", reason="MAVProxy (PyPI 'MAVProxy' 1.8.x) is not installed")

from tests.clients.conftest import StartEmulator
from tests.clients.test_mavproxy import MavProxy, connect

HOME_LAT, HOME_LON = 47.397742, 8.545594
#: seq, current, frame, command, param1-4, lat, lon, alt, autocontinue (QGC WPL 110 columns).
PLAN = [
    (0, 1, 3, 22, 0.0, 0.0, 0.0, 0.0, 47.397742, 8.545594, 10.0, 1),
    (1, 0, 3, 16, 0.0, 2.0, 0.0, 0.0, 47.398100, 8.545594, 10.0, 1),
    (2, 0, 3, 16, 1.0, 2.0, 0.0, 0.0, 47.398100, 8.546000, 15.0, 1),
    (3, 0, 2, 20, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1),
]


def write_plan(path: Path, rows: list[tuple[float, ...]]) -> Path:
    lines = ["QGC WPL 110"] + ["\t".join(f"{v:.7f}" if isinstance(v, float) else str(v) for v in row)
                              for row in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_wp_load_list_clear(emulator: StartEmulator, tmp_path: Path) -> None:
    emu = emulator("nonlinear", 1)
    console = MavProxy(emu.ports[0], tmp_path)
    try:
        connect(console)
        plan = write_plan(tmp_path / "plan.txt", PLAN)
        console.command(f"wp load {plan}")
        console.expect(r"Got MISSION_ACK: TYPE_MISSION: (\w+)", 15.0, "MISSION_ACK of the upload")
        assert console.child.match.group(1) == "ACCEPTED", console.tail()
        assert emu.wait_log("mission: 4 items", 5.0), emu.log()

        console.command("wp list")
        console.expect(r"Requesting (\d+) waypoints", 10.0, "MISSION_COUNT of the download")
        assert int(console.child.match.group(1)) == len(PLAN)
        listed = []
        for _ in PLAN:
            console.expect(r"(\d+) (\d+) (-?[\d.]+) (-?[\d.]+) (-?[\d.]+) p1=(-?[\d.]+) p2=(-?[\d.]+)", 10.0,
                           "a listed waypoint")
            listed.append(tuple(float(g) for g in console.child.match.groups()))
        want = [(r[3], r[2], r[8], r[9], r[10], r[4], r[5]) for r in PLAN]
        for got, row in zip(listed, want, strict=True):
            assert got == pytest.approx(row, abs=1e-6), (got, row)

        console.command("wp clear")
        console.expect(r"Got MISSION_ACK: TYPE_MISSION: (\w+)", 10.0, "MISSION_ACK of the clear")
        assert console.child.match.group(1) == "ACCEPTED"
        assert emu.wait_log("mission cleared", 5.0), emu.log()

        local_ned = (1, 0, 1, 16, 0.0, 0.0, 0.0, 0.0, 5.0, 5.0, -5.0, 1)
        bad = write_plan(tmp_path / "bad.txt", [PLAN[0], local_ned])
        console.command(f"wp load {bad}")
        console.expect(r"Got MISSION_ACK: TYPE_MISSION: (\w+)", 15.0, "MISSION_ACK of the refused upload")
        assert console.child.match.group(1) == "UNSUPPORTED_FRAME", console.tail()
        assert re.search(r"Mission item 1 refused \(UNSUPPORTED_FRAME\)", emu.log()), emu.log()
    finally:
        console.close()
    emu.assert_healthy()
