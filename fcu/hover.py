"""The hover thrust estimator: the collective thrust that holds this vehicle, learnt in flight.

The thrust feed-forward of :class:`fcu.control.ControlCore` is the hover thrust of the
airframe the firmware was configured for (``m g`` of ``AF_*``). A vehicle that is
heavier, or whose rotors give less thrust than the airframe says, needs more: with the
nominal feed-forward its altitude law is left holding the difference, and a law without
an integral settles off its setpoint. PX4 learns the hover thrust in flight
(``mc_hover_thrust_estimator``, used by the position controller with ``MPC_USE_HTE`` 1);
this is the same estimator, in the same units:

* the state is the hover thrust ``h``, *normalised*: the collective thrust as a
  fraction of the airframe's full thrust ``4 b ω_max²`` (PX4's ``MPC_THR_HOVER`` scale,
  with a thrust-linear motor model). It starts at the airframe's own ``m g / (4 b ω_max²)``;
* the measurement is the vertical acceleration (m/s², up): here the change of the
  measured climb rate over the update's interval, against the model
  ``a = g (T_z / h - 1)``, ``T_z`` the mean normalised vertical thrust over that
  interval: the collective thrust the mixer allocated (not what was asked of it when it
  saturated: PX4 fuses the allocated thrust too) as the rotors produce it: their RMS
  speed lagging the interval's commanded one by the airframe's motor time constant (they
  take that long to reach a new speed: a step's thrust would otherwise read as a sudden
  change of the hover thrust), times the interval's mean ``cos φ cos θ``;
* a one-state extended Kalman filter fuses it (PX4's ``ZeroOrderHoverThrustEkf``): the
  state variance grows by ``(HTE_HT_NOISE · Δt)²`` an update, a measurement whose
  normalised innovation exceeds ``HTE_ACC_GATE`` standard deviations is rejected, a
  run of rejections bumps the variance so a sudden change is learnt again, and the
  measurement noise is learnt from the residuals (clamped to [1, 400] (m/s²)²). Above
  ``HTE_VZ_THR`` m/s of climb or descent the measurement noise grows (drag and prop
  wash bias the model there). The estimate stays within ``HTE_THR_RANGE`` of the
  airframe's hover thrust.

It updates every :data:`UPDATE_TICKS` loop ticks (100 Hz at the 1 kHz loop, the rate
PX4's runs at, its local position's); each tick only adds its thrust to the interval's
sum. After a (re)start it waits :data:`SETTLE_TAUS` motor time constants before it
fuses: the lag model's rotor speeds may start from a guess.

The control core scales its feed-forward and its altitude law's output by
``h / h_airframe`` (PX4's thrust ``= (a_sp + g) · h / g``), so the altitude law keeps
seeing the plant it was designed on, ``z̈ = u_z / m``, on a vehicle of another weight or
thrust. The estimator lives as long as the flight: a new control core (a law or gain
change) takes over the firmware's one, and disarming resets it (:meth:`HoverThrust.reset`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from math import ceil, cos, exp, sqrt

from plant.airframe import Airframe

#: Loop ticks between two updates of the estimate.
UPDATE_TICKS = 10
#: After a restart, the estimate is not updated for this many motor time constants.
SETTLE_TAUS = 5.0
#: The learnt measurement noise's bounds, (m/s²)², and its value at a reset (PX4's).
ACC_VAR_MIN, ACC_VAR_MAX, ACC_VAR_RESET = 1.0, 400.0, 5.0
#: Time constants of the residual's bias filter and of the noise learning, s (PX4's).
RESIDUAL_LPF_S, NOISE_LEARNING_S = 1.0, 2.0
#: A run of rejected measurements whose filtered signed test ratio exceeds this bumps the variance.
LARGE_OFFSET_RATIO = 0.2
#: The state variance's bounds, normalised thrust².
STATE_VAR_MIN, STATE_VAR_MAX = 1e-10, 1.0


@dataclass(frozen=True)
class HoverThrustSettings:
    """The estimator's parameters (PX4's names and defaults).

    Attributes
    ----------
    enabled : bool
        ``MPC_USE_HTE``: scale the feed-forward by the estimate (else the airframe's hover thrust).
    noise : float
        ``HTE_HT_NOISE``: process noise of the hover thrust, normalised thrust/s.
    gate_sd : float
        ``HTE_ACC_GATE``: innovation gate, standard deviations.
    err_init : float
        ``HTE_HT_ERR_INIT``: 1-sigma uncertainty of the start value, normalised thrust.
    thr_range : float
        ``HTE_THR_RANGE``: largest deviation of the estimate from the airframe's hover
        thrust, normalised thrust.
    vz_thr_mps : float
        ``HTE_VZ_THR``: climb or descent rate above which the measurement noise grows, m/s.
    """

    enabled: bool = True
    noise: float = 0.0036
    gate_sd: float = 3.0
    err_init: float = 0.1
    thr_range: float = 0.2
    vz_thr_mps: float = 2.0

    @classmethod
    def from_params(cls, get: Callable[[str], float]) -> HoverThrustSettings:
        """From ``MPC_USE_HTE``, ``HTE_HT_NOISE``, ``HTE_ACC_GATE``, ``HTE_HT_ERR_INIT``,
        ``HTE_THR_RANGE`` and ``HTE_VZ_THR``."""
        return cls(bool(get("MPC_USE_HTE")), float(get("HTE_HT_NOISE")), float(get("HTE_ACC_GATE")),
                   float(get("HTE_HT_ERR_INIT")), float(get("HTE_THR_RANGE")), float(get("HTE_VZ_THR")))


class HoverThrust:
    """The hover thrust estimate of one flight and the feed-forward it gives (see the module docstring).

    Parameters
    ----------
    airframe : Airframe
        The airframe the firmware is configured for: its weight ``m g`` (N), full
        thrust ``4 b ω_max²`` (N) and ``g`` (m/s²).
    settings : HoverThrustSettings
        The parameters.

    Attributes
    ----------
    settings : HoverThrustSettings
    estimate : float
        The hover thrust, normalised (fraction of the full thrust).
    variance : float
        Its variance, normalised thrust².
    accel_var : float
        The learnt measurement noise, (m/s²)².
    innovation : float
        The last update's innovation, m/s² (0 before the first).
    test_ratio : float
        The last update's normalised innovation squared over the gate squared (< 1: fused).
    scale : float
        The factor on the feed-forward and the altitude law's output: ``h / h_airframe`` with
        ``MPC_USE_HTE`` 1, else 1 (read-only by convention: a plain attribute, the tick reads it).
    """

    # Slots: the tick reads and writes a dozen of these 1000 times a second.
    __slots__ = ("_decay", "_full_n", "_g", "_gate_sq", "_hi", "_left", "_lo", "_mean1", "_mean2",
                 "_omega", "_per_rotor", "_process_var", "_rate0", "_ratio_lpf", "_residual_lpf",
                 "_rotor_thrust", "_skip", "_sum", "_tilt", "_tilts", "_weight_n", "accel_var",
                 "airframe", "estimate", "innovation", "nominal", "scale", "settings", "test_ratio",
                 "variance")

    def __init__(self, airframe: Airframe, settings: HoverThrustSettings = HoverThrustSettings()) -> None:
        self.airframe = airframe
        self._weight_n = airframe.hover_thrust_n
        self._full_n = 4.0 * airframe.thrust_factor_b * airframe.omega_sq_max
        self._per_rotor = 1.0 / (4.0 * airframe.thrust_factor_b)  # rad²/s² per N of collective thrust
        self._rotor_thrust = 4.0 * airframe.thrust_factor_b  # N of collective thrust per rad²/s²
        self._g = airframe.g_mps2
        self.nominal = self._weight_n / self._full_n  #: the airframe's hover thrust, normalised
        self.settings = settings
        self.estimate = self.variance = self.accel_var = self.innovation = self.test_ratio = 0.0
        self.scale = 1.0
        self.reset()

    def configure(self, settings: HoverThrustSettings) -> None:
        """Put new parameters in force (the estimate is kept; its bounds follow ``HTE_THR_RANGE``)."""
        self.settings = settings
        self._derive()
        self.estimate = min(max(self.estimate, self._lo), self._hi)
        self.scale = self.estimate / self.nominal if settings.enabled else 1.0

    def _derive(self) -> None:
        """The constants of the settings in force."""
        s = self.settings
        self._process_var = s.noise * s.noise
        self._gate_sq = s.gate_sd * s.gate_sd
        self._lo = min(max(self.nominal - s.thr_range, 0.0), 0.8)
        self._hi = min(max(self.nominal + s.thr_range, 0.2), 0.9)

    def reset(self) -> None:
        """Back to the airframe's hover thrust and its start uncertainty (on disarming)."""
        self._derive()
        s = self.settings
        self.estimate = min(max(self.nominal, 0.1), 0.9)
        self.variance = s.err_init * s.err_init
        self.accel_var = ACC_VAR_RESET
        self.innovation = 0.0
        self.test_ratio = 0.0
        self._residual_lpf = 0.0
        self._ratio_lpf = 0.0
        self.scale = self.estimate / self.nominal if s.enabled else 1.0
        # The lag model's RMS rotor speed, rad/s: the airframe's hover speed, to start with (a
        # vehicle released in hover at the airframe's hover thrust).
        self._omega = sqrt(self._weight_n * self._per_rotor)
        self.restart(0.0, 1e-3)

    def restart(self, climb_rate_mps: float, dt: float) -> None:
        """Start a new update interval at this tick (a new core, or the laws restarting after
        the ground): no acceleration is measured across the gap. ``climb_rate_mps``: the
        measured climb rate now, m/s (up); ``dt``: the loop period, s."""
        # The lag model over one update interval of span Δ: a rotor speed ω approaching the
        # commanded ω_c as ω_c + (ω - ω_c) e^(-t/τ); the interval's mean of that and of its square.
        tau, span = self.airframe.motor_tau_s, UPDATE_TICKS * dt
        self._decay = exp(-span / tau) if tau > 0.0 else 0.0
        self._mean1 = tau / span * (1.0 - self._decay)
        self._mean2 = tau / (2.0 * span) * (1.0 - self._decay * self._decay)
        # The rotor speeds the lag model holds are a guess after a gap (the ground, a reset):
        # fuse nothing until SETTLE_TAUS motor time constants have made them the commanded ones.
        self._skip = ceil(SETTLE_TAUS * tau / (UPDATE_TICKS * dt))
        self._left = UPDATE_TICKS + 1  # each call first counts the previous tick's thrust
        self._sum = self._tilts = self._tilt = 0.0
        self._rate0 = climb_rate_mps

    def count(self, roll_rad: float, pitch_rad: float, climb_rate_mps: float, dt: float,
              allocated_n: float) -> float:
        """One tick's part: counts the collective thrust the mixer allocated on the previous tick
        (``allocated_n``, N; less than commanded when it saturated; 0 on the first tick after
        :meth:`restart`) at that tick's tilt, updates the estimate when an interval ends (the
        climb rate ``climb_rate_mps``, m/s up, measures the acceleration; ``dt`` the loop
        period, s) and returns this tick's ``cos φ cos θ`` for roll φ and pitch θ (rad), which the
        next call counts with the thrust this tick commands."""
        tilt = self._tilt
        self._sum += allocated_n * tilt
        self._tilts += tilt
        self._left -= 1
        if not self._left:
            self._update(climb_rate_mps, dt)
        self._tilt = tilt = cos(roll_rad) * cos(pitch_rad)
        return tilt

    def _update(self, climb_rate_mps: float, dt: float) -> None:
        """One fusion of the interval just ended (PX4's predict and fuseAccZ)."""
        span = UPDATE_TICKS * dt
        # The rotors' RMS speed over the interval, lagging the commanded one (the mean allocated
        # thrust's), and the mean thrust it gives, at the interval's mean tilt, normalised.
        tilts = self._tilts
        commanded = sqrt(self._sum / tilts * self._per_rotor) if tilts > 0.0 else 0.0
        offset = self._omega - commanded
        self._omega = commanded + offset * self._decay
        mean_sq = commanded * (commanded + 2.0 * offset * self._mean1) + offset * offset * self._mean2
        thrust_z = mean_sq * self._rotor_thrust * tilts / (UPDATE_TICKS * self._full_n)
        accel = (climb_rate_mps - self._rate0) / span
        self._left, self._sum, self._tilts, self._rate0 = UPDATE_TICKS, 0.0, 0.0, climb_rate_mps
        if self._skip:
            self._skip -= 1
            return
        s, g, h = self.settings, self._g, self.estimate
        var = self.variance + self._process_var * span * span
        jac = -g * thrust_z / (h * h)
        excess = abs(climb_rate_mps) - s.vz_thr_mps + 1.0
        noise_scale = excess if excess > 1.0 else 1.0
        r = self.accel_var * noise_scale * noise_scale
        innov_var = jac * var * jac + r
        if innov_var < r:
            innov_var = r
        innov = accel - (g * thrust_z / h - g)
        ratio = innov * innov / (self._gate_sq * innov_var)
        residual = innov
        if ratio < 1.0:
            gain = var * jac / innov_var
            h = min(max(h + gain * innov, self._lo), self._hi)
            var = min(max((1.0 - gain * jac) * var, STATE_VAR_MIN), STATE_VAR_MAX)
            residual = accel - (g * thrust_z / h - g)
        elif abs(self._ratio_lpf) > LARGE_OFFSET_RATIO:
            var += 1e3 * self._process_var * span
        alpha = span / (RESIDUAL_LPF_S + span)
        self._residual_lpf = (1.0 - alpha) * self._residual_lpf + alpha * residual
        signed = min(max(ratio if innov >= 0.0 else -ratio, -1.0), 1.0)
        self._ratio_lpf = (1.0 - alpha) * self._ratio_lpf + alpha * signed
        beta = span / (NOISE_LEARNING_S + span)
        unbiased = residual - self._residual_lpf
        learnt = (1.0 - beta) * self.accel_var + beta * (unbiased * unbiased + jac * var * jac)
        self.accel_var = min(max(learnt, ACC_VAR_MIN), ACC_VAR_MAX)
        self.estimate, self.variance, self.innovation, self.test_ratio = h, var, innov, ratio
        self.scale = h / self.nominal if s.enabled else 1.0
