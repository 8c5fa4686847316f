"""Periodic steady-state metrics and per-design status codes."""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp


#: Per-design status codes (``SteadyState.status``).
CONVERGED = 0
NOT_CONVERGED = 1
INVALID = 2
STATUS_NAMES = {CONVERGED: "converged", NOT_CONVERGED: "not_converged", INVALID: "invalid"}


class SteadyState(eqx.Module):
    """Means over one period of the periodic steady state, in the swimmer's units.

    - ``V``: mean speed of the joint along x (positive towards the tail at rest);
      ``X = V T`` with ``T = 2 pi / omega``: displacement per cycle.
    - ``P``: mean power of the field (work of the magnetic torque over ``T``);
      ``P_dissipation``: mean viscous dissipation (equal to ``P`` in the steady state).
    - ``eta = V^2 / P`` (the paper's normalisation); ``eta_lighthill = C V^2 / P``, with
      ``C = 6 pi mu r + 2 pi mu L / gamma`` the drag of the rigid straight swimmer along x
      (dimensionless).
    - ``residual``: how far from periodic / from solving the collocation equations (max abs).
    - ``status``: ``CONVERGED`` (0), ``NOT_CONVERGED`` (1) or ``INVALID`` (2), int array.
    - ``method``: name of the engine (static).
    """

    V: jax.Array
    X: jax.Array
    P: jax.Array
    P_dissipation: jax.Array
    eta: jax.Array
    eta_lighthill: jax.Array
    residual: jax.Array
    status: jax.Array
    method: str = eqx.field(static=True, default="")

    @property
    def converged(self):
        return self.status == CONVERGED

    def status_name(self):
        """The status as a string (for one design), or a list of strings (for a batch)."""
        import numpy as np

        s = np.asarray(self.status)
        if s.ndim == 0:
            return STATUS_NAMES[int(s)]
        return [STATUS_NAMES[int(v)] for v in s.ravel()]


def straight_drag(ch):
    """Drag coefficient of the rigid straight chain along its axis,
    ``C = 6 pi mu r + 2 pi mu L / gamma`` (``L`` the total tail length)."""
    return 6 * math.pi * ch.mu * ch.r + 2 * math.pi * ch.mu * jnp.sum(ch.l, axis=-1) / ch.gamma


def make_steady_state(sw, *, V, P, P_dissipation, residual, converged, method):
    """A :class:`SteadyState` from the means of a chain ``sw`` (V, P, dissipation)."""
    T = 2 * math.pi / sw.omega
    drag = straight_drag(sw)
    status = jnp.where(converged, CONVERGED, NOT_CONVERGED).astype(jnp.int32)
    # epsilon = 0 gives V = P = 0: eta is then 0 (its limit), never 0/0
    ratio = jnp.where(P > 0, V**2 / jnp.where(P > 0, P, 1.0), 0.0)
    return SteadyState(V=V, X=V * T, P=P, P_dissipation=P_dissipation, eta=ratio,
                       eta_lighthill=drag * ratio, residual=residual, status=status,
                       method=method)
