"""The project's two small vocabularies: the controlled axes and the plant kinds.

Both are :class:`~enum.StrEnum`: a member equals, hashes and formats as its string
(``Axis.ROLL == "roll"``, ``f"{Axis.Z}" == "z"``), so string-keyed mappings, JSON and
parameter names built with f-strings work with either. Two places need the plain
string explicitly: YAML dumping (``str(axis)``; ``yaml.safe_dump`` refuses subclasses
of ``str``) and identity-based code. The ``repr`` of a member is its string's
(``'roll'``), so messages and command-line choices that list axes read as plain words.

Nothing here imports anything of ours: every layer, the MAVLink bridge included, may
use it.
"""

from __future__ import annotations

from enum import StrEnum


class Axis(StrEnum):
    """A controlled axis: roll, pitch, yaw (angles, rad) or z (altitude, m, up)."""

    ROLL = "roll"
    PITCH = "pitch"
    YAW = "yaw"
    Z = "z"

    def __repr__(self) -> str:
        return repr(self.value)


#: The axes in the order used everywhere in the project (tables, JSON, plant inputs,
#: setpoints and control inputs).
AXES: tuple[Axis, ...] = tuple(Axis)


class PlantKind(StrEnum):
    """Which plant the firmware flies: the paper's four linear SISO plants (eq 44–47)
    or the nonlinear 6-DOF quadcopter (eq 36)."""

    PAPER = "paper"
    NONLINEAR = "nonlinear"

    def __repr__(self) -> str:
        return repr(self.value)
