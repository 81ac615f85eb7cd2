"""The mixer: eq 29 as the exact inverse of eq 28, and its saturation priority."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fcu.mixer import allocation_inverse, mix
from plant.airframe import Airframe, load_airframe
from plant.errors import SimulationError
from plant.quadcopter import rotor_wrench


@pytest.fixture(scope="module")
def af() -> Airframe:
    return load_airframe()


def max_thrust(af: Airframe) -> float:
    return 4 * af.thrust_factor_b * af.omega_sq_max


def at_a_limit(af: Airframe, omega_sq: np.ndarray) -> bool:
    lo, hi = af.omega_sq_min, af.omega_sq_max
    return bool(np.isclose(omega_sq, lo, atol=1e-6 * hi).any() or np.isclose(omega_sq, hi).any())


# --- unsaturated: exact inverse -------------------------------------------------------


def test_allocation_inverse_is_the_exact_inverse_of_eq_28(af: Airframe) -> None:
    m, inv = af.allocation_matrix(), allocation_inverse(af)
    np.testing.assert_allclose(inv @ m, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(m @ inv, np.eye(4), atol=1e-12)


def test_eq_29_as_printed_lacks_the_arm_length(af: Airframe) -> None:
    """Regression guard: the paper prints 1/(2b) where the inverse needs 1/(2lb)."""
    b, d = af.thrust_factor_b, af.drag_factor_d
    printed = np.array(
        [
            [1 / (4 * b), 0, -1 / (2 * b), 1 / (4 * d)],
            [1 / (4 * b), -1 / (2 * b), 0, -1 / (4 * d)],
            [1 / (4 * b), 0, 1 / (2 * b), 1 / (4 * d)],
            [1 / (4 * b), 1 / (2 * b), 0, -1 / (4 * d)],
        ]
    )
    assert not np.allclose(printed @ af.allocation_matrix(), np.eye(4))
    np.testing.assert_allclose(allocation_inverse(af)[:, 1:3] * af.arm_length_m, printed[:, 1:3])


def test_unsaturated_mix_inverts_the_plant_allocation(af: Airframe) -> None:
    rng = np.random.default_rng(20210929)
    for _ in range(200):
        omega = rng.uniform(50.0, af.omega_max_radps - 1.0, size=4)
        want = rotor_wrench(omega, af)
        r = mix(want, af)
        assert not r.saturated
        np.testing.assert_allclose(r.omega_cmd_radps, omega, rtol=1e-9)
        np.testing.assert_allclose(r.u_achieved, want, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(rotor_wrench(r.omega_cmd_radps, af), want, rtol=1e-9, atol=1e-12)


def test_hover_demand_gives_hover_speed(af: Airframe) -> None:
    r = mix([af.hover_thrust_n, 0.0, 0.0, 0.0], af)
    np.testing.assert_allclose(r.omega_cmd_radps, af.hover_omega_radps, rtol=1e-12)


# --- saturation ----------------------------------------------------------------------


def test_any_demand_stays_within_rotor_limits(af: Airframe) -> None:
    rng = np.random.default_rng(7)
    scale = np.array([60.0, 5.0, 5.0, 1.0])
    for _ in range(2000):
        r = mix(rng.uniform(-1.0, 1.0, size=4) * scale, af)
        assert (r.omega_sq >= af.omega_sq_min).all() and (r.omega_sq <= af.omega_sq_max).all()
        assert (r.omega_cmd_radps >= af.omega_min_radps).all()
        assert (r.omega_cmd_radps <= af.omega_max_radps).all()
        np.testing.assert_allclose(r.u_achieved, af.allocation_matrix() @ r.omega_sq)


def test_excess_and_negative_thrust_clip_to_the_limits(af: Airframe) -> None:
    full = mix([10 * af.hover_thrust_n, 0.0, 0.0, 0.0], af)
    assert full.saturated
    np.testing.assert_allclose(full.omega_cmd_radps, af.omega_max_radps)
    assert full.u_achieved[0] == pytest.approx(max_thrust(af))
    idle = mix([-5.0, 0.0, 0.0, 0.0], af)
    assert idle.saturated
    np.testing.assert_allclose(idle.omega_cmd_radps, af.omega_min_radps)


def test_yaw_is_given_up_first_keeping_thrust_roll_and_pitch(af: Airframe) -> None:
    for yaw in (1.0, -1.0):
        want = np.array([af.hover_thrust_n, 0.05, -0.03, yaw])
        r = mix(want, af)
        assert r.saturated
        np.testing.assert_allclose(r.u_achieved[:3], want[:3], rtol=1e-9, atol=1e-12)
        assert 0.0 < r.u_achieved[3] / yaw < 1.0  # reduced, sign kept
        assert at_a_limit(af, r.omega_sq)  # as much yaw as the rotors allow


def test_collective_is_lowered_near_full_throttle_to_keep_roll(af: Airframe) -> None:
    want = np.array([0.98 * max_thrust(af), 0.5, 0.0, 0.0])
    r = mix(want, af)
    assert r.saturated
    assert r.u_achieved[1] == pytest.approx(0.5, rel=1e-9)
    assert r.u_achieved[0] < want[0]
    assert r.omega_sq.max() == pytest.approx(af.omega_sq_max)  # lowered no more than needed


def test_collective_is_raised_near_zero_throttle_to_keep_pitch(af: Airframe) -> None:
    want = np.array([0.5, 0.0, -0.4, 0.0])
    r = mix(want, af)
    assert r.saturated
    assert r.u_achieved[2] == pytest.approx(-0.4, rel=1e-9)
    assert r.u_achieved[0] > want[0]
    assert r.omega_sq.min() == pytest.approx(af.omega_sq_min, abs=1e-6)


def test_collective_is_not_traded_for_yaw(af: Airframe) -> None:
    want = np.array([0.97 * max_thrust(af), 0.0, 0.0, 0.2])
    r = mix(want, af)
    assert r.saturated
    assert r.u_achieved[0] == pytest.approx(want[0], rel=1e-9)
    assert 0.0 <= r.u_achieved[3] < 0.2


def test_impossible_roll_pitch_is_scaled_keeping_its_direction(af: Airframe) -> None:
    want = np.array([af.hover_thrust_n, 10.0, 5.0, 0.3])
    r = mix(want, af)
    assert r.saturated
    assert r.u_achieved[1] / r.u_achieved[2] == pytest.approx(2.0, rel=1e-9)
    assert r.u_achieved[1] == pytest.approx(  # the whole rotor range on the roll pair
        af.arm_length_m * af.thrust_factor_b * (af.omega_sq_max - af.omega_sq_min), rel=1e-9
    )
    assert r.u_achieved[3] == pytest.approx(0.0, abs=1e-12)


# --- result and errors ---------------------------------------------------------------


def test_result_arrays_are_read_only(af: Airframe) -> None:
    r = mix([af.hover_thrust_n, 0.0, 0.0, 0.0], af)
    for a in (r.omega_cmd_radps, r.omega_sq, r.u_achieved):
        with pytest.raises(ValueError, match="read-only"):
            a[0] = 0.0


def test_result_arrays_are_built_once_from_the_tuples(af: Airframe) -> None:
    r = mix([af.hover_thrust_n, 0.02, -0.01, 0.003], af)
    for a, t in ((r.omega_cmd_radps, r.omega_cmd_tuple), (r.omega_sq, r.omega_sq_tuple),
                 (r.u_achieved, r.u_achieved_tuple)):
        assert a.shape == (4,) and a.tolist() == list(t)
        assert np.asarray(t).tolist() == list(t) and len(t) == 4
        assert all(type(v) is float for v in t)
    assert r.omega_cmd_radps is r.omega_cmd_radps  # kept after the first access


def test_unsaturated_mix_is_eq_29_with_numpy(af: Airframe) -> None:
    """Guard for the float mixer (written on plain floats, for the loop's speed): same numbers
    as the matrix form ``allocation_inverse @ U``, sqrt and ``allocation_matrix @ Ω²``."""
    rng = np.random.default_rng(29)
    inv, m = allocation_inverse(af), af.allocation_matrix()
    for _ in range(500):
        want = rotor_wrench(rng.uniform(50.0, af.omega_max_radps - 1.0, size=4), af)
        r = mix(want.tolist(), af)
        sq = inv @ want
        np.testing.assert_allclose(r.omega_sq, sq, rtol=1e-14, atol=0.0)
        np.testing.assert_allclose(r.omega_cmd_radps, np.sqrt(sq), rtol=1e-14, atol=0.0)
        np.testing.assert_allclose(r.u_achieved, m @ r.omega_sq, rtol=1e-14, atol=1e-20)


@pytest.mark.parametrize("saturate", [False, True], ids=["unsaturated", "saturated"])
def test_any_array_like_demand_gives_the_same_result(af: Airframe, saturate: bool) -> None:
    u = [af.hover_thrust_n, 0.02, -0.01, 1.0 if saturate else 0.003]
    ref = mix(u, af)
    assert ref.saturated is saturate
    for same in (tuple(u), np.array(u), [np.float64(v) for v in u], np.array(u, dtype=np.float32).tolist()):
        r = mix(same, af)
        assert r.saturated is saturate
        np.testing.assert_allclose(r.omega_sq_tuple, ref.omega_sq_tuple, rtol=1e-6)
    assert mix([12, 0, 0, 0], af) == mix([12.0, 0.0, 0.0, 0.0], af)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_demand_raises_simulation_error(af: Airframe, bad: float) -> None:
    with pytest.raises(SimulationError, match="U must be finite"):
        mix([af.hover_thrust_n, bad, 0.0, 0.0], af)


def test_wrong_shape_raises_simulation_error(af: Airframe) -> None:
    with pytest.raises(SimulationError, match=r"shape \(4,\)"):
        mix([1.0, 2.0, 3.0], af)


def test_non_numeric_demand_raises_simulation_error(af: Airframe) -> None:
    with pytest.raises(SimulationError, match="not numeric"):
        mix(["lift", 0.0, 0.0, 0.0], af)  # type: ignore[list-item]
