"""The force that holds a planar bead-model swimmer at its height over the wall.

Over a no-slip wall the bead models' spheres are held in the stroke plane
(``docs/theory/wall.md``, "Bead models over the wall"): the wall couples their planar motion
to the out-of-plane one, and what holds the out-of-plane velocities at zero is a force
along the wall's normal and torques about the in-plane axes. This module evaluates them
over the periodic orbit (:func:`jaxswim.orbit_rates`). In resistive-force theory over the
wall they are zero by construction (neither the sphere's self-mobility nor a link's local
drag couples in-plane motion to the normal), so only the bead models have them.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import _config
from ._chain import as_chain, tabulate
from ._collocation import orbit_rates
from ._dynamics import _Bodies
from ._hydro import _perp, bead_wall_reaction
from ._metrics import RESULTS, StatusNames, status_code

#: Newton's relative error of the orbit above which the reaction is reported not converged
ORBIT_TOL = 1e-8


class WallReaction(StatusNames, eqx.Module):
    """The fluid's out-of-plane force and torques on a planar swimmer held over the wall, at
    the nodes of its periodic orbit and their means over the period.

    **Fields:**

    - ``tau``: the nodes, phase ``omega t`` [rad] (n,): the half period for a half-wave
      symmetric drive, whose other half mirrors it (``y -> -y``: ``F_z`` and ``T_y`` repeat,
      ``T_x`` changes sign), or the whole period.
    - ``normal_force``: ``F_z`` at the nodes [force] (n,): positive away from the wall (a
      lift). The force that holds the swimmer at its height is its negative.
    - ``torque``: ``(T_x, T_y)`` at the nodes [force length] (n, 2), about the in-plane axes
      through joint 0.
    - ``mean_normal_force``: the mean of ``F_z`` over the period [force].
    - ``mean_torque``: the means of ``(T_x, T_y)`` over the period [force length] (2,).
    - ``residual``: Newton's relative error of the orbit.
    - ``status``: a :class:`~jaxswim.RESULTS` code: ``converged`` (0), ``newton_not_converged``
      (``residual`` above ``ORBIT_TOL``, 1e-8) or ``nonfinite``.
    """

    tau: jax.Array
    normal_force: jax.Array
    torque: jax.Array
    mean_normal_force: jax.Array
    mean_torque: jax.Array
    residual: jax.Array
    status: jax.Array


def _reaction_at(ch, a, qd):
    """``(F_z, T_x, T_y)`` at one node: angles ``a`` (N+1,), rates ``qd`` (N+3,)."""
    q = jnp.concatenate([jnp.zeros(2, a.dtype), a])
    b = _Bodies(ch, q, qd)
    t_hat = jnp.stack([jnp.cos(b.beta), jnp.sin(b.beta)], axis=-1)
    return bead_wall_reaction(ch, ch.hydrodynamics, b.start, t_hat, _perp(t_hat), b.betad,
                              qd[:2], b.r_c, b.v_c, b.thd)


@_config.x64_only
def wall_reaction(model, n: int = 16) -> WallReaction:
    """The out-of-plane force and torques that the fluid exerts on a planar bead-model
    swimmer held in its stroke plane over the wall, over its periodic orbit.

    **Arguments:**

    - ``model``: a :class:`~jaxswim.Chain` or :class:`~jaxswim.Swimmer` (one design) with a
      bead model (``hydrodynamics="interacting"`` or ``"beads"``) and a finite ``wall``.
      With a table the orbit is the tabulated model's (as :func:`~jaxswim.steady_state`
      has it) and the reaction is evaluated directly at its nodes.
    - ``n``: collocation nodes on the half period (even; default 16).

    **Returns:** a :class:`WallReaction`. ``ValueError`` for a model without a wall, with
    resistive-force theory (whose reaction is zero by construction: ``docs/theory/wall.md``)
    or a bad ``n``.
    """
    ch = as_chain(model)
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or n < 2 \
            or n % 2:
        raise ValueError(f"n must be an even integer >= 2 (nodes on the half period); got "
                         f"n={n!r}")
    wall = getattr(ch, "wall", None)
    if wall is None or (eqx.is_array(wall) and not isinstance(wall, jax.core.Tracer)
                        and not np.all(np.isfinite(np.asarray(wall)))):
        raise ValueError(f"wall_reaction needs a swimmer over a wall (a finite Chain.wall); "
                         f"got wall={None if wall is None else float(np.asarray(wall))}")
    if ch.hydrodynamics.kind == "rft":
        raise ValueError("wall_reaction needs a bead model (hydrodynamics='interacting' or "
                         "'beads'): in resistive-force theory over the wall the out-of-plane "
                         "force is zero by construction; got hydrodynamics='rft'")
    # the orbit of the model as given (with a table, the tabulated drag's, as steady_state
    # has it); the reaction itself is evaluated directly at its nodes
    tau, A, res, _, qd = orbit_rates(tabulate(ch), int(n))
    plain = ch.replace(hydrodynamics=ch.hydrodynamics._replace(table=0))
    F = jax.vmap(lambda a, q: _reaction_at(plain, a, q))(A, qd)
    half = tau.shape[0] == int(n)  # half-wave symmetric: T_x changes sign on the other half
    mean = jnp.mean(F, axis=0)
    mean_torque = jnp.stack([jnp.where(half, 0.0, mean[1]), mean[2]])
    finite = jnp.all(jnp.isfinite(F)) & jnp.isfinite(res)
    status = status_code(nonfinite=~finite, not_converged=~(res <= ORBIT_TOL))
    return WallReaction(tau=tau, normal_force=F[:, 0], torque=F[:, 1:],
                        mean_normal_force=mean[0], mean_torque=mean_torque, residual=res,
                        status=status)


__all__ = ["WallReaction", "wall_reaction", "RESULTS"]
