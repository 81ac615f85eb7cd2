"""Flying the nonlinear vehicle as one flies PX4: take-off, HOLD braking, LAND, OFFBOARD
position/velocity/attitude-with-thrust, POSCTL and ALTCTL from sticks, RC loss, RTL,
reposition, missions, idle on the ground; and the paper plants' refusals.

Every flight is the emulator's (firmware, outer loop, paper laws, 6-DOF plant) ticked
in lockstep at 1 kHz, judged from the vehicle's true state.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import pytest

from fcu.emulator import Emulator
from fcu.firmware import IDLE_SPEED_FRACTION, TAKEOFF_DONE_FRACTION, Firmware
from fcu.gains import default_gain_set
from fcu.loop import LoopConfig
from fcu.mission import MissionItem, NavCommand
from fcu.modes import CommandResult, FlightMode, VehicleState
from fcu.paramvalues import ParamValues
from fcu.setpoints import Sticks, Target
from plant.airframe import load_airframe
from plant.state import QuadState

DEG = math.pi / 180.0


def _emulator(plant: str = "nonlinear", **params: float) -> Emulator:
    values = ParamValues.from_gains(default_gain_set(plant), load_airframe()).with_values(params)
    emu = Emulator(Firmware(values, plant), LoopConfig(speedup=None))
    emu.tick()
    return emu


def _state(emu: Emulator) -> QuadState:
    return emu.vehicle.kinematics()


def _fly(emu: Emulator, seconds: float, each: Callable[[], object] | None = None,
         until: Callable[[], bool] | None = None) -> list[QuadState]:
    """Tick for ``seconds`` (or until ``until()``), calling ``each`` every 50 ms (a setpoint
    stream); the states every 10 ms."""
    states: list[QuadState] = []
    for k in range(round(seconds * 1000)):
        if each is not None and k % 50 == 0:
            each()
        emu.tick()
        if k % 10 == 0:
            states.append(_state(emu))
        if until is not None and until():
            break
    return states


def _airborne(emu: Emulator, alt_m: float = 5.0) -> None:
    fw = emu.firmware
    assert fw.arm()[0] is CommandResult.ACCEPTED
    assert fw.takeoff(alt_m)[0] is CommandResult.ACCEPTED
    _fly(emu, 60.0, until=lambda: fw.mode is FlightMode.AUTO_LOITER)
    _fly(emu, 3.0)


@pytest.mark.parametrize("alt", [3.0, 10.0])
def test_takeoff_completes_within_2_percent_and_hold_keeps_the_takeoff_altitude(alt: float) -> None:
    emu = _emulator(MIS_TAKEOFF_ALT=alt)
    fw = emu.firmware
    fw.arm()
    fw.takeoff()
    _fly(emu, 60.0, until=lambda: fw.mode is FlightMode.AUTO_LOITER)
    assert fw.mode is FlightMode.AUTO_LOITER
    assert _state(emu).z_m >= alt * (1 - TAKEOFF_DONE_FRACTION)
    held = _fly(emu, 10.0)
    assert held[-1].z_m == pytest.approx(alt, rel=0.02)
    assert max(s.z_m for s in held) <= alt * 1.02
    assert math.hypot(held[-1].x_m, held[-1].y_m) < 0.05


def test_armed_on_the_ground_the_rotors_idle_until_the_takeoff() -> None:
    emu = _emulator()
    fw = emu.firmware
    fw.arm()
    _fly(emu, 1.0)
    idle = IDLE_SPEED_FRACTION * fw.airframe.omega_max_radps
    assert fw.state is VehicleState.ARMED
    assert _state(emu).rotor_radps == pytest.approx((idle,) * 4, rel=1e-3)
    assert idle < 0.5 * fw.airframe.hover_omega_radps
    assert _state(emu).z_m == 0.0
    fw.takeoff(2.0)
    _fly(emu, 5.0)
    assert fw.state is VehicleState.AIRBORNE and _state(emu).z_m > 1.0


def test_hold_after_a_10_degree_roll_for_3_s_brakes_within_the_px4_distance() -> None:
    """The braking distance is set by MPC_ACC_HOR and MPC_JERK_AUTO as on PX4:
    v²/(2·MPC_ACC_HOR) + v·MPC_ACC_HOR/(2·MPC_JERK_AUTO) for the speed v at the switch
    (5.1 m/s → 4.3 + 1.0 m at the defaults 3 m/s² and 8 m/s³), and the vehicle stops
    within 10 % of it."""
    emu = _emulator()
    fw = emu.firmware
    _airborne(emu)

    def roll() -> None:
        fw.set_attitude_target(10 * DEG, 0.0, None)
        fw.set_z_target(5.0)
    roll()
    assert fw.set_mode(FlightMode.OFFBOARD)[0] is CommandResult.ACCEPTED
    _fly(emu, 3.0, roll)
    s0 = _state(emu)
    v0 = math.hypot(s0.vx_mps, s0.vy_mps)
    assert v0 == pytest.approx(5.1, abs=0.3)  # the field report: 5.2 m/s
    fw.set_mode(FlightMode.AUTO_LOITER)
    after = _fly(emu, 15.0)
    end = after[-1]
    distance = math.hypot(end.x_m - s0.x_m, end.y_m - s0.y_m)
    acc, jerk = fw.params.get("MPC_ACC_HOR"), fw.params.get("MPC_JERK_AUTO")
    px4 = v0 * v0 / (2 * acc) + v0 * acc / (2 * jerk)
    assert px4 * 0.8 <= distance <= px4 * 1.1, (distance, px4)
    assert math.hypot(end.vx_mps, end.vy_mps) < 0.05
    drift = max(math.hypot(s.x_m - end.x_m, s.y_m - end.y_m) for s in after[-500:])
    assert drift < 0.1  # and it holds there
    assert abs(end.z_m - 5.0) < 0.1


def test_land_lands_within_1_m_of_where_it_was_commanded_even_when_moving() -> None:
    emu = _emulator()
    fw = emu.firmware
    _airborne(emu)
    target = Target(vx_mps=3.0, vy_mps=0.0)
    fw.set_position_target(target)
    fw.set_mode(FlightMode.OFFBOARD)
    _fly(emu, 4.0, lambda: fw.set_position_target(target))
    s0 = _state(emu)
    assert s0.vx_mps > 2.5
    assert fw.land()[0] is CommandResult.ACCEPTED
    _fly(emu, 60.0, until=lambda: not fw.state.armed)
    end = _state(emu)
    assert fw.state is VehicleState.DISARMED and end.z_m == pytest.approx(0.0, abs=0.02)
    assert math.hypot(end.x_m - s0.x_m, end.y_m - s0.y_m) < 1.0


def test_an_offboard_5_m_climb_keeps_to_the_speed_limits_and_does_not_overshoot() -> None:
    emu = _emulator()
    fw = emu.firmware
    _airborne(emu)
    goal = Target(x_m=0.0, y_m=0.0, z_m=10.0)
    fw.set_position_target(goal)
    fw.set_mode(FlightMode.OFFBOARD)
    states = _fly(emu, 12.0, lambda: fw.set_position_target(goal))
    up = fw.params.get("MPC_Z_VEL_MAX_UP")
    assert max(s.vz_mps for s in states) <= up * 1.05
    assert max(s.z_m for s in states) <= 10.0 + 0.1
    assert states[-1].z_m == pytest.approx(10.0, abs=0.05)
    down = Target(x_m=0.0, y_m=0.0, z_m=5.0)
    states = _fly(emu, 12.0, lambda: fw.set_position_target(down))
    assert min(s.vz_mps for s in states) >= -fw.params.get("MPC_Z_VEL_MAX_DN") * 1.05
    assert min(s.z_m for s in states) >= 5.0 - 0.1


def test_offboard_ned_positions_and_velocities_are_flown_within_the_limits() -> None:
    emu = _emulator()
    fw = emu.firmware
    _airborne(emu)
    goal = Target(x_m=10.0, y_m=-5.0, z_m=5.0, yaw_rad=-90 * DEG)
    fw.set_position_target(goal)
    fw.set_mode(FlightMode.OFFBOARD)
    states = _fly(emu, 15.0, lambda: fw.set_position_target(goal))
    end = states[-1]
    assert math.hypot(end.x_m - 10.0, end.y_m + 5.0) < 0.5 and abs(end.z_m - 5.0) < 0.5
    assert end.yaw_rad == pytest.approx(-90 * DEG, abs=2 * DEG)
    assert max(s.x_m for s in states) <= 10.0 + 0.3  # no overshoot beyond a tracking lag
    fast = Target(vx_mps=0.0, vy_mps=20.0)
    states = _fly(emu, 10.0, lambda: fw.set_position_target(fast))
    limit = fw.params.get("MPC_XY_VEL_MAX")
    assert max(math.hypot(s.vx_mps, s.vy_mps) for s in states) <= limit * 1.05
    assert states[-1].vy_mps == pytest.approx(limit, rel=0.03)


def test_an_attitude_target_with_thrust_climbs_and_tilts() -> None:
    emu = _emulator()
    fw = emu.firmware
    fw.arm()
    _fly(emu, 0.5)

    def climb() -> None:
        fw.set_attitude_target(0.0, 0.0, 0.0, thrust=0.7)
    climb()
    fw.set_mode(FlightMode.OFFBOARD)
    states = _fly(emu, 2.0, climb)
    assert states[-1].z_m > 2.0 and states[-1].vz_mps > 2.0

    def tilt() -> None:
        fw.set_attitude_target(30 * DEG, 0.0, 0.0, thrust=0.6)
    states = _fly(emu, 2.0, tilt)
    assert states[-1].roll_rad == pytest.approx(30 * DEG, abs=2 * DEG)
    assert states[-1].vy_mps < -1.0  # rolled right: moving right (−y)
    assert not fw.set_attitude_target(0.0, 0.0, 0.0, thrust=1.5)


def test_posctl_sticks_fly_velocity_centred_sticks_hold_and_rc_loss_returns() -> None:
    emu = _emulator(NAV_RCL_ACT=2, RTL_RETURN_ALT=8.0, RTL_DESCEND_ALT=5.0)
    fw = emu.firmware
    _airborne(emu)
    assert fw.set_mode(FlightMode.POSCTL)[0] is CommandResult.TEMPORARILY_REJECTED  # no sticks yet
    centred = Sticks(0.0, 0.0, 0.5, 0.0)
    fw.manual_control(centred)
    assert fw.set_mode(FlightMode.POSCTL)[0] is CommandResult.ACCEPTED
    forward = Sticks(0.5, 0.0, 0.5, 0.0)
    states = _fly(emu, 8.0, lambda: fw.manual_control(forward))
    speed = fw.params.get("MPC_VEL_MANUAL") * (0.5 - 0.1) / 0.9
    assert states[-1].vx_mps == pytest.approx(speed, rel=0.05) and abs(states[-1].vy_mps) < 0.1
    states = _fly(emu, 8.0, lambda: fw.manual_control(centred))
    assert math.hypot(states[-1].vx_mps, states[-1].vy_mps) < 0.05
    x_held = states[-1].x_m
    up = Sticks(0.0, 0.0, 1.0, 0.0)
    states = _fly(emu, 3.0, lambda: fw.manual_control(up))
    assert states[-1].vz_mps == pytest.approx(fw.params.get("MPC_Z_VEL_MAX_UP"), rel=0.05)
    assert abs(states[-1].x_m - x_held) < 0.2
    _fly(emu, 2.0)  # the sticks stop: after COM_RC_LOSS_T, NAV_RCL_ACT 2 returns
    assert fw.mode is FlightMode.AUTO_RTL
    _fly(emu, 120.0, until=lambda: not fw.state.armed)
    end = _state(emu)
    assert fw.state is VehicleState.DISARMED and math.hypot(end.x_m, end.y_m) < 1.0


def test_altctl_sticks_tilt_and_hold_altitude() -> None:
    emu = _emulator()
    fw = emu.firmware
    _airborne(emu)
    sticks = Sticks(0.0, 1.0, 0.5, 0.0)
    fw.manual_control(sticks)
    assert fw.set_mode(FlightMode.ALTCTL)[0] is CommandResult.ACCEPTED
    states = _fly(emu, 1.0, lambda: fw.manual_control(sticks))
    assert states[-1].roll_rad == pytest.approx(fw.params.get("MPC_MAN_TILT_MAX") * DEG, abs=1 * DEG)
    assert abs(states[-1].z_m - 5.0) < 0.2


def test_rtl_climbs_returns_and_lands_at_home() -> None:
    emu = _emulator(RTL_RETURN_ALT=10.0, RTL_DESCEND_ALT=5.0)
    fw = emu.firmware
    _airborne(emu)
    assert fw.reposition(Target(x_m=20.0, y_m=10.0))[0] is CommandResult.ACCEPTED
    _fly(emu, 20.0)
    s = _state(emu)
    assert math.hypot(s.x_m - 20.0, s.y_m - 10.0) < 0.3 and fw.mode is FlightMode.AUTO_LOITER
    assert fw.return_to_launch()[0] is CommandResult.ACCEPTED
    states = _fly(emu, 120.0, until=lambda: not fw.state.armed)
    assert max(s.z_m for s in states) == pytest.approx(10.0, abs=0.3)
    end = _state(emu)
    assert fw.state is VehicleState.DISARMED and math.hypot(end.x_m, end.y_m) < 1.0
    # The reference keeps to MPC_XY_CRUISE; the vehicle's own velocity overshoots it by the
    # attitude loop's lag (6 %), as a PX4 vehicle's does.
    assert max(math.hypot(s.vx_mps, s.vy_mps)
               for s in states) <= fw.params.get("MPC_XY_CRUISE") * 1.1


def test_a_mission_from_the_ground_takes_off_flies_its_waypoints_and_lands() -> None:
    emu = _emulator()
    fw = emu.firmware
    items = [MissionItem(0, NavCommand.WAYPOINT, 0.0, 0.0, 6.0),
             MissionItem(1, NavCommand.DO_CHANGE_SPEED, speed_mps=3.0),
             MissionItem(2, NavCommand.WAYPOINT, 15.0, 0.0, 6.0, hold_s=2.0, acceptance_radius_m=0.5),
             MissionItem(3, NavCommand.LOITER_TIME, 15.0, -10.0, 8.0, hold_s=3.0),
             MissionItem(4, NavCommand.LAND, 10.0, -10.0)]
    assert fw.set_mode(FlightMode.AUTO_MISSION)[0] is CommandResult.DENIED  # nothing uploaded
    assert fw.set_mission(items)[0] is CommandResult.ACCEPTED and fw.mission_count == 5
    fw.arm()
    assert fw.start_mission()[0] is CommandResult.ACCEPTED
    reached: list[int] = []

    def watch() -> None:  # every item reached is an event (the bridge's MISSION_ITEM_REACHED)
        reached.extend(int(e.text.split()[2]) for e in fw.drain_events() if e.text.endswith(" reached"))
    states = _fly(emu, 180.0, watch, until=lambda: not fw.state.armed)
    assert reached == [0, 1, 2, 3]
    assert max(math.hypot(s.vx_mps, s.vy_mps) for s in states) <= 3.0 * 1.1
    end = _state(emu)
    assert fw.state is VehicleState.DISARMED and math.hypot(end.x_m - 10.0, end.y_m + 10.0) < 1.0
    assert max(s.z_m for s in states) == pytest.approx(8.0, abs=0.3)


def test_a_mission_ends_in_hold_at_its_last_waypoint() -> None:
    emu = _emulator()
    fw = emu.firmware
    _airborne(emu)
    fw.set_mission([MissionItem(0, NavCommand.WAYPOINT, 5.0, 5.0, 5.0)])
    fw.set_mode(FlightMode.AUTO_MISSION)
    _fly(emu, 20.0)
    s = _state(emu)
    assert fw.mission_reached == 0 and fw.mission_current == 0 and fw.mode is FlightMode.AUTO_MISSION
    assert math.hypot(s.x_m - 5.0, s.y_m - 5.0) < 0.3 and math.hypot(s.vx_mps, s.vy_mps) < 0.05
    # A new mission while flying one is flown on at once; a cleared one leaves HOLD.
    assert fw.set_mission([MissionItem(0, NavCommand.DO_CHANGE_SPEED, speed_mps=2.0),
                           MissionItem(1, NavCommand.WAYPOINT, 0.0, 5.0, 6.0)])[0] is CommandResult.ACCEPTED
    _fly(emu, 20.0)
    s = _state(emu)
    assert fw.mission_reached == 1 and math.hypot(s.x_m, s.y_m - 5.0) < 0.3 and abs(s.z_m - 6.0) < 0.3
    assert fw.set_mission([])[0] is CommandResult.ACCEPTED and fw.mission_count == 0
    assert fw.mode is FlightMode.AUTO_LOITER


def test_the_paper_plants_keep_their_attitude_and_altitude_scope() -> None:
    emu = _emulator("paper")
    fw = emu.firmware
    fw.arm()
    for mode in (FlightMode.POSCTL, FlightMode.AUTO_RTL, FlightMode.AUTO_MISSION):
        assert fw.set_mode(mode)[0] is CommandResult.UNSUPPORTED
    assert fw.reposition(Target(x_m=1.0, y_m=1.0))[0] is CommandResult.UNSUPPORTED
    assert not fw.set_position_target(Target(x_m=1.0, y_m=1.0, z_m=1.0))
    assert not fw.set_position_target(Target(vz_mps=1.0))
    assert fw.set_position_target(Target(z_m=1.0))
    mission = [MissionItem(0, NavCommand.WAYPOINT, 1.0, 1.0, 1.0)]
    assert fw.set_mission(mission)[0] is CommandResult.UNSUPPORTED
    # MAVSDK's set_attitude always sends a thrust: accepted, and the z law keeps flying the z target.
    assert fw.set_attitude_target(0.0, 0.0, 0.0, thrust=0.5)
    assert fw.set_mode(FlightMode.OFFBOARD)[0] is CommandResult.ACCEPTED
    _fly(emu, 2.0, lambda: fw.set_attitude_target(0.0, 0.0, 0.0, thrust=0.5))
    assert fw.setpoint[3] == 1.0 and _state(emu).z_m == pytest.approx(1.0, abs=0.1)


def test_a_return_on_the_ground_lands_and_disarms_instead_of_climbing() -> None:
    emu = _emulator()
    fw = emu.firmware
    fw.arm()
    _fly(emu, 0.5)
    assert fw.return_to_launch()[0] is CommandResult.ACCEPTED and fw.mode is FlightMode.AUTO_LAND
    states = _fly(emu, 3.0)
    assert fw.state is VehicleState.DISARMED and max(s.z_m for s in states) < 0.01
