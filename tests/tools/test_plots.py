"""The figures: stepcmd's graded steps (one panel per axis) and the flight-log plot command."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from fcu.emulator import Emulator, ScriptedCommand
from fcu.filelog import FlightLogger
from fcu.firmware import Firmware
from fcu.gains import load_gain_set
from fcu.laws import Law
from fcu.loop import LoopConfig
from fcu.modes import FlightMode
from fcu.paramvalues import ParamValues
from fcu.recorder import LoopRecorder
from fcu.ulog import FCU_LOOP, Topic, logged_string, ulog_bytes
from plant.airframe import load_airframe
from plant.axes import AXES
from tools import logplot, plots, stepcmd
from tools.grading import StepSpec, check_spec, step_metrics

ROOT = Path(__file__).resolve().parents[2]
PNG = b"\x89PNG\r\n\x1a\n"
LAWS = [law.label for law in Law]
SPEC = StepSpec.paper()


def _result(axis: str, law: str, k: int) -> stepcmd.StepResult:
    """A graded first-order step of 10° (1 m for z), faster for higher ``k``."""
    t = np.linspace(0.0, 3.0, 301)
    amp = 1.0 if axis == "z" else np.radians(10.0)
    y = amp * (1.0 - np.exp(-t * (3.0 + k)))
    metrics = step_metrics(t, y / amp)
    return stepcmd.StepResult(axis, law, amp, 0.0, t, y, np.full_like(t, amp), metrics,
                              check_spec(t, y / amp, metrics, SPEC))


def _law_lines(ax: object) -> list[str]:
    return [ln.get_label() for ln in ax.get_lines() if ln.get_label() in LAWS]  # type: ignore[attr-defined]


# ----------------------------------------------------------------------- step figures
def test_the_all_figure_has_one_panel_per_axis_with_the_six_laws_and_one_legend(tmp_path: Path) -> None:
    results = [_result(axis, law, k) for axis in AXES for k, law in enumerate(LAWS)]
    fig = plots.step_results_figure(results, SPEC)
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_title().split(":")[0] for ax in panels] == list(AXES)
    for axis, ax in zip(AXES, panels, strict=True):
        assert sorted(_law_lines(ax)) == sorted(LAWS)
        passed = sum(r.passed for r in results if r.axis == axis)
        assert ax.get_ylabel() and f"{passed} of 6 passed" in ax.get_title()
        assert ax.get_legend() is None  # one legend for the figure, not 4 of 8 entries each
    assert sum(bool(ax.get_xlabel()) for ax in panels) == 2  # the lower row's
    (legend,) = fig.legends
    entries = [t.get_text() for t in legend.get_texts()]
    assert entries == [*LAWS, "setpoint", "spec envelope"]
    # A law has one colour in every panel.
    colours = {(ln.get_label(), ln.get_color()) for ax in panels for ln in ax.get_lines()
               if ln.get_label() in LAWS}
    assert len(colours) == len(LAWS)
    # stepcmd's --plot writes that figure.
    out = tmp_path / "all.png"
    stepcmd.write_plot(results, out, SPEC)
    assert out.read_bytes()[:8] == PNG


def test_a_single_step_is_one_panel_with_its_own_legend(tmp_path: Path) -> None:
    slow, fast = _result("pitch", "PID", 0), _result("pitch", "PID", 5)
    assert not slow.passed and fast.passed
    fig = plots.step_results_figure([slow], SPEC)
    (ax,) = [ax for ax in fig.axes if ax.get_visible()]
    assert _law_lines(ax) == ["PID"]
    assert ax.get_title() == "pitch PID: step 10° (0.1745 rad), FAILED the spec"
    assert plots.step_results_figure([fast], SPEC).axes[0].get_title().endswith(", passed the spec")
    legend = ax.get_legend()
    assert legend is not None
    assert [t.get_text() for t in legend.get_texts()] == ["PID", "setpoint", "spec envelope"]
    assert ax.get_xlabel() == "time since the step (s)"
    assert not fig.legends
    out = tmp_path / "one.png"
    stepcmd.write_plot([_result("pitch", "PID", 0)], out, SPEC)
    assert out.read_bytes()[:8] == PNG


# ----------------------------------------------------------------------- log plots
#: The loop record's fields as logs written before the law terms were recorded have them
#: (fcu.ulog.FCU_LOOP is today's, with them).
_OLD_LOOP = Topic("fcu_loop", (("uint64_t", "timestamp"), ("float[4]", "setpoint"), ("float[4]", "y"),
                               ("float[4]", "u"), ("uint8_t", "saturated"), ("uint8_t", "mode"),
                               ("uint8_t", "state")))


def _synthetic_log(path: Path, topic: Topic, events: tuple[tuple[int, str], ...] = ()) -> Path:
    """One second at 100 Hz of a roll step at 0.2 s in ``topic``'s fields: terms p and d (if
    the topic has them) that sum to u, the mixer saturated over 0.3..0.35 s, and ``events``
    ((µs, text)) as logged strings."""
    rows = []
    for k in range(100):
        t_us = k * 10_000
        sp = 0.1 if t_us >= 200_000 else 0.0
        y = sp * (1.0 - np.exp(-max(0.0, t_us / 1e6 - 0.2) * 8.0))
        p, d = 2.0 * (sp - y), -0.1 * sp
        row: dict[str, float | int | list[float]] = {
            "timestamp": t_us, "setpoint": [sp, 0, 0, 0], "y": [y, 0, 0, 0], "u": [p + d, 0, 0, 0],
            "p": [p, 0, 0, 0], "d": [d, 0, 0, 0], "saturated": int(0.3 < t_us / 1e6 < 0.35), "mode": 14,
            "state": 2}
        values: list[float | int] = []
        for type_text, name in topic.fields:
            v = row.get(name, [0.0] * 4 if type_text.endswith("[4]") else 0)
            values += v if isinstance(v, list) else [v]
        rows.append(topic.data_message(0, *values))
    rows += [logged_string(6, t_us, text) for t_us, text in events]
    path.write_bytes(ulog_bytes(timestamp_us=0, info={"sys_name": "test"}, params=(), topics={0: topic},
                                data=rows))
    return path


def _flown_log(folder: Path) -> Path:
    """The flight log (``fcu --log``'s file) of an emulator run: arm, OFFBOARD, a 0.1 rad roll
    step at 0.2 s (paper plant), 1 s."""
    fw = Firmware(ParamValues.from_gains(load_gain_set("paper"), load_airframe()), "paper")

    def offboard(fw: Firmware) -> None:
        fw.set_attitude_target(0.0, 0.0, None)
        fw.set_mode(FlightMode.OFFBOARD)
    script = [ScriptedCommand(0.0, lambda fw: fw.arm()), ScriptedCommand(0.05, offboard),
              ScriptedCommand(0.2, lambda fw: fw.set_attitude_target(0.1, 0.0, None))]
    rec = LoopRecorder(fw, 1000)
    logger = FlightLogger(rec, fw, folder, loop_rate_hz=1000.0)
    Emulator(fw, LoopConfig(rate_hz=1000.0, speedup=None, duration_s=1.0), script=script, recorder=rec).run()
    logger.close()
    (log,) = folder.glob("*/*.ulg")
    return log


def _figure(log: Path, axes: list[str] | None = None, start: float | None = None,
            end: float | None = None) -> object:
    data, events = logplot.read_loop(log)
    series = logplot.loop_series(data, events, start, end)
    return plots.log_figure(series, axes or logplot.moving_axes(series))


def _labels(ax: object) -> list[str]:
    return [ln.get_label() for ln in ax.get_lines() if not ln.get_label().startswith("_")]  # type: ignore[attr-defined]


def test_plots_a_flown_log(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = _flown_log(tmp_path / "log")
    out = tmp_path / "flight.png"
    assert logplot.main([str(log), "--out", str(out), "--start", "0.1", "--end", "0.9"]) == 0
    assert out.read_bytes()[:8] == PNG
    assert capsys.readouterr().out == f"wrote {out}\n"
    fig = _figure(log)
    top, bottom = fig.axes  # type: ignore[attr-defined]
    assert top.get_title().startswith("roll") and _labels(top) == ["setpoint", "y"]  # only roll moved
    assert _labels(bottom)[0] == "u" and len(_labels(bottom)) > 1  # and the law's terms the record carries
    assert "u = ff + p + i + d + sf" in bottom.get_title()
    assert top.get_ylabel() == "roll (rad)" and bottom.get_xlabel() == "log time (s)"
    events = [t.get_text() for t in top.texts]  # the firmware's events, logged as strings
    assert events[0] == "armed" and any("OFFBOARD" in e for e in events), events


def test_plots_the_law_terms_and_the_events(tmp_path: Path) -> None:
    log = _synthetic_log(tmp_path / "terms.ulg", FCU_LOOP, events=((200_000, "OFFBOARD step"),
                                                                      (5_000_000, "after the span")))
    fig = _figure(log, ["roll", "z"])
    roll_top, _z_top, roll_bottom, z_bottom = fig.axes  # type: ignore[attr-defined]
    assert [ln.split(" ")[0] for ln in _labels(roll_bottom)] == ["u", "p", "d"]  # the zero terms left out
    assert _labels(z_bottom) == ["u"]
    assert "u = ff + p + i + d + sf" in roll_bottom.get_title()
    assert [t.get_text() for t in roll_top.texts] == ["OFFBOARD step"]  # the one event in the log's span
    assert any(ln.get_xdata()[0] == pytest.approx(0.2) for ln in roll_bottom.get_lines()
               if ln.get_label().startswith("_"))
    assert [c.get_label() for c in roll_bottom.collections] == ["mixer saturated"]
    out = tmp_path / "terms.png"
    assert logplot.main([str(log), "--out", str(out), "--axis", "roll", "pitch"]) == 0
    assert out.read_bytes()[:8] == PNG


def test_plots_a_log_without_law_terms(tmp_path: Path) -> None:
    log = _synthetic_log(tmp_path / "old.ulg", _OLD_LOOP)
    out = tmp_path / "old.png"
    assert logplot.main([str(log), "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == PNG
    _top, bottom = fig_axes = _figure(log).axes  # type: ignore[attr-defined]
    assert len(fig_axes) == 2 and _labels(bottom) == ["u"]
    assert "no law terms" in bottom.get_title()


def _bad_inputs(tmp: Path) -> list[tuple[list[str], str]]:
    log = str(_synthetic_log(tmp / "ok.ulg", _OLD_LOOP))
    (tmp / "junk.ulg").write_bytes(b"not a flight log\n" * 10)
    other = Topic("other_topic", (("uint64_t", "timestamp"), ("float", "x")))
    (tmp / "other.ulg").write_bytes(ulog_bytes(timestamp_us=0, info={}, params=(), topics={0: other},
                                               data=[other.data_message(0, 0, 1.0)]))
    (tmp / "cut.ulg").write_bytes((tmp / "ok.ulg").read_bytes()[:40])
    out = str(tmp / "x.png")
    return [
        ([str(tmp / "missing.ulg"), "--out", out], "no such file"),
        ([str(tmp), "--out", out], "not a file"),
        ([str(tmp / "junk.ulg"), "--out", out], "not a ULog file"),
        ([str(tmp / "other.ulg"), "--out", out], "no fcu_loop data"),
        ([str(tmp / "cut.ulg"), "--out", out], "no fcu_loop data"),
        ([log, "--out", out, "--axis", "thrust"], "invalid choice: 'thrust'"),
        ([log, "--out", out, "--start", "0.5", "--end", "0.5"], "must be before --end"),
        ([log, "--out", out, "--start", "nan"], "finite"),
        ([log, "--out", out, "--start", "7", "--end", "9"], "no samples between 7 and 9 s"),
        ([log, "--out", str(tmp / "no-such-dir" / "x.png")], "does not exist"),
        ([log, "--out", str(tmp)], "is a folder"),
        ([log], "--out"),
    ]


def test_refuses_bad_input_with_one_line_and_exit_2(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    for argv, match in _bad_inputs(tmp_path):
        assert logplot.main(argv) == 2, argv
        captured = capsys.readouterr()
        assert captured.out == "", argv
        lines = captured.err.splitlines()
        assert len(lines) == 1 and lines[0].startswith("python -m tools.logplot: error: "), (argv, lines)
        assert match in lines[0], (argv, lines)
    assert not (tmp_path / "x.png").exists()


def test_the_module_runs_as_a_command(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "tools.logplot", str(tmp_path / "none.ulg"), "--out",
                           str(tmp_path / "x.png")], cwd=ROOT, capture_output=True, text=True, timeout=60,
                          check=False)
    assert proc.returncode == 2 and proc.stdout == ""
    missing = tmp_path / "none.ulg"
    assert proc.stderr.splitlines() == [f"python -m tools.logplot: error: {missing}: no such file"]
