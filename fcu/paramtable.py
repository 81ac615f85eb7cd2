"""The firmware's parameter table: every parameter declared once, in ``param_index`` order.

As in PX4, parameters are data: :func:`build_param_table` declares every parameter once
(:class:`fcu.paramspec.ParamSpec`: name, type, default, min, max, unit, description) and
everything else reads that declaration: the values in force (:mod:`fcu.paramvalues`),
their file (:mod:`fcu.paramfile`, ``--params``), the MAVLink parameter protocol (the
bridge's) and the documentation (:func:`markdown_table`, which ``tools.gendocs`` writes
into ``docs/mavlink.md``). A :class:`ParamTable` holds the declarations and answers
lookups; it holds no values.

The table, in its stable order (the MAVLink ``param_index``):

* **Firmware, mission, commander** — ``FCU_LAW`` (active law, the :class:`fcu.laws.Law`
  encoding: 0 PID, 1 PD, 2 LQR, 3 P-LQR, 4 PD-LQR, 5 PD2-LQR), ``FCU_PREFILT`` (unit-DC
  reference prefilter, 0/1), and the PX4-named ``MIS_TAKEOFF_ALT``, ``MPC_LAND_SPEED``,
  ``COM_OF_LOSS_T`` (offboard setpoint loss → HOLD), ``COM_DL_LOSS_T`` (GCS heartbeat
  loss) and ``NAV_DLL_ACT`` (action on GCS loss, PX4 encoding 0 disabled, 1 hold,
  2 return, 3 land); ArduPilot's ``MAV_GCS_SYSID`` (the one ground station whose
  HEARTBEAT counts, 0 = any; PX4 has no such parameter) and ``GCS_PID_MASK`` (the axes
  whose PID_TUNING is streamed, a bit each: roll, pitch, yaw, z; 0 = none).
* **Safety** — ``FCU_STAB_CHK`` (refuse gains whose closed loop is unstable,
  :mod:`fcu.stability`), PX4's ``MPC_TILTMAX_AIR`` (tilt limit of offboard attitude
  targets, deg) and the failure detector's ``FD_FAIL_R``, ``FD_FAIL_P`` (deg),
  ``FD_FAIL_R_TTRI``, ``FD_FAIL_P_TTRI`` (s), ``FD_FAIL_RATE`` (deg/s), ``FD_FAIL_RATE_T``
  (s) and ``FD_FAIL_ACT`` (0 warning only, 3 land, 5 terminate; :mod:`fcu.failure`);
  PX4's ``SYS_FAILURE_EN`` (failure injection allowed, 0 by default) and ours,
  ``SYS_FAIL_MOT_WRG`` (thrust left to a motor with a ``wrong`` failure; :mod:`fcu.faults`).
* **Simulator** — ``SIM_NOISE_ANG``, ``SIM_NOISE_RATE``, ``SIM_NOISE_Z``, ``SIM_NOISE_VZ``:
  standard deviations of the seeded measurement noise (:mod:`fcu.sensors`), 0 by default;
  the air of the nonlinear plant (:mod:`plant.wind`, :func:`fcu.vehicle.wind_settings`):
  PX4's SIH ``SIH_WIND_N``, ``SIH_WIND_E`` (steady wind from north, from east) and ours,
  ``SIM_WIND_W20`` (Dryden turbulence), ``SIM_WIND_GST_N``, ``SIM_WIND_GST_E``,
  ``SIM_WIND_GST_T0``, ``SIM_WIND_GST_DUR`` (a 1-cosine gust); all 0 by default.
  ``SIM_ESTIMATOR`` (0: the laws read the exact state, the default; 1: the nonlinear plant's
  instruments, :mod:`plant.imu`, and estimator, :mod:`fcu.estimator`) with the instruments'
  ``SIM_GYRO_*``, ``SIM_ACC_*``, ``SIM_BARO_*``, ``SIM_GPS_*``, ``SIM_MAG_NOISE``.
* **Estimator** — the complementary filters' gains, PX4's names of ``attitude_estimator_q``
  (``ATT_W_ACC``, ``ATT_W_MAG``, ``ATT_W_GYRO_BIAS``, ``ATT_ACC_COMP``), of
  ``position_estimator_inav`` (``INAV_W_Z_BARO``, ``INAV_W_ACC_BIAS``, ``INAV_W_XY_GPS_P``,
  ``INAV_W_XY_GPS_V``) and ``IMU_GYRO_CUTOFF``; read only with ``SIM_ESTIMATOR`` 1.
* **Logging** — ``SDLOG_RING_S``: seconds of the loop-rate record (:mod:`fcu.recorder`), read
  at start; 0 turns it off (not a PX4 name). ``SDLOG_MODE`` (PX4's values -1..2): when
  ``fcu --log DIR`` writes a flight log (:mod:`fcu.filelog`); ``SDLOG_RATE_HZ`` (ours): its
  rows per second.
* **Outer loop, missions, return, manual control** — PX4's ``MPC_XY_VEL_MAX``,
  ``MPC_XY_CRUISE``, ``MPC_Z_VEL_MAX_UP``/``_DN``, ``MPC_ACC_HOR``, ``MPC_ACC_UP_MAX``,
  ``MPC_ACC_DOWN_MAX``, ``MPC_XY_P``, ``MPC_XY_VEL_P_ACC``, ``MPC_XY_VEL_I_ACC``,
  ``MPC_YAWRAUTO_MAX``, ``MPC_TKO_SPEED``, ``MPC_VEL_MANUAL``, ``MPC_MAN_TILT_MAX``,
  ``MPC_MAN_Y_MAX``, ``MPC_HOLD_DZ`` (:mod:`fcu.guidance`, the POSCTL/ALTCTL sticks),
  ``MPC_USE_HTE`` and the hover thrust estimator's ``HTE_HT_NOISE``, ``HTE_ACC_GATE``,
  ``HTE_HT_ERR_INIT``, ``HTE_THR_RANGE``, ``HTE_VZ_THR`` (:mod:`fcu.hover`, PX4's names, units
  and defaults; normalised thrust is a fraction of the full collective thrust),
  ``NAV_ACC_RAD``, ``NAV_MC_ALT_RAD`` (waypoint acceptance), ``RTL_RETURN_ALT``,
  ``RTL_DESCEND_ALT`` (AUTO.RTL), ``COM_RC_LOSS_T`` and ``NAV_RCL_ACT`` (manual control loss).
* **Gains** of every law on every axis, one parameter per entry of the law's gain
  schema (:attr:`fcu.laws.Law.gains`, in schema order), named
  ``<PREFIX>_<A>_<SUFFIX>``: the law's :attr:`~fcu.laws.Law.param_prefix`, the axis
  letter R, P, Y, Z for roll, pitch, yaw, z, and the gain's
  :attr:`~fcu.laws.Gain.suffix`. A Q diagonal becomes ``Q1..Qn`` (n = the gain set's
  state count for that axis: 3 for roll and pitch of the paper plant, 2 otherwise). A
  derivative-filter bandwidth or output limit of 0 is the gain set's ``None`` (raw
  difference, no limit). The hybrids carry their own Q and R, defaulting to the gain
  set's resolved (inherited) values. ``docs/mavlink.md`` lists them all (generated).
* **Airframe** — ``AF_MASS``, ``AF_ARM_LEN``, ``AF_THRUST_B``, ``AF_DRAG_D``, ``AF_IXX``,
  ``AF_IYY``, ``AF_IZZ``, ``AF_ROTOR_JR``, ``AF_OMEGA_MIN``, ``AF_OMEGA_MAX``,
  ``AF_MOTOR_TAU``, ``AF_G``, ``AF_KDV``: the :class:`plant.airframe.Airframe` fields, SI
  units (:data:`AIRFRAME_PARAMS`).

Ranges. Gains may be anything in ±1e6: the paper tuned within ±150, but its own PID z
Kp is 98.96 and the nonlinear set has gains above 150, so ±150 would refuse shipped
values; ±1e6 only stops absurd inputs. Q ≥ 0 (≤ 1e12), R > 0 (min 1e-9), a
derivative-filter bandwidth in [0, 1e5] rad/s. Airframe ranges are generous physical
bounds, strictly positive where :class:`~plant.airframe.Airframe` requires it; the
airframe's own cross-field rules (``omega_min < omega_max``, hover reachable) are
checked by the values (:meth:`fcu.paramvalues.ParamValues.with_value`). LQR weights get
range checks only: the firmware re-solves the LQR when they change and may still reject
the result.

The Markdown rendering (:func:`markdown_table`) stays here rather than in the docs
generator: it reads nothing but the declarations, and keeping it next to them keeps
the generator a list of blocks, as the bridge's own tables are rendered by
``mavlink_bridge.describe``.

Examples
--------
>>> from fcu.gains import load_gain_set
>>> from plant.airframe import load_airframe
>>> table = build_param_table(load_gain_set("paper"), load_airframe())
>>> table.index("FCU_LAW"), table.spec("FCU_LAW").max
(0, 5)
>>> table.index("fcu_law")
Traceback (most recent call last):
    ...
plant.errors.ConfigError: fcu_law: unknown parameter; did you mean FCU_LAW? (names are case-sensitive)
"""

from __future__ import annotations

import difflib
from collections import Counter
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field

from fcu.gains import AxisGains, GainSet
from fcu.laws import GainKind, Law
from fcu.paramspec import ParamSpec
from fcu.paramspec import format_value as _fmt
from plant.airframe import Airframe
from plant.axes import AXES, PlantKind
from plant.errors import ConfigError

#: Bound on every proportional / integral / derivative gain (see the module docstring).
GAIN_LIMIT = 1e6
#: Upper bound of an LQR weight (Q entries and R).
LQR_WEIGHT_MAX = 1e12
#: Lower bound of R: strictly positive (the LQR needs R > 0).
LQR_R_MIN = 1e-9
#: Upper bound of a derivative-filter bandwidth, rad/s.
DFLT_MAX_RADPS = 1e5

_AXIS_LETTER: dict[str, str] = {"roll": "R", "pitch": "P", "yaw": "Y", "z": "Z"}
_AXIS_UNIT: dict[str, str] = {"roll": "rad", "pitch": "rad", "yaw": "rad", "z": "m"}
#: Range and unit of a gain parameter of each kind: (min, max, unit).
_KIND_RANGE: dict[GainKind, tuple[float, float, str]] = {
    GainKind.GAIN: (-GAIN_LIMIT, GAIN_LIMIT, ""),
    GainKind.FILTER: (0.0, DFLT_MAX_RADPS, "rad/s"),
    GainKind.LIMIT: (0.0, GAIN_LIMIT, ""),
    GainKind.Q_DIAG: (0.0, LQR_WEIGHT_MAX, ""),
    GainKind.R: (LQR_R_MIN, LQR_WEIGHT_MAX, ""),
}
#: The gain kinds whose ``None`` (raw difference, no limit) is the parameter value 0.
ZERO_IS_NONE = (GainKind.FILTER, GainKind.LIMIT)

#: Airframe parameters: name -> (Airframe field, unit, min, max, description).
AIRFRAME_PARAMS: Mapping[str, tuple[str, str, float, float, str]] = {
    "AF_MASS": ("mass_kg", "kg", 1e-3, 1e3, "total mass m"),
    "AF_ARM_LEN": ("arm_length_m", "m", 1e-3, 10.0, "arm length l, centre of gravity to rotor axis"),
    "AF_THRUST_B": ("thrust_factor_b", "N s^2", 1e-12, 1.0, "rotor thrust factor b: T = b Ω²"),
    "AF_DRAG_D": ("drag_factor_d", "N m s^2", 1e-15, 1.0, "rotor drag factor d: Q = d Ω²"),
    "AF_IXX": ("ixx_kgm2", "kg m^2", 1e-9, 1e3, "moment of inertia I_x about body x"),
    "AF_IYY": ("iyy_kgm2", "kg m^2", 1e-9, 1e3, "moment of inertia I_y about body y"),
    "AF_IZZ": ("izz_kgm2", "kg m^2", 1e-9, 1e3, "moment of inertia I_z about body z"),
    "AF_ROTOR_JR": ("rotor_inertia_kgm2", "kg m^2", 0.0, 1.0, "inertia J_r of one rotor about its spin axis"),
    "AF_OMEGA_MIN": ("omega_min_radps", "rad/s", 0.0, 1e5, "lowest rotor speed (below AF_OMEGA_MAX)"),
    "AF_OMEGA_MAX": ("omega_max_radps", "rad/s", 1.0, 1e5,
                     "highest rotor speed (must reach the hover speed)"),
    "AF_MOTOR_TAU": ("motor_tau_s", "s", 1e-5, 10.0, "first-order motor time constant"),
    "AF_G": ("g_mps2", "m/s^2", 0.0, 100.0, "gravitational acceleration g"),
    "AF_KDV": ("linear_drag_nspm", "N/(m/s)", 0.0, 100.0,
               "translational drag against the air, F = -k (v - wind) (PX4's SIH_KDV; 0 = none, "
               "as eq 36; the wind acts through it)"),
}


def gain_param_name(law: Law, axis: str, suffix: str) -> str:
    """The parameter name of a gain: ``<law prefix>_<axis letter>_<suffix>`` (``PID_R_P``).

    Parameters
    ----------
    law : Law
        The law whose :attr:`~fcu.laws.Law.param_prefix` leads the name.
    axis : str
        ``roll``, ``pitch``, ``yaw`` or ``z`` (letters R, P, Y, Z).
    suffix : str
        The gain's :attr:`~fcu.laws.Gain.suffix`, with its index for a Q entry (``Q2``).
    """
    return f"{law.param_prefix}_{_AXIS_LETTER[axis]}_{suffix}"


@dataclass(frozen=True)
class ParamTable:
    """The declarations of every parameter, in ``param_index`` order, and their lookups.

    Iterating yields the specs in order; ``len`` is the MAVLink ``param_count``.

    Parameters
    ----------
    specs : tuple of ParamSpec
        The declarations, usually :func:`build_param_table`'s; names must be unique.
    gains_name : str
        Name of the :class:`~fcu.gains.GainSet` that the values' typed view
        (:meth:`fcu.paramvalues.ParamValues.gain_set`) returns.
    plant : PlantKind, optional
        Plant of that gain set; by default inferred from the specs (three roll LQR
        states: the paper plant; two: the nonlinear plant).

    Raises
    ------
    ConfigError
        If two specs share a name.
    """

    specs: tuple[ParamSpec, ...]
    gains_name: str = "params"
    plant: PlantKind | None = None
    _index: Mapping[str, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        specs = tuple(self.specs)
        index = {s.name: i for i, s in enumerate(specs)}
        if len(index) != len(specs):
            counts = Counter(s.name for s in specs)
            dup = sorted(n for n, c in counts.items() if c > 1)
            raise ConfigError(f"parameter table: duplicate name(s) {dup}")
        object.__setattr__(self, "specs", specs)
        object.__setattr__(self, "_index", index)
        if self.plant is None:
            paper = gain_param_name(Law.LQR, "roll", "Q3") in index
            object.__setattr__(self, "plant", PlantKind.PAPER if paper else PlantKind.NONLINEAR)
        else:
            object.__setattr__(self, "plant", PlantKind(self.plant))

    def __len__(self) -> int:
        """Number of parameters (MAVLink ``param_count``)."""
        return len(self.specs)

    def __iter__(self) -> Iterator[ParamSpec]:
        return iter(self.specs)

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def names(self) -> list[str]:
        """Every parameter name, in table (``param_index``) order."""
        return [s.name for s in self.specs]

    def index(self, name: str) -> int:
        """The ``param_index`` of ``name``; raises :class:`ConfigError` if unknown (see :meth:`unknown`)."""
        i = self._index.get(name) if isinstance(name, str) else None
        if i is None:
            raise ConfigError(self.unknown(name))
        return i

    def spec(self, name: str) -> ParamSpec:
        """The declaration of ``name``; raises :class:`ConfigError` if unknown."""
        return self.specs[self.index(name)]

    def unknown(self, name: object) -> str:
        """Why ``name`` is not a parameter, with the closest names as a hint.

        ``"fcu_law: unknown parameter; did you mean FCU_LAW? (names are case-sensitive)"``,
        ``"PID_R_PP: unknown parameter; did you mean PID_R_P or ...?"``, or, for a
        non-string, ``"1: parameter names are strings"``.
        """
        if not isinstance(name, str):
            return f"{name!r}: parameter names are strings"
        hint = ""
        by_upper = {n.upper(): n for n in self._index}
        if name.upper() in by_upper:
            hint = f"; did you mean {by_upper[name.upper()]}? (names are case-sensitive)"
        else:
            close = difflib.get_close_matches(name, list(self._index), n=3)
            if close:
                hint = f"; did you mean {' or '.join(close)}?"
        return f"{name}: unknown parameter{hint}"


def _gain_specs(law: Law, axis: str, g: AxisGains, base: AxisGains) -> list[ParamSpec]:
    """The parameters of ``law``'s gain schema on ``axis``, in schema order (a Q diagonal
    as ``Q1..Qn``), defaults from ``g``; LQR weights ``g`` lacks come from ``base``, the
    set's LQR entry."""
    group = f"{law.label} {axis}"
    specs: list[ParamSpec] = []
    for gain in law.gains:
        lo, hi, unit = _KIND_RANGE[gain.kind]
        value = g[gain.key]
        if value is None and gain.kind not in ZERO_IS_NONE:
            value = base.of_kind(gain.kind)
            if value is None:
                raise ConfigError(f"gain set: {group} has no {gain.key}")
        if isinstance(value, tuple):
            specs.extend(ParamSpec(gain_param_name(law, axis, f"{gain.suffix}{k}"), "REAL32", q, lo, hi, unit,
                                   f"{group}: {gain.text.format(u=_AXIS_UNIT[axis], k=k)}", group)
                         for k, q in enumerate(value, start=1))
        else:
            specs.append(ParamSpec(gain_param_name(law, axis, gain.suffix), "REAL32",
                                   0.0 if value is None else value, lo, hi, unit,
                                   f"{group}: {gain.text.format(u=_AXIS_UNIT[axis])}", group))
    return specs


def build_param_table(gains: GainSet, airframe: Airframe) -> ParamTable:
    """Declare every parameter, with defaults taken from a gain set and an airframe.

    Parameters
    ----------
    gains : GainSet
        Supplies the default of every gain, LQR weight and ``FCU_PREFILT``; its LQR
        state counts fix how many ``Q`` parameters each axis has; its name and plant
        are the table's.
    airframe : Airframe
        Supplies the defaults of the ``AF_*`` parameters.

    Returns
    -------
    ParamTable
        In the stable order that is the MAVLink ``param_index`` (see the module
        docstring).

    Raises
    ------
    ConfigError
        If a gain set or airframe value lies outside its parameter's range, or the gain
        set has a per-entry prefilter override that differs from its default (the table
        has a single ``FCU_PREFILT`` switch and cannot express it).
    """
    overrides = sorted(f"{law.label} {axis}" for (law, axis), g in gains.entries.items()
                       if g.prefilter is not None and g.prefilter != gains.prefilter)
    if overrides:
        raise ConfigError(f"gain set {gains.name!r}: per-entry prefilter overrides {overrides} cannot be "
                          "expressed by the single FCU_PREFILT parameter")
    fw = "Firmware"
    mpc = "Multicopter position control"
    hte = "Hover thrust estimator"
    specs: list[ParamSpec] = [
        ParamSpec("FCU_LAW", "INT32", int(Law.PD2_LQR), 0, len(Law) - 1, "",
                  "active control law on every axis", fw, tuple((int(law), law.label) for law in Law)),
        ParamSpec("FCU_PREFILT", "INT32", int(gains.prefilter), 0, 1, "",
                  "static unit-DC reference prefilter for every law", fw, ((0, "off"), (1, "on"))),
        ParamSpec("MIS_TAKEOFF_ALT", "REAL32", 2.5, 0.5, 100.0, "m",
                  "takeoff altitude above the takeoff point", "Mission"),
        ParamSpec("MPC_LAND_SPEED", "REAL32", 0.7, 0.2, 3.0, "m/s",
                  "descent speed when landing", "Multicopter position control"),
        ParamSpec("COM_OF_LOSS_T", "REAL32", 1.0, 0.1, 60.0, "s",
                  "offboard setpoint loss timeout; then the vehicle holds position (HOLD)", "Commander"),
        ParamSpec("COM_DL_LOSS_T", "REAL32", 10.0, 1.0, 300.0, "s",
                  "GCS heartbeat (data link) loss timeout; then NAV_DLL_ACT", "Commander"),
        ParamSpec("NAV_DLL_ACT", "INT32", 3, 0, 3, "",
                  "action on GCS data link loss (PX4 encoding)", "Navigator",
                  ((0, "disabled"), (1, "hold"), (2, "return"), (3, "land"))),
        ParamSpec("MAV_GCS_SYSID", "INT32", 0, 0, 255, "",
                  "system id of the ground station whose HEARTBEAT keeps the data link alive "
                  "(ArduPilot's name; PX4 has none); 0 = any ground station", "MAVLink"),
        ParamSpec("GCS_PID_MASK", "INT32", 0, 0, 15, "",
                  "axes whose PID_TUNING is streamed, a bit each: 1 roll, 2 pitch, 4 yaw, 8 z (sent as "
                  "ArduPilot's ACCZ axis); 0 = none (ArduPilot's name and default)", "MAVLink"),
        ParamSpec("FCU_STAB_CHK", "INT32", 1, 0, 1, "",
                  "refuse gains whose closed loop is unstable on the axis's design model at the loop "
                  "period (poles outside the unit circle), at start and on every change", "Firmware",
                  ((0, "off"), (1, "on"))),
        ParamSpec("MPC_TILTMAX_AIR", "REAL32", 60.0, 20.0, 89.0, "deg",
                  "maximum tilt of an offboard attitude target: the roll/pitch vector is scaled down "
                  "to this length (PX4's default is 45; 60 keeps the 1 rad tuning step)",
                  "Multicopter position control"),
        ParamSpec("FD_FAIL_R", "INT32", 90, 0, 180, "deg",
                  "roll beyond this for FD_FAIL_R_TTRI is an attitude failure (FD_FAIL_ACT; PX4's default "
                  "is 60, below the overshoot of a 1 rad step); 0 = off",
                  "Failure detector"),
        ParamSpec("FD_FAIL_P", "INT32", 90, 0, 180, "deg",
                  "pitch beyond this for FD_FAIL_P_TTRI is an attitude failure (FD_FAIL_ACT; PX4's "
                  "default is 60); 0 = off",
                  "Failure detector"),
        ParamSpec("FD_FAIL_R_TTRI", "REAL32", 0.3, 0.02, 5.0, "s",
                  "how long roll must exceed FD_FAIL_R before it is a failure", "Failure detector"),
        ParamSpec("FD_FAIL_P_TTRI", "REAL32", 0.3, 0.02, 5.0, "s",
                  "how long pitch must exceed FD_FAIL_P before it is a failure", "Failure detector"),
        ParamSpec("FD_FAIL_RATE", "INT32", 1500, 0, 100000, "deg/s",
                  "a roll, pitch or yaw rate beyond this for FD_FAIL_RATE_T is a rate failure "
                  "(FD_FAIL_ACT; PX4 has no such check); 0 = off", "Failure detector"),
        ParamSpec("FD_FAIL_RATE_T", "REAL32", 0.3, 0.02, 5.0, "s",
                  "how long a rate must exceed FD_FAIL_RATE before it is a failure", "Failure detector"),
        ParamSpec("FD_FAIL_ACT", "INT32", 5, 0, 5, "",
                  "action on an attitude or rate failure in the air (PX4's failsafe-action encoding); "
                  "on the ground a failure disarms; a non-finite or divergent command always terminates",
                  "Failure detector", ((0, "warning only"), (3, "land"), (5, "terminate"))),
        ParamSpec("SYS_FAILURE_EN", "INT32", 0, 0, 1, "",
                  "failure injection (MAV_CMD_INJECT_FAILURE, docs/faults.md): 0 refuses it, as PX4's "
                  "default", "System", ((0, "disabled"), (1, "enabled"))),
        ParamSpec("SYS_FAIL_MOT_WRG", "REAL32", 0.5, 0.0, 1.0, "",
                  "the fraction of its thrust a motor with an injected 'wrong' failure still gives "
                  "(ours, in the style of PX4's SYS_FAIL_GPS_WRG)", "System"),
        ParamSpec("SIM_NOISE_ANG", "REAL32", 0.0, 0.0, 0.1, "rad",
                  "attitude measurement noise, standard deviation (seeded by --seed)", "Simulator"),
        ParamSpec("SIM_NOISE_RATE", "REAL32", 0.0, 0.0, 1.0, "rad/s",
                  "angular rate measurement noise, standard deviation", "Simulator"),
        ParamSpec("SIM_NOISE_Z", "REAL32", 0.0, 0.0, 1.0, "m",
                  "altitude measurement noise, standard deviation", "Simulator"),
        ParamSpec("SIM_NOISE_VZ", "REAL32", 0.0, 0.0, 1.0, "m/s",
                  "climb rate measurement noise, standard deviation", "Simulator"),
        ParamSpec("SIH_WIND_N", "REAL32", 0.0, -30.0, 30.0, "m/s",
                  "steady wind blowing from north (PX4's SIH; nonlinear plant, acts through AF_KDV)",
                  "Simulator"),
        ParamSpec("SIH_WIND_E", "REAL32", 0.0, -30.0, 30.0, "m/s",
                  "steady wind blowing from east (PX4's SIH)", "Simulator"),
        ParamSpec("SIM_WIND_W20", "REAL32", 0.0, 0.0, 30.0, "m/s",
                  "Dryden turbulence (MIL-F-8785C low altitude): wind speed at 6 m; 0 = none; "
                  "7.7 light, 15.4 moderate, 23.2 severe (seeded by --seed)", "Simulator"),
        ParamSpec("SIM_WIND_GST_N", "REAL32", 0.0, -30.0, 30.0, "m/s",
                  "peak of the 1-cosine gust, blowing from north", "Simulator"),
        ParamSpec("SIM_WIND_GST_E", "REAL32", 0.0, -30.0, 30.0, "m/s",
                  "peak of the 1-cosine gust, blowing from east", "Simulator"),
        ParamSpec("SIM_WIND_GST_T0", "REAL32", 0.0, 0.0, 1e6, "s",
                  "simulated time (since start) at which the gust starts", "Simulator"),
        ParamSpec("SIM_WIND_GST_DUR", "REAL32", 0.0, 0.0, 60.0, "s",
                  "length of the gust (peak at half of it); 0 = no gust", "Simulator"),
        ParamSpec("SIM_ESTIMATOR", "INT32", 0, 0, 1, "",
                  "what the nonlinear plant's laws and outer loop read (the paper plants: the exact state)",
                  "Simulator", values=((0, "the exact state"),
                                       (1, "instruments and the complementary filters (ATT_*, INAV_*)"))),
        ParamSpec("SIM_GYRO_NOISE", "REAL32", 0.07, 0.0, 1.0, "rad/s",
                  "gyroscope white noise, standard deviation of a sample (every tick)", "Simulator"),
        ParamSpec("SIM_GYRO_RW", "REAL32", 1e-3, 0.0, 0.1, "rad/s/sqrt(s)",
                  "gyroscope bias random walk", "Simulator"),
        ParamSpec("SIM_ACC_NOISE", "REAL32", 1.4, 0.0, 10.0, "m/s^2",
                  "accelerometer white noise, standard deviation of a sample (every tick)", "Simulator"),
        ParamSpec("SIM_ACC_RW", "REAL32", 3e-3, 0.0, 1.0, "m/s^2/sqrt(s)",
                  "accelerometer bias random walk", "Simulator"),
        ParamSpec("SIM_BARO_NOISE", "REAL32", 0.14, 0.0, 10.0, "m",
                  "barometric altitude white noise", "Simulator"),
        ParamSpec("SIM_BARO_RW", "REAL32", 0.01, 0.0, 1.0, "m/sqrt(s)",
                  "barometric altitude bias random walk", "Simulator"),
        ParamSpec("SIM_BARO_RATE", "REAL32", 20.0, 1.0, 1000.0, "Hz",
                  "barometer sample rate (a whole number of loop periods)", "Simulator"),
        ParamSpec("SIM_GPS_NOISE", "REAL32", 0.2, 0.0, 10.0, "m",
                  "GPS horizontal position white noise", "Simulator"),
        ParamSpec("SIM_GPS_V_NOISE", "REAL32", 0.077, 0.0, 10.0, "m/s",
                  "GPS velocity white noise", "Simulator"),
        ParamSpec("SIM_GPS_RW", "REAL32", 0.02, 0.0, 1.0, "m/sqrt(s)",
                  "GPS horizontal position bias random walk", "Simulator"),
        ParamSpec("SIM_GPS_RATE", "REAL32", 20.0, 1.0, 1000.0, "Hz",
                  "GPS sample rate (a whole number of loop periods)", "Simulator"),
        ParamSpec("SIM_MAG_NOISE", "REAL32", 0.05, 0.0, 1.0, "rad",
                  "heading source (magnetometer) white noise, 50 Hz", "Simulator"),
        ParamSpec("ATT_W_ACC", "REAL32", 0.2, 0.0, 10.0, "1/s",
                  "attitude filter: weight of the accelerometer's tilt", "Estimator"),
        ParamSpec("ATT_W_MAG", "REAL32", 0.1, 0.0, 10.0, "1/s",
                  "attitude filter: weight of the heading source; 0 = yaw from the gyroscope only",
                  "Estimator"),
        ParamSpec("ATT_W_GYRO_BIAS", "REAL32", 0.1, 0.0, 10.0, "1/s^2",
                  "attitude filter: gyroscope bias gain", "Estimator"),
        ParamSpec("ATT_ACC_COMP", "INT32", 1, 0, 1, "",
                  "attitude filter: subtract the estimated acceleration from the accelerometer", "Estimator",
                  values=((0, "off"), (1, "on"))),
        ParamSpec("IMU_GYRO_CUTOFF", "REAL32", 40.0, 0.0, 1000.0, "Hz",
                  "low-pass cut-off of the estimated rates the laws read; 0 = none", "Estimator"),
        ParamSpec("INAV_W_Z_BARO", "REAL32", 0.5, 0.0, 10.0, "1/s",
                  "inertial navigation: weight of the barometer", "Estimator"),
        ParamSpec("INAV_W_ACC_BIAS", "REAL32", 0.05, 0.0, 1.0, "1/s",
                  "inertial navigation: vertical accelerometer bias gain (stable below INAV_W_Z_BARO)",
                  "Estimator"),
        ParamSpec("INAV_W_XY_GPS_P", "REAL32", 1.0, 0.0, 10.0, "1/s",
                  "inertial navigation: weight of the GPS position", "Estimator"),
        ParamSpec("INAV_W_XY_GPS_V", "REAL32", 2.0, 0.0, 10.0, "1/s",
                  "inertial navigation: weight of the GPS velocity", "Estimator"),
        ParamSpec("SDLOG_RING_S", "REAL32", 120.0, 0.0, 600.0, "s",
                  "length of the vehicle's loop-rate record (the last seconds, one row per tick, "
                  "served as log 0); 0 = off; read at start (145 bytes per tick)", "SD Logging"),
        ParamSpec("SDLOG_MODE", "INT32", 0, -1, 2, "",
                  "when fcu --log DIR writes a ULog flight log (read when a log would start)",
                  "SD Logging", values=((-1, "disabled"), (0, "from arming until disarm"),
                                        (1, "from boot until disarm, then per arming"),
                                        (2, "from boot until shutdown"))),
        ParamSpec("SDLOG_RATE_HZ", "REAL32", 0.0, 0.0, 10000.0, "Hz",
                  "rows per second of the flight log (every n-th tick, n = loop rate / this, rounded); "
                  "0 = every tick; read when a log starts", "SD Logging"),
        ParamSpec("MPC_XY_VEL_MAX", "REAL32", 12.0, 0.5, 20.0, "m/s",
                  "horizontal speed limit of the outer loop (every mode but OFFBOARD attitude)", mpc),
        ParamSpec("MPC_XY_CRUISE", "REAL32", 5.0, 0.5, 20.0, "m/s",
                  "horizontal speed of missions, return and reposition (at most MPC_XY_VEL_MAX)", mpc),
        ParamSpec("MPC_Z_VEL_MAX_UP", "REAL32", 3.0, 0.5, 8.0, "m/s", "climb speed limit", mpc),
        ParamSpec("MPC_Z_VEL_MAX_DN", "REAL32", 1.5, 0.5, 4.0, "m/s", "descent speed limit", mpc),
        ParamSpec("MPC_ACC_HOR", "REAL32", 3.0, 1.0, 15.0, "m/s^2",
                  "horizontal acceleration limit of the reference: braking from v takes "
                  "v^2/(2 MPC_ACC_HOR) + v MPC_ACC_HOR/(2 MPC_JERK_AUTO)",
                  mpc),
        ParamSpec("MPC_JERK_AUTO", "REAL32", 8.0, 1.0, 80.0, "m/s^3",
                  "horizontal jerk limit of the reference (PX4's default is 4)", mpc),
        ParamSpec("MPC_ACC_UP_MAX", "REAL32", 4.0, 1.0, 15.0, "m/s^2",
                  "upward acceleration limit of the reference", mpc),
        ParamSpec("MPC_ACC_DOWN_MAX", "REAL32", 3.0, 1.0, 15.0, "m/s^2",
                  "downward acceleration limit of the reference", mpc),
        ParamSpec("MPC_XY_P", "REAL32", 0.95, 0.0, 2.0, "1/s", "horizontal position gain", mpc),
        ParamSpec("MPC_XY_VEL_P_ACC", "REAL32", 1.8, 0.5, 5.0, "1/s",
                  "horizontal velocity gain (acceleration per velocity error)", mpc),
        ParamSpec("MPC_XY_VEL_I_ACC", "REAL32", 0.4, 0.0, 10.0, "1/s^2",
                  "horizontal velocity integral gain", mpc),
        ParamSpec("MPC_YAWRAUTO_MAX", "REAL32", 45.0, 5.0, 360.0, "deg/s",
                  "yaw rate toward a target heading", mpc),
        ParamSpec("MPC_TKO_SPEED", "REAL32", 1.0, 0.5, 5.0, "m/s",
                  "climb speed of AUTO.TAKEOFF (PX4's default is 1.5)", mpc),
        ParamSpec("MPC_VEL_MANUAL", "REAL32", 10.0, 1.0, 20.0, "m/s",
                  "POSCTL: horizontal speed at full stick", mpc),
        ParamSpec("MPC_MAN_TILT_MAX", "REAL32", 35.0, 5.0, 85.0, "deg",
                  "ALTCTL: tilt at full stick", mpc),
        ParamSpec("MPC_MAN_Y_MAX", "REAL32", 150.0, 5.0, 400.0, "deg/s",
                  "POSCTL and ALTCTL: yaw rate at full stick", mpc),
        ParamSpec("MPC_HOLD_DZ", "REAL32", 0.1, 0.0, 0.5, "",
                  "stick deadzone: within it a stick is centred (position or altitude held)", mpc),
        ParamSpec("MPC_USE_HTE", "INT32", 1, 0, 1, "",
                  "scale the thrust feed-forward by the hover thrust estimate (HTE_*; nonlinear plant)",
                  mpc, values=((0, "the airframe's weight (AF_*)"), (1, "the estimate, learnt in flight"))),
        ParamSpec("HTE_HT_NOISE", "REAL32", 0.0036, 0.0001, 1.0, "normalized_thrust/s",
                  "hover thrust process noise: larger follows a changing hover thrust faster", hte),
        ParamSpec("HTE_ACC_GATE", "REAL32", 3.0, 1.0, 10.0, "SD",
                  "gate of the acceleration innovation, standard deviations", hte),
        ParamSpec("HTE_HT_ERR_INIT", "REAL32", 0.1, 0.0, 1.0, "normalized_thrust",
                  "1-sigma uncertainty of the hover thrust at arming (the airframe's)", hte),
        ParamSpec("HTE_THR_RANGE", "REAL32", 0.2, 0.01, 0.4, "normalized_thrust",
                  "largest deviation of the estimate from the airframe's hover thrust", hte),
        ParamSpec("HTE_VZ_THR", "REAL32", 2.0, 1.0, 10.0, "m/s",
                  "climb or descent rate above which the acceleration counts less (drag, prop wash)", hte),
        ParamSpec("NAV_ACC_RAD", "REAL32", 2.0, 0.05, 200.0, "m",
                  "default horizontal acceptance radius of a waypoint (PX4's default is 10)", "Mission"),
        ParamSpec("NAV_MC_ALT_RAD", "REAL32", 0.8, 0.05, 200.0, "m",
                  "vertical acceptance radius of a waypoint", "Mission"),
        ParamSpec("RTL_RETURN_ALT", "REAL32", 60.0, 0.0, 150.0, "m",
                  "AUTO.RTL: climb to this height above home before returning (a higher vehicle stays "
                  "at its height)", "Return mode"),
        ParamSpec("RTL_DESCEND_ALT", "REAL32", 30.0, 2.0, 100.0, "m",
                  "AUTO.RTL: over home, descend at MPC_Z_VEL_MAX_DN to this height, then land at "
                  "MPC_LAND_SPEED", "Return mode"),
        ParamSpec("COM_RC_LOSS_T", "REAL32", 0.5, 0.0, 35.0, "s",
                  "manual control (MANUAL_CONTROL) loss timeout in POSCTL and ALTCTL; then NAV_RCL_ACT",
                  "Commander"),
        ParamSpec("NAV_RCL_ACT", "INT32", 2, 0, 3, "",
                  "action on manual control loss (PX4 encoding)", "Navigator",
                  ((0, "disabled"), (1, "hold"), (2, "return"), (3, "land"))),
    ]
    for law in Law:
        for axis in AXES:
            specs.extend(_gain_specs(law, axis, gains.gains(law, axis), gains.gains(Law.LQR, axis)))
    for name, (attr, unit, lo, hi, text) in AIRFRAME_PARAMS.items():
        specs.append(ParamSpec(name, "REAL32", getattr(airframe, attr), lo, hi, unit, text, "Airframe"))
    return ParamTable(tuple(specs), gains.name, gains.plant)


def markdown_table(specs: Iterable[ParamSpec]) -> str:
    """A Markdown table of the parameters (name, type, default, min, max, unit, description).

    Parameters
    ----------
    specs : iterable of ParamSpec
        The rows, in order (a :class:`ParamTable` iterates over its specs).

    Returns
    -------
    str
        One row per parameter under a header; enumerated parameters list their values
        in the description. Ends with a newline.
    """

    def cell(text: str) -> str:
        return text.replace("|", "\\|").replace("\n", " ")

    rows = ["| name | type | default | min | max | unit | description |",
            "|---|---|---|---|---|---|---|"]
    for s in specs:
        desc = s.description + (f" Values: {s.values_text()}." if s.values else "")
        rows.append(f"| `{s.name}` | {s.kind} | {_fmt(s.default)} | {_fmt(s.min)} | {_fmt(s.max)} | "
                    f"{cell(s.unit)} | {cell(desc)} |")
    return "\n".join(rows) + "\n"


__all__ = [
    "AIRFRAME_PARAMS",
    "DFLT_MAX_RADPS",
    "GAIN_LIMIT",
    "LQR_R_MIN",
    "LQR_WEIGHT_MAX",
    "ZERO_IS_NONE",
    "ParamTable",
    "build_param_table",
    "gain_param_name",
    "markdown_table",
]
