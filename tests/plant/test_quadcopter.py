"""Physics invariants of the nonlinear plant (eq 25-36), its rotors and the ground contact."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from plant import kernel
from plant.airframe import Airframe, load_airframe
from plant.errors import SimulationError
from plant.integrate import rk4_step, rk4_step_16
from plant.quadcopter import (
    N_STATES,
    Quadcopter,
    QuadState,
    _clip_commands,
    _constants,
    _plant_rhs,
    _plant_rhs_air,
    dynamics,
    gyro_rotor_speed,
    hover_state,
    linearize_hover,
    linearize_hover_rigid_body,
    pack_state,
    project_ground_contact,
    rigid_body_dynamics,
    rotor_wrench,
    small_angle_model,
    unpack_state,
)
from plant.state import (
    ATTITUDE,
    EQ38_STATE_INDICES,
    RATES,
    RIGID_BODY,
    ROTORS,
    VELOCITY,
)
from plant.state import StateIndex as S

DT = 1e-3  # the real-time loop's 1 kHz step


@pytest.fixture(scope="module")
def af() -> Airframe:
    return load_airframe()


def rotational_energy_and_momentum(af: Airframe, rates: np.ndarray) -> tuple[float, float]:
    """½ Σ I ω² and |I ω| with the Euler rates as ω, as eq 34-36 use them."""
    inertia = np.array([af.ixx_kgm2, af.iyy_kgm2, af.izz_kgm2])
    return 0.5 * float(inertia @ rates**2), float(np.linalg.norm(inertia * rates))


# --- state packing ------------------------------------------------------------------


def test_pack_unpack_round_trip() -> None:
    s = QuadState(*[float(i) for i in range(1, 13)], rotor_radps=(13.0, 14.0, 15.0, 16.0))
    x = pack_state(s)
    assert x.shape == (N_STATES,)
    assert x.tolist() == [float(i) for i in range(1, 17)]
    assert unpack_state(x) == s


def test_unpacked_state_has_exactly_the_dataclass_fields() -> None:
    """``unpack_state`` fills the instance directly (speed): it must set every field, once."""
    s = unpack_state(np.arange(16.0))
    assert list(vars(s)) == [f.name for f in dataclasses.fields(QuadState)]
    built = QuadState(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0, (12.0, 13.0, 14.0, 15.0))
    assert s == built and hash(s) == hash(built) and repr(s) == repr(built)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.z_m = 1.0  # type: ignore[misc]


def test_unpack_refuses_wrong_length() -> None:
    with pytest.raises(SimulationError, match="16 entries"):
        unpack_state(np.zeros(12))


# --- equations of motion ------------------------------------------------------------


def test_hover_is_an_equilibrium_over_one_second(af: Airframe) -> None:
    start = hover_state(af, x_m=0.5, y_m=-0.3, z_m=1.0, yaw_rad=0.4)
    quad = Quadcopter(af, start)
    w = af.hover_omega_radps
    for _ in range(1000):
        quad.step([w, w, w, w], DT)
    assert quad.t_s == pytest.approx(1.0)
    np.testing.assert_allclose(quad.state_vector, pack_state(start), rtol=0.0, atol=1e-9)


def test_translational_acceleration_is_thrust_along_body_z_rotated_by_eq_1_to_3(
    af: Airframe,
) -> None:
    """Eq 32 equals R_z(ψ) R_y(θ) R_x(φ) [0, 0, U1]/m − [0, 0, g], with eq 1-3."""
    phi, theta, psi, u1 = 0.3, -0.2, 1.1, 14.0
    c, s = math.cos, math.sin
    rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
    ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
    rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
    expected = rz @ ry @ rx @ np.array([0.0, 0.0, u1]) / af.mass_kg - [0.0, 0.0, af.g_mps2]
    x = np.zeros(12)
    x[ATTITUDE] = phi, theta, psi
    dx = rigid_body_dynamics(0.0, x, np.array([u1, 0.0, 0.0, 0.0]), af)
    np.testing.assert_allclose(dx[VELOCITY], expected, rtol=1e-12, atol=1e-12)


def test_rotational_acceleration_is_eq_35(af: Airframe) -> None:
    x = np.zeros(12)
    x[RATES] = 0.7, -1.3, 2.1
    u = np.array([10.0, 0.02, -0.03, 0.004])
    dx = rigid_body_dynamics(0.0, x, u, af, omega_r_radps=40.0)
    ix, iy, iz, jr = af.ixx_kgm2, af.iyy_kgm2, af.izz_kgm2, af.rotor_inertia_kgm2
    p, q, r = x[RATES]
    assert dx[S.ROLL_RATE_RADPS] == pytest.approx((iy - iz) / ix * q * r + jr * 40.0 / ix * q + u[1] / ix)
    assert dx[S.PITCH_RATE_RADPS] == pytest.approx((iz - ix) / iy * p * r - jr * 40.0 / iy * p + u[2] / iy)
    assert dx[S.YAW_RATE_RADPS] == pytest.approx((ix - iy) / iz * p * q + u[3] / iz)
    np.testing.assert_array_equal(dx[ATTITUDE], x[RATES])


@pytest.mark.parametrize(
    "inertia",
    [None, (2.0e-3, 3.5e-3, 5.0e-3)],  # Table 1 (I_x = I_y), and a fully asymmetric body
    ids=["table1", "asymmetric"],
)
def test_torque_free_rotation_conserves_energy_and_angular_momentum(
    af: Airframe, inertia: tuple[float, float, float] | None
) -> None:
    """U2 = U3 = U4 = 0 and J_r = 0: eq 36 is Euler's free rigid body in the Euler rates."""
    body = dataclasses.replace(af, rotor_inertia_kgm2=0.0)
    if inertia is not None:
        body = dataclasses.replace(
            body, ixx_kgm2=inertia[0], iyy_kgm2=inertia[1], izz_kgm2=inertia[2]
        )
    x = pack_state(
        QuadState(z_m=100.0, roll_rate_radps=1.0, pitch_rate_radps=-0.5, yaw_rate_radps=0.3)
    )
    off = np.zeros(4)  # rotors stopped: no thrust, no moment
    e0, h0 = rotational_energy_and_momentum(body, x[RATES])
    rates_moved = 0.0
    for k in range(2000):
        x = rk4_step(dynamics, k * DT, x, off, DT, body)
        e, h = rotational_energy_and_momentum(body, x[RATES])
        assert e == pytest.approx(e0, rel=1e-9)
        assert h == pytest.approx(h0, rel=1e-9)
        rates_moved = max(rates_moved, float(np.abs(x[RATES] - [1.0, -0.5, 0.3]).max()))
    assert rates_moved > 0.1  # the rates really do exchange: the test is not vacuous


def test_gyroscopic_term_does_no_work(af: Airframe) -> None:
    """+J_r Ω_r θ̇ on φ̈ and −J_r Ω_r φ̇ on θ̈ (eq 35) cancel in the power ½ d(Σ I ω²)/dt."""
    x = np.zeros(12)
    x[RATES] = 1.0, -0.5, 0.3
    free = np.zeros(4)
    e0, _ = rotational_energy_and_momentum(af, x[RATES])
    for _ in range(1000):
        x = rk4_step(
            lambda t, s, u, p: rigid_body_dynamics(t, s, u, p, omega_r_radps=500.0),
            0.0, x, free, DT, af,
        )  # fmt: skip
    e, _ = rotational_energy_and_momentum(af, x[RATES])
    assert e == pytest.approx(e0, rel=1e-9)


def test_gyroscopic_term_sign_follows_eq_35(af: Airframe) -> None:
    assert gyro_rotor_speed([1.0, 2.0, 3.0, 4.0]) == -1.0 + 2.0 - 3.0 + 4.0
    jr, ix, iy = af.rotor_inertia_kgm2, af.ixx_kgm2, af.iyy_kgm2
    # Rotors 2 and 4 faster: Ω_r = +600 rad/s, no moment from eq 28 (U2 = U3 = U4 = 0).
    rotors = (0.0, 300.0, 0.0, 300.0)
    pitching = pack_state(QuadState(pitch_rate_radps=2.0, rotor_radps=rotors))
    rolling = pack_state(QuadState(roll_rate_radps=2.0, rotor_radps=rotors))
    cmd = np.array(rotors)
    p_accel, q_accel = S.ROLL_RATE_RADPS, S.PITCH_RATE_RADPS
    assert dynamics(0.0, pitching, cmd, af)[p_accel] == pytest.approx(+jr * 600.0 * 2.0 / ix, rel=1e-12)
    assert dynamics(0.0, rolling, cmd, af)[q_accel] == pytest.approx(-jr * 600.0 * 2.0 / iy, rel=1e-12)
    # Rotors 1 and 3 faster: Ω_r = −600 rad/s, both terms flip.
    flipped = (300.0, 0.0, 300.0, 0.0)
    pitching = pack_state(QuadState(pitch_rate_radps=2.0, rotor_radps=flipped))
    assert dynamics(0.0, pitching, np.array(flipped), af)[p_accel] == pytest.approx(
        -jr * 600.0 * 2.0 / ix, rel=1e-12
    )


def test_rotor_moments_turn_the_body_the_way_eq_21_to_24_say(af: Airframe) -> None:
    """Rotor 4 faster rolls positive, rotor 3 faster pitches positive, 1+3 yaw positive."""
    w = af.hover_omega_radps

    def accel(rotors: tuple[float, float, float, float]) -> np.ndarray:
        return dynamics(0.0, pack_state(QuadState(rotor_radps=rotors)), np.array(rotors), af)

    assert accel((w, w, w, w + 10))[S.ROLL_RATE_RADPS] > 0.0
    assert accel((w, w, w + 10, w))[S.PITCH_RATE_RADPS] > 0.0
    assert accel((w + 10, w, w + 10, w))[S.YAW_RATE_RADPS] > 0.0
    np.testing.assert_allclose(
        rotor_wrench([w, w, w, w + 10], af),
        af.allocation_matrix() @ np.array([w, w, w, w + 10]) ** 2,
    )


def test_motor_is_a_first_order_lag_with_clipped_command(af: Airframe) -> None:
    quad = Quadcopter(af, QuadState(z_m=50.0))
    steps = round(af.motor_tau_s / DT)
    for _ in range(steps):
        quad.step([300.0, 0.0, 0.0, 0.0], DT)
    assert quad.state.rotor_radps[0] == pytest.approx(300.0 * (1 - math.exp(-1.0)), rel=1e-7)
    x = pack_state(QuadState(rotor_radps=(100.0, 100.0, 100.0, 100.0)))
    dx = dynamics(0.0, x, np.array([1e6, -50.0, 100.0, af.omega_max_radps]), af)
    tau = af.motor_tau_s
    np.testing.assert_allclose(
        dx[ROTORS],
        [(af.omega_max_radps - 100) / tau, -100 / tau, 0.0, (af.omega_max_radps - 100) / tau],
    )


def test_rk4_matches_an_adaptive_reference_solution(af: Airframe) -> None:
    x0 = pack_state(
        QuadState(
            z_m=10.0, roll_rad=0.2, pitch_rate_radps=0.5, rotor_radps=(300.0, 310.0, 290.0, 305.0)
        )
    )
    cmd = np.array([320.0, 280.0, 330.0, 290.0])
    x = x0
    for k in range(500):
        x = rk4_step(dynamics, k * DT, x, cmd, DT, af)
    ref = solve_ivp(
        dynamics, (0.0, 0.5), x0, args=(cmd, af), method="DOP853", rtol=1e-12, atol=1e-12
    )
    np.testing.assert_allclose(x, ref.y[:, -1], rtol=1e-8, atol=1e-8)


# --- the float core against numpy ------------------------------------------------------


def numpy_rk4_step(x: np.ndarray, cmd: np.ndarray, dt: float, af: Airframe) -> np.ndarray:
    """The plant step as computed before the float core: classic RK4 of :func:`dynamics`
    on ndarrays, then the ground projection. The reference of the fast path."""
    k1 = dynamics(0.0, x, cmd, af)
    k2 = dynamics(0.5 * dt, x + 0.5 * dt * k1, cmd, af)
    k3 = dynamics(0.5 * dt, x + 0.5 * dt * k2, cmd, af)
    k4 = dynamics(dt, x + dt * k3, cmd, af)
    return project_ground_contact(x + dt / 6.0 * (k1 + 2.0 * (k2 + k3) + k4), af)


def random_state(rng: np.random.Generator, af: Airframe) -> np.ndarray:
    """Anywhere in the flight envelope and beyond it: any attitude, fast rates, rotors
    up to 10 % over the limit; a fifth of them on the ground, moving down."""
    x = np.concatenate([
        rng.uniform(-5.0, 5.0, 2), rng.uniform(0.0, 3.0, 1),  # position, m
        rng.uniform(-4.0, 4.0, 3),  # velocity, m/s
        rng.uniform(-math.pi, math.pi, 3),  # attitude, rad
        rng.uniform(-6.0, 6.0, 3),  # rates, rad/s
        rng.uniform(0.0, 1.1 * af.omega_max_radps, 4),  # rotors, rad/s
    ])  # fmt: skip
    if rng.random() < 0.2:
        x[S.Z_M], x[S.VZ_MPS] = 0.0, -abs(x[S.VZ_MPS])
    return x


def test_fast_step_equals_the_numpy_rk4_step(af: Airframe) -> None:
    """Guard for the float core (the plant written on plain floats, for the loop's speed):
    ``Quadcopter.step`` must give the numpy RK4 of ``dynamics`` up to rounding."""
    rng = np.random.default_rng(20240611)
    quad = Quadcopter(af)
    grounded = 0
    for _ in range(300):
        x = random_state(rng, af)
        quad.reset(unpack_state(x))
        for _ in range(5):
            # commands beyond both ends of the rotor range exercise the motor clipping
            cmd = rng.uniform(-50.0, 1.2 * af.omega_max_radps, 4)
            dt = float(rng.uniform(1e-4, 0.5 * af.motor_tau_s))
            x = numpy_rk4_step(x, cmd, dt, af)
            quad.step(cmd.tolist(), dt)
            grounded += x[S.Z_M] == 0.0
            np.testing.assert_allclose(quad.state_vector, x, rtol=1e-12, atol=0.0)
    assert grounded > 50  # the ground projection was exercised, resting and sliding


@pytest.mark.parametrize("imported", [False, True], ids=["source", "flown"])
def test_the_still_air_step_is_the_float_rk4_to_the_last_bit(af: Airframe, imported: bool) -> None:
    """Guard for the still-air step written out in one function (the offline rig's speed): it
    must be ``rk4_step_16`` of the float dynamics exactly (in still air, and with a drag in a
    wind), every entry, on any state and command; from its source and as the quadcopter flies
    it (the mypyc-compiled extension where the install built one)."""
    module = kernel.step_module() if imported else kernel.source_module()
    step, air_step = module.still_air_step, module.air_step
    rng = np.random.default_rng(20261224)
    heavy = dataclasses.replace(af, rotor_inertia_kgm2=10 * af.rotor_inertia_kgm2, izz_kgm2=0.5 * af.izz_kgm2,
                                linear_drag_nspm=0.7)
    for frame in (af, heavy):  # gyroscopic and inertia terms of another size, a drag
        c = _constants(frame)
        for _ in range(400):
            x = random_state(rng, frame).tolist()
            cmd = _clip_commands(rng.uniform(-50.0, 1.2 * frame.omega_max_radps, 4).tolist(), c)
            dt = float(rng.uniform(1e-4, 0.5 * frame.motor_tau_s))
            wind = (float(rng.normal(0.0, 5.0)), float(rng.normal(0.0, 5.0)), float(rng.normal(0.0, 1.0)))
            assert step(x, cmd, dt, c) == rk4_step_16(_plant_rhs, 0.0, x, cmd, dt, c)
            assert air_step(x, cmd, wind, dt, c) == rk4_step_16(_plant_rhs_air, 0.0, x, (cmd, wind), dt, c)
    stalled = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1e200, 0.0, 1e200, *[0.0] * 4]
    with pytest.raises(ValueError):  # an infinite angle in a stage, as math.sin says
        step(stalled, (0.0,) * 4, DT, c)
    with pytest.raises(ValueError):
        air_step(stalled, (0.0,) * 4, (0.0, 0.0, 0.0), DT, c)


def test_step_accepts_any_array_like_command_with_the_same_result(af: Airframe) -> None:
    start = QuadState(z_m=1.0, roll_rad=0.2, rotor_radps=(300.0, 310.0, 290.0, 305.0))
    cmds = ([320.0, 280.0, 330.0, 290.0], (320.0, 280.0, 330.0, 290.0), np.array([320, 280, 330, 290]),
            [np.float64(320.0), 280, 330.0, 290.0], (320, 280, 330, 290))
    results = []
    for cmd in cmds:
        quad = Quadcopter(af, start)
        results.append(quad.step(cmd, DT))
        assert quad.state is results[-1]  # built once per step, then kept
    assert all(r == results[0] for r in results)
    assert all(type(v) is float for v in pack_state(results[0]).tolist())


def test_state_vector_is_a_fresh_copy(af: Airframe) -> None:
    quad = Quadcopter(af, QuadState(z_m=1.0))
    v = quad.state_vector
    v[S.Z_M] = -7.0
    assert quad.state_vector[S.Z_M] == 1.0 and quad.state.z_m == 1.0
    assert quad.state_vector is not quad.state_vector


def test_float_rk4_is_the_numpy_rk4_to_the_last_bit() -> None:
    """Same operations in the same order: the unrolled 16-float RK4 equals ``rk4_step``."""
    rng = np.random.default_rng(5)
    a = rng.normal(size=(16, 16))

    def f_np(t: float, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
        return np.array([math.sin(v) for v in (p @ x).tolist()]) + u * t

    def f_list(t: float, x: Sequence[float], u: np.ndarray, p: np.ndarray) -> list[float]:
        return f_np(t, np.array(x), u, p).tolist()

    x0, u = rng.normal(size=16), np.array([2.0])
    fast = rk4_step_16(f_list, 0.3, x0.tolist(), u, 0.01, a)
    assert fast == rk4_step(f_np, 0.3, x0, u, 0.01, a).tolist()
    with pytest.raises(ValueError):
        rk4_step_16(f_list, 0.0, [0.0] * 12, u, 0.01, a[:12, :12])


@pytest.mark.parametrize(
    "start",
    [
        QuadState(z_m=1.0, roll_rate_radps=1e200, yaw_rate_radps=1e200),  # inf angle mid-step
        QuadState(z_m=1.0, rotor_radps=(1e160, 0.0, 0.0, 0.0)),  # NaN at the end of the step
    ],
    ids=["angle", "rotor"],
)
def test_non_finite_state_after_a_step_raises_simulation_error(af: Airframe, start: QuadState) -> None:
    quad = Quadcopter(af, start)
    with pytest.raises(SimulationError, match="state became non-finite"):
        quad.step([0.0, 0.0, 0.0, 0.0], DT)


# --- linearisation --------------------------------------------------------------------


def test_hover_linearisation_equals_the_small_angle_model(af: Airframe) -> None:
    a12, b12 = linearize_hover_rigid_body(af)
    a8, b8 = small_angle_model(af)
    idx = list(EQ38_STATE_INDICES)
    np.testing.assert_allclose(a12[np.ix_(idx, idx)], a8, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(b12[idx, :], b8, rtol=1e-6, atol=1e-9)
    # The coupling eq 38 drops: tilting accelerates horizontally by g per rad (eq 32).
    assert a12[S.VX_MPS, S.PITCH_RAD] == pytest.approx(af.g_mps2, rel=1e-6)
    assert a12[S.VY_MPS, S.ROLL_RAD] == pytest.approx(-af.g_mps2, rel=1e-6)


def test_small_angle_model_entries(af: Airframe) -> None:
    a8, b8 = small_angle_model(af)
    assert a8.shape == (8, 8) and b8.shape == (8, 4)
    assert np.count_nonzero(a8) == 4 and np.count_nonzero(b8) == 4
    assert b8[1, 0] == 1 / af.mass_kg and b8[3, 1] == 1 / af.ixx_kgm2
    assert b8[5, 2] == 1 / af.iyy_kgm2 and b8[7, 3] == 1 / af.izz_kgm2


def test_full_linearisation_is_the_rigid_body_one_through_rotors_and_motor_lag(
    af: Airframe,
) -> None:
    a16, b16 = linearize_hover(af)
    a12, b12 = linearize_hover_rigid_body(af)
    tau, w = af.motor_tau_s, af.hover_omega_radps
    np.testing.assert_allclose(a16[RIGID_BODY, RIGID_BODY], a12, rtol=1e-6, atol=1e-9)
    # dU/dΩ = M · diag(2Ω) at hover (eq 28); the gyro term vanishes because all rates are 0
    np.testing.assert_allclose(
        a16[RIGID_BODY, ROTORS], b12 @ af.allocation_matrix() * (2 * w), rtol=1e-6, atol=1e-9
    )
    np.testing.assert_allclose(a16[ROTORS, ROTORS], -np.eye(4) / tau, rtol=1e-6)
    np.testing.assert_allclose(b16[ROTORS], np.eye(4) / tau, rtol=1e-6)
    np.testing.assert_array_equal(b16[RIGID_BODY], 0.0)


# --- ground contact ----------------------------------------------------------------


def test_disarmed_vehicle_on_the_ground_stays_at_z_0(af: Airframe) -> None:
    quad = Quadcopter(af)
    for _ in range(2000):
        s = quad.step([0.0, 0.0, 0.0, 0.0], DT)
        assert s.z_m == 0.0
        assert s.vz_mps == 0.0
    np.testing.assert_array_equal(quad.state_vector, 0.0)


def test_dropped_vehicle_falls_and_comes_to_rest_on_the_ground(af: Airframe) -> None:
    quad = Quadcopter(af, QuadState(z_m=1.0))
    lowest = math.inf
    for k in range(1, 1001):
        s = quad.step([0.0, 0.0, 0.0, 0.0], DT)
        lowest = min(lowest, s.z_m)
        if k == 300:  # free fall: z = 1 − g t²/2
            assert s.z_m == pytest.approx(1.0 - 0.5 * af.g_mps2 * 0.3**2, abs=1e-9)
    assert lowest == 0.0
    np.testing.assert_array_equal(quad.state_vector, 0.0)


def test_tilted_touchdown_rests_level_and_keeps_heading(af: Airframe) -> None:
    quad = Quadcopter(
        af, QuadState(z_m=0.2, vx_mps=1.0, roll_rad=0.3, yaw_rad=0.7, pitch_rate_radps=1.0)
    )
    for _ in range(500):
        s = quad.step([0.0, 0.0, 0.0, 0.0], DT)
    assert (s.z_m, s.vx_mps, s.vz_mps, s.roll_rad, s.pitch_rad, s.pitch_rate_radps) == (0,) * 6
    assert s.yaw_rad == pytest.approx(0.7)


def test_vehicle_lifts_off_when_thrust_exceeds_weight(af: Airframe) -> None:
    quad = Quadcopter(af)
    w = 1.1 * af.hover_omega_radps
    for _ in range(1000):
        s = quad.step([w, w, w, w], DT)
    assert s.z_m > 0.1 and s.vz_mps > 0.0


def test_ground_projection_only_acts_at_or_below_z_0(af: Airframe) -> None:
    airborne = pack_state(QuadState(z_m=1e-6, vz_mps=-3.0, vx_mps=1.0))
    np.testing.assert_array_equal(project_ground_contact(airborne, af), airborne)
    # Touching down with thrust above weight: no penetration, sliding allowed (not resting).
    w = 1.2 * af.hover_omega_radps
    landing = pack_state(QuadState(z_m=-1e-4, vz_mps=-1.0, vx_mps=1.0, rotor_radps=(w, w, w, w)))
    out = project_ground_contact(landing, af)
    assert (out[S.Z_M], out[S.VZ_MPS], out[S.VX_MPS]) == (0.0, 0.0, 1.0)


# --- errors --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "cmd", [[math.nan, 0.0, 0.0, 0.0], [0.0, math.inf, 0.0, 0.0], [0.0, 0.0, -math.inf, 0.0]]
)
def test_non_finite_command_raises_simulation_error(af: Airframe, cmd: list[float]) -> None:
    quad = Quadcopter(af)
    with pytest.raises(SimulationError, match="omega_cmd must be finite"):
        quad.step(cmd, DT)


@pytest.mark.parametrize("dt", [math.nan, math.inf, 0.0, -1e-3, 0.05])
def test_bad_step_raises_simulation_error(af: Airframe, dt: float) -> None:
    with pytest.raises(SimulationError, match="dt = "):
        Quadcopter(af).step([0.0, 0.0, 0.0, 0.0], dt)


def test_bad_command_shape_and_state_raise_simulation_error(af: Airframe) -> None:
    quad = Quadcopter(af)
    with pytest.raises(SimulationError, match=r"shape \(4,\)"):
        quad.step([0.0, 0.0, 0.0], DT)
    with pytest.raises(SimulationError, match="not numeric"):
        quad.step(["fast", 0.0, 0.0, 0.0], DT)  # type: ignore[list-item]
    with pytest.raises(SimulationError, match="below the ground"):
        quad.reset(QuadState(z_m=-0.1))
    with pytest.raises(SimulationError, match="must be finite"):
        quad.reset(QuadState(roll_rad=math.nan))
    with pytest.raises(SimulationError, match="negative rotor speed"):
        quad.reset(QuadState(rotor_radps=(-1.0, 0.0, 0.0, 0.0)))


def test_reset_restores_rest_and_time(af: Airframe) -> None:
    quad = Quadcopter(af, QuadState(z_m=3.0))
    quad.step([100.0, 100.0, 100.0, 100.0], DT)
    quad.reset()
    assert quad.t_s == 0.0
    assert quad.state == QuadState()
