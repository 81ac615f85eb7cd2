"""MAVProxy's ``graph PID_TUNING.P`` sees the laws' terms, headless.

MAVProxy's graph module (``module load graph``, then ``graph EXPR ...``) evaluates each
expression against the messages MAVProxy received (``mavutil.evaluate_expression`` over
its ``master.messages``) whenever a message it names arrives, and hands the values to a
``live_graph.LiveGraph``, whose window runs in a child process on wxPython. There is no
display (nor wxPython) here, so before loading the graph module this test loads a small
MAVProxy module of its own (:data:`HEADLESS_GRAPH`, written next to MAVProxy's working
folder) that replaces only ``LiveGraph``: the stand-in prints every value row it is given
and, on ``headlessgraph save FILE``, draws the rows with matplotlib's non-interactive Agg
backend. Everything upstream of the window is MAVProxy's own: the ``graph`` command, its
parsing of the expressions, the dialect decoding PID_TUNING (ArduPilot's ``ardupilotmega``,
MAVProxy's default), and the evaluation per message.

The session is what an ArduPilot user does: ``param set GCS_PID_MASK 1`` (roll), then
``graph PID_TUNING.P PID_TUNING.SRate PID_TUNING.desired``, ``long SET_MESSAGE_INTERVAL
194 20000`` (50 Hz), then a 10° roll step in
OFFBOARD (setpoints from a pymavlink sender on the second link, as in ``test_mavproxy``).
The test shows that the graph receives rows while the vehicle flies the step, that ``P``
and ``SRate`` (the state feedback of the default PD2-LQR) move and are non-zero, that
``desired`` reaches the step, that ``status PID_TUNING`` reports axis 1 (ROLL) with the
same fields, and that a PNG is drawn from the rows.
"""

from __future__ import annotations

import math
import re
import time
from pathlib import Path

import pytest

from tests.clients.conftest import StartEmulator
from tests.clients.test_mavproxy import STEP_RAD, MavProxy, SetpointStreamer, connect, offboard_roll_step

pytest.importorskip("matplotlib", reason="matplotlib draws the headless graph (Agg)")

#: The stand-in for MAVProxy's graph window: a MAVProxy module (``module load headlessgraph``).
HEADLESS_GRAPH = '''
"""Replaces MAVProxy's live graph window by one that prints its rows and draws them with Agg."""
from MAVProxy.modules.lib import live_graph, mp_module


class HeadlessLiveGraph:
    instances = []

    def __init__(self, fields, title="", timespan=20.0, tickresolution=0.2, colors=None, labels=None):
        self.fields = list(fields)
        self.rows = []
        HeadlessLiveGraph.instances.append(self)
        print("headless graph of %s" % ",".join(self.fields))

    def add_values(self, values):
        self.rows.append(list(values))
        print("graph row %d: %s" % (len(self.rows), " ".join(repr(v) for v in values)))

    def close(self):
        pass

    def is_alive(self):
        return True


class HeadlessGraphModule(mp_module.MPModule):
    def __init__(self, mpstate):
        super().__init__(mpstate, "headlessgraph", "headless live graph")
        live_graph.LiveGraph = HeadlessLiveGraph
        self.add_command("headlessgraph", self.cmd, "headlessgraph save FILE")

    def cmd(self, args):
        import matplotlib
        matplotlib.use("Agg")
        from matplotlib import pyplot as plt
        graph = HeadlessLiveGraph.instances[-1]
        fig, ax = plt.subplots()
        for i, name in enumerate(graph.fields):
            ax.plot([r[i] if r[i] is not None else float("nan") for r in graph.rows], label=name)
        ax.legend()
        fig.savefig(args[1])
        plt.close(fig)
        print("headless graph saved %d rows to %s" % (len(graph.rows), args[1]))


def init(mpstate):
    return HeadlessGraphModule(mpstate)
'''

#: A row the headless graph printed. Its last value is matched as a number (or None) and not up to
#: the line's end: print() writes the row and its newline apart, and MAVProxy's prompt thread
#: can write "OFFBOARD> " between them.
_ROW = re.compile(r"graph row (\d+): (\S+) (\S+) (None|[-+]?[0-9][0-9.eE+-]*)")


def _rows(transcript: str) -> list[tuple[float, float, float]]:
    """The (P, SRate, desired) rows the graph was given, in order (None values left out)."""
    out = []
    for _, p, srate, desired in _ROW.findall(transcript):
        if "None" not in (p, srate, desired):
            out.append((float(p), float(srate), float(desired)))
    return out


def test_mavproxy_graph_of_pid_tuning_sees_the_terms(emulator: StartEmulator, tmp_path: Path) -> None:
    (tmp_path / "headlessgraph.py").write_text(HEADLESS_GRAPH, encoding="utf-8")  # MAVProxy's cwd
    emu = emulator("paper", 2)
    console = MavProxy(emu.ports[0], tmp_path)
    streamer = SetpointStreamer(emu.ports[1])
    try:
        connect(console)
        assert console.param_show("GCS_PID_MASK") == 0
        console.command("module load headlessgraph")
        console.expect(r"Loaded module headlessgraph", 10.0, "the headless graph module")
        console.command("module load graph")
        console.expect(r"Loaded module graph", 10.0, "MAVProxy's graph module")
        console.command("param set GCS_PID_MASK 1")  # roll, as in ArduPilot
        console.wait_param("GCS_PID_MASK", 1)
        console.command("graph PID_TUNING.P PID_TUNING.SRate PID_TUNING.desired")
        console.expect(r"headless graph of PID_TUNING\.P,PID_TUNING\.SRate,PID_TUNING\.desired", 5.0,
                       "the graph window (stand-in)")

        console.command("long SET_MESSAGE_INTERVAL 194 20000")  # 50 Hz instead of the default 10
        assert console.ack("SET_MESSAGE_INTERVAL") == "ACCEPTED"

        console.command("arm throttle")
        assert console.ack("COMPONENT_ARM_DISARM") == "ACCEPTED"
        console.wait_armed(True, 5.0)
        offboard_roll_step(console, streamer)  # the roll reaches 10° and holds there

        tuning = console.status("PID_TUNING")
        assert tuning["axis"] == 1  # PID_TUNING_AXIS ROLL
        assert tuning["desired"] == pytest.approx(STEP_RAD, abs=1e-4)  # rad, FRD roll
        assert tuning["achieved"] == pytest.approx(STEP_RAD, abs=0.01)
        assert tuning["PDmod"] == 1.0
        total = tuning["FF"] + tuning["P"] + tuning["I"] + tuning["D"] + tuning["SRate"]
        assert math.isfinite(total) and tuning["SRate"] != 0.0 and tuning["FF"] != 0.0  # PD2-LQR

        console.command(f"headlessgraph save {tmp_path / 'pid.png'}")
        console.expect(r"headless graph saved (\d+) rows", 10.0, "the graph drawn with Agg")
        saved = int(console.child.match.group(1))
        time.sleep(0.2)
        rows = _rows(console.transcript.getvalue())
        # 50 Hz for the seconds of the step (and before it): the graph saw them all.
        assert saved >= 50 and len(rows) >= 50, console.tail()
        assert (tmp_path / "pid.png").stat().st_size > 1000
        p = [r[0] for r in rows]
        srate = [r[1] for r in rows]
        desired = [r[2] for r in rows]
        assert max(desired) == pytest.approx(STEP_RAD, abs=1e-4)
        assert min(desired) == pytest.approx(0.0, abs=1e-4)  # the rows start before the step
        assert max(abs(v) for v in p) > 0.0 and len(set(p)) > 3  # P moves through the step
        assert max(abs(v) for v in srate) > 0.0 and len(set(srate)) > 3  # so does the state feedback
        emu.assert_healthy()
    finally:
        streamer.stop()
        console.close()
