"""Airframe parameters of the nonlinear quadcopter plant (Table 1 plus documented assumptions).

Frame convention (the paper's, §2): inertial frame E with z pointing **up**; body frame B
with x towards rotor 1, y towards rotor 4, z up. Rotors 1 and 3 lie on the body x axis
(at +l and -l), rotors 2 and 4 on the body y axis (at -l and +l), as eq 21-22 imply.

The shipped default is ``plant/data/airframe.yaml``; its comments justify every value the
paper does not give (g, J_r, rotor speed limits, motor time constant, translational drag).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from plant.config import as_float, get_float, load_package_yaml, load_yaml
from plant.errors import ConfigError

#: Name of the default airframe file inside ``plant/data``.
DEFAULT_AIRFRAME_FILE = "airframe.yaml"

# Bounds of every field, shared by ``__post_init__`` and ``from_mapping`` so both give
# the same rule: (lower bound, lower bound excluded).
_BOUNDS: dict[str, tuple[float, bool]] = {
    "mass_kg": (0.0, True),
    "arm_length_m": (0.0, True),
    "thrust_factor_b": (0.0, True),
    "drag_factor_d": (0.0, True),
    "ixx_kgm2": (0.0, True),
    "iyy_kgm2": (0.0, True),
    "izz_kgm2": (0.0, True),
    "rotor_inertia_kgm2": (0.0, False),
    "omega_min_radps": (0.0, False),
    "omega_max_radps": (0.0, True),
    "motor_tau_s": (0.0, True),
    "g_mps2": (0.0, False),
    "linear_drag_nspm": (0.0, False),
}
#: Fields a file may leave out, with the value they then take (added after the first files
#: were written; 0 keeps the paper's eq 36, which has no aerodynamic drag).
OPTIONAL_FIELDS: dict[str, float] = {"linear_drag_nspm": 0.0}


@dataclass(frozen=True)
class Airframe:
    """Physical parameters of the quadcopter, SI units (Table 1 of the paper).

    Parameters
    ----------
    mass_kg : float
        Total mass m, kg (> 0).
    arm_length_m : float
        Distance l from the centre of gravity to each rotor axis, m (> 0).
    thrust_factor_b : float
        Thrust factor b, N s^2: rotor thrust ``T_i = b Ω_i^2`` (eq 19).
    drag_factor_d : float
        Drag factor d, N m s^2: rotor reaction torque ``Q_i = d Ω_i^2`` (eq 23).
    ixx_kgm2, iyy_kgm2, izz_kgm2 : float
        Principal moments of inertia I_x, I_y, I_z about the body axes, kg m^2 (eq 13.1).
    rotor_inertia_kgm2 : float
        Inertia J_r of one rotor about its spin axis, kg m^2 (>= 0; eq 25/35).
    omega_min_radps, omega_max_radps : float
        Rotor speed range, rad/s, ``0 <= omega_min < omega_max``; the hover speed must
        be reachable (``hover_omega_radps <= omega_max_radps``).
    motor_tau_s : float
        Time constant of the first-order motor lag ``dΩ/dt = (Ω_cmd - Ω)/tau``, s (> 0).
    g_mps2 : float
        Gravitational acceleration g, m/s^2 (>= 0; eq 15).
    linear_drag_nspm : float
        Translational drag against the air, N/(m/s) (>= 0; not in the paper, default 0):
        ``F = −k (v − w)`` with v the vehicle's and w the air's velocity (PX4's SIH
        ``SIH_KDV``, whose default is 1). The wind (:mod:`plant.wind`) acts through it only.

    Raises
    ------
    ConfigError
        If a value is not a finite number, is out of range, or the limits are inconsistent.

    Examples
    --------
    >>> af = load_airframe()
    >>> round(af.hover_omega_radps, 1), round(af.hover_thrust_n, 3)
    (306.6, 11.772)
    """

    mass_kg: float
    arm_length_m: float
    thrust_factor_b: float
    drag_factor_d: float
    ixx_kgm2: float
    iyy_kgm2: float
    izz_kgm2: float
    rotor_inertia_kgm2: float
    omega_min_radps: float
    omega_max_radps: float
    motor_tau_s: float
    g_mps2: float
    linear_drag_nspm: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            lo, lo_open = _BOUNDS[f.name]
            value = as_float(getattr(self, f.name), f"Airframe.{f.name}", lo=lo, lo_open=lo_open)
            object.__setattr__(self, f.name, value)  # normalise int -> float
        if self.omega_min_radps >= self.omega_max_radps:
            raise ConfigError(
                f"Airframe: omega_min_radps ({self.omega_min_radps:g}) must be below "
                f"omega_max_radps ({self.omega_max_radps:g})"
            )
        if self.hover_omega_radps > self.omega_max_radps:
            raise ConfigError(
                f"Airframe: omega_max_radps ({self.omega_max_radps:g} rad/s) is below the hover "
                f"speed {self.hover_omega_radps:.1f} rad/s: the vehicle cannot lift its weight"
            )

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str) -> Airframe:
        """Build an airframe from a mapping with exactly the field names as keys.

        Parameters
        ----------
        data : mapping
            One entry per field of :class:`Airframe` (SI units, names as the fields); those
            of :data:`OPTIONAL_FIELDS` may be left out.
        where : str
            Name of the source (a file name, a key path), used in error messages.

        Raises
        ------
        ConfigError
            On a missing, unknown, non-numeric or out-of-range key, naming ``where``.
        """
        if not isinstance(data, Mapping):
            raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(data) - set(names), key=str)
        if unknown:
            bad = ", ".join(map(repr, unknown))
            raise ConfigError(f"{where}: unknown key(s) {bad}; expected {', '.join(names)}")
        values = {}
        for name in names:
            if name in OPTIONAL_FIELDS and name not in data:
                values[name] = OPTIONAL_FIELDS[name]
                continue
            lo, lo_open = _BOUNDS[name]
            values[name] = get_float(data, name, where, lo=lo, lo_open=lo_open)
        try:
            return cls(**values)
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from exc

    @property
    def hover_omega_radps(self) -> float:
        """Rotor speed at which four rotors carry the weight, ``sqrt(m g / 4b)``, rad/s (eq 20)."""
        return math.sqrt(self.mass_kg * self.g_mps2 / (4.0 * self.thrust_factor_b))

    @property
    def hover_thrust_n(self) -> float:
        """Total thrust ``U1 = m g`` that balances gravity at level hover, N (eq 32)."""
        return self.mass_kg * self.g_mps2

    @property
    def omega_sq_min(self) -> float:
        """Lowest squared rotor speed ``omega_min^2``, rad^2/s^2."""
        return self.omega_min_radps**2

    @property
    def omega_sq_max(self) -> float:
        """Highest squared rotor speed ``omega_max^2``, rad^2/s^2."""
        return self.omega_max_radps**2

    @cached_property
    def _allocation(self) -> np.ndarray:
        b, d = self.thrust_factor_b, self.drag_factor_d
        lb = self.arm_length_m * b
        m = np.array(
            [
                [b, b, b, b],
                [0.0, -lb, 0.0, lb],
                [-lb, 0.0, lb, 0.0],
                [d, -d, d, -d],
            ]
        )
        m.setflags(write=False)
        return m

    def allocation_matrix(self) -> np.ndarray:
        """The 4x4 matrix of eq 28 mapping ``[Ω1², Ω2², Ω3², Ω4²]`` to ``[U1, U2, U3, U4]``.

        ``U1`` is the total thrust along body z (N), ``U2``, ``U3``, ``U4`` the roll, pitch
        and yaw moments about body x, y, z (N m).

        Returns
        -------
        ndarray, shape (4, 4)
            A read-only array (cached; copy it before modifying).

        Examples
        --------
        >>> load_airframe().allocation_matrix() @ [1.0, 0.0, 0.0, 0.0]
        array([ 3.13e-05,  0.00e+00, -6.26e-06,  7.50e-07])
        """
        return self._allocation


def load_airframe(path: str | Path | None = None) -> Airframe:
    """Load an airframe from a YAML file whose top level holds the :class:`Airframe` fields.

    Parameters
    ----------
    path : str or Path, optional
        The file to read; ``None`` loads the shipped default ``plant/data/airframe.yaml``
        (Table 1 of the paper plus documented assumptions).

    Raises
    ------
    ConfigError
        If the file cannot be read or parsed, or a value is missing or invalid; the
        message names the file and the key.
    """
    if path is None:
        data = load_package_yaml("plant", DEFAULT_AIRFRAME_FILE)
        where = f"plant/data/{DEFAULT_AIRFRAME_FILE}"
    else:
        data = load_yaml(path)
        where = str(path)
    return Airframe.from_mapping(data, where)
