"""``tools.flights``: the tools' offline flights are the firmware's (fcu.simulate), one per use."""

from __future__ import annotations

import numpy as np
import pytest

from fcu.gains import build_law, load_gain_set
from fcu.laws import Law
from fcu.profile import hover_axis_models
from fcu.simulate import simulate_nonlinear_step, simulate_step
from plant.airframe import load_airframe
from plant.axes import AXES
from plant.errors import ConfigError
from plant.linear import paper_plants
from tools import flights

AF = load_airframe()


@pytest.mark.parametrize("law", [Law.PID, Law.PD2_LQR], ids=lambda v: v.label)
def test_a_paper_trial_is_the_set_flown_on_its_plant(law: Law) -> None:
    gains = load_gain_set("tuned")
    plant = paper_plants()["pitch"]
    entry = gains.gains(law, "pitch")
    run = flights.trial("paper", law, "pitch", gains, dt=1e-3, horizon_s=0.5)(entry)
    ref = simulate_step(plant, build_law(law, entry, plant, prefilter=gains.prefilter), dt=1e-3,
                        horizon_s=0.5)
    assert np.array_equal(run.y, ref.y) and np.array_equal(run.u, ref.u)


def test_a_nonlinear_trial_flies_the_law_on_every_axis() -> None:
    gains = load_gain_set("nonlinear")
    entry = gains.gains(Law.PD, "yaw")
    run = flights.trial("nonlinear", Law.PD, "yaw", gains, dt=1e-3, horizon_s=0.3, airframe=AF)(entry)
    models = hover_axis_models(AF)
    laws = {a: build_law(Law.PD, gains.gains(Law.PD, a), models[a], prefilter=True) for a in AXES}
    ref = simulate_nonlinear_step(laws, AF, "yaw", dt=1e-3, horizon_s=0.3,
                                  reference=flights.STEP_AMPLITUDE["yaw"], altitude_m=flights.ALTITUDE_M)
    assert np.array_equal(run.y, ref.y)
    assert run.reference == flights.STEP_AMPLITUDE["yaw"]


def test_the_other_axes_hold_with_the_pd_start_by_default() -> None:
    g = flights.hold_gains("roll", AF)
    assert g == flights.start_gains(Law.PD, "roll", AF) == flights.start_set(AF).gains(Law.PD, "roll")
    default = flights.fly_nonlinear(Law.PD, "roll", g, AF, dt=1e-3, horizon_s=0.2)
    held = flights.fly_nonlinear(Law.PD, "roll", g, AF, dt=1e-3, horizon_s=0.2, others_law=flights.HOLD_LAW,
                                 others={a: flights.hold_gains(a, AF) for a in AXES})
    assert np.array_equal(default.y, held.y)


def test_unknown_plant_or_axis_is_a_config_error() -> None:
    gains = load_gain_set("paper")
    with pytest.raises(ConfigError, match="unknown plant"):
        flights.trial("balloon", Law.PD, "roll", gains, dt=1e-3, horizon_s=1.0)
    with pytest.raises(ConfigError, match="unknown axis"):
        flights.trial("paper", Law.PD, "x", gains, dt=1e-3, horizon_s=1.0)
    with pytest.raises(ConfigError, match="unknown axis"):
        flights.fly_nonlinear(Law.PD, "x", flights.hold_gains("roll", AF), AF, dt=1e-3)


def test_a_step_in_turbulence_repeats_for_its_seed_and_still_air_is_the_default() -> None:
    from dataclasses import replace

    from plant.wind import WindSettings

    gains = load_gain_set("nonlinear")
    draggy = replace(AF, linear_drag_nspm=0.5)
    air = WindSettings(w20_mps=7.7)

    def fly(**kw: object) -> np.ndarray:
        return flights.fly_nonlinear(Law.PD, "z", gains.gains(Law.PD, "z"), AF, dt=1e-3, horizon_s=1.0,
                                     flown=draggy, **kw).y  # type: ignore[arg-type]
    still = fly()
    assert np.array_equal(fly(wind=WindSettings()), still)
    gusty = fly(wind=air, seed=3)
    assert np.array_equal(fly(wind=air, seed=3), gusty)  # the same turbulence for a seed
    assert not np.array_equal(gusty, still) and not np.array_equal(fly(wind=air, seed=4), gusty)
