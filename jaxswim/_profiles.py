"""Designing a flexible tail: per-link stiffness and magnetisation profiles of a filament.

The uniform filament (:meth:`Chain.filament`: ``N`` links, joints ``k_j = A / l``, moments
``h_j = m l``, base spring ``k_0 = kappa0 A / l``) is the starting point. The design
variables are the logarithms of ratios to it:

- ``"magnetisation"``: ``h_j = m l exp(y_j)``, ``j = 1..N`` (``N`` variables);
- ``"stiffness"``: ``k_j = (A / l) exp(y_j)`` for the interior joints ``j = 1..N-1``
  (``N - 1`` variables; the attachment ``k_0`` stays as given);
- ``"attachment"``: ``k_0 = kappa0 (A / l) exp(y_0)`` (one variable, no budget).

The constraints of a fabricated tail hold exactly at every iterate (``docs/theory/optimisation.md``,
"Profile optimisation"):

- the magnetic budget ``sum_j h_j = m L``, i.e. ``sum_j exp(y_j) = N``;
- the total compliance ``sum_{j=1}^{N-1} 1/k_j`` of the uniform filament, i.e.
  ``sum_j exp(-y_j) = N - 1``;
- every ratio within ``[lo, hi]`` (``bounds_ratio``, default ``(0.1, 10)``).

Method: projected L-BFGS in ``y``. A trial point is mapped onto the feasible set by the
exact Kullback-Leibler projection of each budget group: a common shift in log space, then
clipping to the bounds, ``z_j = clip(z_j - tau, a, b)`` with ``z = +-y`` and ``tau`` chosen
so that the budget holds (bisection for the active set, then ``tau`` in closed form). The
gradient is projected onto the tangent space of the budgets, with the components held at a
bound (by their multiplier-corrected gradient pointing outwards) removed; the L-BFGS
direction is projected the same way. Convergence: the norm of that projected gradient of
``log f`` below ``gtol``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
import optax

from . import _config
from ._chain import Chain, check_links, filament_chain
from ._collocation import Collocation, collocation_steady_state
from ._design import Filament
from ._leading_order import leading_order
from ._metrics import RESULTS
from ._optimize import (check_model, line_search_step, pick_start, progress_fn,
                        raise_unconverged, solve)

#: the profiles an optimiser may free, in the order of the design vector
PROFILES = ("magnetisation", "stiffness", "attachment")
OBJECTIVES = ("V", "X", "eta")
DEFAULT_RATIO = (0.1, 10.0)
#: the uniform filament the profiles redistribute (``optimize``'s ``fix`` may change them)
UNIFORM = ("sp", "mn", "delta")
_CONSTS = ("sp", "mn", "delta", "mh", "kappa0", "gamma", "epsilon")
_AT_BOUND_TOL = 1e-9
#: how a profile's entries are named: h_1..h_N (links), k_1..k_{N-1} (joints), k_0
_ENTRY = {"magnetisation": ("h", 1), "stiffness": ("k", 1), "attachment": ("k", 0)}


# --------------------------------------------------------------------------- structure
@dataclasses.dataclass(frozen=True)
class _Group:
    name: str      # a PROFILES entry
    start: int     # first index in y
    size: int
    sigma: float   # budget sum_j exp(sigma y_j) = count; 0: no budget
    count: float


def _groups(links: int, free: tuple) -> tuple:
    out, at = [], 0
    for name in PROFILES:
        if name not in free:
            continue
        if name == "magnetisation":
            g = _Group(name, at, links, 1.0, float(links))
        elif name == "stiffness":
            g = _Group(name, at, links - 1, -1.0, float(links - 1))
        else:
            g = _Group(name, at, 1, 0.0, 0.0)
        out.append(g)
        at += g.size
    return tuple(out)


def check_free(free, links: int) -> tuple:
    """``free`` as a tuple of :data:`PROFILES` names, or ``ValueError`` naming the problem
    (an unknown name, a repeated one, or ``links`` too small for the profile)."""
    if isinstance(free, str):
        free = tuple(s.strip() for s in free.split(",") if s.strip())
    try:
        free = tuple(free)
    except TypeError:
        raise ValueError(f"free must be profile names among {', '.join(PROFILES)}; got "
                         f"free={free!r}") from None
    if not free:
        raise ValueError(f"free must name at least one profile among {', '.join(PROFILES)}; "
                         f"got free={free!r}")
    for name in free:
        if name not in PROFILES:
            raise ValueError(f"unknown profile {name!r}: choose among {', '.join(PROFILES)}; "
                             f"got free={free!r}")
    if len(set(free)) != len(free):
        raise ValueError(f"free names a profile twice; got free={free!r}")
    if "magnetisation" in free and links < 2:
        raise ValueError("a magnetisation profile needs at least 2 links (the budget "
                         f"sum h_j = m L fixes a single link); got links={links}")
    if "stiffness" in free and links < 3:
        raise ValueError("a stiffness profile needs at least 3 links (2 interior joints: the "
                         f"compliance budget fixes a single one); got links={links}")
    return tuple(p for p in PROFILES if p in free)


def check_ratio(bounds_ratio) -> tuple:
    """``(lo, hi)`` with ``0 < lo <= 1 <= hi`` finite, or ``ValueError``."""
    try:
        lo, hi = (float(v) for v in bounds_ratio)
    except (TypeError, ValueError):
        raise ValueError("bounds_ratio must be a pair (lo, hi) of numbers; got "
                         f"bounds_ratio={bounds_ratio!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo > 0 and hi > 0):
        raise ValueError(f"bounds_ratio must be positive and finite; got bounds_ratio="
                         f"{bounds_ratio!r}")
    if lo > hi:
        raise ValueError(f"bounds_ratio must have lo <= hi; got bounds_ratio={bounds_ratio!r}")
    if not (lo <= 1.0 <= hi):
        raise ValueError("bounds_ratio must contain 1 (the uniform filament must be feasible); "
                         f"got bounds_ratio={bounds_ratio!r}")
    return lo, hi


# -------------------------------------------------------------------------- the model
def profile_chain(links: int, groups: tuple, y, consts) -> Chain:
    """The filament of constants ``consts`` (``sp, mn, delta, mh, kappa0, gamma, epsilon``)
    with the profiles ``y`` of ``groups`` applied (pure jax; traced values allowed)."""
    c = dict(zip(_CONSTS, consts))
    base = filament_chain(links, c["sp"], c["mn"], c["delta"], c["mh"], c["kappa0"],
                          c["gamma"], c["epsilon"])
    k, h = base.k, base.h
    for g in groups:
        e = jnp.exp(y[g.start:g.start + g.size])
        if g.name == "magnetisation":
            h = h * e
        elif g.name == "stiffness":
            k = k.at[1:].multiply(e)
        else:
            k = k.at[0].multiply(e[0])
    return Chain(r=base.r, l=base.l, k=k, h=h, h_head=base.h_head, gamma=base.gamma,
                 mu=base.mu, B0=base.B0, omega=base.omega, epsilon=base.epsilon)


def profiles_of(links: int, groups: tuple, y, kappa0) -> dict:
    """``{"k": (N,), "h": (N,)}`` in filament units (``k_j`` in ``A / l``, ``h_j`` in ``m l``)."""
    k = np.ones(links)
    k[0] = kappa0
    h = np.ones(links)
    for g in groups:
        e = np.exp(np.asarray(y[g.start:g.start + g.size], float))
        if g.name == "magnetisation":
            h = h * e
        elif g.name == "stiffness":
            k[1:] = k[1:] * e
        else:
            k[0] = k[0] * e[0]
    return {"k": k, "h": h}


def _metrics_fn(links, groups, model, n):
    config = Collocation(n=max(int(n), 2))

    def metrics(y, consts):
        ch = profile_chain(links, groups, y, consts)
        if model == "leading-order":
            lo = leading_order(ch)
            return dict(V=lo.V, X=lo.X, P=lo.P, eta=lo.eta,
                        status=jnp.asarray(0, jnp.int32))
        ss = collocation_steady_state(ch, config, throw=False)
        return dict(V=ss.V, X=ss.X, P=ss.P, eta=ss.eta, status=ss.status)
    return metrics


# ---------------------------------------------------------------------- the feasible set
def project(y, groups, lo, hi, fixed=None):
    """The feasible point nearest ``y`` in Kullback-Leibler divergence of each budget group
    (``docs/theory/optimisation.md``, "Profile optimisation"): per group, ``y -> clip(y - sigma tau)``
    with ``tau`` such that ``sum exp(sigma y) = count``; groups without a budget are clipped.
    ``lo, hi``: the ratio bounds (may be traced). ``fixed`` (bool, like ``y``): components
    left as they are (the optimiser's held ones, at their bounds); the others absorb the
    budget. Pure jax."""
    la, lb = jnp.log(lo), jnp.log(hi)
    fixed = jnp.zeros(y.shape, bool) if fixed is None else fixed
    out = y
    for g in groups:
        sl = slice(g.start, g.start + g.size)
        fx = fixed[sl]
        if g.sigma == 0:
            out = out.at[sl].set(jnp.where(fx, y[sl], jnp.clip(y[sl], la, lb)))
            continue
        z = g.sigma * y[sl]
        a, b = (la, lb) if g.sigma > 0 else (-lb, -la)
        count = g.count - jnp.sum(jnp.where(fx, jnp.exp(z), 0.0))

        def excess(tau, z=z, a=a, b=b, count=count, fx=fx):
            return jnp.sum(jnp.where(fx, 0.0, jnp.exp(jnp.clip(z - tau, a, b)))) - count

        def bisect(_, ab, excess=excess):
            t0, t1 = ab
            mid = 0.5 * (t0 + t1)
            pos = excess(mid) > 0
            return jnp.where(pos, mid, t0), jnp.where(pos, t1, mid)

        zmin = jnp.min(jnp.where(fx, jnp.inf, z))
        zmax = jnp.max(jnp.where(fx, -jnp.inf, z))
        bracket = (jnp.where(jnp.all(fx), 0.0, zmin - b), jnp.where(jnp.all(fx), 0.0, zmax - a))
        t0, t1 = jax.lax.fori_loop(0, 200, bisect, bracket)
        tau = 0.5 * (t0 + t1)
        # the active set at tau, then tau in closed form on it (exact to rounding)
        zt = z - tau
        at_a, at_b = ~fx & (zt <= a), ~fx & (zt >= b)
        inner = ~(at_a | at_b | fx)
        rest = count - jnp.sum(at_a) * jnp.exp(a) - jnp.sum(at_b) * jnp.exp(b)
        ok = jnp.any(inner) & (rest > 0)
        lse = jax.scipy.special.logsumexp(jnp.where(inner, z, -jnp.inf))
        tau = jnp.where(ok, lse - jnp.log(jnp.where(ok, rest, 1.0)), tau)
        out = out.at[sl].set(jnp.where(fx, y[sl], g.sigma * jnp.clip(z - tau, a, b)))
    return out


_project_batch = jax.jit(jax.vmap(project, in_axes=(0, None, None, None)), static_argnums=1)


def _normal_part(v, y, held, groups):
    """``lam nu`` per budget group: ``nu = sigma exp(sigma y)`` the budget's normal and
    ``lam`` the least-squares fit of ``v`` by it over the components not ``held``."""
    out = jnp.zeros_like(v)
    for g in groups:
        if g.sigma == 0:
            continue
        sl = slice(g.start, g.start + g.size)
        nu = g.sigma * jnp.exp(g.sigma * y[sl])
        nuf = jnp.where(held[sl], 0.0, nu)
        nn = jnp.vdot(nuf, nuf)
        lam = jnp.where(nn > 0, jnp.vdot(v[sl], nuf) / jnp.where(nn > 0, nn, 1.0), 0.0)
        out = out.at[sl].set(lam * nu)
    return out


def _tangent(v, y, held, groups):
    """``v`` projected onto the tangent space of the budgets with the ``held`` components
    fixed: zero there, the budget normal's component removed elsewhere."""
    return jnp.where(held, 0.0, v - _normal_part(v, y, held, groups))


def _held(y, g, groups, la, lb):
    """Components at a bound whose multiplier-corrected loss gradient ``g - lam nu`` points
    outwards, the multipliers fitted on the components off the bounds."""
    low, high = y <= la + 1e-12, y >= lb - 1e-12
    corr = g - _normal_part(g, y, low | high, groups)
    return (low & (corr > 0)) | (high & (corr < 0))


def budget_residuals(links, groups, y) -> dict:
    """Relative residuals of the budgets at ``y`` (numpy): ``{"moment": .., "compliance":
    ..}`` for the groups present."""
    out = {}
    for g in groups:
        if g.sigma == 0:
            continue
        s = np.sum(np.exp(g.sigma * np.asarray(y[g.start:g.start + g.size], float)))
        out["moment" if g.name == "magnetisation" else "compliance"] = abs(s - g.count) / g.count
    return out


# ---------------------------------------------------------------------------- the solver
@functools.lru_cache(maxsize=32)
def _build(links, groups, model, n, memory_size):
    """``(init, run)`` for one problem shape, both jitted: ``init(y0)`` the loop's state for
    a batch of starts, ``run(state, lo, hi, args, gtol, stop, max_evals)`` the loop."""
    metrics = _metrics_fn(links, groups, model, n)
    opt = optax.scale_by_lbfgs(memory_size=memory_size)
    c1 = 1e-4
    tiny = float(np.finfo(np.float64).tiny)

    def h_fn(y, args):
        consts, sign, index = args
        m = metrics(y, consts)
        f = jnp.stack([sign * m["V"], sign * m["X"], m["eta"]])[index]
        ok = (m["status"] == 0) & jnp.isfinite(f) & (f > 0)
        return jnp.where(ok, jnp.log(jnp.maximum(f, tiny)), -jnp.inf), (f, m)

    vg = jax.value_and_grad(h_fn, has_aux=True)

    def start(y0):
        nan = jnp.asarray(jnp.nan)
        return dict(y=y0, loss=jnp.asarray(jnp.inf), f=nan, g=jnp.zeros_like(y0),
                    pg=jnp.zeros_like(y0), d=jnp.zeros_like(y0), t=jnp.asarray(1.0),
                    opt=opt.init(y0), held=jnp.zeros(y0.shape, bool), it=jnp.asarray(0),
                    evals=jnp.asarray(0), gnorm=jnp.asarray(jnp.inf), fails=jnp.asarray(0),
                    done=jnp.asarray(False), first=jnp.asarray(True),
                    ss_status=jnp.asarray(0, jnp.int32),
                    metrics=dict(V=nan, X=nan, P=nan, eta=nan))

    def direction(y, pg, st, held, reset):
        st = jax.tree_util.tree_map(lambda a, b: jnp.where(reset, a, b), opt.init(y), st)
        u, st_new = opt.update(pg, st, y)
        d = _tangent(-u, y, held, groups)
        bad = ~(jnp.vdot(d, pg) < 0)
        d = jnp.where(bad, -pg, d)
        st = jax.tree_util.tree_map(lambda a, b: jnp.where(bad, a, b), opt.init(y), st_new)
        d = d * jnp.minimum(1.0, 1.0 / jnp.maximum(jnp.max(jnp.abs(d)), 1e-300))
        return d, st

    def loop(c, lo, hi, args, gtol, stop, max_evals):
        la, lb = jnp.log(lo), jnp.log(hi)

        def cond(c):
            return (~c["done"]) & (c["it"] < stop) & (c["evals"] < max_evals)

        def body(c):
            y, first = c["y"], c["first"]
            # held components stay on their bounds; the others absorb the budgets
            yt = project(jnp.where(first, y, y + c["t"] * c["d"]), groups, lo, hi,
                         fixed=c["held"] & ~first)
            (ht, (ft, mt)), dh = vg(yt, args)
            lt, gt = -ht, -dh
            s = yt - y
            slope0 = jnp.vdot(c["pg"], s)
            armijo = lt <= c["loss"] + c1 * slope0
            # where the change is at the objective's rounding level, the approximate Wolfe
            # condition decides (Hager & Zhang): the slope must not have turned up steeply
            noise = jnp.abs(lt - c["loss"]) <= 1e-11 * (1 + jnp.abs(c["loss"]))
            wolfe = noise & (jnp.vdot(gt, s) <= (1 - 2 * c1) * jnp.abs(slope0))
            accept = first | (jnp.isfinite(lt) & (slope0 < 0) & (armijo | wolfe))
            held_t = _held(yt, gt, groups, la, lb)
            pg_t = _tangent(gt, yt, held_t, groups)
            gnorm_t = jnp.linalg.norm(pg_t)
            d_t, st_t = direction(yt, pg_t, c["opt"], held_t, first)
            t_short = 0.5 * c["t"]
            give_up = ~accept & (t_short * jnp.max(jnp.abs(c["d"])) < 1e-14)
            d_r, st_r = direction(y, c["pg"], c["opt"], c["held"], True)
            return line_search_step(
                c, accept=accept, give_up=give_up, first=first, t_reset=1.0, t_short=t_short,
                loss=lt, f=ft, metrics=mt, gnorm=gnorm_t, gtol=gtol,
                kept=dict(y=yt, g=gt, pg=pg_t, held=held_t),
                restarted=dict(d=(d_t, d_r), opt=(st_t, st_r)))

        return jax.lax.while_loop(cond, body, c)

    @jax.jit
    def run(carry, lo, hi, args, gtol, stop, max_evals):
        return jax.vmap(lambda c: loop(c, lo, hi, args, gtol, stop, max_evals))(carry)

    return jax.jit(jax.vmap(start)), run


# ------------------------------------------------------------------------------ results
@dataclasses.dataclass(frozen=True)
class ProfileResult:
    """Result of a profile optimisation (:func:`optimize` with ``free=`` profile names).

    - ``k, h``: the optimal profiles, shape ``(N,)``, in filament units (``k_j`` in
      ``A / l``, ``k[0]`` the attachment; ``h_j`` in ``m l``); the uniform filament has
      ``k = (kappa0, 1, .., 1)`` and ``h = (1, .., 1)``.
    - ``y``: the design vector (log-ratios, in the order of ``free``).
    - ``value, V, X, P, eta``: the objective and the metrics at the optimum (``epsilon**2``
      coefficients for the leading order, values at ``epsilon`` for the full model), in the
      filament's units (``L omega``, ``L``, ``zeta_n L^3 omega^2``).
    - ``uniform``: the same metrics of the uniform filament; ``gain``: ``value`` over the
      uniform filament's value of the same objective.
    - ``grad_norm``: norm of the projected gradient of ``log f`` in ``y`` (budget tangent
      space, components held at a bound removed); ``converged``: below ``gtol``.
    - ``iterations``, ``evaluations`` (value-and-gradient evaluations, line search included)
      of the returned start; ``status``, ``reason``.
    - ``at_bound``: names of profile entries at a ratio bound: ``"h_j"`` (link ``j = 1..N``),
      ``"k_j"`` (joint ``j = 0..N-1``; ``k_0`` the attachment, ``k[j]`` of the array).
    - ``residuals``: relative residuals of the budgets at the optimum.
    - ``starts``: per-start ``value``, ``grad_norm``, ``iterations``, ``evaluations``,
      ``converged``.
    - ``history``: with ``history=True``, ``{"evaluations", "value"}``, arrays of shape
      ``(iterations, n_starts)`` after each iteration; else ``None``.
    """

    links: int
    objective: str
    model: str
    free: tuple
    constants: dict
    bounds_ratio: tuple
    y: np.ndarray
    k: np.ndarray
    h: np.ndarray
    value: float
    V: float
    X: float
    P: float
    eta: float
    uniform: dict
    gain: float
    grad_norm: float
    iterations: int
    evaluations: int
    converged: bool
    status: str
    reason: str
    at_bound: list
    residuals: dict
    starts: dict
    epsilon: float | None
    sign: float
    history: dict | None = None
    method: str = "lbfgs"

    def to_dict(self) -> dict:
        """The CLI's JSON object: the optimiser's usual keys, then ``profiles``,
        ``uniform`` and ``gain``."""
        c = self.constants
        out = {"links": self.links, "objective": self.objective, "model": self.model}
        out.update({k: c[k] for k in ("sp", "mn", "delta")})
        out.update({k: getattr(self, k) for k in ("value", "V", "X", "P", "eta", "grad_norm",
                                                 "iterations", "converged", "at_bound")})
        out.update(status=self.status, reason=self.reason, method=self.method,
                   evaluations=self.evaluations, epsilon=self.epsilon, gamma=c["gamma"],
                   mh=c["mh"], kappa0=c["kappa0"], free=list(self.free),
                   bounds_ratio=list(self.bounds_ratio), residuals=self.residuals,
                   profiles={"k": [float(v) for v in self.k], "h": [float(v) for v in self.h]},
                   uniform=self.uniform, gain=self.gain)
        return out


def _problem(objective, links, free, fix, constants, gamma, model, epsilon):
    """Check a profile problem: ``(links, free, groups, epsilon, n, p)`` with ``n`` the
    collocation's node count (0: leading order) and ``p`` the uniform filament's checked
    parameters; ``ValueError`` naming what is wrong."""
    n_links = check_links(links)
    free = check_free(free, n_links)
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {', '.join(OBJECTIVES)} for a profile "
                         f"optimisation; got objective={objective!r}")
    for k, v in (("fix", fix), ("constants", constants)):
        if v is not None and not isinstance(v, dict):
            raise ValueError(f"{k} must be a dict; got {k}={v!r}")
    for name in (fix or {}):
        if name not in UNIFORM:
            raise ValueError(f"fix names must be among {', '.join(UNIFORM)} for a profile "
                             f"optimisation (the uniform filament); got fix[{name!r}]")
    for name in (constants or {}):
        if name not in ("mh", "kappa0"):
            raise ValueError(f"constants must be among mh, kappa0; got constants[{name!r}]")
    epsilon, n = check_model(model, epsilon)
    fam = Filament(n_links)
    p = fam.check({**fam.defaults, **fam.reference, **(fix or {}), **(constants or {}),
                   "gamma": gamma, "epsilon": 0.0 if epsilon is None else epsilon})
    if "magnetisation" in free and p["mn"] == 0:
        raise ValueError("a magnetisation profile needs a magnetic tail; got mn=0.0")
    if "attachment" in free and p["kappa0"] == 0:
        raise ValueError("an attachment profile needs a spring to scale; got kappa0=0.0")
    return n_links, free, _groups(n_links, free), epsilon, n, p


def optimize_profiles(objective="V", links=16, *, free=("stiffness", "magnetisation"),
                      fix=None, constants=None, gamma=3.0, model="leading-order",
                      epsilon=None, bounds_ratio=DEFAULT_RATIO, n_starts=1, seed=0,
                      max_iterations=500, gtol=1e-8, memory_size=60,
                      progress: bool | Callable | None = None,
                      throw: bool = True, history: bool = False) -> ProfileResult:
    """Maximise ``objective`` over the stiffness and/or magnetisation profile of a filament.

    Called by :func:`~jaxswim.optimize` when its ``free`` names profiles; see the module
    docstring for the variables, the constraints and the method.

    **Arguments:**

    - ``objective``: ``'V'``, ``'X'`` or ``'eta'`` (``V, X`` in the swimming direction of the
      uniform filament).
    - ``links``: ``N`` (2 or more for magnetisation, 3 or more for stiffness).
    - ``free``: profile names among :data:`PROFILES` (a tuple or a comma-separated string).
    - ``fix``: the uniform filament, ``{"sp": .., "mn": .., "delta": ..}`` (defaults 3, 2,
      10); ``constants``: ``{"mh": .., "kappa0": ..}`` (defaults 0, 2).
    - ``model``: ``'leading-order'`` or ``'full'`` (needs ``epsilon``).
    - ``bounds_ratio``: ``(lo, hi)``, the range of every ratio to the uniform value
      (``0 < lo <= 1 <= hi``; default ``(0.1, 10)``).
    - ``n_starts``: the uniform filament first, then ``n_starts - 1`` feasible random starts
      (the projection of log-uniform draws in the box; ``seed``).
    - ``max_iterations``, ``gtol`` (on the projected gradient of ``log f``),
      ``memory_size`` (L-BFGS pairs kept; default 60, about the number of variables at
      N = 32: from the uniform start at N = 16 and 32, memories of 5, 10, 30, 60 and 120
      took 93, 87, 59, 58, 58 and 107, 101, 70, 68, 68 evaluations to come within 1e-6 of
      the optimum), ``progress`` (True: a line on stderr; or a callable
      ``(iteration, n_converged, n_starts, best)``), ``throw`` (raise ``RuntimeError`` with
      ``err.result`` when the best start did not converge), ``history`` (record every
      start's evaluations and accepted value after each iteration into ``result.history``;
      one compiled call per iteration, so a little slower: for convergence plots).

    **Returns:** a :class:`ProfileResult`: the best converged start (the best finite one if
    none converged and ``throw=False``).
    """
    _config.ensure_x64()
    lo, hi = check_ratio(bounds_ratio)
    n_links, free, groups, epsilon, n, p = _problem(objective, links, free, fix, constants,
                                                    gamma, model, epsilon)
    for k, v in (("max_iterations", max_iterations), ("memory_size", memory_size),
                 ("n_starts", n_starts)):
        if isinstance(v, bool) or int(v) != v or int(v) < 1:
            raise ValueError(f"{k} must be a positive integer; got {k}={v!r}")
    gtol = float(gtol)
    if not (math.isfinite(gtol) and gtol > 0):
        raise ValueError(f"gtol must be positive and finite; got gtol={gtol!r}")
    if not isinstance(throw, bool):
        raise ValueError(f"throw must be True or False; got throw={throw!r}")
    consts = jnp.asarray([p[k] for k in _CONSTS])
    size = sum(g.size for g in groups)
    init, run = _build(n_links, groups, model, n, int(memory_size))
    jlo, jhi = jnp.asarray(lo), jnp.asarray(hi)
    # the uniform filament's metrics (and so the swimming direction) from one evaluation by
    # the optimiser's own compiled loop: no separate compilation of the model
    probe = run(init(jnp.zeros((1, size))), jlo, jhi,
                (consts, jnp.asarray(1.0), jnp.asarray(0, jnp.int32)), jnp.asarray(gtol), 1, 1)
    u = {k: float(v[0]) for k, v in probe["metrics"].items()}
    u_status = int(probe["ss_status"][0])
    if u_status != 0 or not np.isfinite(u["V"]):
        raise ValueError(f"the uniform filament has no valid steady state (status "
                         f"{RESULTS.name(u_status)}); got {p}")
    sign = 1.0 if u["V"] >= 0 else -1.0
    index = OBJECTIVES.index(objective)
    uniform = {k: u[k] for k in ("V", "X", "P", "eta")}
    u_value = {"V": sign * uniform["V"], "X": sign * uniform["X"], "eta": uniform["eta"]}[objective]

    rng = np.random.default_rng(seed)
    y0 = np.zeros((int(n_starts), size))
    y0[1:] = rng.uniform(math.log(lo), math.log(hi), (int(n_starts) - 1, size))
    y0 = np.array(_project_batch(jnp.asarray(y0), groups, jlo, jhi))
    y0[0] = 0.0  # the uniform filament itself, exactly
    y0 = jnp.asarray(y0)
    args = (consts, jnp.asarray(sign), jnp.asarray(index, jnp.int32))
    record = {"evaluations": [], "value": []}

    def keep(carry):
        record["evaluations"].append(np.asarray(carry["evals"]))
        record["value"].append(np.asarray(carry["f"], float))

    carry = solve(run, init(y0), (jlo, jhi, args, jnp.asarray(gtol)), int(max_iterations),
                  20 * int(max_iterations), progress_fn(progress, "optimize profiles"),
                  record=keep if history else None)
    fs, gn, conv, codes, best = pick_start(carry, gtol, objective)
    y = np.asarray(carry["y"][best], float)
    m = {k: float(v[best]) for k, v in carry["metrics"].items()}
    status, reason = RESULTS.name(codes[best]), RESULTS.message(codes[best])
    prof = profiles_of(n_links, groups, y, p["kappa0"])
    at_bound = []
    for g in groups:
        tag, first = _ENTRY[g.name]
        for j in range(g.size):
            v = y[g.start + j]
            if abs(v - math.log(lo)) < _AT_BOUND_TOL or abs(v - math.log(hi)) < _AT_BOUND_TOL:
                at_bound.append(f"{tag}_{first + j}")
    result = ProfileResult(
        links=n_links, objective=objective, model=model, free=free,
        constants={k: p[k] for k in _CONSTS if k != "epsilon"}, bounds_ratio=(lo, hi), y=y,
        k=prof["k"], h=prof["h"], value=float(fs[best]), V=m["V"], X=m["X"], P=m["P"],
        eta=m["eta"], uniform=uniform, gain=float(fs[best]) / u_value,
        grad_norm=float(gn[best]), iterations=int(carry["it"][best]),
        evaluations=int(carry["evals"][best]), converged=bool(conv[best]), status=status,
        reason=reason, at_bound=at_bound, residuals=budget_residuals(n_links, groups, y),
        starts=dict(value=fs, grad_norm=gn, iterations=np.asarray(carry["it"]),
                    evaluations=np.asarray(carry["evals"]), converged=conv),
        epsilon=epsilon, sign=sign,
        history={k: np.array(v) for k, v in record.items()} if history else None)
    if throw and not result.converged:
        raise_unconverged(result, gtol)
    return result


def objective_fn(objective="V", links=16, *, free=("stiffness", "magnetisation"), fix=None,
                 constants=None, gamma=3.0, model="leading-order", epsilon=None):
    """``(f, size, groups, consts)``: the jitted objective ``f(y) -> value`` (``-inf``
    where the steady state fails) of a profile problem, for other optimisers (the CMA-ES
    and random-search baselines of ``benchmarks/profiles.py``); ``f`` vmaps over ``y``."""
    n_links, free, groups, epsilon, n, p = _problem(objective, links, free, fix, constants,
                                                    gamma, model, epsilon)
    consts = jnp.asarray([p[k] for k in _CONSTS])
    raw = _metrics_fn(n_links, groups, model, n)
    size = sum(g.size for g in groups)
    sign = 1.0 if float(jax.jit(raw)(jnp.zeros(size), consts)["V"]) >= 0 else -1.0
    index = OBJECTIVES.index(objective)

    @jax.jit
    def f(y):
        m = raw(y, consts)
        v = jnp.stack([sign * m["V"], sign * m["X"], m["eta"]])[index]
        return jnp.where((m["status"] == 0) & jnp.isfinite(v), v, -jnp.inf)

    return f, size, groups, consts
