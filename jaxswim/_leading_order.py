"""Automatic small-amplitude expansion of any swimmer, by autodiff at the rest state.

With ``z = (theta, phi, psi)`` and the closed angle dynamics ``a' = f(a, psi)``:

- first order: ``a_1 = Re(a_hat e^{i omega t})`` with ``(i omega - J) a_hat = -i g``,
  ``J = df/da`` and ``g = df/dpsi`` at rest (``psi_1 = sin omega t = Re(-i e^{i omega t})``);
- second-order means by harmonic balance: for any instantaneous quantity ``u(z)`` that
  vanishes at rest (the joint's x-velocity, the field's power, the dissipation),
  ``<u_2> = grad_a u . <a_2> + 1/4 Re(z_hat^H H_u z_hat)``. The model is symmetric under
  the reflection ``y -> -y`` (``z -> -z``), so ``f`` is odd (its Hessian at rest vanishes,
  hence ``<a_2> = 0``) and ``x'`` and the powers are even: only the quadratic term remains.
  This holds for every magnetisation, and a test checks both facts; it also keeps ``alpha = 0``
  (where ``J`` is singular) well defined.

No hand algebra: ``J, g`` and the Hessians are jax derivatives of the same force balance that
the time-domain and collocation engines use. The results are the coefficients of
``epsilon**2`` in the swimmer's own units.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp

from . import _config
from ._dynamics import dissipation, magnetic_power, rates
from ._model import Swimmer


class LeadingOrder(eqx.Module):
    """Leading-order results; ``V, X, P, eta`` are coefficients of ``epsilon**2``.

    - ``V``: mean speed along x; ``X = 2 pi V / omega``: displacement per cycle.
    - ``P``: mean power of the field; ``P_dissipation``: mean viscous dissipation (equal).
    - ``eta = V^2 / P`` (the paper's normalisation); ``eta_lighthill = C V^2 / P``
      with ``C = 6 pi mu r + 2 pi mu l / gamma`` the drag of the straight swimmer along x.
    - ``theta_hat, phi_hat``: complex first-order amplitudes (per unit epsilon), so that
      ``theta_1(t) = Re(theta_hat e^{i omega t}) = C sin + D cos`` with ``C = -Im``, ``D = Re``.
    - ``J`` (2,2), ``g`` (2,): the linearised angle dynamics ``a' = J a + g psi``.
    """

    V: jax.Array
    X: jax.Array
    P: jax.Array
    P_dissipation: jax.Array
    eta: jax.Array
    eta_lighthill: jax.Array
    theta_hat: jax.Array
    phi_hat: jax.Array
    J: jax.Array
    g: jax.Array


def _instantaneous(sw: Swimmer, z):
    """(theta', phi', x', P_field, P_viscous) at angles ``z[:2]`` and field direction ``z[2]``."""
    q = jnp.concatenate([jnp.zeros(2, z.dtype), z[:2]])
    qdot = rates(sw, q, z[2])
    return jnp.stack([qdot[2], qdot[3], qdot[0], magnetic_power(sw, q, qdot, z[2]),
                      dissipation(sw, q, qdot)])


def leading_order(sw: Swimmer) -> LeadingOrder:
    """Leading-order (``epsilon**2``) mean speed, displacement, power and efficiency.

    **Arguments:** ``sw``, a :class:`Swimmer` (its ``epsilon`` is ignored).

    **Returns:** a :class:`LeadingOrder`. Pure: jit, vmap and grad apply.
    """
    _config.ensure_x64()
    z0 = jnp.zeros(3, dtype=jnp.float64)
    fun = lambda z: _instantaneous(sw, z)  # noqa: E731
    jac = jax.jacfwd(fun)(z0)  # (5, 3)
    hess = jax.jacfwd(jax.jacfwd(fun))(z0)  # (5, 3, 3)
    J, g = jac[:2, :2], jac[:2, 2]
    omega = sw.omega
    a_hat = jnp.linalg.solve(1j * omega * jnp.eye(2) - J, -1j * g)
    z_hat = jnp.concatenate([a_hat, jnp.array([-1j])])

    def quad(H):
        return 0.25 * jnp.real(jnp.conj(z_hat) @ (H @ z_hat))

    V, P, P_diss = jax.vmap(quad)(hess[2:])  # <a_2> = 0 by the reflection symmetry
    drag = 6 * math.pi * sw.mu * sw.r + 2 * math.pi * sw.mu * sw.l / sw.gamma
    return LeadingOrder(
        V=V, X=2 * math.pi * V / omega, P=P, P_dissipation=P_diss, eta=V**2 / P,
        eta_lighthill=drag * V**2 / P, theta_hat=a_hat[0], phi_hat=a_hat[1], J=J, g=g,
    )
