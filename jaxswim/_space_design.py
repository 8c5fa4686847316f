"""Design of a flexible tail in space by gradients: the filament (and the field's cone) that
swims fastest, or most efficiently, under a rotating or conical field
(``docs/theory/helix.md``, "Designing the tail in space").

The problem is posed through the project's one solver (:func:`jaxswim._solver.build`, a
:class:`~jaxswim._solver.Box` in the log-parameters), as for the rigid helix
(:mod:`jaxswim._helix_design`): the free parameters among :data:`SPACE_DESIGN`, within
bounds; the rest of the filament and the field are data. Each evaluation is the
synchronous relative equilibrium of :func:`jaxswim.steady_state_in_space` reached from
rest (an unstable one followed along its unstable mode), and its gradient is exact (the
implicit-function theorem). A design whose equilibrium is not stable has no value (the
line search backs away from it), so the optimum is a state the swimmer keeps.
"""

from __future__ import annotations

import dataclasses
import math

import jax.numpy as jnp
import numpy as np

from . import _config, _solver
from ._chain3d import TWIST_RATIO
from ._chain_space import MAX_STEPS, TOL, _state
from ._design import Filament
from ._helix import RotatingField
from ._metrics import RESULTS
from ._problem import SolvedDesign

#: The design parameters of the tail in space (positive: optimised in their logarithms):
#: the filament's ``sp, mn, mh, delta, kappa0`` and the field's cone angle.
SPACE_DESIGN = ("sp", "mn", "mh", "delta", "kappa0", "cone")
#: ``V``: the speed ``|V|`` along the field's axis (either direction); ``eta``:
#: ``V^2 / P``.
SPACE_OBJECTIVES = ("V", "eta")
_FILAMENT = ("sp", "mn", "mh", "delta", "kappa0")


@dataclasses.dataclass(frozen=True)
class SpaceDesignResult(SolvedDesign):
    """The optimal tail in space (:class:`~jaxswim.DesignResult`'s fields and the ones
    below). Units are the filament's (``docs/theory/chain.md``, "The filament preset"):
    speed ``L omega_0``, power ``zeta_n L^3 omega_0^2``.

    **Fields:**

    - ``objective``: ``"V"`` or ``"eta"``; ``model``: ``"chain-in-space"``; ``epsilon``:
      ``None`` (no amplitude: the problem solved).
    - ``design``: ``{sp, mn, mh, delta, kappa0, cone}`` of the optimum (free or held; with
      ``hold_moments``, ``mn`` and ``mh`` as they follow ``sp``), a dict of floats.
    - ``value``: the objective maximised there: ``|V|`` or ``eta``.
    - ``V``: the signed speed along the field's axis (``direction`` its sign); ``X``:
      the distance per turn of the field ``2 pi V / omega``; ``P``: the field's mean power;
      ``eta``: ``V^2 / P``.
    - ``converged``, ``status``, ``reason``: a :class:`~jaxswim.RESULTS` name and message.
    - ``iterations``, ``evaluations``: of the returned start; ``method``: ``"lbfgs"`` or
      ``"newton"``.
    - ``at_bound``: the free parameters that end on a bound (a list of names).
    - ``starts``: ``{f, grad_norm, status}`` of the start; ``history``: ``None``.
    - ``links``, ``twist``, ``omega`` (the field's frequency, in units of the unit
      frequency of ``sp``), ``hold_moments``: the problem's data.
    - ``start_value``: the objective at the start; ``direction``: ``+1`` or ``-1``, the
      sense of swimming along ``e_z`` at the optimum.
    - ``field``: the optimal :class:`~jaxswim.RotatingField` (the given one with its cone
      replaced).
    """

    links: int
    twist: float
    omega: float
    hold_moments: bool
    start_value: float
    direction: int
    field: RotatingField

    def to_dict(self):
        out = {k: getattr(self, k) for k in self.FIELDS if k not in ("starts", "history")}
        out.update(links=self.links, twist=self.twist, omega=self.omega,
                   hold_moments=self.hold_moments, start_value=self.start_value,
                   direction=self.direction,
                   gain=self.value / self.start_value if self.start_value > 0 else None)
        return out


def design_values(x, args):
    """The design ``{sp, mn, mh, delta, kappa0, cone}`` of the log-variables ``x``: held
    entries exactly ``p0``; with ``hold_moments``, ``mn`` and ``mh`` scale as
    ``(sp / sp0)^4`` (the tail's stiffness ``A`` changes, its moments and the field do not:
    ``Sp^4``, ``Mn`` and ``Mh`` all go as ``1 / A``)."""
    p0, free, hold = args
    q = jnp.where(free, jnp.exp(x), p0)
    ratio = jnp.where(hold, (q[0] / p0[0]) ** 4, 1.0)
    q = q.at[1].multiply(ratio).at[2].multiply(ratio)
    return dict(zip(SPACE_DESIGN, q))


def _build(family, objective, twist, method):
    tiny = float(np.finfo(np.float64).tiny)

    def h_fn(x, args):
        consts, omega, B0, dargs = args
        q = design_values(x, dargs)
        ch = family.chain({**consts, **{k: q[k] for k in _FILAMENT}, "epsilon": 0.0})
        field = RotatingField(B0, omega, q["cone"])
        ss = _state(ch, field, None, twist, 1.0, TOL, MAX_STEPS, True)
        f = jnp.abs(ss.V) if objective == "V" else ss.eta
        m = dict(V=ss.V, X=2 * math.pi * ss.V / omega, P=ss.P, eta=ss.eta,
                 status=ss.status)
        ok = (ss.status == RESULTS.successful) & jnp.isfinite(f) & (f > 0)
        return jnp.where(ok, jnp.log(jnp.maximum(f, tiny)), -jnp.inf), (f, m)

    key = f"space-design {family!r} {objective} twist={twist!r}"
    return _solver.build(h_fn, _solver.Box(len(SPACE_DESIGN)), method=method, key=key)


_BUILT = {}


def optimize_in_space(family: Filament, field: RotatingField, start: dict, *,
                      free=("sp",), bounds=None, objective: str = "V",
                      hold_moments: bool = False, twist: float = TWIST_RATIO,
                      method: str = "lbfgs", max_iterations: int = 100,
                      gtol: float = 1e-8, throw: bool = True) -> SpaceDesignResult:
    """The flexible tail (and cone angle) that swims fastest, or most efficiently, in its
    synchronous state under a rotating or conical field: projected L-BFGS (or Newton) on
    exact gradients of the relative equilibrium (:func:`jaxswim.steady_state_in_space`).

    **Arguments:**

    - ``family``: a :class:`~jaxswim.Filament` (its ``links``; RFT drag).
    - ``field``: the :class:`~jaxswim.RotatingField`, unbatched: its ``B0`` and ``omega``
      are held (``omega`` in units of the unit frequency of ``sp``), its ``cone`` is the
      start (or the held value) of the design's ``cone``.
    - ``start``: the filament's parameters ``{sp, mn, delta[, mh, kappa0, gamma]}``
      (the family's defaults fill the rest; ``gamma`` is always held).
    - ``free``: the optimised parameters among ``sp, mn, mh, delta, kappa0, cone`` (each
      positive at the start; a tuple or a comma-separated string); default ``("sp",)``.
    - ``bounds``: ``{name: (lo, hi)}`` of free parameters; default ``start / 10`` to
      ``start * 10`` (the cone's upper bound at most ``pi``).
    - ``objective``: ``"V"`` (default: the speed ``|V|``, in whichever direction the
      swimmer goes) or ``"eta"`` (``V^2 / P``).
    - ``hold_moments``: a free ``sp`` is the tail's bending stiffness ``A`` with its
      moments, its length and the field held: ``mn`` and ``mh`` then follow ``sp`` as
      ``(sp / sp0)^4`` (``sp^4``, ``mn`` and ``mh`` all go as ``1 / A``); needs ``sp``
      free and neither ``mn`` nor ``mh``. Default False: the parameters are independent.
    - ``twist``: twist over bending stiffness (default 2/3).
    - ``method``: ``"lbfgs"`` or ``"newton"``; ``max_iterations``; ``gtol`` on the projected
      gradient of ``log f`` in the log-parameters; ``throw``: raise ``RuntimeError`` if not
      converged (default True).

    **Returns:** a :class:`SpaceDesignResult`.
    """
    _config.ensure_x64()
    if not isinstance(family, Filament):
        raise ValueError(f"family must be a jaxswim.Filament; got family={family!r:.60}")
    if family.hydrodynamics.kind != "rft":
        raise ValueError("the chain in space has RFT drag only; got hydrodynamics="
                         f"{family.hydrodynamics.kind!r}")
    if not isinstance(field, RotatingField):
        raise ValueError(f"field must be a jaxswim.RotatingField; got field={field!r:.60}")
    if any(np.ndim(v) for v in (field.B0, field.omega, field.cone)):
        raise ValueError("optimize_in_space optimises one design: give an unbatched field")
    if objective not in SPACE_OBJECTIVES:
        raise ValueError(f"objective must be one of {', '.join(SPACE_OBJECTIVES)}; got "
                         f"objective={objective!r}")
    if method not in _solver.METHODS:
        raise ValueError(f"method must be one of {', '.join(_solver.METHODS)}; got "
                         f"method={method!r}")
    if not (isinstance(twist, (int, float)) and math.isfinite(twist) and twist > 0):
        raise ValueError(f"twist must be positive and finite; got twist={twist!r}")
    if not isinstance(start, dict):
        raise ValueError(f"start must be a dict of the filament's parameters; got "
                         f"start={start!r:.60}")
    p = family.check({"epsilon": 0.0, **start})
    p0 = np.array([p[k] for k in _FILAMENT] + [float(field.cone)])
    free, mask, x0, llo, lhi = _solver.log_box(SPACE_DESIGN, p0, free, bounds,
                                               top={"cone": math.pi})
    hold = bool(hold_moments)
    if hold and ("sp" not in free or {"mn", "mh"} & set(free)):
        raise ValueError("hold_moments ties mn and mh to a free sp: free must contain sp "
                         f"and neither mn nor mh; got free={','.join(free)!r}")
    key = (family, objective, float(twist), method)
    if key not in _BUILT:
        _BUILT[key] = _build(family, objective, float(twist), method)
    init, run, _ = _BUILT[key]
    consts = {k: jnp.asarray(p[k]) for k in ("gamma",)}
    dargs = (jnp.asarray(p0), jnp.asarray(mask), jnp.asarray(hold))
    args = (consts, jnp.asarray(field.omega, float), jnp.asarray(field.B0, float), dargs)
    data = (jnp.asarray(llo), jnp.asarray(lhi), jnp.asarray(mask))
    x0 = jnp.asarray(x0)[None]
    # the start's value: the first pass of the loop evaluates it
    carry0 = _solver.solve(run, init(x0, data, 1.0), (data, args, float(gtol), 1.0), 1,
                           1, None)
    f0 = float(np.asarray(carry0["f"])[0])
    carry = _solver.solve(run, init(x0, data, 1.0), (data, args, float(gtol), 1.0),
                          int(max_iterations), 20 * int(max_iterations), None)
    fs, gn, conv, codes, best = _solver.pick_start(carry, float(gtol), objective)
    x = np.asarray(carry["x"][best])
    q = {k: float(v) for k, v in design_values(jnp.asarray(x), dargs).items()}
    m = {k: float(v[best]) for k, v in carry["metrics"].items()}
    at = _solver.at_bound(SPACE_DESIGN, mask, x, llo, lhi)
    code = int(codes[best])
    res = SpaceDesignResult(
        objective=objective, model="chain-in-space", epsilon=None, design=q,
        value=float(fs[best]), V=m["V"], X=m["X"], P=m["P"], eta=m["eta"],
        converged=bool(conv[best]), status=RESULTS.name(code), reason=RESULTS.message(code),
        iterations=int(np.asarray(carry["it"])[best]),
        evaluations=int(np.asarray(carry["evals"])[best]), method=method, at_bound=at,
        starts={"f": fs, "grad_norm": gn, "status": [RESULTS.name(c) for c in codes]},
        history=None, links=family.links, twist=float(twist), omega=float(field.omega),
        hold_moments=hold, start_value=f0,
        direction=int(np.sign(m["V"])) if math.isfinite(m["V"]) else 0,
        field=RotatingField(field.B0, field.omega, q["cone"]))
    if throw and not res.converged:
        raise RuntimeError(f"optimize_in_space did not converge: {res.status}: {res.reason}; "
                           "pass throw=False to get the result anyway")
    return res
