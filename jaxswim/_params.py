"""The parameter problem: optimise the design parameters of a model family.

:func:`optimize_params` (called by :func:`jaxswim.optimize`) maximises a performance measure
over any subset of a family's ``design`` parameters (``(omega, alpha, delta)`` of the
paper's cases, ``(sp, mn, delta)`` of the filament), with either model:

- ``model='leading-order'``: the ``epsilon**2`` coefficients of :func:`leading_order`
  (epsilon-free; Table I of the paper is computed with it);
- ``model='full'``: the full nonlinear periodic steady state at amplitude ``epsilon``
  (exact gradients by the implicit-function theorem).

The design vector is ``x = log p`` (every parameter stays positive), in the box of the log
bounds, minimised by the one solver of jaxswim (:mod:`jaxswim._solver`: projected L-BFGS or
Newton, a projected backtracking line search, many starts in one vmapped loop).

Stopping rule: a start has converged when ``|| P(d log|f| / d log p) ||_2 < gtol``, the
projected gradient of the log of the objective in the free log-parameters.

The objective always goes through the model: the leading order is the automatic expansion
:func:`leading_order` of the family's chain (the paper's closed forms are test oracles only,
so a change of physics can never bypass the optimiser). Any model family works
(:class:`~jaxswim.PaperCase`, :class:`~jaxswim.Filament`): the free parameters are the
family's ``design`` names. A user-defined objective is compiled once per function object:
define it once and reuse it.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from . import _config
from . import _solver
from ._design import Family, Filament, PaperCase, drag_json
from ._metrics import RESULTS
from ._model import CASES
from ._problem import (design_chain, family_of, MODELS, OBJECTIVES, SolvedDesign, check_model,
                       check_objective, draw_starts, family_chain, family_constants,
                       model_metrics, objective_value, positive_finite, resolve_bounds,
                       swim_sign)
from ._solver import METHODS, REPORT_AT_BOUND, pick_start, progress_fn, raise_unconverged, solve

PARAMS = PaperCase.design
#: Default bounds (natural units): wide enough that an optimum at one of them means the
#: objective has no interior maximum in that direction (see ``OptimizeResult.supremum``).
DEFAULT_BOUNDS = PaperCase.bounds
#: Random starts are drawn log-uniformly from this box (intersected with the bounds).
START_BOX = PaperCase.start_box


@dataclasses.dataclass(frozen=True)
class OptimizeResult(SolvedDesign):
    """Result of :func:`optimize` (the parameter problem): a
    :class:`~jaxswim._problem.SolvedDesign` (the fields :data:`DesignResult.FIELDS
    <jaxswim.DesignResult>` first, in that order) with the fields below that it adds.

    The design's parameters are also attributes by name (``res.omega``, ``res.alpha``,
    ``res.delta`` of the paper's cases; ``res.sp``, ``res.mn``, ``res.delta`` of a filament).

    **Fields:**

    - ``case``: the paper's case, ``'i'``, ``'ii'`` or ``'iii'`` (``None`` for a filament).
    - ``objective``: the objective's name (``'V'``, ``'X'``, ``'eta'``, or a callable's
      ``__name__``); ``model``: ``'leading-order'`` or ``'full'``.
    - ``design``: the optimal design, ``{name: value}`` over the family's design parameters
      (``omega, alpha, delta`` of the paper's cases, in the natural units of the case;
      ``sp, mn, delta`` of a filament), free or fixed.
    - ``value``: the objective there (as maximised, i.e. ``sign * V`` for ``'V'``).
    - ``V``, ``X``, ``P``, ``eta``: metrics at the optimum, in the paper's normalised units of
      the case (a filament's: ``L omega``, ``L``, ``zeta_n L^3 omega^2``), with their sign
      (``V, X < 0`` in case iii): ``epsilon**2`` coefficients for the leading-order model,
      values at ``epsilon`` for the full model.
    - ``grad_norm``: Euclidean norm of the projected gradient of ``log|f|`` in the
      log-parameters, ``d log|f| / d log p`` (fixed parameters and bound-held components
      excluded), at the optimum.
    - ``iterations``: L-BFGS (or Newton) iterations of the returned start; ``evaluations``:
      objective (value-and-gradient) evaluations of that start, line search included.
    - ``converged``: ``grad_norm < gtol`` (and, for the full model, the steady state
      converged).
    - ``at_bound``: names of free parameters that end within 1e-9 (in log) of a bound.
    - ``supremum``: True when a *default* bound (one the caller did not set) is active: the
      objective still increases at the edge of the wide default box, so it has no interior
      maximum there; ``value`` is the best within the box and the supremum lies beyond.
    - ``ascent_direction``: for an optimum at a bound, the direction in ``(log omega,
      log alpha, log delta)`` (unit norm; ``{name: component}`` over the design parameters)
      along which the objective keeps increasing if the active bounds are relaxed (free
      parameters follow their optimum); ``None`` otherwise.
    - ``bound_gain``: ``{name: d log|f| / d log p}`` outwards at each active bound (> 0).
    - ``note``: a sentence explaining a bound-limited optimum ('' otherwise).
    - ``epsilon``: the amplitude [rad] of the full model (``None`` for the leading order);
      ``gamma``: the tail slenderness.
    - ``sign``: the swimming direction, ``+1`` or ``-1`` (the sign of the leading-order ``V``
      at the family's reference design; -1 in case iii).
    - ``bounds``: ``{name: (lo, hi)}`` of the free parameters (natural units); ``fixed``:
      ``{name: value}`` of the fixed ones.
    - ``starts``: per-start arrays ``omega_start, alpha_start, delta_start, omega, alpha,
      delta, value, grad_norm, iterations, evaluations, converged, status`` for inspection
      (with a filament's names for a filament).
    - ``family``: the model family solved, a :class:`~jaxswim.PaperCase` or
      :class:`~jaxswim.Filament` (with its drag model); default ``None``.
    - ``constants``: the family's constants other than ``gamma`` and ``epsilon``
      (a filament's ``mh``, ``kappa0``; empty for the paper's cases); default ``{}``.
    - ``hessian``: the exact Hessian of ``log|f|`` in the free log-parameters at the optimum
      (rows and columns in the order of the free parameters); ``None`` (the default) unless
      ``tolerance=True``.
    - ``tolerance``: ``{name: t}``, the relative change ``p -> p (1 + t)`` of one free
      parameter that alone costs 1% of the objective (from ``hessian`` and the gradient;
      downwards, ``t < 0``, for a parameter at its upper bound; ``None`` if the quadratic
      model never loses 1%); ``None`` (the default) unless ``tolerance=True``.
    - ``principal``: the principal directions of ``hessian`` (unit vectors in the free
      log-parameters, ``direction``), tightest first, with the step in log (``log_step``)
      that costs 1% and the ``curvature``; ``None`` (the default) unless ``tolerance=True``.
    - ``status``, ``reason``: the :class:`~jaxswim.RESULTS` name and message of the returned
      start (``"converged"`` and '', the defaults; else e.g. ``"max_iterations"``,
      ``"line_search_failed"``, or the steady state's own failure).
    - ``method``: ``"lbfgs"`` (default) or ``"newton"``.
    - ``history``: ``None`` (not recorded by the parameter problem; the field is shared with
      the other results).

    ``chain()`` is the optimal swimmer, a :class:`~jaxswim.Chain` (as
    :meth:`ProfileResult.chain <jaxswim.ProfileResult>` and ``WaveformResult.chain()``).
    """

    case: str | None
    grad_norm: float
    supremum: bool
    ascent_direction: dict | None
    bound_gain: dict
    note: str
    gamma: float
    sign: float
    bounds: dict
    fixed: dict
    family: Family = None
    constants: dict = dataclasses.field(default_factory=dict)
    hessian: list | None = None
    tolerance: dict | None = None
    principal: list | None = None

    def chain(self):
        """The optimal swimmer as a :class:`~jaxswim.Chain`: the family's chain (its drag
        model and wall) at ``design`` and ``constants`` (``epsilon``, 0 for a leading-order
        result)."""
        return design_chain(self.family, self.design, self.constants, self.gamma,
                            self.epsilon)

    def to_dict(self) -> dict:
        """The CLI's JSON object (stable keys first, extras after)."""
        out = {"case": self.case} if isinstance(self.family, PaperCase) else {}
        if isinstance(self.family, Filament):
            out["links"] = self.family.links
        out.update(objective=self.objective, model=self.model, **self.design)
        out.update({k: getattr(self, k) for k in ("value", "V", "X", "P", "eta", "grad_norm",
                                                 "iterations", "converged", "at_bound")})
        out.update(status=self.status, reason=self.reason, method=self.method)
        out.update(evaluations=self.evaluations, supremum=self.supremum,
                   ascent_direction=self.ascent_direction, bound_gain=self.bound_gain,
                   note=self.note, epsilon=self.epsilon, gamma=self.gamma)
        for k, v in self.constants.items():
            if k not in out:
                out[k] = v
        if self.family is not None:
            out.update(drag_json(self.family))
        if self.hessian is not None:
            out.update(hessian=self.hessian, tolerance=self.tolerance, principal=self.principal)
        return out


@functools.lru_cache(maxsize=64)
def _build(objective, family, model, n, use_log, memory_size, method="lbfgs"):
    """``(init, run, value_and_grad)`` of the parameter problem: the design vector is the
    log-parameters ``x = log p`` of the family's ``design`` (a :class:`~jaxswim._solver.Box`
    of log bounds, fixed parameters with ``lo = hi``), minimised by the one loop of
    :func:`jaxswim._solver.build`. Everything but the objective (bounds, fixed values, the
    family's constants, starts, tolerances, the case) is traced, so one compilation serves
    them all; ``run.log_hessian(x, args)`` is the exact Hessian of ``log|f|``."""
    tiny = float(np.finfo(np.float64).tiny)

    def h_fn(x, args):
        """``log f`` (use_log) or ``f``; -inf where invalid. Aux: ``(f, metrics)``."""
        consts, sign, free, pfix, index, case_id = args
        # fixed parameters enter exactly (not as exp(log p))
        q = dict(zip(family.design, jnp.where(free, jnp.exp(x), pfix)))
        q.update(zip(family.constants, consts))
        m = model_metrics(family_chain(family, q, case_id), model, n)
        m.update(q)
        f = jnp.asarray(objective_value(objective, m, sign, index), jnp.float64)
        h = jnp.log(jnp.maximum(f, tiny)) if use_log else f
        # log f is undefined where f <= 0 (a design that swims backwards): not a flat
        # plateau at log(tiny), where a start would "converge" at once with no gradient
        ok = (m["status"] == 0) & jnp.isfinite(f) & ((f > 0) if use_log else True)
        return jnp.where(ok, h, -jnp.inf), (f, m)

    key = None if callable(objective) else repr((objective, family, model, n))
    init, run, vg = _solver.build(h_fn, _solver.Box(len(family.design)), method=method,
                                  memory_size=memory_size, use_log=use_log, key=key)

    @jax.jit
    def log_hessian(x, args):
        """Hessian of ``log|f|`` in the log-parameters ``x`` (all of them; exact, through the
        implicit-function rule of every order for the full model)."""
        return jax.hessian(lambda y: jnp.log(jnp.abs(h_fn(y, args)[1][0])))(x)

    run.log_hessian = log_hessian
    return init, run, vg


def pose_params(objective, case="i", *, model="leading-order", epsilon=None, gamma=3.0,
                fix=None, bounds=None, constants=None, links=None) -> dict:
    """Check a parameter problem (the owner of its rules; :class:`jaxswim.Problem` calls it
    at construction, :func:`optimize_params` before it compiles anything): a dict with the
    ``family``, the paper's ``case`` (``None`` for a filament), the objective's ``name``,
    ``gamma``, ``epsilon`` and the collocation's node count ``n``, the ``fixed`` values, the
    bounds ``lo``, ``hi`` (natural units) and whether the caller set them (``user``), the
    ``free`` mask and the constants (``consts``, ``cvec``); ``ValueError`` naming what is
    wrong."""
    family = family_of(case, links)
    PARAMS = family.design
    if model not in MODELS:
        raise ValueError(f"model must be one of {', '.join(MODELS)}; got model={model!r}")
    name = check_objective(objective)
    gamma = positive_finite("gamma", gamma)
    epsilon, n = check_model(model, epsilon)
    for k, v in (("fix", fix), ("bounds", bounds), ("constants", constants)):
        if v is not None and not isinstance(v, dict):
            raise ValueError(f"{k} must be a dict; got {k}={v!r}")
    fixed, lo, hi, user = resolve_bounds(dict(fix or {}), dict(bounds or {}), family)
    free = np.array([p not in fixed for p in PARAMS])
    if not free.any():  # said at once, before anything is traced or compiled
        raise ValueError(f"nothing to optimise: every parameter is fixed "
                         f"({', '.join(f'{p}={fixed[p]:g}' for p in PARAMS)}); free one, or "
                         "use 'jaxswim simulate' / js.steady_state for a single design")
    consts, cvec = family_constants(family, constants, gamma, epsilon)
    return dict(family=family, case=family.case if isinstance(family, PaperCase) else None,
                name=name, gamma=gamma, epsilon=epsilon, n=n, fixed=fixed, lo=lo, hi=hi,
                user=user, free=free, consts=consts, cvec=cvec)


def optimize_params(objective="V", case="i", *, model="leading-order", epsilon=None,
                    gamma=3.0, fix=None, bounds=None, start=None, n_starts=None, seed=0,
                    learning_rate=None, max_iterations=None, gtol=1e-8, memory_size=None,
                    log_objective=None, progress=None, links=None, constants=None,
                    tolerance: bool = False, method: str = "lbfgs",
                    throw: bool = True) -> "OptimizeResult":
    """Maximise ``objective`` over the design parameters of a model family (the parameter
    problem of :func:`jaxswim.optimize`, which documents every argument)."""
    _config.ensure_x64()
    n_starts = 8 if n_starts is None else n_starts
    max_iterations = 300 if max_iterations is None else max_iterations
    memory_size = 10 if memory_size is None else memory_size
    posed = pose_params(objective, case, model=model, epsilon=epsilon, gamma=gamma,
                        fix=fix, bounds=bounds, constants=constants, links=links)
    family, case, name, gamma, epsilon, n = (posed[k] for k in (
        "family", "case", "name", "gamma", "epsilon", "n"))
    fixed, lo, hi, user, free, consts, cvec = (posed[k] for k in (
        "fixed", "lo", "hi", "user", "free", "consts", "cvec"))
    PARAMS = family.design
    for k, v in (("max_iterations", max_iterations), ("memory_size", memory_size)):
        if int(v) != v or int(v) < 1:
            raise ValueError(f"{k} must be a positive integer; got {k}={v!r}")
    gtol = positive_finite("gtol", gtol)
    if learning_rate is not None:
        learning_rate = positive_finite("learning_rate", learning_rate)
    for k, v in (("tolerance", tolerance), ("throw", throw)):
        if not isinstance(v, bool):
            raise ValueError(f"{k} must be True or False; got {k}={v!r}")
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}; got method={method!r}")
    use_log = (not callable(objective)) if log_objective is None else bool(log_objective)
    x0 = draw_starts(start, n_starts, seed, lo, hi, fixed, family)
    llo, lhi = np.log(lo), np.log(hi)
    sign = swim_sign(family, cvec)

    # one compilation for the built-in objectives and for the paper's three cases
    key = objective if callable(objective) else "built-in"
    fam_key = (dataclasses.replace(family, case="i") if isinstance(family, PaperCase)
               else family)
    init, run, vg = _build(key, fam_key, model, n, use_log, int(memory_size), method)
    pfix = np.array([fixed.get(k, 1.0) for k in PARAMS])
    index = OBJECTIVES.index(objective) if not callable(objective) else 0
    case_id = CASES.index(case) if case is not None else 0
    args = (jnp.asarray(cvec), jnp.asarray(sign), jnp.asarray(free), jnp.asarray(pfix),
            jnp.asarray(index, jnp.int32), jnp.asarray(case_id, jnp.int32))
    jlo, jhi, jfree = jnp.asarray(llo), jnp.asarray(lhi), jnp.asarray(free)
    t0 = 1.0 if learning_rate is None else learning_rate
    max_evals = 20 * int(max_iterations)
    data = (jlo, jhi, jfree)
    carry = solve(run, init(jnp.asarray(x0), data, t0), (data, args, gtol, t0),
                  int(max_iterations), max_evals, progress_fn(progress))

    xs = np.asarray(carry["x"])
    fs, gn, conv, codes, best = pick_start(carry, gtol, name)
    x = xs[best]
    g = np.asarray(carry["g"][best])  # gradient of the loss
    f = fs[best]
    m = {k: float(v[best]) for k, v in carry["metrics"].items()}
    p = np.where(free, np.exp(x), pfix)

    # bounds reached, and the direction the objective keeps increasing in
    at_lo = free & (np.abs(x - llo) < REPORT_AT_BOUND)
    at_hi = free & (np.abs(x - lhi) < REPORT_AT_BOUND)
    k3 = len(PARAMS)
    at_bound = [PARAMS[j] for j in range(k3) if at_lo[j] or at_hi[j]]
    scale = float(carry["scale"][best])
    rel = -g * scale / (1.0 if use_log else max(abs(float(f)), 1e-300))  # d log|f| / d log p
    outward = np.where(at_lo, -1.0, np.where(at_hi, 1.0, 0.0))
    gain = {PARAMS[j]: float(rel[j] * outward[j]) for j in range(k3) if outward[j] != 0}
    pushing = [k for k, v in gain.items() if v > 0]
    supremum = any(not user[PARAMS.index(k)] for k in pushing)
    direction, note = None, ""
    if pushing:
        direction = _ascent_direction(run, init, x, len(x0), llo, lhi, free, at_lo, pushing,
                                      args, gtol, t0, int(max_iterations), PARAMS)
        parts = []
        for k in pushing:
            j = PARAMS.index(k)
            side = "lower" if at_lo[j] else "upper"
            b = lo[j] if at_lo[j] else hi[j]
            parts.append(f"the {side} bound of {k} ({b:g}; d log|f|/d log {k} = "
                         f"{rel[j]:+.3g})")
        logs = ", ".join(f"log {k}" for k in PARAMS)
        if direction is None:
            along = ("(the direction could not be determined: relaxing the bound did not "
                     "move the optimum beyond the objective's accuracy)")
        else:
            dtxt = ", ".join(f"{direction[k]:+.3f}" for k in PARAMS)
            along = f"along d({logs}) = ({dtxt}) with the other free parameters at their optimum"
        note = (f"objective {name} still increases towards {' and '.join(parts)}, "
                f"{along}: ")
        if supremum:
            note += ("no interior maximum within the default bounds; the value is the best "
                     "on the boundary and the supremum lies beyond it")
        else:
            note += "a constrained optimum, limited by the bounds given"
    hessian, tol, principal = (_tolerances(run, x, args, free, rel, at_hi, PARAMS)
                               if tolerance else (None, None, None))
    p0 = np.where(free, np.exp(np.clip(x0, llo, lhi)), pfix)
    ps = np.where(free, np.exp(xs), pfix)
    starts = {f"{k}_start": p0[:, j] for j, k in enumerate(PARAMS)}
    starts.update({k: ps[:, j] for j, k in enumerate(PARAMS)})
    starts.update(value=fs, grad_norm=gn, iterations=np.asarray(carry["it"]),
                  evaluations=np.asarray(carry["evals"]), converged=conv,
                  status=np.array([RESULTS.name(c) for c in codes], dtype=object))
    result = OptimizeResult(
        case=case, objective=name, model=model,
        design={k: float(p[j]) for j, k in enumerate(PARAMS)},
        value=float(f), V=float(m["V"]), X=float(m["X"]),
        P=float(m["P"]), eta=float(m["eta"]), grad_norm=float(gn[best]),
        iterations=int(carry["it"][best]), evaluations=int(carry["evals"][best]),
        converged=bool(conv[best]), at_bound=at_bound, supremum=bool(supremum),
        ascent_direction=direction, bound_gain=gain, note=note, epsilon=epsilon, gamma=gamma,
        sign=sign, bounds={k: (float(lo[j]), float(hi[j])) for j, k in enumerate(PARAMS)
                           if k not in fixed},
        fixed=fixed, starts=starts, family=family,
        constants={k: v for k, v in consts.items() if k not in ("gamma", "epsilon")},
        hessian=hessian, tolerance=tol, principal=principal,
        status=RESULTS.name(codes[best]), reason=RESULTS.message(codes[best]), method=method,
        history=None)
    if throw and not result.converged:
        raise_unconverged(result, gtol)
    return result


TOLERANCE_LOSS = 0.01


def _loss_distance(g, h, loss=TOLERANCE_LOSS):
    """Smallest ``d > 0`` with ``g d + h d^2 / 2 = log(1 - loss)`` (the quadratic model of
    ``log|f|`` along one direction), or ``None`` if the model never loses that much."""
    target = math.log1p(-loss)
    roots = np.roots([0.5 * h, g, -target]) if h != 0 else (
        np.array([target / g]) if g != 0 else np.array([]))
    roots = [float(r.real) for r in np.atleast_1d(roots) if abs(r.imag) < 1e-12 and r.real > 0]
    return min(roots) if roots else None


def _tolerances(run, x, args, free, rel, at_hi, PARAMS):
    """Design tolerances at the optimum ``x`` (log-parameters) from the exact Hessian of
    ``log|f|`` there (``docs/theory/steady-state.md``, "Design tolerance").

    **Returns:** ``(hessian, tolerance, principal)``: the Hessian in the free log-parameters
    (a list of rows, in the order of the free parameters); for each free parameter the relative
    change ``p -> p (1 + t)`` that alone costs :data:`TOLERANCE_LOSS` of the objective (upwards,
    downwards for a parameter at its upper bound; ``None`` if the quadratic model never loses
    that much); and the principal directions (unit vectors in the free log-parameters, the
    tightest first) with the step in log that costs the same.
    """
    fi = np.flatnonzero(free)
    H = np.asarray(run.log_hessian(jnp.asarray(x), args))[np.ix_(fi, fi)]
    if not np.all(np.isfinite(H)):
        return None, None, None
    H = 0.5 * (H + H.T)
    tolerance = {}
    for a, j in enumerate(fi):
        s = -1.0 if at_hi[j] else 1.0
        d = _loss_distance(s * float(rel[j]), float(H[a, a]))
        tolerance[PARAMS[j]] = None if d is None else float(np.expm1(s * d))
    lam, vec = np.linalg.eigh(H)
    principal = []
    for k in np.argsort(lam):  # most negative curvature (tightest) first
        d = _loss_distance(0.0, float(lam[k]))
        if d is not None:
            v = vec[:, k] * np.sign(vec[np.argmax(np.abs(vec[:, k])), k])
            principal.append({"log_step": d, "curvature": float(lam[k]),
                              "direction": {PARAMS[j]: float(v[a]) for a, j in enumerate(fi)}})
    return H.tolist(), tolerance, principal


def _ascent_direction(run, init, x, nstarts, llo, lhi, free, at_lo, pushing, args, gtol, t0,
                      max_iterations, PARAMS=PARAMS, step=0.05):
    """Unit direction in ``(log omega, log alpha, log delta)`` along which the optimum moves
    when the active bounds are relaxed outwards by ``step`` (in log) and the other free
    parameters follow their optimum: a finite-difference sensitivity of the constrained
    optimum, computed by re-running the same compiled loop from ``x``."""
    lo, hi = llo.copy(), lhi.copy()
    for k in pushing:
        j = PARAMS.index(k)
        if at_lo[j]:
            lo[j] -= step
        else:
            hi[j] += step
    x0 = jnp.tile(jnp.asarray(x)[None, :], (nstarts, 1))
    data = (jnp.asarray(lo), jnp.asarray(hi), jnp.asarray(free))
    c = solve(run, init(x0, data, t0), (data, args, gtol, t0), max_iterations,
              20 * max_iterations, None)
    d = np.asarray(c["x"][0]) - x
    norm = np.linalg.norm(d)
    if not (np.isfinite(norm) and norm > 0):
        return None  # the relaxed problem did not move: no direction can be given
    d = d / norm
    return {PARAMS[j]: float(d[j]) for j in range(len(PARAMS))}


