"""Design of a rigid helix by gradients: the helix that swims fastest, at the step-out
frequency of its branch or at a given frequency (``docs/theory/helix.md``, "Design").

The design problem is posed through the project's one solver (:func:`jaxswim._solver.build`,
a :class:`~jaxswim._solver.Box` in the log-parameters): the free parameters among
``radius, pitch, turns, cargo``, within bounds; the rest of the helix (``gamma``, the
moment, ``mu``) and the field are data. The optimal helix is built from the start by
``eqx.tree_at``, so no field of it can be lost.
"""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from . import _config, _solver
from ._helix import (NEWTON_MAX_ITERATIONS, NEWTON_TOL, Helix, RotatingField, _broadcast,
                     _check_pair, _step_out, _sync_state)
from ._metrics import RESULTS
from ._problem import SolvedDesign

#: The helix's design parameters (positive: optimised in their logarithms).
HELIX_DESIGN = ("radius", "pitch", "turns", "cargo")
#: ``step_out_speed``: the synchronous speed at the step-out frequency of the branch (the
#: fastest the swimmer goes in that field); ``V``: the synchronous speed at the field's
#: ``omega``.
HELIX_OBJECTIVES = ("step_out_speed", "V")


@dataclasses.dataclass(frozen=True)
class HelixDesignResult(SolvedDesign):
    """The optimal helix (:class:`~jaxswim.DesignResult`'s fields, and ``helix``: the
    optimal :class:`~jaxswim.Helix`; ``omega``: the frequency of the optimum, the
    step-out frequency for ``step_out_speed``).

    **Fields:**

    - ``objective``: ``"step_out_speed"`` or ``"V"``; ``model``: ``"rigid-helix"``;
      ``epsilon``: ``None`` (no amplitude: the problem solved).
    - ``design``: ``{radius, pitch, turns, cargo}`` of the optimum (free or held), a dict of
      floats [length] (``turns`` [-]).
    - ``value``: the speed maximised there [length / time].
    - ``V``: the synchronous speed at the optimum's frequency [length / time]; ``X``: the
      distance per turn of the field, ``2 pi V / omega`` [length]; ``P``: the field's mean
      power [W] and ``eta``: ``V^2 / P`` [(length / time)^2 / W] of the synchronous state at
      the field's ``omega`` (NaN for ``step_out_speed``).
    - ``converged``: the returned start converged; ``status``, ``reason``: a
      :class:`~jaxswim.RESULTS` name and message.
    - ``iterations``, ``evaluations``: of the returned start; ``method``: ``"lbfgs"`` or
      ``"newton"``.
    - ``at_bound``: the free parameters that end on a bound (a list of names).
    - ``starts``: per-start values, a dict of ``f``, ``grad_norm`` and ``status``;
      ``history``: ``None``.
    - ``helix``: the optimal :class:`~jaxswim.Helix` (the start with its design replaced).
    - ``omega``: the frequency of the optimum, the step-out frequency for
      ``step_out_speed``, the field's ``omega`` for ``"V"`` [rad / time].
    """

    helix: Helix
    omega: float

    def to_dict(self):
        return {k: getattr(self, k) for k in self.FIELDS if k not in ("starts", "history")} | {
            "omega": self.omega}


def _objective(helix, field, objective):
    """``(f, metrics)`` of one helix: the speed maximised and ``{V, X, P, eta, status}``
    (``X = 2 pi V / omega`` at the optimum's frequency; ``P``, ``eta`` of the synchronous
    state at ``omega``, NaN at step-out)."""
    if objective == "step_out_speed":
        so = _step_out(helix, field, "rest", 1e-10)
        nan = jnp.full_like(so.V, jnp.nan)
        return so.V, dict(V=so.V, X=2 * math.pi * so.V / so.omega, P=nan, eta=nan,
                          status=so.status)
    ss = _sync_state(helix, field, start="rest", tol=NEWTON_TOL,
                     max_iterations=NEWTON_MAX_ITERATIONS)
    return ss.V, dict(V=ss.V, X=2 * math.pi * ss.V / field.omega, P=ss.P, eta=ss.eta,
                      status=ss.status)


def _build(objective, method):
    tiny = float(np.finfo(np.float64).tiny)

    def h_fn(x, args):
        base, field, free, p0 = args
        q = jnp.where(free, jnp.exp(x), p0)  # fixed parameters enter exactly
        helix = eqx.tree_at(lambda h: (h.radius, h.pitch, h.turns, h.cargo), base,
                            tuple(q[i] for i in range(len(HELIX_DESIGN))))
        f, m = _objective(helix, field, objective)
        ok = (m["status"] == RESULTS.successful) & jnp.isfinite(f) & (f > 0)
        return jnp.where(ok, jnp.log(jnp.maximum(f, tiny)), -jnp.inf), (f, m)

    return _solver.build(h_fn, _solver.Box(len(HELIX_DESIGN)), method=method)


_BUILT = {}


def optimize_helix(helix: Helix, field: RotatingField, *, free=("pitch", "turns"),
                   bounds=None, objective: str = "step_out_speed", method: str = "lbfgs",
                   max_iterations: int = 100, gtol: float = 1e-8,
                   throw: bool = True) -> HelixDesignResult:
    """The helix that swims fastest, by projected L-BFGS (or Newton) on exact gradients.

    **Arguments:**

    - ``helix``: the start, a single :class:`~jaxswim.Helix`; its parameters not in
      ``free`` (and ``gamma``, ``moment``, ``mu``) are held.
    - ``field``: the :class:`~jaxswim.RotatingField` (its ``B0`` and ``cone``; its ``omega``
      too for ``objective="V"``, and to select the branch for ``step_out_speed``).
    - ``free``: the optimised parameters among ``radius, pitch, turns, cargo`` (positive;
      a left-handed helix is optimised with its handedness held: not supported, give
      ``pitch > 0``).
    - ``bounds``: ``{name: (lo, hi)}``; default ``start / 10`` to ``start * 10``.
    - ``objective``: ``"step_out_speed"`` (default: the synchronous speed at the step-out
      frequency of the swimmer's branch) or ``"V"`` (at the field's ``omega``).
    - ``method``: ``"lbfgs"`` or ``"newton"``; ``max_iterations``; ``gtol`` on the projected
      gradient of ``log f`` in the log-parameters; ``throw``: raise if not converged.

    **Returns:** a :class:`HelixDesignResult` (``design``, ``value``, ``helix``, ``omega``,
    ``status``, ``at_bound``, ...).
    """
    _config.ensure_x64()
    _check_pair(helix, field, "optimize_helix")
    if _broadcast(helix, field) != ():
        raise ValueError("optimize_helix optimises one design: give an unbatched helix and "
                         "field")
    if objective not in HELIX_OBJECTIVES:
        raise ValueError(f"objective must be one of {', '.join(HELIX_OBJECTIVES)}; got "
                         f"objective={objective!r}")
    if method not in _solver.METHODS:
        raise ValueError(f"method must be one of {', '.join(_solver.METHODS)}; got "
                         f"method={method!r}")
    p0 = np.array([float(getattr(helix, k)) for k in HELIX_DESIGN])
    free, mask, x0, llo, lhi = _solver.log_box(HELIX_DESIGN, p0, free, bounds)
    key = (objective, method)
    if key not in _BUILT:
        _BUILT[key] = _build(objective, method)
    init, run, _ = _BUILT[key]
    data = (jnp.asarray(llo), jnp.asarray(lhi), jnp.asarray(mask))
    args = (helix, field, jnp.asarray(mask), jnp.asarray(p0))
    x0 = jnp.asarray(x0)[None]
    carry = _solver.solve(run, init(x0, data, 1.0), (data, args, float(gtol), 1.0),
                          int(max_iterations), 20 * int(max_iterations), None)
    fs, gn, conv, codes, best = _solver.pick_start(carry, float(gtol), objective)
    x = np.asarray(carry["x"][best])
    q = np.where(mask, np.exp(x), p0)
    design = {k: float(v) for k, v in zip(HELIX_DESIGN, q)}
    opt = eqx.tree_at(lambda h: (h.radius, h.pitch, h.turns, h.cargo), helix,
                      tuple(jnp.asarray(v) for v in q))
    m = {k: float(v[best]) for k, v in carry["metrics"].items()}
    at = _solver.at_bound(HELIX_DESIGN, mask, x, llo, lhi)
    code = int(codes[best])
    res = HelixDesignResult(
        objective=objective, model="rigid-helix", epsilon=None, design=design,
        value=float(fs[best]), V=m["V"], X=m["X"], P=m["P"], eta=m["eta"], converged=bool(conv[best]), status=RESULTS.name(code),
        reason=RESULTS.message(code), iterations=int(np.asarray(carry["it"])[best]),
        evaluations=int(np.asarray(carry["evals"])[best]), method=method, at_bound=at,
        starts={"f": fs, "grad_norm": gn, "status": [RESULTS.name(c) for c in codes]},
        history=None, helix=opt, omega=2 * math.pi * m["V"] / m["X"])
    if throw and not res.converged:
        raise RuntimeError(f"optimize_helix did not converge: {res.status}: {res.reason}; "
                           "pass throw=False to get the result anyway")
    return res
