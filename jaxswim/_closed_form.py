"""The paper's closed-form leading-order results for case (i), used as test oracles.

Eqs. (8), (12)-(13), (15)-(19), (21), (22) of Gutman & Or (2016), with eq. (8)'s ``A12``,
``A22`` and eq. (22) as corrected in ``docs/theory/corrections.md`` ("Corrections to the paper"). All
quantities are the coefficients of ``epsilon**2`` in the normalised units of case (i) (length ``r``, time ``t_m``, ``mu = 1``).
Every function is pure jax.numpy: it jits, vmaps and differentiates.
"""

from __future__ import annotations

import functools
import inspect
import math

import jax.numpy as jnp

from . import _config
from ._model import _is_concrete, _real_array, check_value


def _oracle(fn):
    """Public closed form: float64 only, and every concrete argument a real number or array
    (``ValueError`` naming it otherwise; traced arguments pass, they are checked where they
    were made)."""
    sig = inspect.signature(fn)

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        _config.ensure_x64()
        bound = sig.bind(*args, **kwargs)
        for name, value in list(bound.arguments.items()):
            if _is_concrete(value):
                _real_array(name, value)
                # the formulas' domain: omega, delta, gamma > 0 and alpha >= 0
                check_value(name, value, positive=name in ("omega", "delta", "gamma"),
                            nonnegative=name == "alpha")
                bound.arguments[name] = jnp.asarray(value, jnp.float64)
        return fn(*bound.args, **bound.kwargs)
    return wrapper


def _q4(d, g):
    return d**4 + 6 * g * d**3 + 18 * g * d**2 + 42 * g * d + 36 * g**2


@_oracle
def linear_coefficients(alpha, delta, gamma=3.0):
    """Eq. (8): ``(A, B)`` of the linearised angle dynamics ``a' = A a + B sin(omega t)``.

    ``A`` has shape ``(2, 2)`` (rows ``theta, phi``), ``B`` shape ``(2,)``.
    """
    a, d, g = alpha, delta, gamma
    den = 7 * d + 24 * g
    A11 = 12 * g / (d * den)
    A12 = (a * d**2 + 6 * g * a * d + 9 * g * a + 144 * g) / (12 * d * den)
    A21 = -4 * g * (3 * d**2 + 14 * d + 12 * g) / (d**3 * den)
    A22 = -(a * d**4 + 6 * g * a * d**3 + 18 * g * a * d**2 + 42 * g * a * d + 36 * g**2 * a
            + 144 * g * d**2 + 672 * g * d + 576 * g**2) / (12 * d**3 * den)
    B1 = -12 * g / (d * den)
    B2 = 4 * g * (3 * d**2 + 14 * d + 12 * g) / (d**3 * den)
    return jnp.array([[A11, A12], [A21, A22]]), jnp.array([B1, B2])


def _speed_coefficients(alpha, delta, gamma):
    a, d, g = alpha, delta, gamma
    b1 = 288 * a * d * g**3 * (3 * d**2 + 14 * d + 12 * g)
    a4 = 144 * d**6 * (7 * d + 24 * g) ** 2 * (d + 3 * g)
    a2 = (_q4(d, g) ** 2 * a**2 + 288 * g**2 * (3 * d**2 + 14 * d + 12 * g) ** 2 * a
          + 9216 * g**2 * (7 * d + 6 * g) ** 2) * (d + 3 * g)
    a0 = 16 * (d + 3 * g) * (2 * d + 3 * g) ** 2 * a**2 * g**2
    return b1, a4, a2, a0


@_oracle
def speed(omega, alpha, delta, gamma=3.0):
    """Eq. (12): mean speed ``V / epsilon**2`` [r / t_m]."""
    b1, a4, a2, a0 = _speed_coefficients(alpha, delta, gamma)
    w2 = omega**2
    return b1 * w2 / (a4 * w2**2 + a2 * w2 + a0)


@_oracle
def displacement(omega, alpha, delta, gamma=3.0):
    """Eq. (12): displacement per cycle ``X / epsilon**2 = 2 pi V / omega`` [r]."""
    b1, a4, a2, a0 = _speed_coefficients(alpha, delta, gamma)
    w2 = omega**2
    return 2 * math.pi * b1 * omega / (a4 * w2**2 + a2 * w2 + a0)


@_oracle
def power(omega, alpha, delta, gamma=3.0):
    """Eq. (15): mean power ``P / epsilon**2`` [mu r^3 / t_m^2]."""
    a, d, g = alpha, delta, gamma
    w2 = omega**2
    num = (16 / 3) * math.pi * g * (288 * d**3 * (7 * d + 6 * g) * (7 * d + 24 * g) * w2**2
                                    + a**2 * (2 * d + 3 * g) * _q4(d, g) * w2)
    den = (144 * d**6 * (7 * d + 24 * g) ** 2 * w2**2
           + (_q4(d, g) ** 2 * a**2 + 288 * g**2 * (3 * d**2 + 14 * d + 12 * g) ** 2 * a
              + 9216 * g**2 * (7 * d + 6 * g) ** 2) * w2
           + 16 * g**2 * (2 * d + 3 * g) ** 2 * a**2)
    return num / den


def _efficiency_coefficients(alpha, delta, gamma):
    a, d, g = alpha, delta, gamma
    q4 = _q4(d, g)
    s = 3 * d**2 + 14 * d + 12 * g
    p5 = (28 * d**5 + 165 * d**4 * g + (144 * g + 252) * d**3 * g + (216 * g + 588) * d**2 * g
          + 1008 * d * g**2 + 432 * g**3)
    n2 = 15552 * a**2 * d**2 * g**5 * s**2
    d6 = 41472 * d**9 * math.pi * (d + 3 * g) ** 2 * (7 * d + 6 * g) * (7 * d + 24 * g) ** 3
    d4 = 144 * math.pi * d**3 * (7 * d + 24 * g) * (d + 3 * g) ** 2 * (
        q4 * p5 * a**2 + 576 * g**2 * (7 * d + 6 * g) * s**2 * a + 18432 * g**2 * (7 * d + 6 * g) ** 3)
    d2 = math.pi * a**2 * (2 * d + 3 * g) * (d + 3 * g) ** 2 * (
        q4**3 * a**2 + 288 * g**2 * q4 * s**2 * a + 4608 * g**2 * (7 * d + 6 * g) * p5)
    d0 = 16 * a**4 * g**2 * math.pi * (d + 3 * g) ** 2 * (2 * d + 3 * g) ** 3 * q4
    return n2, d6, d4, d2, d0


@_oracle
def efficiency(omega, alpha, delta, gamma=3.0):
    """Eqs. (16)-(17): Lighthill efficiency ``eta / epsilon**2 = V^2 / P`` [1 / (mu r)]."""
    n2, d6, d4, d2, d0 = _efficiency_coefficients(alpha, delta, gamma)
    w2 = omega**2
    return n2 * w2 / (d6 * w2**3 + d4 * w2**2 + d2 * w2 + d0)


@_oracle
def omega_v(alpha, delta, gamma=3.0):
    """Eq. (18): the frequency that maximises ``V`` at fixed ``alpha, delta``."""
    return jnp.sqrt((2 * delta + 3 * gamma) * alpha * gamma / (3 * (7 * delta + 24 * gamma) * delta**3))


@_oracle
def omega_x(alpha, delta, gamma=3.0):
    """Eq. (19): the frequency that maximises ``X`` at fixed ``alpha, delta``.

    Evaluated in the algebraically equal form ``sqrt(2 a0 / (a2 + sqrt(a2^2 + 12 a0 a4)))``,
    which avoids the cancellation of the printed form when ``12 a0 a4 << a2^2``.
    """
    _, a4, a2, a0 = _speed_coefficients(alpha, delta, gamma)
    return jnp.sqrt(2 * a0 / (a2 + jnp.sqrt(a2**2 + 12 * a0 * a4)))


@_oracle
def omega_eta(alpha, delta, gamma=3.0):
    """Eq. (20): the positive root of ``2 d6 w^6 + d4 w^4 - d0 = 0`` (maximises ``eta``).

    Solved as a cubic in ``u = w^2`` by Newton's method from a bracket-safe start.
    """
    _, d6, d4, _, d0 = _efficiency_coefficients(alpha, delta, gamma)
    # p(u) = 2 d6 u^3 + d4 u^2 - d0 is increasing for u > 0 and has one positive root.
    u = jnp.minimum((d0 / (2 * d6)) ** (1 / 3), jnp.sqrt(d0 / d4))
    for _ in range(60):
        p = 2 * d6 * u**3 + d4 * u**2 - d0
        dp = 6 * d6 * u**2 + 2 * d4 * u
        u = u - p / dp
    return jnp.sqrt(u)


@_oracle
def speed_at_omega_v(alpha, delta, gamma=3.0):
    """Eq. (21): ``V(omega_v, alpha, delta) / epsilon**2``."""
    a, d, g = alpha, delta, gamma
    return (288 * g**3 * d * (3 * d**2 + 14 * d + 12 * g) * a
            / ((d + 3 * g) * ((_q4(d, g) * a + 672 * g * d + 576 * g**2) ** 2)))


@_oracle
def alpha_v(delta, gamma=3.0):
    """Eq. (22), corrected (``docs/theory/corrections.md``, "Corrections to the paper", item 9): the
    stiffness that maximises ``V(omega_v)``."""
    return 96 * gamma * (7 * delta + 6 * gamma) / _q4(delta, gamma)


@_oracle
def speed_at_alpha_v(delta, gamma=3.0):
    """Eq. (23) as printed (checked in ``docs/theory/corrections.md``, "Corrections to the paper", item
    10): ``V(omega_v, alpha_v, delta)/epsilon^2``."""
    d, g = delta, gamma
    return 0.75 * g**2 * d * (3 * d**2 + 14 * d + 12 * g) / (
        (d + 3 * g) * (7 * d + 6 * g) * _q4(d, g))
