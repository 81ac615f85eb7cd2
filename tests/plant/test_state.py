"""The state layout: one set of names for the 16 entries, and the QuadState view agreeing with it."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

from plant.state import (
    ATTITUDE,
    AXIS_STATE_INDEX,
    EQ38_STATE_INDICES,
    N_RIGID,
    N_STATES,
    POSITION,
    RATES,
    RIGID_BODY,
    ROTORS,
    SCALAR_FIELDS,
    VELOCITY,
    QuadState,
    StateIndex,
    state_from_values,
    state_values,
)


def test_indices_number_the_vector_without_gaps() -> None:
    assert [int(i) for i in StateIndex] == list(range(N_STATES)) and N_STATES == 16 and N_RIGID == 12


def test_slices_cover_the_vector_once_in_order() -> None:
    entries = range(N_STATES)
    groups = [entries[s] for s in (POSITION, VELOCITY, ATTITUDE, RATES, ROTORS)]
    assert [i for g in groups for i in g] == list(entries)
    assert [len(g) for g in groups] == [3, 3, 3, 3, 4]
    assert list(entries[RIGID_BODY]) == list(range(N_RIGID))


def test_quadstate_fields_are_the_index_names_in_vector_order() -> None:
    assert [f.name for f in dataclasses.fields(QuadState)] == [*SCALAR_FIELDS, "rotor_radps"]
    assert SCALAR_FIELDS[StateIndex.VZ_MPS] == "vz_mps" and len(SCALAR_FIELDS) == N_RIGID


def test_values_round_trip_through_the_named_view() -> None:
    v = [float(i) for i in range(N_STATES)]
    s = state_from_values(v)
    assert state_values(s) == v
    assert (s.z_m, s.roll_rate_radps, s.rotor_radps) == (2.0, 9.0, (12.0, 13.0, 14.0, 15.0))
    assert s == QuadState(*v[:N_RIGID], rotor_radps=(12.0, 13.0, 14.0, 15.0))  # type: ignore[arg-type]
    assert list(vars(s)) == [f.name for f in dataclasses.fields(QuadState)]


def test_each_axis_reads_its_value_and_rate() -> None:
    fields = {axis: (SCALAR_FIELDS[i], SCALAR_FIELDS[j]) for axis, (i, j) in AXIS_STATE_INDEX.items()}
    assert fields == {"roll": ("roll_rad", "roll_rate_radps"), "pitch": ("pitch_rad", "pitch_rate_radps"),
                      "yaw": ("yaw_rad", "yaw_rate_radps"), "z": ("z_m", "vz_mps")}
    assert EQ38_STATE_INDICES == (2, 5, 6, 9, 7, 10, 8, 11)  # [z, ż, φ, φ̇, θ, θ̇, ψ, ψ̇]


def test_the_layout_imports_no_numpy() -> None:
    """The telemetry side (the bridge, the send process) imports it: it must stay light."""
    code = "import sys, plant.state; sys.exit('numpy' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0
