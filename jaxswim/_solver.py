"""The one design solver: a projected quasi-Newton (or Newton) line search over a feasible set.

Every design problem of jaxswim (model parameters, tail profiles, any mix of them) is
minimised by the same loop, written once here (``docs/theory/optimisation.md``): a loss
``-h(x)`` of a design vector ``x``, a feasible set that owns its projection, its active set
and its tangent space, and one of two directions:

- ``"lbfgs"``: ``optax.scale_by_lbfgs`` on the projected gradient, projected onto the
  tangent space of the active constraints (restarted along steepest descent where it is not
  a descent direction);
- ``"newton"``: the exact Hessian of the Lagrangian (the loss Hessian minus the
  constraints' curvature weighted by their multipliers) restricted to that tangent space,
  its eigenvalues replaced by their magnitudes (floored at 1e-10 of the largest): the
  Newton step where the restricted Hessian is positive definite, a descent direction
  everywhere.

A step moves at most :data:`MAX_STEP` in any component (a factor ``e**3`` of a log-variable)
and is projected back onto the feasible set. The line search accepts on the Armijo condition
or, where the change is at the rounding level of the loss (:data:`NOISE`), on the
approximate Wolfe condition of Hager & Zhang; it shortens the step by 1/4 while the step is
long, 1/2 near the end. A search that backtracks to nothing restarts along steepest descent;
twice in a row is a ``line_search_failed``. Many starts run together: one jitted, vmapped
``lax.while_loop`` evaluates the objective (and its gradient) once per pass for each start.

The feasible sets (:class:`Box`, :class:`Budgets`, and :class:`Product` of them) are
hashable descriptions; their numbers (bounds, masks) are traced ``data``, so one
compilation serves every box. Constrained problems that no projection solves (a peak bound
on a waveform) go to :func:`slsqp`, which maps SciPy's exit modes onto :class:`RESULTS`.
"""

from __future__ import annotations

import dataclasses
import math
import sys

import jax
import jax.numpy as jnp
import numpy as np

from . import _lazy
from ._metrics import RESULTS
from ._programs import Stored

optax = _lazy.module("optax")  # imported on first use (start-up time)

#: the Armijo constant
C1 = 1e-4
#: relative change of the loss at which the approximate Wolfe condition decides
NOISE = 1e-11
#: the largest step of any component per iteration (in log-variables: a factor e**3)
MAX_STEP = 3.0
#: |x - bound| below which a component is at the bound for the active set
AT_BOUND = 1e-12
#: |x - bound| (in log) below which a result reports a design variable in ``at_bound``
REPORT_AT_BOUND = 1e-9
METHODS = ("lbfgs", "newton")
_TINY = float(np.finfo(np.float64).tiny)


# -------------------------------------------------------------------------- feasible sets
@dataclasses.dataclass(frozen=True)
class Box:
    """``lo <= x <= hi`` componentwise, ``data = (lo, hi, free)`` (``free`` False: the
    component is fixed, ``lo = hi``). A component is held where it is fixed, or at a bound
    with the loss gradient pointing outwards."""

    size: int

    def project(self, x, held, data):
        lo, hi, _ = data
        return jnp.clip(x, lo, hi)

    def held(self, x, g, data):
        lo, hi, free = data
        return (~free) | ((x <= lo + AT_BOUND) & (g > 0)) | ((x >= hi - AT_BOUND) & (g < 0))

    def tangent(self, v, x, held, data):
        return jnp.where(held, 0.0, v)

    def curvature(self, x, g, held, data):
        return jnp.zeros_like(x)

    def initial_held(self, data):
        return ~data[2]


@dataclasses.dataclass(frozen=True)
class Group:
    """One budget group of :class:`Budgets`: ``sum_j exp(sigma y_j) = count`` over
    ``y[start:start + size]`` (``sigma = 0``: no budget, only the bounds)."""

    name: str
    start: int
    size: int
    sigma: float
    count: float


@dataclasses.dataclass(frozen=True)
class Budgets:
    """Log-ratios ``y`` with budgets per :class:`Group` and every ratio within
    ``[lo, hi]`` (``data = (lo, hi)``, the ratio bounds, not their logs). The projection is
    the exact Kullback-Leibler projection of each group (``docs/theory/optimisation.md``,
    "Profile optimisation"); the tangent space removes each budget's normal."""

    groups: tuple
    size: int

    def project(self, y, held, data):
        return project_budgets(y, self.groups, data[0], data[1], held)

    def held(self, y, g, data):
        la, lb = jnp.log(data[0]), jnp.log(data[1])
        low, high = y <= la + AT_BOUND, y >= lb - AT_BOUND
        corr = g - _normal_part(g, y, low | high, self.groups)
        return (low & (corr > 0)) | (high & (corr < 0))

    def tangent(self, v, y, held, data):
        return jnp.where(held, 0.0, v - _normal_part(v, y, held, self.groups))

    def curvature(self, y, g, held, data):
        """The diagonal of ``sum_g lam_g Hess c_g``, the budgets' curvature weighted by the
        multipliers of the loss gradient ``g``: the Hessian of the Lagrangian is the loss
        Hessian minus this, on the tangent space (without it Newton's method converges only
        linearly on the curved budget)."""
        out = jnp.zeros_like(y)
        for grp in self.groups:
            if grp.sigma == 0:
                continue
            sl = slice(grp.start, grp.start + grp.size)
            e = jnp.exp(grp.sigma * y[sl])
            nuf = jnp.where(held[sl], 0.0, grp.sigma * e)
            nn = jnp.vdot(nuf, nuf)
            lam = jnp.where(nn > 0, jnp.vdot(g[sl], nuf) / jnp.where(nn > 0, nn, 1.0), 0.0)
            out = out.at[sl].set(lam * grp.sigma ** 2 * e)
        return out

    def initial_held(self, data):
        return jnp.zeros(self.size, bool)


@dataclasses.dataclass(frozen=True)
class Product:
    """The product of feasible sets over consecutive slices of ``x``; ``data`` is the tuple
    of the parts' data."""

    parts: tuple

    @property
    def size(self):
        return sum(p.size for p in self.parts)

    def _split(self, *arrays):
        at = 0
        for p in self.parts:
            yield p, tuple(a[at:at + p.size] for a in arrays)
            at += p.size

    def project(self, x, held, data):
        return jnp.concatenate([p.project(a, h, d) for (p, (a, h)), d
                                in zip(self._split(x, held), data)])

    def held(self, x, g, data):
        return jnp.concatenate([p.held(a, b, d) for (p, (a, b)), d
                                in zip(self._split(x, g), data)])

    def tangent(self, v, x, held, data):
        return jnp.concatenate([p.tangent(a, b, h, d) for (p, (a, b, h)), d
                                in zip(self._split(v, x, held), data)])

    def curvature(self, x, g, held, data):
        return jnp.concatenate([p.curvature(a, b, h, d) for (p, (a, b, h)), d
                                in zip(self._split(x, g, held), data)])

    def initial_held(self, data):
        return jnp.concatenate([p.initial_held(d) for p, d in zip(self.parts, data)])


def log_box(names, p0, free, bounds=None, top=None):
    """The box in the log-parameters of a design problem whose parameters ``names`` start
    at ``p0`` (an array in that order) with ``free`` of them optimised (a tuple or a
    comma-separated string): checks every rule once and names the parameter it breaks.

    ``bounds``: ``{name: (lo, hi)}`` of free parameters (default ``start / 10`` to
    ``start * 10``); ``top``: ``{name: cap}``, the largest value a parameter may take (the
    default upper bound is capped there too). **Returns:** ``(free, mask, x0, llo, lhi)``:
    the free names (a tuple), which parameters are free, the start's logarithms (held
    entries: the log of their value, or 0 where it is not positive) and the box; held
    entries have ``llo = lhi = x0``.
    """
    free = tuple(free.split(",")) if isinstance(free, str) else tuple(free)
    bad = [k for k in free if k not in names]
    if bad or not free or len(set(free)) != len(free):
        raise ValueError(f"free must name some of {', '.join(names)} (each once); got "
                         f"free={','.join(free)!r}")
    top = dict(top or {})
    p0 = np.asarray(p0, float)
    for k in free:
        v = p0[names.index(k)]
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"a free {k} must start positive and finite (it is optimised "
                             f"in its logarithm); got {k}={v!r}")
    bounds = dict(bounds or {})
    for k in bounds:
        if k not in free:
            raise ValueError(f"bounds apply to free parameters ({', '.join(free)}); got "
                             f"bounds for {k!r}")
    mask = np.array([k in free for k in names])
    safe = np.where(mask, p0, np.where(np.isfinite(p0) & (p0 > 0), p0, 1.0))
    lo, hi = safe / 10, safe * 10
    for k, cap in top.items():
        j = names.index(k)
        hi[j] = min(hi[j], cap)
    for k, b in bounds.items():
        j = names.index(k)
        try:
            lo_k, hi_k = (float(v) for v in b)
        except (TypeError, ValueError):
            raise ValueError(f"bounds[{k!r}] must be (lo, hi); got {b!r}") from None
        cap = top.get(k, math.inf)
        if not (0 < lo_k <= p0[j] <= hi_k < math.inf and hi_k <= cap):
            rule = f"<= {cap:g}" if k in top else "< inf"
            raise ValueError(f"bounds[{k!r}] must satisfy 0 < lo <= start <= hi {rule}; "
                             f"got ({lo_k:g}, {hi_k:g}) with start {k}={p0[j]:g}")
        lo[j], hi[j] = lo_k, hi_k
    x0 = np.log(safe)
    return free, mask, x0, np.where(mask, np.log(lo), x0), np.where(mask, np.log(hi), x0)


def at_bound(names, mask, x, llo, lhi) -> list:
    """The free parameters among ``names`` whose log-value ``x`` ends on a bound of the box
    ``(llo, lhi)`` (within :data:`REPORT_AT_BOUND`)."""
    return [k for j, k in enumerate(names)
            if mask[j] and (abs(x[j] - llo[j]) < REPORT_AT_BOUND
                            or abs(x[j] - lhi[j]) < REPORT_AT_BOUND)]


def project_budgets(y, groups, lo, hi, fixed=None):
    """The feasible point nearest ``y`` in Kullback-Leibler divergence of each budget group:
    per group, ``y -> sigma clip(sigma y - tau, a, b)`` with ``tau`` such that
    ``sum exp(sigma y) = count``; groups without a budget are clipped. ``lo, hi``: the ratio
    bounds (may be traced). ``fixed`` (bool, like ``y``): components left as they are (held at
    their bounds); the others absorb the budget. Pure jax: bisection for the active set, then
    ``tau`` in closed form on it (exact to rounding)."""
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
        zt = z - tau
        at_a, at_b = ~fx & (zt <= a), ~fx & (zt >= b)
        inner = ~(at_a | at_b | fx)
        rest = count - jnp.sum(at_a) * jnp.exp(a) - jnp.sum(at_b) * jnp.exp(b)
        ok = jnp.any(inner) & (rest > 0)
        lse = jax.scipy.special.logsumexp(jnp.where(inner, z, -jnp.inf))
        tau = jnp.where(ok, lse - jnp.log(jnp.where(ok, rest, 1.0)), tau)
        out = out.at[sl].set(jnp.where(fx, y[sl], g.sigma * jnp.clip(z - tau, a, b)))
    return out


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


# ---------------------------------------------------------------------------- the loop
def build(h_fn, feasible, *, method="lbfgs", memory_size=10, use_log=True, key=None):
    """``(init, run, evaluate)`` of the multi-start loop for the objective ``h_fn``.

    - ``h_fn(x, args) -> (h, (f, metrics))``: the quantity maximised (``log f`` or ``f``;
      ``-inf`` where the design is invalid or its steady state failed), the objective ``f``
      and the metrics (``V, X, P, eta, status``) as aux. ``args`` is traced.
    - ``feasible``: a :class:`Box`, :class:`Budgets` or :class:`Product`.
    - ``use_log``: ``h = log f`` (the stopping measure is then ``|| P dh/dx ||``); else
      ``h = f``, scaled by ``|f(start)|`` and measured relative to ``|f|``.

    ``init(x0 (S, n), data, t0)`` makes the state of ``S`` starts; ``run(state, data, args,
    gtol, t0, stop, max_evals)`` (jitted) advances them until each has converged, stalled,
    or reached ``stop`` iterations or ``max_evals`` evaluations.

    ``key``: a string naming everything ``h_fn`` closes over (its objective, model family
    and model); given, ``init`` and ``run`` keep their lowered programs on disk
    (:class:`jaxswim._programs.Stored`), so a new process skips tracing them. ``None``
    (the default, and for a user's callable objective): plain ``jax.jit``.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}; got method={method!r}")
    F = feasible
    opt = optax.scale_by_lbfgs(memory_size=int(memory_size))
    vg = jax.value_and_grad(h_fn, has_aux=True)

    if method == "newton":
        def grad_aux(x, args):
            (h, aux), dh = vg(x, args)
            return dh, (h, aux, dh)

        def evaluate(x, args):
            Hh, (h, aux, dh) = jax.jacfwd(grad_aux, has_aux=True)(x, args)
            return (h, aux), dh, Hh
    else:
        def evaluate(x, args):
            (h, aux), dh = vg(x, args)
            return (h, aux), dh, jnp.zeros((x.shape[0], x.shape[0]))

    def lbfgs_direction(x, pg, st, held, reset, data):
        st = jax.tree_util.tree_map(lambda a, b: jnp.where(reset, a, b), opt.init(x), st)
        u, st_new = opt.update(pg, st, x)
        d = F.tangent(-u, x, held, data)
        # not a descent direction (curvature information lost): restart the memory
        bad = ~(jnp.vdot(d, pg) < 0)
        u0, st0 = opt.update(pg, opt.init(x), x)
        d = jnp.where(bad, F.tangent(-u0, x, held, data), d)
        st = jax.tree_util.tree_map(lambda a, b: jnp.where(bad, a, b), st0, st_new)
        return d, st

    def newton_direction(x, g, pg, H, held, steepest, data):
        n = x.shape[0]
        P = jax.vmap(lambda v: F.tangent(v, x, held, data))(jnp.eye(n)).T
        # the Hessian of the Lagrangian on the tangent space (the identity off it)
        HL = H - jnp.diag(F.curvature(x, g, held, data))
        M = P @ HL @ P + (jnp.eye(n) - P)
        ok = jnp.all(jnp.isfinite(M))
        lam, V = jnp.linalg.eigh(jnp.where(ok, 0.5 * (M + M.T), jnp.eye(n)))
        mag = jnp.abs(lam)
        mag = jnp.maximum(mag, 1e-10 * jnp.maximum(jnp.max(mag), _TINY))
        d = F.tangent(-(V @ ((V.T @ pg) / mag)), x, held, data)
        use_sd = steepest | ~ok | ~jnp.all(jnp.isfinite(d)) | ~(jnp.vdot(d, pg) < 0)
        return jnp.where(use_sd, -pg, d)

    def direction(x, g, H, st, held, reset, data, steepest=False):
        pg = F.tangent(g, x, held, data)
        if method == "newton":
            d = newton_direction(x, g, pg, H, held, steepest, data)
        else:
            d, st = lbfgs_direction(x, pg, st, held, reset | steepest, data)
        d = d * jnp.minimum(1.0, MAX_STEP / jnp.maximum(jnp.max(jnp.abs(d)), 1e-300))
        return d, st

    def start(x0, data, t0):
        nan = jnp.asarray(jnp.nan)
        n = x0.shape[0]
        return dict(x=x0, loss=jnp.asarray(jnp.inf), f=nan, g=jnp.zeros_like(x0),
                    d=jnp.zeros_like(x0), t=jnp.asarray(t0, jnp.float64), opt=opt.init(x0),
                    H=jnp.zeros((n, n)), held=F.initial_held(data), it=jnp.asarray(0),
                    evals=jnp.asarray(0), gnorm=jnp.asarray(jnp.inf), scale=jnp.asarray(1.0),
                    fails=jnp.asarray(0), done=jnp.asarray(False), first=jnp.asarray(True),
                    ss_status=jnp.asarray(0, jnp.int32),
                    metrics=dict(V=nan, X=nan, P=nan, eta=nan))

    def loop(c, data, args, gtol, t0, stop, max_evals):
        def cond(c):
            return (~c["done"]) & (c["it"] < stop) & (c["evals"] < max_evals)

        def body(c):
            x, g, held, first = c["x"], c["g"], c["held"], c["first"]
            # the first pass evaluates the start itself; held components stay where they are
            xt = F.project(jnp.where(first, x, x + c["t"] * c["d"]), held & ~first, data)
            (ht, (ft, mt)), dh, Hh = evaluate(xt, args)
            scale = c["scale"]
            if not use_log:  # loss = -f / |f(start)|
                scale = jnp.where(first, jnp.where(jnp.abs(ft) > 0, jnp.abs(ft), 1.0), scale)
            lt, gt, Ht = -ht / scale, -dh / scale, -Hh / scale
            s = xt - x
            slope0 = jnp.vdot(F.tangent(g, x, held, data), s)
            armijo = lt <= c["loss"] + C1 * slope0
            noise = jnp.abs(lt - c["loss"]) <= NOISE * (1 + jnp.abs(c["loss"]))
            wolfe = noise & (jnp.vdot(gt, s) <= (1 - 2 * C1) * jnp.abs(slope0))
            accept = first | (jnp.isfinite(lt) & (slope0 < 0) & (armijo | wolfe))
            held_t = F.held(xt, gt, data)
            # the stopping measure: || P d log|f| / dx ||
            rel = dh if use_log else dh / jnp.maximum(jnp.abs(ft), 1e-300)
            gnorm_t = jnp.linalg.norm(F.tangent(rel, xt, held_t, data))
            d_t, st_t = direction(xt, gt, Ht, c["opt"], held_t, first | jnp.any(held_t != held),
                                  data)
            dmax = jnp.max(jnp.abs(c["d"]))
            t_short = c["t"] * jnp.where(c["t"] * dmax > 1e-3, 0.25, 0.5)
            # backtracked to nothing: restart along steepest descent; twice: stuck
            give_up = ~accept & (t_short * dmax < 1e-14)
            d_r, st_r = direction(x, g, c["H"], c["opt"], held, True, data, steepest=True)
            keep = lambda a, b: jnp.where(accept, a, b)  # noqa: E731
            pick = lambda a, r, b: jnp.where(accept, a, jnp.where(give_up, r, b))  # noqa: E731
            new = dict(c, x=keep(xt, x), g=keep(gt, g), H=keep(Ht, c["H"]),
                       held=keep(held_t, held), loss=keep(lt, c["loss"]), f=keep(ft, c["f"]),
                       gnorm=keep(gnorm_t, c["gnorm"]), scale=scale,
                       d=pick(d_t, d_r, c["d"]),
                       opt=jax.tree_util.tree_map(pick, st_t, st_r, c["opt"]),
                       t=jnp.where(accept | give_up, t0, t_short),
                       it=c["it"] + (accept & ~first), evals=c["evals"] + 1,
                       fails=jnp.where(accept, 0, c["fails"] + give_up),
                       first=jnp.asarray(False),
                       ss_status=keep(jnp.asarray(mt["status"], jnp.int32), c["ss_status"]),
                       metrics={k: keep(jnp.asarray(mt[k], jnp.float64), c["metrics"][k])
                                for k in ("V", "X", "P", "eta")})
            new["done"] = ((accept & (gnorm_t < gtol)) | (new["fails"] >= 2)
                           | (first & ~jnp.isfinite(lt)))
            return new

        return jax.lax.while_loop(cond, body, c)

    def run(carry, data, args, gtol, t0, stop, max_evals):
        return jax.vmap(lambda c: loop(c, data, args, gtol, t0, stop, max_evals))(carry)

    def init(x0, data, t0):
        return jax.vmap(lambda x: start(x, data, t0))(x0)

    full = None if key is None else f"{key} {method} {memory_size} {use_log} {F!r}"
    # as jax.jit: the iteration counts and tolerances are traced (one program for them all)
    run = Stored(run, "solver-run", full, scalars="traced")
    init = Stored(init, "solver-init", full, scalars="traced")

    return init, run, vg


def solve(run, carry, args, max_iterations, max_evals, report, record=None):
    """Run the jitted loop ``run(carry, *args, stop, max_evals)`` up to ``max_iterations``:
    at once, or in chunks of 25 iterations when reporting progress, or of 1 when
    ``record(carry)`` is to see every iteration. A ``KeyboardInterrupt`` between chunks
    returns the state reached so far (with a line on stderr)."""
    chunk = (1 if record is not None else max_iterations if report is None
             else max(1, min(25, max_iterations)))
    done_it = 0
    while done_it < max_iterations:
        done_it = min(max_iterations, done_it + chunk)
        try:
            carry = run(carry, *args, done_it, max_evals)
        except KeyboardInterrupt:
            if done_it <= chunk:
                raise
            print(f"\ninterrupted after {done_it - chunk} iterations: returning the best "
                  "start so far (not converged)", file=sys.stderr)
            break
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


def start_status(carry, conv):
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


def pick_start(carry, gtol, name):
    """``(f, grad_norm, converged, codes, best)`` of a finished multi-start loop: per-start
    values, projected gradient norms, convergence and :class:`RESULTS` codes, and the index
    of the best converged start (the best finite one if none converged);
    ``RuntimeError`` if every start failed."""
    fs = np.asarray(carry["f"], dtype=float)
    gn = np.asarray(carry["gnorm"], dtype=float)
    conv = np.asarray(carry["done"]) & (gn < gtol) & np.isfinite(np.asarray(carry["loss"]))
    codes = start_status(carry, conv)
    cand = np.where(conv)[0] if conv.any() else np.where(np.isfinite(fs))[0]
    if cand.size == 0:
        raise RuntimeError(f"every start failed (non-finite objective); objective={name!r}")
    return fs, gn, conv, codes, int(cand[np.argmax(fs[cand])])


def progress_fn(progress, label="optimize"):
    """``None``, a wrapper of a user's callable ``(iteration, n_converged, n_starts, best)``,
    or (``True``) a progress line on stderr."""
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


def raise_unconverged(result, gtol):
    """Raise the ``RuntimeError`` of a ``throw=True`` optimisation whose returned start did
    not converge, with the result at ``err.result``."""
    err = RuntimeError(
        f"optimize did not converge: {result.reason} (status {result.status}; best start: "
        f"|grad| = {result.grad_norm:.2e} > gtol = {gtol:g} after {result.iterations} "
        f"iterations); pass throw=False to get the result (also at err.result)")
    err.result = result
    raise err


# ------------------------------------------------------------------------------ SLSQP
#: SciPy SLSQP's exit modes (``OptimizeResult.status``) as :class:`RESULTS` codes
SLSQP_MODES = {0: RESULTS.successful, 8: RESULTS.line_search_failed,
               9: RESULTS.max_iterations}


def slsqp_status(mode: int) -> int:
    """The :class:`RESULTS` code of an SLSQP exit mode: 0 converged, 8 (positive directional
    derivative in the line search) ``line_search_failed``, 9 (iteration limit)
    ``max_iterations``, the others (2-7: the quadratic subproblem is singular, inconsistent
    or rank-deficient) ``subproblem_failed``."""
    return SLSQP_MODES.get(int(mode), RESULTS.subproblem_failed)


def slsqp(value_and_grad, x0, *, bounds, constraints, max_iterations, ftol, failed):
    """Minimise ``value_and_grad(x) -> (value, grad)`` by SciPy's SLSQP from ``x0`` within
    ``bounds`` (a list of ``(lo, hi)``) and ``constraints`` (SciPy's dicts, with ``jac``).
    A non-finite value or gradient (a failed steady state) counts as ``failed`` with no
    slope, from which SLSQP's line search backs off. Returns ``(x, code, message,
    iterations, evaluations)`` with ``code`` from :func:`slsqp_status`."""
    from scipy.optimize import minimize

    cache = {}
    count = [0]

    def evaluate(x):
        key = x.tobytes()
        if key not in cache:
            val, g = value_and_grad(x)
            val, g = float(val), np.asarray(g, float)
            if not (math.isfinite(val) and val < failed and np.all(np.isfinite(g))):
                val, g = failed, np.zeros_like(g)
            cache.clear()
            cache[key] = (val, g)
            count[0] += 1
        return cache[key]

    res = minimize(lambda x: evaluate(x)[0], x0, jac=lambda x: evaluate(x)[1],
                   method="SLSQP", bounds=bounds, constraints=constraints,
                   options=dict(maxiter=int(max_iterations), ftol=ftol))
    return (np.asarray(res.x, float), slsqp_status(res.status), str(res.message),
            int(res.nit), count[0])
