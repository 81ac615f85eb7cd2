"""Offboard setpoints from the wire: the one declaration of what each type mask and frame does.

SET_ATTITUDE_TARGET, SET_POSITION_TARGET_LOCAL_NED and SET_POSITION_TARGET_GLOBAL_INT
say per field group, in ``type_mask``, whether the vehicle should use it (bit clear) or
ignore it (bit set). :data:`ATTITUDE_GROUPS` and :data:`POSITION_GROUPS` declare, for
every group, what the bridge does with it given and ignored and which partial masks it
refuses; :data:`LOCAL_FRAMES` and :data:`GLOBAL_FRAMES` declare the coordinate frames.
The decoders below (:func:`attitude_target`, :func:`local_ned_target`,
:func:`global_int_target`) take every decision from those tables, and
:mod:`mavlink_bridge.describe` prints the same tables into ``docs/mavlink.md``, so the
documented combinations are the ones handled. Whatever a table does not accept comes
back as a :class:`Refusal` naming it (the bridge sends its text as STATUSTEXT); nothing
is dropped silently.

Frames (:mod:`mavlink_bridge.frames`): the targets are built in the paper's frame,
x = north, y = −east, z = −down, ψ = −yaw, ψ̇ = −yaw_rate. FRD body rates (p, q, r)
become the paper's Euler rates (p, −q, −r), exact at level attitude (the small-angle
reading the paper's model makes of its body rates).

Every position target goes to the firmware's ``set_position_target``; alongside a fresh
attitude target (OFFBOARD attitude and altitude, ``stepcmd``'s steps) the firmware uses
its z alone, as the paper's altitude law setpoint.

All functions are pure; lengths in m, angles in rad.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

from fcu.setpoints import AttitudeTarget, Sticks, Target
from mavlink_bridge.codec import mav
from mavlink_bridge.frames import (
    local_from_global,
    normalized_quaternion,
    north_east_from_heading,
    paper_euler_from_frd,
    paper_euler_from_frd_quaternion,
    paper_from_ned,
)

#: SET_ATTITUDE_TARGET's THRUST_BODY_SET bit (newer than this pymavlink's enum): use
#: ``thrust_body`` instead of ``thrust``.
ATTITUDE_TARGET_TYPEMASK_THRUST_BODY_SET = 32
#: COMMAND_INT / MISSION_ITEM_INT ``x``, ``y`` value meaning "not given" (PX4).
INT32_UNSET = 2**31 - 1


class Rule(Enum):
    """How a field group's bits are read."""

    ALL_OR_NONE = "all or none"
    """Given when its bits are clear, ignored when set; some set and some clear is refused."""
    EACH = "each"
    """Each bit on its own: a component whose bit is set is taken as 0."""
    REFUSED = "refused"
    """Must be ignored: the message is refused when it is given."""
    REFUSED_IF_SET = "refused if set"
    """A flag bit (set = use another field): the message is refused when it is set."""
    NO_EFFECT = "no effect"
    """A flag bit with no effect here (it qualifies fields that are refused anyway)."""


@dataclass(frozen=True)
class MaskGroup:
    """One field group of a setpoint message's ``type_mask``.

    Attributes
    ----------
    fields : str
        The wire fields, as MAVLink names them.
    bits : int
        Their ``type_mask`` bits.
    rule : Rule
        How the bits are read.
    given : str
        What the bridge does with the fields when they are given (docs).
    ignored : str
        What the vehicle does when they are ignored (docs).
    """

    fields: str
    bits: int
    rule: Rule
    given: str
    ignored: str

    def is_given(self, mask: int) -> bool:
        """True if any of the group's fields is used (one of its bits clear; for the
        ``*_IF_SET`` / ``NO_EFFECT`` flags: the bit set)."""
        if self.rule in (Rule.REFUSED_IF_SET, Rule.NO_EFFECT):
            return bool(mask & self.bits)
        return mask & self.bits != self.bits

    def refusal(self, mask: int) -> str:
        """Why ``mask`` is refused for this group, or ``""`` if it is not."""
        set_bits = mask & self.bits
        if self.rule is Rule.ALL_OR_NONE and 0 < set_bits < self.bits:
            return f"{self.fields} given in part (0x{self.bits:03x} bits must all be set or all clear)"
        if self.rule in (Rule.REFUSED, Rule.REFUSED_IF_SET) and self.is_given(mask):
            return f"{self.fields} not supported"
        return ""


class Position(Enum):
    """How a frame reads the position fields."""

    LOCAL = "about home (the local origin)"
    OFFSET = "offset from the current position, NED axes"
    HEADING_OFFSET = "offset from the current position, x forward / y right along the heading"
    GLOBAL_AMSL = "lat/lon (1e-7 deg), alt m AMSL"
    GLOBAL_RELATIVE = "lat/lon (1e-7 deg), alt m above home"
    REFUSED = "refused"


class Velocity(Enum):
    """How a frame reads the velocity fields."""

    NED = "north, east, down"
    HEADING = "forward, right (along the heading), down"


@dataclass(frozen=True)
class FrameRule:
    """One accepted ``coordinate_frame``.

    Attributes
    ----------
    frame : int
        MAV_FRAME value.
    name : str
        Its name without the prefix.
    position, velocity : Position, Velocity
        How its position and velocity fields are read.
    """

    frame: int
    name: str
    position: Position
    velocity: Velocity


@dataclass(frozen=True)
class Refusal:
    """A setpoint the bridge does not fly.

    Attributes
    ----------
    key : str
        Stats key (:meth:`mavlink_bridge.bridge.MavlinkBridge.stats` ``refused``).
    text : str
        One line for STATUSTEXT, naming the message and what is refused.
    """

    key: str
    text: str


@dataclass(frozen=True)
class Pose:
    """Where the vehicle is now (paper frame), for offsets and body frames.

    Attributes
    ----------
    x_m, y_m, z_m : float
        Position, m (x north, y west, z up, from home).
    yaw_rad : float
        Heading ψ, rad (counter-clockwise from north).
    """

    x_m: float = 0.0
    y_m: float = 0.0
    z_m: float = 0.0
    yaw_rad: float = 0.0


_RATE_BITS = (mav.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE,
              mav.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE,
              mav.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE)

#: SET_ATTITUDE_TARGET.type_mask, group by group.
ATTITUDE_GROUPS: tuple[MaskGroup, ...] = (
    MaskGroup("q", mav.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE, Rule.ALL_OR_NONE,
              "attitude (unit quaternion, FRD/NED) → roll φ, pitch θ, yaw ψ; the body rates are not used",
              "the body rates move the attitude setpoint (rates only)"),
    MaskGroup("body_roll_rate, body_pitch_rate, body_yaw_rate", sum(_RATE_BITS), Rule.EACH,
              "with q ignored: FRD body rates p, q, r (rad/s) → Euler rates (φ̇, θ̇, ψ̇) = (p, −q, −r)",
              "rate 0 (that angle held); with q also ignored the message is refused (nothing to fly)"),
    MaskGroup("thrust", mav.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE, Rule.ALL_OR_NONE,
              "collective thrust in [0, 1], outside refused (the paper plants, without rotors, keep the z "
              "law)",
              "the paper's z law holds the latest altitude target"),
    MaskGroup("thrust_body (THRUST_BODY_SET)", ATTITUDE_TARGET_TYPEMASK_THRUST_BODY_SET, Rule.REFUSED_IF_SET,
              "refused (a thrust vector is not supported)", "`thrust` is used"),
)
#: SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT .type_mask, group by group.
POSITION_GROUPS: tuple[MaskGroup, ...] = (
    MaskGroup("x, y (lat_int, lon_int)",
              mav.POSITION_TARGET_TYPEMASK_X_IGNORE | mav.POSITION_TARGET_TYPEMASK_Y_IGNORE, Rule.ALL_OR_NONE,
              "horizontal position (frame below) → x = north, y = −east",
              "horizontal position not given (held, or flown by the velocity)"),
    MaskGroup("z (alt)", mav.POSITION_TARGET_TYPEMASK_Z_IGNORE, Rule.ALL_OR_NONE,
              "altitude (frame below) → z = −down (with an attitude target: the paper's z law setpoint)",
              "altitude not given (held, or flown by vz)"),
    MaskGroup("vx, vy", mav.POSITION_TARGET_TYPEMASK_VX_IGNORE | mav.POSITION_TARGET_TYPEMASK_VY_IGNORE,
              Rule.ALL_OR_NONE, "horizontal velocity (frame below) → vx = north, vy = −east; with x, y: "
              "feed-forward",
              "horizontal velocity not given"),
    MaskGroup("vz", mav.POSITION_TARGET_TYPEMASK_VZ_IGNORE, Rule.ALL_OR_NONE,
              "vertical velocity → vz = −down; with z: feed-forward", "vertical velocity not given"),
    MaskGroup("afx, afy, afz", mav.POSITION_TARGET_TYPEMASK_AX_IGNORE | mav.POSITION_TARGET_TYPEMASK_AY_IGNORE
              | mav.POSITION_TARGET_TYPEMASK_AZ_IGNORE, Rule.REFUSED,
              "refused (acceleration and force setpoints are not supported)", "—"),
    MaskGroup("FORCE_SET", mav.POSITION_TARGET_TYPEMASK_FORCE_SET, Rule.NO_EFFECT,
              "no effect (it qualifies afx..afz, which must be ignored)", "—"),
    MaskGroup("yaw", mav.POSITION_TARGET_TYPEMASK_YAW_IGNORE, Rule.ALL_OR_NONE,
              "heading (FRD yaw, rad, absolute in every frame) → ψ = −yaw",
              "yaw_rate if given, else heading held"),
    MaskGroup("yaw_rate", mav.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE, Rule.ALL_OR_NONE,
              "yaw rate (rad/s) → ψ̇ = −yaw_rate (the firmware flies yaw when both are given)",
              "yaw rate not given"),
)
_XY, _Z, _VXY, _VZ, _ACC, _FORCE, _YAW, _YAW_RATE = POSITION_GROUPS
_ATT, _RATES, _THRUST, _THRUST_BODY = ATTITUDE_GROUPS
#: The position fields that make a target: with none of them given there is nothing to fly.
_FLOWN = (_XY, _Z, _VXY, _VZ)

#: SET_POSITION_TARGET_LOCAL_NED.coordinate_frame (others refused, as PX4 refuses them).
LOCAL_FRAMES: tuple[FrameRule, ...] = (
    FrameRule(mav.MAV_FRAME_LOCAL_NED, "LOCAL_NED", Position.LOCAL, Velocity.NED),
    FrameRule(mav.MAV_FRAME_LOCAL_OFFSET_NED, "LOCAL_OFFSET_NED", Position.OFFSET, Velocity.NED),
    FrameRule(mav.MAV_FRAME_BODY_NED, "BODY_NED", Position.REFUSED, Velocity.HEADING),
    FrameRule(mav.MAV_FRAME_BODY_OFFSET_NED, "BODY_OFFSET_NED", Position.HEADING_OFFSET, Velocity.HEADING),
)
#: SET_POSITION_TARGET_GLOBAL_INT.coordinate_frame (others refused; no terrain model).
GLOBAL_FRAMES: tuple[FrameRule, ...] = (
    FrameRule(mav.MAV_FRAME_GLOBAL_INT, "GLOBAL_INT", Position.GLOBAL_AMSL, Velocity.NED),
    FrameRule(mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, "GLOBAL_RELATIVE_ALT_INT", Position.GLOBAL_RELATIVE,
              Velocity.NED),
)

ATTITUDE_MESSAGE = "SET_ATTITUDE_TARGET"
LOCAL_MESSAGE = "SET_POSITION_TARGET_LOCAL_NED"
GLOBAL_MESSAGE = "SET_POSITION_TARGET_GLOBAL_INT"


def _mask_refusal(message: str, mask: int, groups: Sequence[MaskGroup]) -> Refusal | None:
    for group in groups:
        why = group.refusal(mask)
        if why:
            return Refusal("unsupported_mask", f"{message}: type_mask 0x{mask:04x}: {why}")
    return None


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def attitude_target(mask: int, q: Sequence[float], body_rates: tuple[float, float, float],
                    thrust: float) -> AttitudeTarget | Refusal:
    """SET_ATTITUDE_TARGET's fields → an :class:`~fcu.setpoints.AttitudeTarget` (paper frame), per
    :data:`ATTITUDE_GROUPS`.

    Parameters
    ----------
    mask : int
        ``type_mask``.
    q : sequence of 4 float
        FRD/NED attitude quaternion (w, x, y, z); it must be finite and of norm 1 within
        :data:`~mavlink_bridge.frames.QUATERNION_NORM_TOLERANCE` when used.
    body_rates : tuple of 3 float
        FRD body rates p, q, r, rad/s.
    thrust : float
        Collective thrust, 0..1.

    Returns
    -------
    AttitudeTarget or Refusal
        ``attitude_rad`` is None when q is ignored; ``rates_radps`` is given only then
        (with an attitude PX4 does not use the rates either).

    Examples
    --------
    >>> t = attitude_target(1 | 2 | 4, (math.cos(0.1), math.sin(0.1), 0.0, 0.0), (0.0, 0.0, 0.0), 0.7)
    >>> [round(a, 6) + 0.0 for a in t.attitude_rad], t.rates_radps, t.thrust
    ([0.2, 0.0, 0.0], None, 0.7)
    >>> attitude_target(128 | 64, (0.0,) * 4, (0.1, 0.2, 0.3), 0.0)
    AttitudeTarget(attitude_rad=None, rates_radps=(0.1, -0.2, -0.3), thrust=None)
    """
    refused = _mask_refusal(ATTITUDE_MESSAGE, mask, ATTITUDE_GROUPS)
    if refused is not None:
        return refused
    attitude: tuple[float, float, float] | None = None
    rates: tuple[float, float, float] | None = None
    if _ATT.is_given(mask):
        unit = normalized_quaternion(tuple(float(c) for c in q))
        if unit is None:
            return Refusal("bad_quaternion", f"{ATTITUDE_MESSAGE}: q is not a finite unit quaternion")
        attitude = paper_euler_from_frd_quaternion(unit)
    elif _RATES.is_given(mask):
        p, q_rate, r = (0.0 if mask & bit else float(v)
                        for bit, v in zip(_RATE_BITS, body_rates, strict=True))
        if not _finite(p, q_rate, r):
            return Refusal("nan_setpoint", f"{ATTITUDE_MESSAGE}: body rates must be numbers")
        rates = paper_euler_from_frd(p, q_rate, r)
    else:
        return Refusal("attitude_ignored", f"{ATTITUDE_MESSAGE}: type_mask 0x{mask:02x} ignores the attitude "
                                           "and every body rate (nothing to fly)")
    thrust_value: float | None = None
    if _THRUST.is_given(mask):
        thrust_value = float(thrust)
        if not (math.isfinite(thrust_value) and 0.0 <= thrust_value <= 1.0):
            return Refusal("bad_thrust", f"{ATTITUDE_MESSAGE}: thrust {thrust_value:g} is not in [0, 1]")
    return AttitudeTarget(attitude, rates, thrust_value)


def _frame(message: str, frame: int, rules: Sequence[FrameRule]) -> FrameRule | Refusal:
    for rule in rules:
        if rule.frame == frame:
            return rule
    names = ", ".join(f"{r.name} {r.frame}" for r in rules)
    return Refusal("unsupported_frame", f"{message}: frame {frame} not supported ({names})")


def _common(message: str, mask: int, frame: FrameRule, velocity: tuple[float, float, float],
            yaw: float, yaw_rate: float, pose: Pose) -> dict[str, float | None] | Refusal:
    """The velocity and yaw fields of a position target, in the paper's frame (by name)."""
    out: dict[str, float | None] = {}
    vn, ve, vd = (float(v) for v in velocity)
    if _VXY.is_given(mask):
        if not _finite(vn, ve):
            return Refusal("nan_setpoint", f"{message}: vx, vy must be numbers")
        if frame.velocity is Velocity.HEADING:
            vn, ve = north_east_from_heading(vn, ve, -pose.yaw_rad)
        out["vx_mps"], out["vy_mps"], _ = paper_from_ned(vn, ve, 0.0)
    if _VZ.is_given(mask):
        if not _finite(vd):
            return Refusal("nan_setpoint", f"{message}: vz must be a number")
        out["vz_mps"] = -vd
    for group, value, name in ((_YAW, yaw, "yaw_rad"), (_YAW_RATE, yaw_rate, "yaw_rate_radps")):
        if group.is_given(mask):
            if not _finite(value):
                return Refusal("nan_setpoint", f"{message}: {group.fields} must be a number")
            out[name] = -float(value)
    return out


def _nothing(message: str, mask: int) -> Refusal:
    return Refusal("nothing_given", f"{message}: type_mask 0x{mask:04x} ignores every position and velocity "
                                    "(nothing to fly)")


def local_ned_target(frame: int, mask: int, position: tuple[float, float, float],
                     velocity: tuple[float, float, float], yaw: float, yaw_rate: float,
                     pose: Pose) -> Target | Refusal:
    """SET_POSITION_TARGET_LOCAL_NED's fields → a :class:`~fcu.setpoints.Target` (paper frame), per
    :data:`POSITION_GROUPS` and :data:`LOCAL_FRAMES`.

    Parameters
    ----------
    frame : int
        ``coordinate_frame``.
    mask : int
        ``type_mask``.
    position : tuple of 3 float
        ``x, y, z``, m (NED; forward, right, down in BODY_OFFSET_NED).
    velocity : tuple of 3 float
        ``vx, vy, vz``, m/s (NED; forward, right, down in the BODY frames).
    yaw, yaw_rate : float
        FRD heading, rad, and its rate, rad/s.
    pose : Pose
        The vehicle now (offsets and the heading of the body frames).

    Examples
    --------
    >>> t = local_ned_target(1, 0xFF8, (3.0, 4.0, -5.0), (0.0,) * 3, 0.0, 0.0, Pose())
    >>> t.x_m, t.y_m, t.z_m, t.vx_mps, t.yaw_rad
    (3.0, -4.0, 5.0, None, None)
    """
    rule = _frame(LOCAL_MESSAGE, frame, LOCAL_FRAMES)
    if isinstance(rule, Refusal):
        return rule
    refused = _mask_refusal(LOCAL_MESSAGE, mask, POSITION_GROUPS)
    if refused is not None:
        return refused
    if not any(g.is_given(mask) for g in _FLOWN):
        return _nothing(LOCAL_MESSAGE, mask)
    if rule.position is Position.REFUSED and (_XY.is_given(mask) or _Z.is_given(mask)):
        return Refusal("unsupported_frame", f"{LOCAL_MESSAGE}: frame {rule.name} {rule.frame} takes "
                                            "velocities only (positions: LOCAL_NED, LOCAL_OFFSET_NED, "
                                            "BODY_OFFSET_NED)")
    fields = _common(LOCAL_MESSAGE, mask, rule, velocity, yaw, yaw_rate, pose)
    if isinstance(fields, Refusal):
        return fields
    north, east, down = (float(v) for v in position)
    if _XY.is_given(mask):
        if not _finite(north, east):
            return Refusal("nan_setpoint", f"{LOCAL_MESSAGE}: x, y must be numbers")
        if rule.position is Position.HEADING_OFFSET:
            north, east = north_east_from_heading(north, east, -pose.yaw_rad)
        x, y, _ = paper_from_ned(north, east, 0.0)
        if rule.position is not Position.LOCAL:
            x, y = x + pose.x_m, y + pose.y_m
        fields["x_m"], fields["y_m"] = x, y
    if _Z.is_given(mask):
        if not _finite(down):
            return Refusal("nan_setpoint", f"{LOCAL_MESSAGE}: z must be a number")
        fields["z_m"] = -down + (0.0 if rule.position is Position.LOCAL else pose.z_m)
    return Target(**fields)


def global_int_target(frame: int, mask: int, lat_int: int, lon_int: int, alt_m: float,
                      velocity: tuple[float, float, float], yaw: float, yaw_rate: float,
                      home: tuple[float, float, float], pose: Pose) -> Target | Refusal:
    """SET_POSITION_TARGET_GLOBAL_INT's fields → a :class:`~fcu.setpoints.Target` (paper frame, about
    ``home``), per :data:`POSITION_GROUPS` and :data:`GLOBAL_FRAMES`.

    Parameters
    ----------
    frame : int
        ``coordinate_frame``: GLOBAL_INT (alt AMSL) or GLOBAL_RELATIVE_ALT_INT (alt above home).
    mask : int
        ``type_mask``.
    lat_int, lon_int : int
        Latitude and longitude, 1e-7 deg.
    alt_m : float
        Altitude, m.
    velocity : tuple of 3 float
        ``vx, vy, vz``, m/s NED.
    yaw, yaw_rate : float
        FRD heading, rad, and its rate, rad/s.
    home : tuple of float
        ``(lat_deg, lon_deg, alt_m)`` AMSL of the local origin.
    pose : Pose
        The vehicle now (unused by the global frames; the signature matches :func:`local_ned_target`).

    Examples
    --------
    >>> home = (47.397742, 8.545594, 488.0)
    >>> t = global_int_target(6, 0xFF8, 473977420, 85455940, 10.0, (0.0,) * 3, 0.0, 0.0, home, Pose())
    >>> round(t.x_m, 6) + 0.0, round(t.y_m, 6) + 0.0, t.z_m
    (0.0, 0.0, 10.0)
    """
    rule = _frame(GLOBAL_MESSAGE, frame, GLOBAL_FRAMES)
    if isinstance(rule, Refusal):
        return rule
    refused = _mask_refusal(GLOBAL_MESSAGE, mask, POSITION_GROUPS)
    if refused is not None:
        return refused
    if not any(g.is_given(mask) for g in _FLOWN):
        return _nothing(GLOBAL_MESSAGE, mask)
    fields = _common(GLOBAL_MESSAGE, mask, rule, velocity, yaw, yaw_rate, pose)
    if isinstance(fields, Refusal):
        return fields
    if _XY.is_given(mask):
        lat, lon = lat_int / 1e7, lon_int / 1e7
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            return Refusal("bad_position", f"{GLOBAL_MESSAGE}: lat {lat:g}, lon {lon:g} out of range")
        north, east, _ = local_from_global(lat, lon, home[2], home)
        fields["x_m"], fields["y_m"], _ = paper_from_ned(north, east, 0.0)
    if _Z.is_given(mask):
        alt = float(alt_m)
        if not _finite(alt):
            return Refusal("nan_setpoint", f"{GLOBAL_MESSAGE}: alt must be a number")
        fields["z_m"] = alt - home[2] if rule.position is Position.GLOBAL_AMSL else alt
    return Target(**fields)


def given_fields(target: Target | AttitudeTarget) -> str:
    """The fields a target gives, for a refusal's text (paper-frame names, values as given).

    Examples
    --------
    >>> given_fields(Target(x_m=1.0, y_m=2.0, z_m=3.0))
    'x 1, y 2, z 3'
    >>> given_fields(AttitudeTarget((0.1, 0.0, 0.0), None, 0.5))
    'attitude, thrust 0.5'
    """
    if isinstance(target, AttitudeTarget):
        parts = [name for name, v in (("attitude", target.attitude_rad), ("rates", target.rates_radps))
                 if v is not None]
        if target.thrust is not None:
            parts.append(f"thrust {target.thrust:g}")
        return ", ".join(parts)
    names = (("x", target.x_m), ("y", target.y_m), ("z", target.z_m), ("vx", target.vx_mps),
             ("vy", target.vy_mps), ("vz", target.vz_mps), ("yaw", target.yaw_rad),
             ("yaw rate", target.yaw_rate_radps))
    return ", ".join(f"{name} {v:.3g}" for name, v in names if v is not None)


#: MANUAL_CONTROL's full scale: x, y, r in [−1000, 1000], z in [0, 1000] (MAVSDK and
#: QGroundControl on PX4 send the throttle as 0..1000, 500 centred).
STICK_FULL_SCALE = 1000


def sticks(x: int, y: int, z: int, r: int) -> Sticks | Refusal:
    """MANUAL_CONTROL's axes → normalised :class:`~fcu.setpoints.Sticks`.

    ``x`` pitch (forward +), ``y`` roll (right +), ``z`` throttle, ``r`` yaw (clockwise +),
    each divided by :data:`STICK_FULL_SCALE`; an axis out of range (INT16_MAX, which
    MAVLink uses for "axis not sent", included) is refused: the vehicle needs all four.

    Examples
    --------
    >>> sticks(250, -1000, 500, 0)
    Sticks(pitch=0.25, roll=-1.0, throttle=0.5, yaw=0.0)
    >>> sticks(0, 0, -10, 0).key
    'bad_sticks'
    """
    full = STICK_FULL_SCALE
    bad = [f"{name} {v}" for name, v, lo in (("x", x, -full), ("y", y, -full), ("z", z, 0), ("r", r, -full))
           if not (isinstance(v, int) or (isinstance(v, float) and math.isfinite(v))) or not lo <= v <= full]
    if bad:
        return Refusal("bad_sticks", f"MANUAL_CONTROL: {', '.join(bad)} out of range "
                                     f"(x, y, r in [-{full}, {full}], z in [0, {full}])")
    return Sticks(pitch=x / full, roll=y / full, throttle=z / full, yaw=r / full)
