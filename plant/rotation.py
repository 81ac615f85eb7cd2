"""Rotations between the inertial frame and the body frame (the paper's eq 4), in plain floats.

Inertial frame x forward, y left, z up; body frame x forward, y left, z up; Z-Y-X Euler
angles roll φ, pitch θ, yaw ψ (rad). ``R`` is the body-to-inertial rotation of eq 4::

    R = [[cψ cθ,  cψ sθ sφ − sψ cφ,  cψ sθ cφ + sψ sφ],
         [sψ cθ,  sψ sθ sφ + cψ cφ,  sψ sθ cφ − cψ sφ],
         [−sθ,    cθ sφ,             cθ cφ          ]]

No NumPy: the telemetry side reads it too.
"""

from __future__ import annotations

import math


def to_body(roll: float, pitch: float, yaw: float, x: float, y: float, z: float
            ) -> tuple[float, float, float]:
    """``Rᵀ v``: the inertial vector ``v = (x, y, z)`` in the body frame of the attitude
    (rad); R is the body-to-inertial rotation of eq 4 (Z-Y-X Euler angles)."""
    cf, sf = math.cos(roll), math.sin(roll)
    ct, st = math.cos(pitch), math.sin(pitch)
    cp, sp = math.cos(yaw), math.sin(yaw)
    # The rows of Rᵀ are the columns of R.
    return (cp * ct * x + sp * ct * y - st * z,
            (cp * st * sf - sp * cf) * x + (sp * st * sf + cp * cf) * y + ct * sf * z,
            (cp * st * cf + sp * sf) * x + (sp * st * cf - cp * sf) * y + ct * cf * z)


def to_inertial(roll: float, pitch: float, yaw: float, x: float, y: float, z: float
                ) -> tuple[float, float, float]:
    """``R v``: the body vector ``v = (x, y, z)`` in the inertial frame (the inverse of :func:`to_body`)."""
    cf, sf = math.cos(roll), math.sin(roll)
    ct, st = math.cos(pitch), math.sin(pitch)
    cp, sp = math.cos(yaw), math.sin(yaw)
    return (cp * ct * x + (cp * st * sf - sp * cf) * y + (cp * st * cf + sp * sf) * z,
            sp * ct * x + (sp * st * sf + cp * cf) * y + (sp * st * cf - cp * sf) * z,
            -st * x + ct * sf * y + ct * cf * z)
