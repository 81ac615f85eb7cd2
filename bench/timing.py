"""Timing helper shared by the benchmarks: one round of a measured loop, gc off."""

from __future__ import annotations

import gc
import time
from collections.abc import Callable


def per_item_us(run: Callable[[], int]) -> float:
    """µs per item of one round; ``run`` does the work and returns how many items
    (calls, messages) it handled. The garbage collector is off during the round, as
    :mod:`timeit` does, so a collection does not land in one round only."""
    gc.disable()
    try:
        t0 = time.perf_counter_ns()
        n = run()
        return (time.perf_counter_ns() - t0) / n / 1e3
    finally:
        gc.enable()


def hover_tick_us(seconds: float, params: dict[str, float], rate_hz: float = 1000.0) -> float:
    """µs per tick of the lockstep emulator (no MAVLink, no recorder: the loop's own work)
    flying the nonlinear quadcopter hovering at 10 m in an armed OFFBOARD attitude hold for
    ``seconds`` simulated seconds, with the default parameters changed by ``params``."""
    from fcu.emulator import Emulator, ScriptedCommand
    from fcu.firmware import Firmware
    from fcu.gains import default_gain_set
    from fcu.loop import LoopConfig
    from fcu.modes import FlightMode
    from fcu.paramvalues import ParamValues
    from fcu.vehicle import NonlinearVehicle
    from plant.airframe import load_airframe
    from plant.quadcopter import hover_state

    def offboard(fw: Firmware) -> None:
        fw.set_attitude_target(0.0, 0.0, None)
        fw.set_z_target(10.0)
        fw.set_mode(FlightMode.OFFBOARD)

    values = ParamValues.from_gains(default_gain_set("nonlinear"), load_airframe()).with_values(params)
    fw = Firmware(values, "nonlinear")
    vehicle = NonlinearVehicle(fw.airframe, 1.0 / rate_hz, hover_state(fw.airframe, z_m=10.0))
    script = [ScriptedCommand(0.0, lambda f: f.arm()), ScriptedCommand(0.0, offboard)]
    emu = Emulator(fw, LoopConfig(rate_hz=rate_hz, speedup=None, duration_s=seconds), script=script,
                   vehicle=vehicle)
    t0 = time.perf_counter()
    stats = emu.run()
    return (time.perf_counter() - t0) / stats.ticks * 1e6


def compare_hover_cases(cases: dict[str, dict[str, float]], *, seconds: float, repeats: int,
                        baseline_text: str) -> None:
    """Time each case of ``cases`` (name → parameter changes; the first is the baseline) with
    :func:`hover_tick_us`, run for run interleaved after a warm-up of the last, and print the
    best and median µs a tick of each and the best against the baseline's, same run."""
    import statistics

    times: dict[str, list[float]] = {name: [] for name in cases}
    hover_tick_us(0.5, list(cases.values())[-1])  # warm-up: imports, bytecode
    for _ in range(max(1, repeats)):
        for name, params in cases.items():
            times[name].append(hover_tick_us(seconds, params))
    base_name = next(iter(cases))
    base = min(times[base_name])
    print(f"nonlinear plant, lockstep hover, {seconds:g} simulated s a run, {repeats} runs each "
          f"({baseline_text}: best {base:.2f} us a tick)")
    width = max(len(name) for name in cases)
    for name, values in times.items():
        best = min(values)
        print(f"  {name:<{width}} best {best:6.2f} us/tick  median {statistics.median(values):6.2f}  "
              f"(+{best - base:5.2f} us, {best / base:.2f}x {base_name})")
