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

from . import _config
from . import _solver
from ._chain import Chain, check_links
from ._design import Filament, drag_json
from ._metrics import RESULTS
from ._problem import (OBJECTIVES, SolvedDesign, check_model, family_chain, model_metrics,
                       positive_finite, resolve_bounds)
from ._solver import Group as _Group
from ._solver import REPORT_AT_BOUND, pick_start, progress_fn, raise_unconverged, solve
from ._solver import project_budgets as project

#: the profiles an optimiser may free, in the order of the design vector
PROFILES = ("magnetisation", "stiffness", "attachment")
DEFAULT_RATIO = (0.1, 10.0)
#: the uniform filament the profiles redistribute (``optimize``'s ``fix`` may change them)
UNIFORM = ("sp", "mn", "delta")
_CONSTS = ("sp", "mn", "delta", "mh", "kappa0", "gamma", "epsilon")
#: how a profile's entries are named: h_1..h_N (links), k_1..k_{N-1} (joints), k_0
_ENTRY = {"magnetisation": ("h", 1), "stiffness": ("k", 1), "attachment": ("k", 0)}


# --------------------------------------------------------------------------- structure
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


def split_free(free, links: int) -> tuple:
    """``(profiles, body)``: the :data:`PROFILES` named in ``free`` (in that order) and the
    filament parameters among :data:`UNIFORM` freed with them, or ``ValueError`` naming the
    problem (an unknown name, a repeated one, no profile, or ``links`` too small for one)."""
    names = _names(free)
    body = tuple(p for p in UNIFORM if p in names)
    return check_free(tuple(p for p in names if p not in UNIFORM), links, free), body


def _names(free):
    if isinstance(free, str):
        return tuple(s.strip() for s in free.split(",") if s.strip())
    try:
        return tuple(free)
    except TypeError:
        raise ValueError(f"free must be profile names among {', '.join(PROFILES)}; got "
                         f"free={free!r}") from None


def check_free(free, links: int, given=None) -> tuple:
    """``free`` as a tuple of :data:`PROFILES` names, or ``ValueError`` naming the problem
    (an unknown name, a repeated one, or ``links`` too small for the profile)."""
    shown = free if given is None else given
    if isinstance(free, str):
        free = tuple(s.strip() for s in free.split(",") if s.strip())
    try:
        free = tuple(free)
    except TypeError:
        raise ValueError(f"free must be profile names among {', '.join(PROFILES)}; got "
                         f"free={free!r}") from None
    if not free:
        raise ValueError(f"free must name at least one profile among {', '.join(PROFILES)}; "
                         f"got free={shown!r}")
    for name in free:
        if name not in PROFILES:
            raise ValueError(f"unknown profile {name!r}: choose among {', '.join(PROFILES)} "
                             f"(and the filament's {', '.join(UNIFORM)}); got free={shown!r}")
    if len(set(free)) != len(free):
        raise ValueError(f"free names a profile twice; got free={shown!r}")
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
def apply_profiles(ch: Chain, groups: tuple, y) -> Chain:
    """``ch`` with the profiles ``y`` of ``groups`` applied to its joint stiffnesses and
    link moments (pure jax; traced values allowed), by :meth:`Chain.replace`: every other
    field, the drag model and the drive included, is the chain's own."""
    k, h = ch.k, ch.h
    for g in groups:
        e = jnp.exp(y[g.start:g.start + g.size])
        if g.name == "magnetisation":
            h = h * e
        elif g.name == "stiffness":
            k = k.at[1:].multiply(e)
        else:
            k = k.at[0].multiply(e[0])
    return ch.replace(k=k, h=h)


def profile_chain(links, groups: tuple, y, consts) -> Chain:
    """The filament (``links``: a count or a :class:`~jaxswim.Filament`, whose drag model
    is kept) of constants ``consts`` (``sp, mn, delta, mh, kappa0, gamma, epsilon``) with
    the profiles ``y`` of ``groups`` applied."""
    fam = links if isinstance(links, Filament) else Filament(links)
    return apply_profiles(fam.chain(dict(zip(_CONSTS, consts))), groups, y)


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


def y_of(groups: tuple, k, h, kappa0) -> np.ndarray:
    """The design variables ``y`` of ``groups`` for the profiles ``k``, ``h`` (shape ``(N,)``,
    filament units): the inverse of :func:`profiles_of` (numpy)."""
    parts = {"magnetisation": lambda: np.log(h), "stiffness": lambda: np.log(k[1:]),
             "attachment": lambda: np.log(k[:1] / kappa0)}
    return np.concatenate([parts[g.name]() for g in groups] or [np.zeros(0)])


_project_batch = jax.jit(jax.vmap(project, in_axes=(0, None, None, None)), static_argnums=1)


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


def _metrics_fn(family, groups, model, n):
    """``(x, consts) -> metrics`` with ``x = (y, log sp, log mn, log delta)``; the body
    parameters that are not free come from ``consts`` (``_CONSTS`` order), exactly."""
    size = sum(g.size for g in groups)

    def metrics(x, consts, free):
        c = dict(zip(_CONSTS, consts))
        body = jnp.where(free, jnp.exp(x[size:]), consts[:3])
        c.update(zip(UNIFORM, body))
        return model_metrics(apply_profiles(family_chain(family, c), groups, x[:size]),
                             model, n)
    return metrics


# ---------------------------------------------------------------------------- the solver
@functools.lru_cache(maxsize=32)
def _build(family, groups, model, n, memory_size, method="lbfgs"):
    """``(init, run)`` for one problem shape: the design vector ``(y, log sp, log mn,
    log delta)`` in the product of the budgets and the box of the filament's parameters,
    minimised by the one loop of :func:`jaxswim._solver.build`."""
    metrics = _metrics_fn(family, groups, model, n)
    tiny = float(np.finfo(np.float64).tiny)
    size = sum(g.size for g in groups)

    def h_fn(x, args):
        consts, sign, index, free = args
        m = metrics(x, consts, free)
        f = jnp.stack([sign * m["V"], sign * m["X"], m["eta"]])[index]
        ok = (m["status"] == 0) & jnp.isfinite(f) & (f > 0)
        return jnp.where(ok, jnp.log(jnp.maximum(f, tiny)), -jnp.inf), (f, m)

    feasible = _solver.Product((_solver.Budgets(groups, size), _solver.Box(len(UNIFORM))))
    init, run, _ = _solver.build(h_fn, feasible, method=method, memory_size=memory_size)
    return init, run


# ------------------------------------------------------------------------------ results
@dataclasses.dataclass(frozen=True)
class ProfileResult(SolvedDesign):
    """Result of a profile optimisation (:func:`optimize` with ``free=`` profile names).

    The fields ``objective``, ``model``, ``epsilon``, ``value``, ``V``, ``X``, ``P``,
    ``eta``, ``converged``, ``status``, ``reason``, ``iterations``, ``evaluations``,
    ``method``, ``at_bound``, ``starts`` and ``history`` are those of every optimiser's result
    (:data:`DesignResult.FIELDS <jaxswim.DesignResult>`, first and in that order, as in
    :class:`~jaxswim.OptimizeResult`); ``design`` is the filament's ``sp, mn, delta`` at the
    optimum (the profiles are ``k``, ``h``).

    **Fields:**

    - ``links``: ``N``, the number of links of the filament.
    - ``objective``: ``'V'``, ``'X'`` or ``'eta'``; ``model``: ``'leading-order'`` or
      ``'full'``.
    - ``design``: the filament's ``sp, mn, delta`` at the optimum (also in ``constants``).
    - ``free``: the profiles optimised (in the order of :data:`PROFILES`), then the filament
      parameters freed with them.
    - ``constants``: the filament's ``sp, mn, delta`` (the optimum's, for those freed with
      the profiles; ``start`` holds their starting values), ``mh, kappa0, gamma``.
    - ``bounds_ratio``: ``(lo, hi)``, the range of every ratio to the uniform value.
    - ``y``: the design vector (log-ratios, in the order of ``free``): ``N`` entries for
      ``'magnetisation'``, ``N - 1`` for ``'stiffness'``, 1 for ``'attachment'``.
    - ``k``, ``h``: the optimal profiles, shape ``(N,)``, in filament units (``k_j`` in
      ``A / l``, ``k[0]`` the attachment; ``h_j`` in ``m l``); the uniform filament has
      ``k = (kappa0, 1, .., 1)`` and ``h = (1, .., 1)``.
    - ``value``, ``V``, ``X``, ``P``, ``eta``: the objective (as maximised, ``sign * V`` for
      ``'V'``) and the metrics at the optimum (``epsilon**2`` coefficients for the leading
      order, values at ``epsilon`` for the full model), in the filament's units
      (``L omega``, ``L``, ``zeta_n L^3 omega^2``).
    - ``uniform``: the same metrics ``V, X, P, eta`` of the uniform filament (at the start's
      ``sp, mn, delta``); ``gain``: ``value`` over the uniform filament's value of the same
      objective.
    - ``grad_norm``: norm of the projected gradient of ``log f`` in ``y`` (budget tangent
      space, components held at a bound removed); ``converged``: below ``gtol``.
    - ``iterations``, ``evaluations`` (value-and-gradient evaluations, line search included)
      of the returned start; ``status``, ``reason``: a :class:`~jaxswim.RESULTS` name and
      message.
    - ``at_bound``: names of profile entries at a ratio bound: ``"h_j"`` (link ``j = 1..N``),
      ``"k_j"`` (joint ``j = 0..N-1``; ``k_0`` the attachment, ``k[j]`` of the array), and
      of freed filament parameters at a bound.
    - ``residuals``: relative residuals of the budgets at the optimum (``"moment"``,
      ``"compliance"``, for the budgets present).
    - ``starts``: per-start ``value``, ``grad_norm``, ``iterations``, ``evaluations``,
      ``converged``.
    - ``epsilon``: the amplitude [rad] of the full model (``None`` for the leading order);
      ``sign``: the swimming direction of the uniform filament, ``+1`` or ``-1``.
    - ``history``: with ``history=True``, ``{"evaluations", "value"}``, arrays of shape
      ``(iterations, n_starts)`` after each iteration; else ``None`` (the default).
    - ``method``: ``"lbfgs"`` (default) or ``"newton"``.
    - ``family``: the :class:`~jaxswim.Filament` (with its drag model); default ``None``.
    - ``start``: the starting values of the filament parameters freed with the profiles
      (default ``{}``).
    """

    links: int
    free: tuple
    constants: dict
    bounds_ratio: tuple
    y: np.ndarray
    k: np.ndarray
    h: np.ndarray
    uniform: dict
    gain: float
    grad_norm: float
    residuals: dict
    sign: float
    family: Filament | None = None
    start: dict = dataclasses.field(default_factory=dict)

    def chain(self) -> Chain:
        """The optimal swimmer as a :class:`~jaxswim.Chain` (the family's drag model; the
        filament's ``epsilon``, 0 for a leading-order result)."""
        c = dict(self.constants, epsilon=0.0 if self.epsilon is None else self.epsilon)
        groups = _groups(self.links, tuple(f for f in self.free if f in PROFILES))
        return profile_chain(self.family or Filament(self.links), groups, self.y,
                             [c[k] for k in _CONSTS])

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
        if self.family is not None:
            out.update(drag_json(self.family))
        return out


def pose_profiles(objective, links, free, fix, constants, gamma, model, epsilon, bounds=None):
    """Check a profile problem (the owner of its rules; :class:`jaxswim.Problem` calls it at
    construction, :func:`optimize_profiles` before it compiles anything): ``(family, free,
    body, groups, epsilon, n, p, lo, hi)``: the :class:`~jaxswim.Filament`, the profiles
    and the freed filament parameters, the groups, the amplitude and the collocation's node
    count (0: leading order), the uniform filament's checked parameters and the log bounds
    of ``(sp, mn, delta)`` (equal for the fixed ones); ``ValueError`` naming what is
    wrong."""
    family = links if isinstance(links, Filament) else Filament(check_links(links))
    n_links = family.links
    free, body = split_free(free, n_links)
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {', '.join(OBJECTIVES)} for a profile "
                         f"optimisation; got objective={objective!r}")
    for k, v in (("fix", fix), ("constants", constants), ("bounds", bounds)):
        if v is not None and not isinstance(v, dict):
            raise ValueError(f"{k} must be a dict; got {k}={v!r}")
    for name in (fix or {}):
        if name not in UNIFORM:
            raise ValueError(f"fix names must be among {', '.join(UNIFORM)} for a profile "
                             f"optimisation (the uniform filament); got fix[{name!r}]")
    for name in (bounds or {}):
        if name not in body:
            raise ValueError(f"bounds apply to the filament parameters freed with the "
                             f"profiles ({', '.join(body) or 'none'}); got bounds[{name!r}]")
    for name in (constants or {}):
        if name not in ("mh", "kappa0"):
            raise ValueError(f"constants must be among mh, kappa0; got constants[{name!r}]")
    epsilon, n = check_model(model, epsilon)
    p = family.check({**family.defaults, **family.reference, **(fix or {}), **(constants or {}),
                      "gamma": positive_finite("gamma", gamma),
                      "epsilon": 0.0 if epsilon is None else epsilon})
    if "magnetisation" in free and p["mn"] == 0:
        raise ValueError("a magnetisation profile needs a magnetic tail; got mn=0.0")
    if "attachment" in free and p["kappa0"] == 0:
        raise ValueError("an attachment profile needs a spring to scale; got kappa0=0.0")
    # the body's box in log: the family's bounds (or those given) for the freed parameters;
    # the others are read from the constants (exactly, inf included) and sit at 0
    _, lo, hi, _ = resolve_bounds({}, dict(bounds or {}), family)
    for j, k in enumerate(UNIFORM):
        if k in body and not lo[j] <= p[k] <= hi[j]:
            raise ValueError(f"the start {k}={p[k]:g} lies outside its bounds "
                             f"[{lo[j]:g}, {hi[j]:g}]")
    held = np.array([k not in body for k in UNIFORM])
    return (family, free, body, _groups(n_links, free), epsilon, n, p,
            np.where(held, 0.0, np.log(lo)), np.where(held, 0.0, np.log(hi)))


def optimize_profiles(objective="V", links=16, *, free=("stiffness", "magnetisation"),
                      fix=None, constants=None, gamma=3.0, model="leading-order",
                      epsilon=None, bounds_ratio=DEFAULT_RATIO, bounds=None, n_starts=1,
                      seed=0, max_iterations=500, gtol=1e-8, memory_size=60,
                      method="lbfgs", progress: bool | Callable | None = None,
                      throw: bool = True, history: bool = False) -> ProfileResult:
    """Maximise ``objective`` over the stiffness and/or magnetisation profile of a filament
    (and any of its parameters ``sp, mn, delta`` freed with them).

    Called by :func:`~jaxswim.optimize` when its ``free`` names profiles; see the module
    docstring for the variables, the constraints and the method.

    **Arguments:**

    - ``objective``: ``'V'`` (default), ``'X'`` or ``'eta'`` (``V, X`` in the swimming
      direction of the uniform filament).
    - ``links``: ``N`` (default 16; 2 or more for magnetisation, 3 or more for stiffness), or
      a :class:`~jaxswim.Filament` (its drag model is the one optimised).
    - ``free``: profile names among :data:`PROFILES`, and any of ``'sp'``, ``'mn'``,
      ``'delta'`` to optimise with them (a tuple or a comma-separated string; default
      ``('stiffness', 'magnetisation')``).
    - ``fix``: the uniform filament, ``{"sp": .., "mn": .., "delta": ..}`` (defaults 3, 2,
      10; the start of a freed one); ``constants``: ``{"mh": .., "kappa0": ..}`` (defaults
      0, 2); ``bounds``: ``{name: (lo, hi)}`` of a freed parameter (default: the
      filament's, :attr:`Filament.bounds <jaxswim.Filament>`).
    - ``gamma``: slenderness of the links (default 3).
    - ``model``: ``'leading-order'`` (default; ``epsilon`` must be None) or ``'full'`` (needs
      ``epsilon``); ``epsilon``: the field amplitude [rad] of the full model (default
      ``None``).
    - ``bounds_ratio``: ``(lo, hi)``, the range of every ratio to the uniform value
      (``0 < lo <= 1 <= hi``; default ``(0.1, 10)``).
    - ``n_starts``: the uniform filament first, then ``n_starts - 1`` feasible random starts
      (the projection of log-uniform draws in the box; ``seed``, default 0); default 1.
    - ``method``: ``'lbfgs'`` (default) or ``'newton'`` (the exact Hessian, restricted to
      the budgets' tangent space).
    - ``max_iterations`` (default 500), ``gtol`` (on the projected gradient of ``log f``;
      default 1e-8), ``memory_size`` (L-BFGS pairs kept; default 60, about the number of
      variables at N = 32).
    - ``progress``: True for a line on stderr, or a callable
      ``(iteration, n_converged, n_starts, best)`` (default ``None``: silent).
    - ``throw``: raise ``RuntimeError`` with ``err.result`` when the best start did not
      converge (default True).
    - ``history``: record every start's evaluations and accepted value after each iteration
      into ``result.history`` (default False; one compiled call per iteration, so a little
      slower: for convergence plots).

    **Returns:** a :class:`ProfileResult`: the best converged start (the best finite one if
    none converged and ``throw=False``).
    """
    _config.ensure_x64()
    lo, hi = check_ratio(bounds_ratio)
    family, free, body, groups, epsilon, n, p, blo, bhi = pose_profiles(
        objective, links, free, fix, constants, gamma, model, epsilon, bounds)
    n_links = family.links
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
    bfree = np.array([k in body for k in UNIFORM])
    init, run = _build(family, groups, model, n, int(memory_size), method)
    data = ((jnp.asarray(lo), jnp.asarray(hi)),
            (jnp.asarray(blo), jnp.asarray(bhi), jnp.asarray(bfree)))
    xb = np.array([math.log(p[k]) if bfree[j] else 0.0 for j, k in enumerate(UNIFORM)])
    # the uniform filament's metrics (and so the swimming direction) from one evaluation by
    # the optimiser's own compiled loop: no separate compilation of the model
    x_u = jnp.asarray(np.concatenate([np.zeros(size), xb])[None])
    probe = run(init(x_u, data, 1.0), data,
                (consts, jnp.asarray(1.0), jnp.asarray(0, jnp.int32), jnp.asarray(bfree)),
                jnp.asarray(gtol), 1.0, 1, 1)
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
    y0 = np.array(_project_batch(jnp.asarray(y0), groups, jnp.asarray(lo), jnp.asarray(hi)))
    y0[0] = 0.0  # the uniform filament itself, exactly
    x0 = jnp.asarray(np.concatenate([y0, np.tile(xb, (int(n_starts), 1))], axis=1))
    args = (consts, jnp.asarray(sign), jnp.asarray(index, jnp.int32), jnp.asarray(bfree))
    record = {"evaluations": [], "value": []}

    def keep(carry):
        record["evaluations"].append(np.asarray(carry["evals"]))
        record["value"].append(np.asarray(carry["f"], float))

    carry = solve(run, init(x0, data, 1.0), (data, args, jnp.asarray(gtol), 1.0),
                  int(max_iterations), 20 * int(max_iterations),
                  progress_fn(progress, "optimize profiles"), record=keep if history else None)
    fs, gn, conv, codes, best = pick_start(carry, gtol, objective)
    x = np.asarray(carry["x"][best], float)
    y = x[:size]
    m = {k: float(v[best]) for k, v in carry["metrics"].items()}
    status, reason = RESULTS.name(codes[best]), RESULTS.message(codes[best])
    prof = profiles_of(n_links, groups, y, p["kappa0"])
    at_bound = []
    for g in groups:
        tag, first = _ENTRY[g.name]
        for j in range(g.size):
            v = y[g.start + j]
            if abs(v - math.log(lo)) < REPORT_AT_BOUND or abs(v - math.log(hi)) < REPORT_AT_BOUND:
                at_bound.append(f"{tag}_{first + j}")
    xb_opt = x[size:]
    at_bound += [k for j, k in enumerate(UNIFORM) if bfree[j] and (
        abs(xb_opt[j] - blo[j]) < REPORT_AT_BOUND or abs(xb_opt[j] - bhi[j]) < REPORT_AT_BOUND)]
    constants_out = {k: p[k] for k in _CONSTS if k != "epsilon"}
    constants_out.update({k: float(math.exp(xb_opt[j])) for j, k in enumerate(UNIFORM)
                          if bfree[j]})
    result = ProfileResult(
        links=n_links, objective=objective, model=model, free=free + body,
        design={k: constants_out[k] for k in UNIFORM},
        constants=constants_out, bounds_ratio=(lo, hi), y=y,
        k=prof["k"], h=prof["h"], value=float(fs[best]), V=m["V"], X=m["X"], P=m["P"],
        eta=m["eta"], uniform=uniform, gain=float(fs[best]) / u_value,
        grad_norm=float(gn[best]), iterations=int(carry["it"][best]),
        evaluations=int(carry["evals"][best]), converged=bool(conv[best]), status=status,
        reason=reason, at_bound=at_bound, residuals=budget_residuals(n_links, groups, y),
        starts=dict(value=fs, grad_norm=gn, iterations=np.asarray(carry["it"]),
                    evaluations=np.asarray(carry["evals"]), converged=conv),
        epsilon=epsilon, sign=sign,
        history={k: np.array(v) for k, v in record.items()} if history else None,
        method=method, family=family, start={k: p[k] for k in body})
    if throw and not result.converged:
        raise_unconverged(result, gtol)
    return result


def objective_fn(objective="V", links=16, *, free=("stiffness", "magnetisation"), fix=None,
                 constants=None, gamma=3.0, model="leading-order", epsilon=None):
    """``(f, size, groups, consts)``: the jitted objective ``f(y) -> value`` (``-inf``
    where the steady state fails) of a profile problem (profiles only), for other optimisers
    (the CMA-ES and random-search baselines of ``benchmarks/profiles.py``); ``f`` vmaps
    over ``y``."""
    family, free, body, groups, epsilon, n, p, _, _ = pose_profiles(
        objective, links, free, fix, constants, gamma, model, epsilon)
    if body:
        raise ValueError(f"objective_fn takes profiles only; got free={free + body!r}")
    consts = jnp.asarray([p[k] for k in _CONSTS])
    raw = _metrics_fn(family, groups, model, n)
    size = sum(g.size for g in groups)
    nofree = jnp.zeros(len(UNIFORM), bool)
    pad = jnp.zeros(len(UNIFORM))
    sign = 1.0 if float(jax.jit(raw)(jnp.zeros(size + 3), consts, nofree)["V"]) >= 0 else -1.0
    index = OBJECTIVES.index(objective)

    @jax.jit
    def f(y):
        m = raw(jnp.concatenate([y, pad]), consts, nofree)
        v = jnp.stack([sign * m["V"], sign * m["X"], m["eta"]])[index]
        return jnp.where((m["status"] == 0) & jnp.isfinite(v), v, -jnp.inf)

    return f, size, groups, consts
