"""Closed-loop poles of a law on its axis's design model, and the check that refuses unstable gains.

Below saturation every law is linear (:class:`fcu.laws.LinearTerms`), and so is its
design model (:class:`fcu.design.AxisModel`). One tick of the loop the firmware runs,
with the reference at 0, is then one linear map of the closed-loop state

    z = (x, y[k−1], ẏ_f[k−1], ẏ_f[k−2], ÿ_f[k−1], I)

(the model's state x; each derivative filter's previous sample and output, present
only if its gain is non-zero; the integral, only if Ki is)::

    y   = C x
    ẏ_f = a·ẏ_f[k−1] + b·(y − y[k−1])          (a, b: FilteredDerivative.coefficients(dt))
    ÿ_f = a·ÿ_f[k−1] + b·(ẏ_f − ẏ_f[k−2])
    u   = −g_y·y − K·x + I − Kd1·ẏ_f − Kd2·ÿ_f
    x'  = Ad x + Bd u                             (the model held by ZOH over dt)
    I'  = I − Ki·y·dt

exactly the arithmetic of :meth:`fcu.laws.ControlLaw.update` and of the exact ZOH
stepping of :mod:`plant.linear`. :func:`closed_loop_matrix` builds that map's matrix
row by row from these equations, and its eigenvalues are the closed-loop poles in z at
the loop period. The loop is stable when every pole lies inside the unit circle; one
outside (``|z| > 1 + POLE_TOLERANCE``) makes the gains refused
(:func:`check_core`, :meth:`fcu.firmware.Firmware.reconfigure`) unless ``FCU_STAB_CHK``
is 0. The check is linear, so it is local: the mixer's saturation and the nonlinear
plant's large-angle behaviour are the failure detector's (:mod:`fcu.failure`).

A check costs well under a millisecond per axis (a 4×4 to 8×8 eigenvalue problem and
one matrix exponential), so a gain change stays interactive.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from fcu.design import AxisModel
from fcu.laws import ControlLaw, FilteredDerivative
from plant.errors import ConfigError
from plant.linear import zoh_discretize

#: A pole counts as unstable beyond this margin outside the unit circle (rounding of the
#: eigenvalue solver on a marginal integrator is ~1e-12).
POLE_TOLERANCE = 1e-9
#: How many offending poles a refusal names (the rest are counted).
SHOWN_POLES = 4


@dataclass(frozen=True)
class AxisStability:
    """The closed-loop poles of one axis.

    Attributes
    ----------
    axis : str
        The axis (``roll``, ``pitch``, ``yaw``, ``z``).
    poles : tuple of complex
        Every closed-loop pole in z at the loop period, largest modulus first.
    """

    axis: str
    poles: tuple[complex, ...]

    @property
    def radius(self) -> float:
        """The largest pole modulus (spectral radius)."""
        return max((abs(p) for p in self.poles), default=0.0)

    @property
    def stable(self) -> bool:
        """Every pole inside the unit circle (within :data:`POLE_TOLERANCE`)."""
        return self.radius <= 1.0 + POLE_TOLERANCE

    def unstable_poles(self) -> tuple[complex, ...]:
        """The poles outside the unit circle, largest modulus first."""
        return tuple(p for p in self.poles if abs(p) > 1.0 + POLE_TOLERANCE)

    def reason(self) -> str:
        """One line naming the offending poles (``""`` if stable).

        ``"closed loop unstable on roll: poles 1.83, 0.3±0.96j (|z| > 1)"``.
        """
        bad = self.unstable_poles()
        if not bad:
            return ""
        extra = len(_distinct(bad)) - SHOWN_POLES
        more = f" and {extra} more" if extra > 0 else ""
        return f"closed loop unstable on {self.axis}: poles {format_poles(bad)}{more} (|z| > 1)"


def _distinct(poles: Sequence[complex]) -> list[complex]:
    """``poles`` with each complex-conjugate pair kept once (the one with ``imag >= 0``)."""
    return [p for p in poles if p.imag >= 0.0 or not any(abs(q - p.conjugate()) < 1e-12 * max(1.0, abs(p))
                                                          for q in poles if q is not p)]


def format_poles(poles: Sequence[complex]) -> str:
    """Poles as ``1.83, 0.3±0.96j`` (three significant digits, a conjugate pair once).

    Examples
    --------
    >>> format_poles([1.5 + 0j, 0.3 + 0.96j, 0.3 - 0.96j])
    '1.5, 0.3±0.96j'
    """
    out: list[str] = []
    for p in _distinct(poles)[:SHOWN_POLES]:
        if abs(p.imag) <= 1e-12 * max(1.0, abs(p.real)):
            out.append(f"{p.real:.3g}")
        else:
            out.append(f"{p.real:.3g}±{abs(p.imag):.3g}j")
    return ", ".join(out)


def closed_loop_matrix(law: ControlLaw, model: AxisModel, dt: float) -> np.ndarray:
    """The matrix of one loop tick on the closed-loop state (see the module docstring).

    Parameters
    ----------
    law : ControlLaw
        The law (its :meth:`~fcu.laws.ControlLaw.linear_terms`).
    model : AxisModel
        The axis's continuous design model; the law's K multiplies its state.
    dt : float
        Loop period, s.

    Returns
    -------
    ndarray, shape (m, m)
        ``z[k+1] = M z[k]``; m = the model's order plus the law's states.

    Raises
    ------
    ConfigError
        K does not match the model's order, or ``dt`` is not a positive period.
    """
    terms = law.linear_terms()
    a_c = np.asarray(model.a, dtype=float)
    b_c = np.asarray(model.b, dtype=float).reshape(-1, 1)
    c = np.asarray(model.c, dtype=float).reshape(1, -1)
    n = a_c.shape[0]
    if terms.k and len(terms.k) != n:
        raise ConfigError(f"{law.law.label}: K has {len(terms.k)} entries for a model of order {n}")
    ad, bd = zoh_discretize(a_c, b_c, dt)
    d1 = bool(terms.kd1 or terms.kd2)
    d2 = bool(terms.kd2)
    integral = bool(terms.ki)
    # Index of each controller state in z, after the model's n states.
    names = [*(("p1", "d1") if d1 else ()), *(("p2", "d2") if d2 else ()), *(("i",) if integral else ())]
    index = {name: n + j for j, name in enumerate(names)}
    m = n + len(names)

    def unit(name: str) -> np.ndarray:
        row = np.zeros(m)
        row[index[name]] = 1.0
        return row

    fa, fb = FilteredDerivative(terms.deriv_filter_radps).coefficients(dt)
    y = np.zeros(m)
    y[:n] = c[0]
    dy = fa * unit("d1") + fb * (y - unit("p1")) if d1 else np.zeros(m)
    ddy = fa * unit("d2") + fb * (dy - unit("p2")) if d2 else np.zeros(m)
    u = -terms.g_y * y - terms.kd1 * dy - terms.kd2 * ddy
    if terms.k:
        u[:n] -= np.asarray(terms.k, dtype=float)
    if integral:
        u += unit("i")
    rows = np.zeros((m, m))
    rows[:n, :n] = ad
    rows[:n] += bd @ u.reshape(1, m)
    if d1:
        rows[index["p1"]] = y
        rows[index["d1"]] = dy
    if d2:
        rows[index["p2"]] = dy
        rows[index["d2"]] = ddy
    if integral:
        rows[index["i"]] = unit("i") - terms.ki * dt * y
    return rows


def axis_stability(axis: str, law: ControlLaw, model: AxisModel, dt: float) -> AxisStability:
    """The closed-loop poles of ``law`` on ``model`` at the period ``dt`` s (:class:`AxisStability`).

    A matrix with non-finite entries (gains so large the products overflow) counts as
    one pole at infinity.
    """
    m = closed_loop_matrix(law, model, dt)
    if not np.isfinite(m).all():
        return AxisStability(axis, (complex(np.inf),))
    poles = np.linalg.eigvals(m)
    ordered = sorted((complex(p) for p in poles), key=lambda p: (-abs(p), -p.imag))
    return AxisStability(axis, tuple(ordered))


def check_core(laws: Mapping[str, ControlLaw], models: Mapping[str, AxisModel], dt: float) -> None:
    """Refuse laws whose closed loop is unstable on some axis.

    Parameters
    ----------
    laws : mapping of axis to ControlLaw
        The laws of a control core (:attr:`fcu.control.ControlCore.laws`).
    models : mapping of axis to AxisModel
        The design models of those axes.
    dt : float
        Loop period, s.

    Raises
    ------
    ConfigError
        With :meth:`AxisStability.reason` of every unstable axis, joined by ``"; "``.
    """
    reasons = [s.reason() for s in (axis_stability(axis, law, models[axis], dt) for axis, law in laws.items())
               if not s.stable]
    if reasons:
        raise ConfigError("; ".join(reasons))
