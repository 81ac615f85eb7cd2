"""The axis and plant-kind vocabularies stand in for their strings everywhere."""

from __future__ import annotations

import json

from plant.axes import AXES, Axis, PlantKind


def test_axes_are_their_strings() -> None:
    assert AXES == ("roll", "pitch", "yaw", "z") and AXES == tuple(Axis)
    assert {"roll": 1}[Axis.ROLL] == 1 and {Axis.Z: 2}["z"] == 2
    assert f"{Axis.PITCH}" == "pitch" and str(Axis.YAW) == "yaw" and Axis("z") is Axis.Z
    assert json.dumps({Axis.ROLL: Axis.Z}) == '{"roll": "z"}'
    # Messages that list the axes read as before.
    assert repr(AXES) == "('roll', 'pitch', 'yaw', 'z')"


def test_plant_kinds() -> None:
    assert [str(k) for k in PlantKind] == ["paper", "nonlinear"]
    assert PlantKind("nonlinear") is PlantKind.NONLINEAR and PlantKind.PAPER == "paper"
    assert repr(PlantKind.PAPER) == "'paper'"
