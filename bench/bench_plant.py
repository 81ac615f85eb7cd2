"""Benchmark: one tick of the nonlinear plant and of the mixer, each against a numpy baseline.

Usage: ``python bench/bench_plant.py [--repeat N] [--steps N]``. Prints the median µs per
call, measured in the same run, of

* ``Quadcopter.step`` (the float core: :func:`plant.integrate.rk4_step_16` over the
  plant's scalar right-hand side, ground contact, the returned ``QuadState``) against the
  **baseline** :func:`plant.integrate.rk4_step`, the generic numpy RK4, over
  :func:`plant.quadcopter.dynamics` followed by :func:`project_ground_contact`, on the
  same flight (random commands around hover, a fixed seed); the two final states are
  compared so the baseline is known to compute the same thing;
* ``fcu.mixer.mix`` on demands as the controller passes them (lists of floats), without
  and with saturation, against the **baseline** of the unsaturated mixer in numpy: the
  demand checked as an array, ``allocation_inverse @ U``, the range test, ``sqrt``,
  ``allocation_matrix @ Ω²`` and three read-only arrays (no saturation priority, so it is
  a lower bound of a numpy mixer's cost).

Each is a median over ``--repeat`` short rounds (``--steps`` calls, a fraction of a
scheduler time slice, so most rounds run undisturbed), ours and the baseline interleaved
so machine load hits both alike; the ratios are the robust numbers on a shared machine,
and the minimum is printed beside the median as the unloaded estimate. Targets
(1 ms tick at 30x real time, the whole tick in about 33 µs): step <= 12 µs, mix <= 4 µs.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from bench.timing import per_item_us
from fcu.mixer import allocation_inverse, mix
from plant.airframe import Airframe, load_airframe
from plant.integrate import rk4_step
from plant.quadcopter import Quadcopter, dynamics, hover_state, pack_state, project_ground_contact

DT = 1e-3
STEP_TARGET_US = 12.0
MIX_TARGET_US = 4.0




def plant_rounds(af: Airframe, steps: int, repeat: int) -> tuple[list[float], list[float], float]:
    """µs per step of ours and of the baseline per round, and their largest relative difference."""
    rng = np.random.default_rng(2021)
    w = af.hover_omega_radps
    cmd_arrays = list(w + rng.normal(scale=5.0, size=(steps, 4)))
    cmd_lists = [c.tolist() for c in cmd_arrays]
    start = hover_state(af, z_m=10.0)
    x0 = pack_state(start)
    quad = Quadcopter(af, start)
    final: dict[str, np.ndarray] = {}

    def ours() -> int:
        quad.reset(start)
        for c in cmd_lists:
            quad.step(c, DT)
        final["ours"] = quad.state_vector
        return steps

    def baseline() -> int:
        x = x0
        t = 0.0
        for c in cmd_arrays:
            x = project_ground_contact(rk4_step(dynamics, t, x, c, DT, af), af)
            t += DT
        final["baseline"] = x
        return steps

    fast, base = [], []
    for _ in range(repeat):
        fast.append(per_item_us(ours))
        base.append(per_item_us(baseline))
    diff = np.abs(final["ours"] - final["baseline"]) / np.maximum(np.abs(final["baseline"]), 1e-300)
    return fast, base, float(diff.max())


def numpy_mix(u: list[float], af: Airframe) -> tuple[bool, np.ndarray, np.ndarray, np.ndarray]:
    """The unsaturated mixer with numpy (the baseline of :func:`mix`; see the module docstring)."""
    want = np.asarray(u, dtype=float)
    if want.shape != (4,) or not np.isfinite(want).all():
        raise ValueError(f"bad demand {u!r}")
    sq = allocation_inverse(af) @ want
    saturated = bool(sq.min() < af.omega_sq_min or sq.max() > af.omega_sq_max)
    out = (np.sqrt(sq), sq, af.allocation_matrix() @ sq)
    for a in out:
        a.setflags(write=False)
    return (saturated, *out)


def mix_rounds(af: Airframe, n: int, repeat: int) -> dict[str, list[float]]:
    """µs per call of ``mix`` (unsaturated, saturated) and of the numpy baseline, per round."""
    rng = np.random.default_rng(29)
    hover = np.array([af.hover_thrust_n, 0.0, 0.0, 0.0])
    calm = [(hover + rng.normal(scale=[1.0, 0.05, 0.05, 0.005])).tolist() for _ in range(n)]
    # yaw far beyond what the rotors allow: every call takes the saturation priority path
    hard = [(hover + rng.normal(scale=[1.0, 0.05, 0.05, 0.005]) + [0.0, 0.0, 0.0, 1.0]).tolist()
            for _ in range(n)]
    assert not any(mix(u, af).saturated for u in calm) and all(mix(u, af).saturated for u in hard)
    for u in calm[:10]:  # the baseline computes the same thing
        np.testing.assert_allclose(numpy_mix(u, af)[1], mix(u, af).omega_cmd_radps, rtol=1e-14)

    def run(f: Callable[[list[float]], object], demands: list[list[float]]) -> Callable[[], int]:
        def loop() -> int:
            for u in demands:
                f(u)
            return len(demands)

        return loop

    cases = {
        "mix": run(lambda u: mix(u, af), calm),
        "mix, saturated": run(lambda u: mix(u, af), hard),
        "baseline": run(lambda u: numpy_mix(u, af), calm),
    }
    times: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(repeat):
        for name, loop in cases.items():
            times[name].append(per_item_us(loop))
    return times


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=51, help="rounds per measurement (median)")
    ap.add_argument("--steps", type=int, default=200, help="plant steps (and mix calls) per round")
    args = ap.parse_args()
    af = load_airframe()

    fast, base, worst = plant_rounds(af, args.steps, args.repeat)
    f, b = statistics.median(fast), statistics.median(base)
    print(f"same flight ({args.steps} steps at 1 kHz): largest relative state difference "
          f"ours vs baseline = {worst:.1e}")
    print(f"µs per call, median of {args.repeat} rounds of {args.steps} (min)")
    print(f"Quadcopter.step:                        {f:7.2f}  ({min(fast):.2f})")
    print(f"baseline rk4_step(dynamics) + ground:   {b:7.2f}  ({min(base):.2f})")
    print(f"  ratio baseline / ours: {b / f:.2f}x   (target step <= {STEP_TARGET_US:g} µs: "
          f"{'met' if f <= STEP_TARGET_US else 'NOT met'})")

    times = mix_rounds(af, args.steps, args.repeat)
    m, ms, mb = (statistics.median(times[k]) for k in ("mix", "mix, saturated", "baseline"))
    print(f"mix, unsaturated:                       {m:7.2f}  ({min(times['mix']):.2f})")
    print(f"mix, saturated (priority path):         {ms:7.2f}  ({min(times['mix, saturated']):.2f})")
    print(f"baseline numpy mixer (no saturation):   {mb:7.2f}  ({min(times['baseline']):.2f})")
    print(f"  ratio baseline / mix: {mb / m:.2f}x unsaturated, {mb / ms:.2f}x saturated   "
          f"(target mix <= {MIX_TARGET_US:g} µs: {'met' if m <= MIX_TARGET_US else 'NOT met'})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
