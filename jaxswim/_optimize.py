"""Gradient-based design optimisation of ``(omega, alpha, delta)`` with optax.

:func:`optimize` maximises a performance measure of one case over any subset of the three
nondimensional design parameters, with either model:

- ``model='leading-order'``: the ``epsilon**2`` coefficients of :func:`leading_order`
  (epsilon-free; Table I of the paper is computed with it);
- ``model='full'``: the full nonlinear periodic steady state at amplitude ``epsilon``
  (:func:`nondimensional_metrics`, exact gradients by the implicit-function theorem).

Method: L-BFGS on the log-parameters ``x = log p`` (so every parameter stays positive),
projected onto the box of bounds. ``optax.scale_by_lbfgs`` gives the quasi-Newton direction;
a backtracking line search (Armijo, or the approximate Wolfe condition where rounding hides
the decrease) takes the step; after each step ``x`` is clipped to ``[log lo, log hi]``, and a
parameter at a bound whose gradient pushes outward is held there (its gradient component is
zeroed) until the gradient turns inward. Many starting points run together: one jitted,
vmapped ``lax.while_loop`` advances all of them, each pass evaluating the objective and its
gradient once per start (the objective is traced once, so compilation stays small); the best
converged start is returned.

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

import csv
import dataclasses
import os
import functools
import math
import sys
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
import optax

from . import _closed_form as _cf
from . import _config
from ._batch import as_family, design_leading_order
from ._collocation import Collocation, collocation_steady_state, default_nodes
from ._design import Family, Filament, PaperCase
from ._hydro import Hydrodynamics
from ._leading_order import leading_order
from ._metrics import RESULTS
from ._model import CASES

PARAMS = PaperCase.design
OBJECTIVES = ("V", "X", "eta")
MODELS = ("leading-order", "full")
METHODS = ("lbfgs", "newton")
#: Default bounds (natural units): wide enough that an optimum at one of them means the
#: objective has no interior maximum in that direction (see ``OptimizeResult.supremum``).
DEFAULT_BOUNDS = PaperCase.bounds
#: Random starts are drawn log-uniformly from this box (intersected with the bounds).
START_BOX = PaperCase.start_box
_AT_BOUND_TOL = 1e-9  # |log p - log bound| below which a parameter is "at" the bound


def design_by_name(self, name):
    """``__getattr__`` of the optimisers' results: the optimal design's parameters by name
    (``res.omega``, ``res.sp``, ...)."""
    design = self.__dict__.get("design", {})
    if name in design:
        return design[name]
    raise AttributeError(name)


@dataclasses.dataclass(frozen=True)
class OptimizeResult:
    """Result of :func:`optimize`.

    - ``omega, alpha, delta``: the optimal design (natural units of the case).
    - ``value``: the objective there (as maximised, i.e. ``sign * V`` for ``'V'``).
    - ``V, X, P, eta``: metrics at the optimum, in the paper's normalised units of the case,
      with their sign (``V, X < 0`` in case iii): ``epsilon**2`` coefficients for the
      leading-order model, values at ``epsilon`` for the full model.
    - ``grad_norm``: Euclidean norm of the projected gradient of ``log|f|`` in the
      log-parameters, ``d log|f| / d log p`` (fixed parameters and bound-held components
      excluded), at the optimum.
    - ``iterations``: L-BFGS iterations of the returned start; ``evaluations``: objective
      (value-and-gradient) evaluations of that start, line search included.
    - ``converged``: ``grad_norm < gtol`` (and, for the full model, the steady state
      converged).
    - ``status``, ``reason``: the :class:`~jaxswim.RESULTS` name and message of the returned
      start (``"converged"`` and ''; else e.g. ``"max_iterations"``, ``"line_search_failed"``,
      or the steady state's own failure).
    - ``method``: ``"lbfgs"`` or ``"newton"``.
    - ``at_bound``: names of free parameters that end within 1e-9 (in log) of a bound.
    - ``supremum``: True when a *default* bound (one the caller did not set) is active: the
      objective still increases at the edge of the wide default box, so it has no interior
      maximum there; ``value`` is the best within the box and the supremum lies beyond.
    - ``ascent_direction``: for an optimum at a bound, the direction in ``(log omega,
      log alpha, log delta)`` (unit norm) along which the objective keeps increasing if the
      active bounds are relaxed (free parameters follow their optimum); ``None`` otherwise.
    - ``bound_gain``: ``{name: d log|f| / d log p}`` outwards at each active bound (> 0).
    - ``note``: a sentence explaining a bound-limited optimum ('' otherwise).
    - ``starts``: per-start arrays ``omega_start, alpha_start, delta_start, omega, alpha,
      delta, value, grad_norm, iterations, evaluations, converged, status`` for inspection.
    - ``case, model, objective, epsilon, gamma, sign, bounds, fixed``: the problem solved.
    - ``hessian``: the exact Hessian of ``log|f|`` in the free log-parameters at the optimum
      (rows and columns in the order of the free parameters).
    - ``tolerance``: ``{name: t}``, the relative change ``p -> p (1 + t)`` of one free
      parameter that alone costs 1% of the objective (from ``hessian`` and the gradient;
      downwards, ``t < 0``, for a parameter at its upper bound; ``None`` if the quadratic
      model never loses 1%).
    - ``principal``: the principal directions of ``hessian`` (unit vectors in the free
      log-parameters, ``direction``), tightest first, with the step in log (``log_step``)
      that costs 1%.
    """

    case: str | None
    objective: str
    model: str
    design: dict
    value: float
    V: float
    X: float
    P: float
    eta: float
    grad_norm: float
    iterations: int
    evaluations: int
    converged: bool
    at_bound: list
    supremum: bool
    ascent_direction: dict | None
    bound_gain: dict
    note: str
    epsilon: float | None
    gamma: float
    sign: float
    bounds: dict
    fixed: dict
    starts: dict
    family: Family = None
    constants: dict = dataclasses.field(default_factory=dict)
    hessian: list | None = None
    tolerance: dict | None = None
    principal: list | None = None
    status: str = "converged"
    reason: str = ""
    method: str = "lbfgs"

    __getattr__ = design_by_name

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
        if self.hessian is not None:
            out.update(hessian=self.hessian, tolerance=self.tolerance, principal=self.principal)
        return out


def check_model(model, epsilon):
    """``(epsilon, n)``: the amplitude as a float (None for the leading order) and the
    collocation's node count (0 for the leading order); ``ValueError`` for an unknown model,
    a full model without a finite non-zero amplitude, or a leading order with one."""
    if model not in MODELS:
        raise ValueError(f"model must be one of {', '.join(MODELS)}; got model={model!r}")
    if model == "leading-order":
        if epsilon is not None:
            raise ValueError("the leading-order model is epsilon-free (coefficients of "
                             f"epsilon^2); got epsilon={epsilon!r} (use model='full')")
        return None, 0
    if epsilon is None:
        raise ValueError("model='full' needs an amplitude; got epsilon=None")
    try:
        epsilon = float(epsilon)
    except (TypeError, ValueError):
        raise ValueError(f"epsilon must be a number; got epsilon={epsilon!r}") from None
    if not (math.isfinite(epsilon) and epsilon != 0):
        raise ValueError(f"epsilon must be finite and non-zero; got epsilon={epsilon!r}")
    return epsilon, default_nodes(epsilon)


# ----------------------------------------------------------------------------- validation
def _positive_finite(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number; got {name}={value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be positive and finite; got {name}={value!r}")
    return v


def _check_names(kind, mapping, names=PARAMS):
    for name in mapping:
        if name not in names:
            raise ValueError(f"{kind} names must be among {', '.join(names)}; "
                             f"got {kind}[{name!r}]")


def _resolve_bounds(fix, bounds, family=PaperCase("i")):
    PARAMS = family.design
    _check_names("fix", fix, PARAMS)
    _check_names("bounds", bounds, PARAMS)
    fixed = {k: _positive_finite(k, v) for k, v in fix.items()}
    for k, v in fixed.items():  # the model's own range checks apply to fixed values too
        family.check({**family.safe, k: v})
    both = sorted(set(fixed) & set(bounds))
    if both:
        raise ValueError(f"{both[0]} is both fixed and bounded; got fix[{both[0]!r}]="
                         f"{fix[both[0]]!r}, bounds[{both[0]!r}]={bounds[both[0]]!r}")
    lo, hi, user = [], [], []
    for name in PARAMS:
        if name in bounds:
            b = bounds[name]
            try:
                a, c = b
            except (TypeError, ValueError):
                raise ValueError(f"bounds[{name!r}] must be a pair (lo, hi); got {b!r}") from None
            a = _positive_finite(f"bounds[{name!r}] lower", a)
            c = _positive_finite(f"bounds[{name!r}] upper", c)
            if not a < c:
                raise ValueError(f"bounds[{name!r}] must have lo < hi; got {name}={a!r}:{c!r}")
            for v in (a, c):
                family.check({**family.safe, name: v})
            user.append(True)
        elif name in fixed:
            a = c = fixed[name]
            user.append(True)
        else:
            a, c = family.bounds[name]
            user.append(False)
        lo.append(a)
        hi.append(c)
    return fixed, np.array(lo), np.array(hi), np.array(user)


# ---------------------------------------------------------------------------------- model
def _metrics_fn(family, model, n):
    """``(p (k,), consts (c,), case_id) -> dict`` of metrics, pure jax: ``p`` the design
    parameters, ``consts`` the family's constants (both in the family's order); ``case_id``
    (traced) picks the paper's case, so one compilation serves all three."""
    config = Collocation(n=max(int(n), 2))

    def metrics(p, consts, case_id):
        q = dict(zip(family.design, p))
        q.update(zip(family.constants, consts))
        ch = (PaperCase.chain_of_case(case_id, q, family.hydrodynamics)
              if isinstance(family, PaperCase) else family.chain(q))
        if model == "leading-order":
            lo = leading_order(ch)
            V, X, P, eta = lo.V, lo.X, lo.P, lo.eta
            status = jnp.asarray(0, jnp.int32)
        else:
            ss = collocation_steady_state(ch, config, throw=False)
            V, X, P, eta, status = ss.V, ss.X, ss.P, ss.eta, ss.status
        return dict(V=V, X=X, P=P, eta=eta, status=status, **q)
    return metrics


def _objective_fn(objective):
    """``(metrics, sign, index) -> f``: a callable objective, or the built-in ones selected
    by a traced ``index`` into ``(sign V, sign X, eta)`` (one compilation for all three)."""
    if callable(objective):
        return lambda m, sign, index: objective(m)
    return lambda m, sign, index: jnp.stack([sign * m["V"], sign * m["X"], m["eta"]])[index]


def line_search_step(c, *, accept, give_up, first, t_reset, t_short, loss, f, metrics, gnorm,
                     gtol, kept, restarted):
    """The next state of a projected line-search loop (this module's and the profile
    optimiser's, ``_profiles.py``). Where the trial is ``accept``-ed, its ``loss, f, gnorm``,
    metrics and the ``kept`` fields (``{name: trial value}``) replace the state's, and the
    ``restarted`` fields (``{name: (trial value, restart value)}``) take their trial value;
    where the search ``give_up`` (backtracked to nothing), those take their restart value and
    the step resets; otherwise the step shortens to ``t_short``. Done: accepted with
    ``gnorm < gtol``, stuck twice, or a non-finite start."""
    keep = lambda a, b: jnp.where(accept, a, b)  # noqa: E731
    pick = lambda a, r, b: jnp.where(accept, a, jnp.where(give_up, r, b))  # noqa: E731
    new = dict(c)
    for k, v in kept.items():
        new[k] = keep(v, c[k])
    for k, (a, r) in restarted.items():
        new[k] = jax.tree_util.tree_map(pick, a, r, c[k])
    new.update(
        loss=keep(loss, c["loss"]), f=keep(f, c["f"]), gnorm=keep(gnorm, c["gnorm"]),
        t=jnp.where(accept | give_up, t_reset, t_short), it=c["it"] + (accept & ~first),
        evals=c["evals"] + 1, fails=jnp.where(accept, 0, c["fails"] + give_up),
        first=jnp.asarray(False),
        ss_status=keep(jnp.asarray(metrics["status"], jnp.int32), c["ss_status"]),
        metrics={k: keep(jnp.asarray(metrics[k], jnp.float64), c["metrics"][k])
                 for k in ("V", "X", "P", "eta")})
    new["done"] = ((accept & (gnorm < gtol)) | (new["fails"] >= 2)
                   | (first & ~jnp.isfinite(loss)))
    return new


@functools.lru_cache(maxsize=64)
def _build(objective, family, model, n, use_log, memory_size, method="lbfgs"):
    """``(init, run, value_and_grad)`` for one kind of problem; ``run`` is jitted.

    ``run`` advances every start (vmapped) by a ``lax.while_loop`` in which each pass
    evaluates the objective and its gradient at one trial point: the objective is traced
    once, which keeps compilation small. The L-BFGS direction comes from
    ``optax.scale_by_lbfgs``; the step is a projected backtracking line search that accepts on
    the Armijo condition or, where rounding hides the decrease, on the approximate Wolfe
    condition (Hager & Zhang). Everything but the objective (bounds, fixed values, the
    family's constants, starts, tolerances) is a traced argument, so one compilation serves
    them all.
    """
    metrics = _metrics_fn(family, model, n)
    objf = _objective_fn(objective)
    opt = optax.scale_by_lbfgs(memory_size=memory_size)
    c1 = 1e-4
    tiny = float(np.finfo(np.float64).tiny)

    def h_fn(x, args):
        """``log f`` (use_log) or ``f``; -inf where invalid. Aux: ``(f, metrics)``."""
        consts, sign, free, pfix, index, case_id = args
        # fixed parameters enter exactly (not as exp(log p))
        m = metrics(jnp.where(free, jnp.exp(x), pfix), consts, case_id)
        f = jnp.asarray(objf(m, sign, index), jnp.float64)
        h = jnp.log(jnp.maximum(f, tiny)) if use_log else f
        # log f is undefined where f <= 0 (a design that swims backwards): not a flat
        # plateau at log(tiny), where a start would "converge" at once with no gradient
        ok = (m["status"] == 0) & jnp.isfinite(f) & ((f > 0) if use_log else True)
        return jnp.where(ok, h, -jnp.inf), (f, m)

    vg = jax.value_and_grad(h_fn, has_aux=True)

    def held(x, g, lo, hi, free):
        # fixed, or at a bound with the loss gradient g pointing outwards
        return (~free) | ((x <= lo + 1e-12) & (g > 0)) | ((x >= hi - 1e-12) & (g < 0))

    def lbfgs_direction(x, g, st, act, reset):
        """Projected L-BFGS descent direction for the loss gradient ``g``."""
        pg = jnp.where(act, 0.0, g)
        st = jax.tree_util.tree_map(lambda a, b: jnp.where(reset, a, b), opt.init(x), st)
        u, st_new = opt.update(pg, st, x)
        d = jnp.where(act, 0.0, -u)
        # not a descent direction (curvature information lost): restart the memory
        bad = ~(jnp.vdot(d, pg) < 0)
        u0, st0 = opt.update(pg, opt.init(x), x)
        d = jnp.where(bad, jnp.where(act, 0.0, -u0), d)
        st = jax.tree_util.tree_map(lambda a, b: jnp.where(bad, a, b), st0, st_new)
        return d, st

    def newton_direction(g, H, act, steepest):
        """Projected Newton direction ``-|H_ff|^-1 g_f`` on the free, non-held components:
        the exact loss Hessian with its eigenvalues replaced by their magnitudes (floored at
        1e-10 of the largest), which is the Newton step where ``H_ff`` is positive definite
        and a descent direction everywhere; steepest descent when asked (a stalled line
        search) or where the Hessian is not finite."""
        pg = jnp.where(act, 0.0, g)
        both = (~act)[:, None] & (~act)[None, :]
        M = jnp.where(both, H, 0.0) + jnp.diag(jnp.where(act, 1.0, 0.0))
        ok = jnp.all(jnp.isfinite(M))
        lam, V = jnp.linalg.eigh(jnp.where(ok, 0.5 * (M + M.T), jnp.eye(M.shape[0])))
        mag = jnp.abs(lam)
        mag = jnp.maximum(mag, 1e-10 * jnp.maximum(jnp.max(mag), tiny))
        d = -(V @ ((V.T @ pg) / mag))
        d = jnp.where(act, 0.0, d)
        use_sd = steepest | ~ok | ~jnp.all(jnp.isfinite(d)) | ~(jnp.vdot(d, pg) < 0)
        return jnp.where(use_sd, -pg, d)

    def direction(x, g, H, st, act, reset, steepest=False):
        """The descent direction of ``method`` (capped at a factor e^3 per parameter)."""
        if method == "newton":
            d = newton_direction(g, H, act, steepest)
        else:
            d, st = lbfgs_direction(x, g, st, act, reset | steepest)
        # at most a factor e^3 per step in any parameter
        d = d * jnp.minimum(1.0, 3.0 / jnp.maximum(jnp.max(jnp.abs(d)), 1e-300))
        return d, st

    if method == "newton":
        def grad_aux(x, args):
            (h, aux), dh = vg(x, args)
            return dh, (h, aux, dh)

        def evaluate(x, args):
            """``(h, (f, metrics)), dh, Hh``: value, gradient and exact Hessian of ``h``."""
            Hh, (h, aux, dh) = jax.jacfwd(grad_aux, has_aux=True)(x, args)
            return (h, aux), dh, Hh
    else:
        def evaluate(x, args):
            (h, aux), dh = vg(x, args)
            return (h, aux), dh, jnp.zeros((x.shape[0], x.shape[0]))

    def start(x0, free, t0):
        nan = jnp.asarray(jnp.nan)
        return dict(x=x0, loss=jnp.asarray(jnp.inf), f=nan, g=jnp.zeros_like(x0),
                    d=jnp.zeros_like(x0), t=jnp.asarray(t0, jnp.float64), opt=opt.init(x0),
                    H=jnp.zeros((x0.shape[0], x0.shape[0])),
                    act=~free, it=jnp.asarray(0), evals=jnp.asarray(0),
                    gnorm=jnp.asarray(jnp.inf), scale=jnp.asarray(1.0),
                    fails=jnp.asarray(0), done=jnp.asarray(False), first=jnp.asarray(True),
                    ss_status=jnp.asarray(0, jnp.int32),
                    metrics=dict(V=nan, X=nan, P=nan, eta=nan))

    def loop(c, lo, hi, free, args, gtol, t0, stop, max_evals):
        def cond(c):
            return (~c["done"]) & (c["it"] < stop) & (c["evals"] < max_evals)

        def body(c):
            x, g, act, first = c["x"], c["g"], c["act"], c["first"]
            # the first pass evaluates the start itself
            xt = jnp.clip(jnp.where(act | first, x, x + c["t"] * c["d"]), lo, hi)
            (ht, (ft, mt)), dh, Hh = evaluate(xt, args)
            # loss = -h / scale; scale = |f(start)| for a linear objective, else 1
            scale = c["scale"]
            if not use_log:
                scale = jnp.where(first, jnp.where(jnp.abs(ft) > 0, jnp.abs(ft), 1.0), scale)
            lt, gt, Ht = -ht / scale, -dh / scale, -Hh / scale
            s = xt - x
            slope0 = jnp.vdot(jnp.where(act, 0.0, g), s)
            armijo = lt <= c["loss"] + c1 * slope0
            tiny_change = jnp.abs(lt - c["loss"]) <= 1e-13 * (1 + jnp.abs(c["loss"]))
            wolfe_approx = tiny_change & (jnp.vdot(gt, s) <= (1 - 2 * c1) * jnp.abs(slope0))
            accept = first | (jnp.isfinite(lt) & (slope0 < 0) & (armijo | wolfe_approx))
            # stopping measure: || projected d log|f| / d log p ||
            act_t = held(xt, gt, lo, hi, free)
            rel = dh if use_log else dh / jnp.maximum(jnp.abs(ft), 1e-300)
            gnorm_t = jnp.linalg.norm(jnp.where(act_t, 0.0, rel))
            d_t, st_t = direction(xt, gt, Ht, c["opt"], act_t, first | jnp.any(act_t != act))
            t_short = c["t"] * jnp.where(c["t"] * jnp.max(jnp.abs(c["d"])) > 1e-3, 0.25, 0.5)
            # backtracked to nothing: restart the memory along steepest descent; twice: stuck
            give_up = ~accept & (t_short * jnp.max(jnp.abs(c["d"])) < 1e-14)
            d_r, st_r = direction(x, g, c["H"], c["opt"], act, True, steepest=True)
            new = line_search_step(
                c, accept=accept, give_up=give_up, first=first, t_reset=t0, t_short=t_short,
                loss=lt, f=ft, metrics=mt, gnorm=gnorm_t, gtol=gtol,
                kept=dict(x=xt, g=gt, H=Ht, act=act_t),
                restarted=dict(d=(d_t, d_r), opt=(st_t, st_r)))
            new["scale"] = scale
            return new

        return jax.lax.while_loop(cond, body, c)

    @jax.jit
    def run(carry, lo, hi, free, args, gtol, t0, stop, max_evals):
        return jax.vmap(lambda c: loop(c, lo, hi, free, args, gtol, t0, stop, max_evals))(
            carry)

    def init(x0, free, t0):
        return jax.vmap(lambda x: start(x, free, t0))(x0)

    @jax.jit
    def log_hessian(x, args):
        """Hessian of ``log|f|`` in the log-parameters ``x`` (all of them; exact, through the
        implicit-function rule of every order for the full model)."""
        return jax.hessian(lambda y: jnp.log(jnp.abs(h_fn(y, args)[1][0])))(x)

    run.log_hessian = log_hessian
    return init, run, vg


def _sign(family, consts):
    """The sign of the leading-order V at the family's reference design (the swimming
    direction: -1 for case iii, which swims towards its head), with resistive-force theory
    whatever the family's drag model: the direction is the case's, and with cargo-tail
    interaction a design may swim the other way (its V then counts as negative)."""
    q = dict(family.reference)
    q.update(zip(family.constants, consts))
    if getattr(family, "hydrodynamics", Hydrodynamics()).kind != "rft":
        family = dataclasses.replace(family, hydrodynamics=Hydrodynamics())
    V = design_leading_order(family, q)[0]
    return 1.0 if float(V) >= 0 else -1.0


def family_constants(family, constants, gamma, epsilon):
    """``(consts, cvec)``: the family's constants (its defaults, ``constants``, ``gamma`` and
    ``epsilon``; 0 for the leading order) checked, as a dict and as an array in the family's
    order; ``ValueError`` for an unknown name."""
    eps = 0.0 if epsilon is None else epsilon
    consts = dict(family.defaults)
    consts.update(constants or {})
    bad = sorted(set(constants or {}) - set(family.constants) | ({"gamma", "epsilon"}
                                                                 & set(constants or {})))
    if bad:
        raise ValueError(f"constants must be among {', '.join(c for c in family.constants if c not in ('gamma', 'epsilon'))} "
                         f"(gamma and epsilon are arguments of their own); got "
                         f"constants[{bad[0]!r}]")
    consts.update(gamma=gamma, epsilon=eps)
    checked = family.check({**family.reference, **consts})
    consts = {k: checked[k] for k in family.constants}
    return consts, np.array([consts[k] for k in family.constants])


def _starts(start, n_starts, seed, lo, hi, fixed, family=PaperCase("i")):
    PARAMS, START_BOX = family.design, family.start_box
    if start is not None:
        if not isinstance(start, dict):
            raise ValueError(f"start must be a dict of parameter values; got start={start!r}")
        _check_names("start", start, PARAMS)
        cols = {k: np.atleast_1d(np.asarray(v, dtype=float)) for k, v in start.items()}
        n = max(c.size for c in cols.values()) if cols else 1
        x0 = np.empty((n, len(PARAMS)))
        for j, name in enumerate(PARAMS):
            if name in cols:
                v = cols[name]
                if not (np.all(np.isfinite(v)) and np.all(v > 0)):
                    raise ValueError(f"start values must be positive and finite; got "
                                     f"start[{name!r}]={start[name]!r}")
                x0[:, j] = np.log(np.broadcast_to(v, (n,)))
            else:
                x0[:, j] = 0.5 * (np.log(lo[j]) + np.log(hi[j]))
                if name in START_BOX:
                    a, b = np.log(START_BOX[name])
                    x0[:, j] = np.clip(0.5 * (a + b), np.log(lo[j]), np.log(hi[j]))
        return x0
    n = int(n_starts)
    if n < 1:
        raise ValueError(f"n_starts must be a positive integer; got n_starts={n_starts!r}")
    rng = np.random.default_rng(seed)
    x0 = np.empty((n, len(PARAMS)))
    for j, name in enumerate(PARAMS):
        a, b = np.log(START_BOX[name])
        la, lb = np.log(lo[j]), np.log(hi[j])
        a, b = max(a, la), min(b, lb)
        if a > b:  # start box and bounds disjoint: use the bounds
            a, b = la, lb
        x0[:, j] = rng.uniform(a, b, n)
    return x0


def optimize(objective="V", case="i", *, model="leading-order", epsilon=None, gamma=3.0,
             fix=None, bounds=None, start=None, n_starts=None, seed=0, learning_rate=None,
             max_iterations=None, gtol=1e-8, memory_size=None, log_objective=None,
             progress: bool | Callable | None = None, links=None,
             constants=None, tolerance: bool = False, method: str = "lbfgs",
             throw: bool = True, free=None, bounds_ratio=None, waveform=None,
             constraint=None, actuation=None, parity=None):
    """Maximise a performance measure over the design of a model family.

    The paper's swimmer (``case`` ``'i'``, ``'ii'``, ``'iii'``) has the design
    ``(omega, alpha, delta)``; the ``links``-link filament (``links=N``, or
    ``case=Filament(N)``) has ``(sp, mn, delta)`` with the constants ``mh``, ``kappa0``
    (``constants={'mh': .., 'kappa0': ..}``, defaults 0 and 2), ``gamma`` and ``epsilon``.
    The result's design is ``res.design`` (also ``res.omega``, ``res.sp``, ... by name).

    **Arguments:**

    - ``objective``: ``'V'`` (mean speed), ``'X'`` (displacement per cycle), ``'eta'``
      (efficiency ``V**2/P``), or a callable ``f(m) -> scalar`` of the dict ``m`` with keys
      ``V, X, P, eta, omega, alpha, delta, gamma, epsilon`` (jax scalars), written with
      ``jax.numpy`` so that it differentiates; it is *maximised* (return ``-g`` to minimise
      ``g``). Direction convention: ``'V'`` and ``'X'`` maximise the magnitude in the
      swimming direction, ``sign * V`` with ``sign`` the sign of ``V`` at the reference
      design ``(omega, alpha, delta) = (0.5, 10, 2)`` of the case (-1 in case iii, which swims
      towards its head); the returned ``V, X`` keep their sign. Callables get no sign.
    - ``case``: ``'i'``, ``'ii'`` or ``'iii'``.
    - ``model``: ``'leading-order'`` (``epsilon**2`` coefficients; ``epsilon`` must be None) or
      ``'full'`` (the nonlinear steady state at ``epsilon``, required).
    - ``gamma``: tail slenderness (default 3).
    - ``fix``: ``{name: value}`` parameters held fixed, e.g. ``{'alpha': 10.88}``.
    - ``bounds``: ``{name: (lo, hi)}`` in natural units (default :data:`DEFAULT_BOUNDS`),
      enforced by projection (clipping ``log p``).
    - ``start``: ``{name: value or array}`` starting points (overrides ``n_starts``);
      missing names take the centre of :data:`START_BOX`. Default: ``n_starts`` (8) points drawn
      log-uniformly (``seed``) from :data:`START_BOX` intersected with the bounds.
    - ``learning_rate``: the first trial step of each line search, as a multiple of the L-BFGS
      direction (default 1; steps are also capped at a factor ``e**3`` per parameter);
      ``memory_size``: L-BFGS memory (default 10; 60 for a profile optimisation).
    - ``max_iterations``: L-BFGS iterations per start at most (default 300; 500 for a
      profile optimisation).
    - ``gtol``: **stopping rule**: a start has converged when the Euclidean norm of the
      projected gradient of ``log|f|`` with respect to the free log-parameters,
      ``|| P(d log|f| / d log p) ||_2``, is below ``gtol`` (default 1e-8). ``P`` zeroes fixed
      parameters and those held at a bound by an outward gradient. The optimum's error in
      ``log p`` is about ``gtol`` divided by the curvature of ``log f`` there (1e-8 to 1e-7
      on flat peaks); pass a smaller ``gtol`` (down to ~1e-12 for the leading order) for more.
    - ``log_objective``: minimise ``-log f`` (True; the default for the built-in objectives,
      which are positive after the sign) or ``-f / |f(start)|`` (False; the default for
      callables, which may change sign).
    - ``progress``: True for a progress line on stderr, or a callable
      ``(iteration, n_converged, n_starts, best_value)``.
    - ``tolerance``: also compute the exact Hessian of ``log|f|`` in the free log-parameters
      at the optimum and the design tolerances from it (``hessian``, ``tolerance``,
      ``principal`` of the result). Off by default: the Hessian's compilation is slow; on 2
      CPU cores a 4-start case (i) speed optimisation with it took 40 s in all (full model,
      eps 0.4) and 114 s (leading order, where it is a fourth-order expansion).

    - ``method``: ``'lbfgs'`` (default) or ``'newton'``: a projected Newton method on the
      exact Hessian of the loss (see below).
    - ``throw``: ``True`` (default, as in optimistix): raise ``RuntimeError`` (with the
      result at ``err.result``) when the returned start did not converge, the message saying
      why; ``False``: return it with ``converged=False`` and its ``status``/``reason``.

    - ``free``, ``bounds_ratio``: **profile optimisation** of the ``links``-link filament:
      ``free`` names per-link profiles among ``'stiffness'``, ``'magnetisation'`` and
      ``'attachment'`` (a tuple, or a comma-separated string); ``fix`` then gives the uniform
      filament ``{'sp', 'mn', 'delta'}`` (defaults 3, 2, 10) and ``constants`` its ``mh``,
      ``kappa0``; ``bounds_ratio = (lo, hi)`` bounds every ratio to the uniform value
      (default ``(0.1, 10)``). The magnetic moment and the interior joints' total compliance
      are kept exactly; one start (the uniform filament) by default. Returns a
      :class:`~jaxswim.ProfileResult`; see :func:`jaxswim.optimize_profiles`.
      ``bounds``, ``start``, ``learning_rate``, ``log_objective``, ``tolerance`` and
      ``method='newton'`` do not apply there.

    - ``waveform``, ``constraint``, ``actuation``, ``parity``: **waveform optimisation**:
      ``waveform=K`` frees the ``2K`` Fourier coefficients of the field's shape (with the
      body parameters not in ``fix``), under ``constraint='peak'`` (``max|psi| <=
      epsilon``, the default) or ``'rms'``, in ``actuation='direction'`` (default) or
      ``'coils'``, with ``parity='all'`` harmonics (default) or ``'odd'`` ones. Returns a
      :class:`~jaxswim.WaveformResult` with the best sinusoid under the same constraint and
      ``gain``; see :func:`jaxswim.optimize_waveform` (SLSQP with exact gradients).
      ``n_starts`` (default 4), ``start``, ``max_iterations`` apply; ``learning_rate``,
      ``gtol``, ``memory_size``, ``log_objective``, ``tolerance``, ``method`` do not.

    **Returns:** an :class:`OptimizeResult`. The best (largest objective) converged start is
    returned; if none converged, the best start with ``converged=False`` (``throw=False``). When the optimum
    lies on a bound, ``at_bound``, ``bound_gain``, ``ascent_direction``, ``supremum`` and
    ``note`` say where the objective would keep increasing (e.g. case i's ``eta`` has no
    interior maximum: it rises as ``omega, alpha -> 0`` at a fixed ratio).
    """
    _config.ensure_x64()
    if waveform is not None:
        return _waveform_optimize(
            objective, case, links=links, waveform=waveform, constraint=constraint,
            actuation=actuation, parity=parity, model=model, epsilon=epsilon, gamma=gamma,
            fix=fix, bounds=bounds, constants=constants, start=start, n_starts=n_starts,
            seed=seed, max_iterations=max_iterations, progress=progress, throw=throw,
            not_applicable=dict(free=(free, None), bounds_ratio=(bounds_ratio, None),
                                learning_rate=(learning_rate, None),
                                memory_size=(memory_size, None),
                                log_objective=(log_objective, None),
                                tolerance=(tolerance, False), method=(method, "lbfgs"),
                                gtol=(gtol, 1e-8)))
    for name, value in (("constraint", constraint), ("actuation", actuation),
                        ("parity", parity)):
        if value is not None:
            raise ValueError(f"{name} applies to a waveform optimisation only (pass "
                             f"waveform=K); got {name}={value!r}")
    if free is not None or bounds_ratio is not None:
        return _profile_optimize(
            objective, case, model=model, epsilon=epsilon, gamma=gamma, fix=fix,
            bounds=bounds, start=start, n_starts=n_starts, seed=seed,
            learning_rate=learning_rate, max_iterations=max_iterations, gtol=gtol,
            memory_size=memory_size, log_objective=log_objective, progress=progress,
            links=links, constants=constants, tolerance=tolerance, method=method,
            throw=throw, free=free, bounds_ratio=bounds_ratio)
    n_starts = 8 if n_starts is None else n_starts
    max_iterations = 300 if max_iterations is None else max_iterations
    memory_size = 10 if memory_size is None else memory_size
    if links is not None:
        if not (isinstance(case, str) and case == "i"):
            raise ValueError(f"give either links or case, not both; got links={links!r}, "
                             f"case={case!r}")
        family = Filament(links)
    else:
        family = as_family(case)
    PARAMS = family.design
    case = family.case if isinstance(family, PaperCase) else None
    if model not in MODELS:
        raise ValueError(f"model must be one of {', '.join(MODELS)}; got model={model!r}")
    if callable(objective):
        name = getattr(objective, "__name__", "callable")
    elif objective in OBJECTIVES:
        name = objective
    else:
        raise ValueError(f"objective must be one of {', '.join(OBJECTIVES)} or a callable; "
                         f"got objective={objective!r}")
    gamma = _positive_finite("gamma", gamma)
    epsilon, n = check_model(model, epsilon)
    for k, v in (("max_iterations", max_iterations), ("memory_size", memory_size)):
        if int(v) != v or int(v) < 1:
            raise ValueError(f"{k} must be a positive integer; got {k}={v!r}")
    gtol = _positive_finite("gtol", gtol)
    if learning_rate is not None:
        learning_rate = _positive_finite("learning_rate", learning_rate)
    for k, v in (("fix", fix), ("bounds", bounds), ("constants", constants)):
        if v is not None and not isinstance(v, dict):
            raise ValueError(f"{k} must be a dict; got {k}={v!r}")
    fixed, lo, hi, user = _resolve_bounds(dict(fix or {}), dict(bounds or {}), family)
    for k, v in (("tolerance", tolerance), ("throw", throw)):
        if not isinstance(v, bool):
            raise ValueError(f"{k} must be True or False; got {k}={v!r}")
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}; got method={method!r}")
    use_log = (not callable(objective)) if log_objective is None else bool(log_objective)
    free = np.array([p not in fixed for p in PARAMS])
    if not free.any():  # said at once, before anything is traced or compiled
        raise ValueError(f"nothing to optimise: every parameter is fixed "
                         f"({', '.join(f'{p}={fixed[p]:g}' for p in PARAMS)}); free one, or "
                         "use 'jaxswim simulate' / js.steady_state for a single design")
    x0 = _starts(start, n_starts, seed, lo, hi, fixed, family)
    llo, lhi = np.log(lo), np.log(hi)
    consts, cvec = family_constants(family, constants, gamma, epsilon)
    sign = _sign(family, cvec)

    # one compilation for the built-in objectives and for the paper's three cases
    key = objective if callable(objective) else "built-in"
    fam_key = (PaperCase("i", family.hydrodynamics) if isinstance(family, PaperCase)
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
    carry = solve(run, init(jnp.asarray(x0), jfree, t0), (jlo, jhi, jfree, args, gtol, t0),
                   int(max_iterations), max_evals, progress_fn(progress))

    xs = np.asarray(carry["x"])
    fs, gn, conv, codes, best = pick_start(carry, gtol, name)
    x = xs[best]
    g = np.asarray(carry["g"][best])  # gradient of the loss
    f = fs[best]
    m = {k: float(v[best]) for k, v in carry["metrics"].items()}
    p = np.where(free, np.exp(x), pfix)

    # bounds reached, and the direction the objective keeps increasing in
    at_lo = free & (np.abs(x - llo) < _AT_BOUND_TOL)
    at_hi = free & (np.abs(x - lhi) < _AT_BOUND_TOL)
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
        status=RESULTS.name(codes[best]), reason=RESULTS.message(codes[best]), method=method)
    if throw and not result.converged:
        raise_unconverged(result, gtol)
    return result


def raise_unconverged(result, gtol):
    """Raise the ``RuntimeError`` of a ``throw=True`` optimisation whose returned start did
    not converge, with the result at ``err.result``."""
    err = RuntimeError(
        f"optimize did not converge: {result.reason} (status {result.status}; best start: "
        f"|grad| = {result.grad_norm:.2e} > gtol = {gtol:g} after {result.iterations} "
        f"iterations); pass throw=False to get the result (also at err.result)")
    err.result = result
    raise err


def pick_start(carry, gtol, name):
    """``(f, grad_norm, converged, codes, best)`` of a finished multi-start loop: per-start
    values, projected gradient norms, convergence and :class:`RESULTS` codes, and the index
    of the best converged start (the best finite one if none converged);
    ``RuntimeError`` if every start failed."""
    fs = np.asarray(carry["f"], dtype=float)
    gn = np.asarray(carry["gnorm"], dtype=float)
    conv = np.asarray(carry["done"]) & (gn < gtol) & np.isfinite(np.asarray(carry["loss"]))
    codes = _start_status(carry, conv)
    cand = np.where(conv)[0] if conv.any() else np.where(np.isfinite(fs))[0]
    if cand.size == 0:
        raise RuntimeError(f"every start failed (non-finite objective); objective={name!r}")
    return fs, gn, conv, codes, int(cand[np.argmax(fs[cand])])


def _profile_optimize(objective, case, *, links, free, bounds_ratio, bounds, start,
                      learning_rate, log_objective, tolerance, method, n_starts,
                      max_iterations, memory_size, **kw):
    """``optimize`` with ``free`` profiles: check what does not apply, then
    :func:`~jaxswim._profiles.optimize_profiles`."""
    from ._profiles import optimize_profiles

    if isinstance(case, Filament):
        links, case = case.links, "i"
    if links is None or not (isinstance(case, str) and case == "i"):
        raise ValueError("a profile optimisation needs a filament: pass links=N (and no "
                         f"case); got links={links!r}, case={case!r}")
    if free is None:
        raise ValueError(f"bounds_ratio applies to profile optimisation only: pass free=; got "
                         f"bounds_ratio={bounds_ratio!r}")
    for name, value, default in (("bounds", bounds, None), ("start", start, None),
                                 ("learning_rate", learning_rate, None),
                                 ("log_objective", log_objective, None),
                                 ("tolerance", tolerance, False), ("method", method, "lbfgs")):
        if value != default:
            raise ValueError(f"{name} does not apply to a profile optimisation (use "
                             f"bounds_ratio for the bounds); got {name}={value!r}")
    given = dict(bounds_ratio=bounds_ratio, n_starts=n_starts, max_iterations=max_iterations,
                 memory_size=memory_size)  # None: optimize_profiles's own default
    return optimize_profiles(objective, links, free=free, **kw,
                             **{k: v for k, v in given.items() if v is not None})


def _waveform_optimize(objective, case, *, waveform, constraint, actuation, parity,
                       n_starts, max_iterations, not_applicable, **kw):
    """``optimize`` with ``waveform=K``: check what does not apply, then
    :func:`~jaxswim._waveforms.optimize_waveform`."""
    from ._waveforms import optimize_waveform

    for name, (value, default) in not_applicable.items():
        if value != default:
            raise ValueError(f"{name} does not apply to a waveform optimisation; got "
                             f"{name}={value!r}")
    if callable(objective):
        raise ValueError("a waveform optimisation takes objective 'V', 'X' or 'eta'; got a "
                         "callable")
    given = dict(constraint=constraint, actuation=actuation, parity=parity,
                 n_starts=n_starts, max_iterations=max_iterations)
    return optimize_waveform(objective, case, harmonics=waveform, **kw,
                             **{k: v for k, v in given.items() if v is not None})


def _start_status(carry, conv):
    """The :class:`RESULTS` code of each start: converged; else the steady state's own
    failure where it failed; else a start whose objective is not positive (its logarithm
    undefined), non-finite, a stalled line search, or the iteration limit."""
    ss = np.asarray(carry["ss_status"])
    finite = np.isfinite(np.asarray(carry["loss"]))
    f = np.asarray(carry["f"], dtype=float)
    nonpositive = ~finite & np.isfinite(f) & (f <= 0)  # only a log objective refuses f <= 0
    stalled = np.asarray(carry["fails"]) >= 2
    return np.select(
        [conv, ss != 0, nonpositive, ~finite, stalled],
        [RESULTS.successful, ss, RESULTS.nonpositive, RESULTS.nonfinite,
         RESULTS.line_search_failed], RESULTS.max_iterations).astype(int)


#: the objective's relative loss that defines a design tolerance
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


def solve(run, carry, args, max_iterations, max_evals, report, record=None):
    """Run the jitted loop ``run(carry, *args, stop, max_evals)`` (this module's and the
    profile optimiser's) up to ``max_iterations``: at once, or in chunks of 25 iterations when
    reporting progress, or of 1 when ``record(carry)`` is to see every iteration."""
    chunk = (1 if record is not None else max_iterations if report is None
             else max(1, min(25, max_iterations)))
    done_it = 0
    while done_it < max_iterations:
        done_it = min(max_iterations, done_it + chunk)
        carry = run(carry, *args, done_it, max_evals)
        if record is not None:
            record(carry)
        if report is not None:
            f = np.asarray(carry["f"])
            report(done_it, int(np.sum(carry["done"])), f.size,
                   float(np.nanmax(f)) if np.any(np.isfinite(f)) else math.nan)
        if bool(np.all(np.asarray(carry["done"]) | (np.asarray(carry["evals"]) >= max_evals))):
            break
    if report is not None:
        report(None, None, None, None)
    return carry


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
    jfree = jnp.asarray(free)
    c = solve(run, init(x0, jfree, t0), (jnp.asarray(lo), jnp.asarray(hi), jfree, args, gtol,
                                        t0), max_iterations, 20 * max_iterations, None)
    d = np.asarray(c["x"][0]) - x
    norm = np.linalg.norm(d)
    if not (np.isfinite(norm) and norm > 0):
        return None  # the relaxed problem did not move: no direction can be given
    d = d / norm
    return {PARAMS[j]: float(d[j]) for j in range(len(PARAMS))}


def progress_fn(progress, label="optimize"):
    """``None``, a wrapper of a user's callable, or a progress line on stderr."""
    if progress is None or progress is False:
        return None
    if callable(progress):
        def call(it, nconv, n, best):
            if it is not None:
                progress(it, nconv, n, best)
        return call

    def line(it, nconv, n, best):
        if it is None:
            print(file=sys.stderr)
        else:
            print(f"\r{label}: iteration {it}, {nconv}/{n} starts converged, best "
                  f"{best:.6g}", end="", file=sys.stderr, flush=True)
    return line


# ------------------------------------------------------------------------------- Table I
#: Table I of the paper, case (i) column as printed (cases ii and iii are withheld).
TABLE1_PAPER = {
    ("i", "V", "delta"): (1.7016, "text: 1.7016; Table: 1.7"), ("i", "V", "alpha"): (10.88, ""),
    ("i", "V", "omega"): (0.57, "text: 0.5713"), ("i", "V", "value"): (3.1e-3, ""),
    ("i", "X", "delta"): (3.018, ""), ("i", "X", "omega"): (0.06826, ""),
    ("i", "X", "value"): (125.5e-3, ""),
    ("i", "eta", "delta"): (2.15, ""), ("i", "eta", "alpha"): (0.0019, ""),
    ("i", "eta", "omega"): (5e-5, ""), ("i", "eta", "value"): (1.1454e-4, ""),
}


def eta_supremum(case="i", gamma=3.0, floors=(1e-6, 1e-7)):
    """Estimate the supremum of the leading-order ``eta`` of ``case`` (approached as
    ``omega, alpha -> 0`` at a fixed ratio): the bound-limited optimum with the lower bounds
    of omega and alpha at each floor, extrapolated linearly in the floor (the deficit is
    linear in it). Returns ``(estimate, [OptimizeResult per floor])``."""
    res = [optimize("eta", case, gamma=gamma, throw=False,
                    bounds={"omega": (fl, 1e3), "alpha": (fl, 1e4)}) for fl in floors]
    (s1, f1), (s2, f2) = [(fl, r.eta) for fl, r in zip(floors[-2:], res[-2:])]
    return f2 + (f2 - f1) * s2 / (s1 - s2), res


def table1(gamma=3.0, progress=None):
    """The nine optima of Table I (leading order), beside the paper's printed case (i).

    For each case: ``V`` with ``omega, alpha, delta`` free; ``X`` at ``alpha = alpha_v`` of
    that case with ``omega, delta`` free; ``eta`` with all free (which has only a supremum:
    its optimum is at the lower bound of ``omega``, and a supremum row extrapolates the
    limit). Returns a list of row dicts: ``case, objective, quantity, model, paper,
    rel_diff, note``.
    """
    rows = []

    def add(case, obj, q, value, note=""):
        paper, pnote = TABLE1_PAPER.get((case, obj, q), (None, ""))
        rel = None if paper is None else (abs(value) - paper) / paper
        rows.append(dict(case=case, objective=obj, quantity=q, model=float(value),
                         paper="withheld" if case != "i" else (paper if paper is not None
                                                               else ""),
                         rel_diff=rel, note="; ".join(t for t in (pnote, note) if t)))

    for case in ("i", "ii", "iii"):
        if progress:
            progress(f"case ({case}): V")
        rv = optimize("V", case, gamma=gamma, throw=False)
        for q in ("delta", "alpha", "omega"):
            add(case, "V", q, getattr(rv, q))
        add(case, "V", "value", rv.V, "" if rv.converged else "NOT CONVERGED")
        if progress:
            progress(f"case ({case}): X at alpha_v")
        rx = optimize("X", case, gamma=gamma, fix={"alpha": rv.alpha}, throw=False)
        for q in ("delta", "omega"):
            add(case, "X", q, getattr(rx, q))
        add(case, "X", "value", rx.X, f"at alpha = alpha_v = {rv.alpha:.6g}"
            + ("" if rx.converged else "; NOT CONVERGED"))
        if progress:
            progress(f"case ({case}): eta")
        re_ = optimize("eta", case, gamma=gamma, throw=False)
        sup_note = ("no interior maximum: eta increases as omega, alpha -> 0 at a fixed "
                    "ratio; this is the best point within the default bounds "
                    f"(at the bound of {', '.join(re_.at_bound)})") if re_.supremum else ""
        for q in ("delta", "alpha", "omega"):
            add(case, "eta", q, getattr(re_, q), sup_note if q == "omega" else "")
        add(case, "eta", "value", re_.eta, sup_note)
        if re_.supremum:
            sup, _ = eta_supremum(case, gamma)
            add(case, "eta", "supremum", sup, "limit omega, alpha -> 0 (extrapolated from "
                "lower bounds 1e-6, 1e-7)" + ("; the paper's optimum is a point below this "
                                              "supremum, not a maximum" if case == "i" else ""))
            if case == "i":
                rows[-1]["paper"] = TABLE1_PAPER[("i", "eta", "value")][0]
                rows[-1]["rel_diff"] = (sup - rows[-1]["paper"]) / rows[-1]["paper"]
                at_paper = float(_cf.efficiency(5e-5, 0.0019, 2.15, gamma))
                add(case, "eta", "at paper's point", at_paper,
                    f"closed form at (5e-5, 0.0019, 2.15); {(at_paper / sup - 1):+.2e} "
                    "relative to the supremum")
                rows[-1]["paper"] = TABLE1_PAPER[("i", "eta", "value")][0]
                rows[-1]["rel_diff"] = (at_paper - rows[-1]["paper"]) / rows[-1]["paper"]
    return rows


def write_table1(rows, path):
    """Write the rows of :func:`table1` to the CSV file ``path`` (atomically)."""
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["case", "objective", "quantity", "model", "paper", "rel_diff", "note"])
        for r in rows:
            w.writerow([r["case"], r["objective"], r["quantity"], repr(r["model"]),
                        r["paper"] if isinstance(r["paper"], str) else repr(r["paper"]),
                        "" if r["rel_diff"] is None else repr(r["rel_diff"]), r["note"]])
    os.replace(tmp, path)
