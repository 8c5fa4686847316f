"""The field waveform as a design variable: optimal actuation under a peak or RMS bound.

The drive is ``epsilon w(tau)`` with the ``K``-harmonic shape
``w = sum_k a_k sin(k tau) + b_k cos(k tau)`` (:class:`~jaxswim.Waveform`). The design
variables are the ``2K`` coefficients (``parity="odd"``: those of the odd harmonics only,
which keeps the half-wave symmetry and so the collocation's half-period fast path), and,
optionally, the body parameters of the family (those not in ``fix``, in log, within their
bounds). The constraint bounds the applied drive by the sinusoid's (``docs/theory/waveforms.md``,
"Waveform optimisation"):

- ``"peak"``: ``max_tau |w(tau)| <= 1`` (the field direction never exceeds ``epsilon``;
  for coils, ``|B_y| <= epsilon B0``);
- ``"rms"``: ``sqrt(<w^2>) <= 1 / sqrt 2``, i.e. ``sum_k a_k^2 + b_k^2 <= 1``.

Method: SLSQP (``scipy.optimize``, the sequential quadratic programme for smooth
inequality constraints) on the objective ``-sign f / |f(start)|``, with its gradient from
JAX (exact, by the implicit-function theorem for the full model). The RMS bound is one
smooth constraint. The peak bound is imposed at ``G = 64 K`` equispaced phases
(``1 - w(tau_g)^2 >= 0``); between them a ``K``-harmonic shape can exceed its samples
slightly, so the returned waveform is divided by ``max(1, max_tau |w|)``, the peak found by
Newton's method on ``w' = 0`` (:func:`~jaxswim._drive.peak`): the constraint holds on the
waveform actually applied, to rounding, and the metrics are those of that waveform.

Starts: the sinusoid ``w = sin tau``, the peak-normalised ``K``-harmonic square wave (for the
peak bound), and random shapes scaled onto the bound (``n_starts`` in all). The best
sinusoid under the same constraint and free parameters (the same method with ``K = 1``)
is the reference of the reported ``gain``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import sys
import time
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from . import _config
from ._chain import Chain
from ._collocation import waveform_nodes
from ._design import Filament, PaperCase, drag_json
from ._drive import ACTUATIONS, Waveform, _check_harmonics, peak
from ._metrics import RESULTS
from ._model import CASES
from ._params import optimize_params
from ._problem import (design_chain, family_of, SolvedDesign, check_model, check_names,
                       family_chain, family_constants, model_metrics, positive_finite,
                       resolve_bounds, swim_sign)
from ._profiles import (DEFAULT_RATIO, _groups, apply_profiles, check_ratio, project,
                        split_free, y_of)
from ._solver import REPORT_AT_BOUND, slsqp

CONSTRAINTS = ("peak", "rms")
PARITIES = ("all", "odd")
OBJECTIVES = ("V", "X", "eta")
#: value of the scaled objective where the steady state fails (SLSQP backtracks from it)
_FAILED = 1e3


def _selected(harmonics: int, parity: str) -> np.ndarray:
    k = np.arange(1, harmonics + 1)
    return k if parity == "all" else k[k % 2 == 1]


def _shape(c, K, sel):
    """Full ``(a, b)`` (K,) from the free coefficients ``c = (a_sel, b_sel)``."""
    m = sel.size
    a = jnp.zeros(K, c.dtype).at[sel - 1].set(c[:m])
    b = jnp.zeros(K, c.dtype).at[sel - 1].set(c[m:2 * m])
    return a, b


def with_drive(ch: Chain, a, b, actuation, half) -> Chain:
    """``ch`` driven by the shape ``(a, b)`` (by :meth:`Chain.replace`: every other field,
    the drag model included, is the chain's own)."""
    return ch.replace(waveform=Waveform(a, b, actuation=actuation, half_wave=half))


@functools.lru_cache(maxsize=32)
def _build(family, model, n, K, sel_key, actuation, parity, groups=()):
    """The jitted value-and-gradient of the scaled objective (with the metrics as aux) for
    one problem shape: one compilation serves the waveform, its sinusoid reference (the
    other coefficients locked at zero) and the final evaluation. The design vector is
    ``(c, log p, y)``: the free coefficients, the family's log design parameters and the
    profiles of ``groups`` (a filament's; none by default)."""
    sel = np.asarray(sel_key)
    m = 2 * sel.size
    k = len(family.design)
    half = parity == "odd"

    def metrics(x, pfix, free, consts, case_id):
        c, logp, y = x[:m], x[m:m + k], x[m + k:]
        q = dict(zip(family.design, jnp.where(free, jnp.exp(logp), pfix)))
        q.update(zip(family.constants, consts))
        ch = apply_profiles(family_chain(family, q, case_id), groups, y)
        a, b = _shape(c, K, sel)
        return model_metrics(with_drive(ch, a, b, actuation, half), model, n)

    def loss(x, pfix, free, consts, case_id, sign, index, scale):
        mt = metrics(x, pfix, free, consts, case_id)
        f = jnp.stack([sign * mt["V"], sign * mt["X"], mt["eta"]])[index]
        ok = (mt["status"] == 0) & jnp.isfinite(f)
        return jnp.where(ok, -f / scale, _FAILED), mt

    return jax.jit(jax.value_and_grad(loss, has_aux=True))


@dataclasses.dataclass(frozen=True)
class WaveformResult(SolvedDesign):
    """Result of a waveform optimisation (:func:`optimize` with ``waveform=K``).

    The fields ``objective``, ``model``, ``epsilon``, ``design``, ``value``, ``V``, ``X``,
    ``P``, ``eta``, ``converged``, ``status``, ``reason``, ``iterations``, ``evaluations``,
    ``method``, ``at_bound``, ``starts`` and ``history`` are those of every optimiser's result
    (:data:`DesignResult.FIELDS <jaxswim.DesignResult>`, first and in that order, as in
    :class:`~jaxswim.OptimizeResult`); ``method`` is ``"slsqp"``.

    **Fields:**

    - ``objective``: ``'V'``, ``'X'`` or ``'eta'``; ``model``: ``'leading-order'`` or
      ``'full'``.
    - ``family``: the model family, a :class:`~jaxswim.PaperCase` or
      :class:`~jaxswim.Filament` (with its drag model).
    - ``harmonics``: ``K``, the number of harmonics of the shape; ``constraint``: ``'peak'``
      or ``'rms'``; ``actuation``: ``'direction'`` or ``'coils'``; ``parity``: ``'all'`` or
      ``'odd'``.
    - ``design``: the body parameters (free or fixed), natural units of the family;
      ``fixed``: ``{name: value}`` of the fixed ones.
    - ``a``, ``b``: the optimal shape's sine and cosine coefficients, shape ``(K,)``, per unit
      ``epsilon``: the applied drive is ``epsilon w(tau)`` (rad for ``"direction"``, ``B0``
      for ``"coils"``); ``peak``, ``rms``: ``max |w|`` and ``sqrt(<w^2>)`` of that shape.
    - ``value``, ``V``, ``X``, ``P``, ``eta``: the objective (as maximised, ``sign * V`` for
      ``'V'``) and the metrics of the applied waveform (``epsilon**2`` coefficients for the
      leading order, values at ``epsilon`` for the full model), in the family's units.
    - ``sinusoid``: the best sinusoid under the same constraint and free parameters
      (``value, V, X, P, eta``, ``converged``, its coefficients ``a, b`` and its ``design``;
      with profiles, its ``profiles``); ``None`` with ``sinusoid=False``. ``gain``:
      ``value / sinusoid value`` (``None`` without the sinusoid).
    - ``converged``: SLSQP reported success and the steady state converged;
      ``status``, ``reason``: a :class:`~jaxswim.RESULTS` name and message; ``message``:
      SLSQP's.
    - ``iterations``, ``evaluations``: SLSQP iterations and objective (value-and-gradient)
      evaluations of the returned start.
    - ``starts``: per-start ``value`` (nan where it failed), ``converged``, ``kind``
      (``'sinusoid'``, ``'square'`` or ``'random'``). A ``KeyboardInterrupt`` during a start
      after the first returns the finished starts' best (with a line on stderr) instead of
      losing them.
    - ``epsilon``: the amplitude of the full model (rad, or ``B0`` for coils; ``None`` for
      the leading order); ``gamma``: the tail slenderness.
    - ``sign``: the swimming direction, ``+1`` or ``-1`` (as in
      :class:`~jaxswim.OptimizeResult`).
    - ``at_bound``: free body parameters that end within 1e-9 (in log) of a bound (default
      ``[]``).
    - ``method``: ``"slsqp"`` (the default).
    - ``profiles``: with profiles optimised together with the waveform (a filament),
      ``{"k", "h", "y"}``: the optimal profiles ``k``, ``h`` (lists of length ``N``, in
      filament units as in :class:`~jaxswim.ProfileResult`) and the design vector ``y``;
      ``None`` (the default) otherwise.
    - ``free``: the profile names optimised (default ``()``: none).
    - ``constants``: the family's constants other than ``gamma`` and ``epsilon`` (a
      filament's ``mh``, ``kappa0``; empty for the paper's cases; default ``{}``).
    - ``history``: ``None`` (not recorded by the waveform optimisation).

    ``chain()`` is the optimal swimmer, a :class:`~jaxswim.Chain`.
    """

    family: object
    harmonics: int
    constraint: str
    actuation: str
    parity: str
    fixed: dict
    a: np.ndarray
    b: np.ndarray
    peak: float
    rms: float
    sinusoid: dict | None
    gain: float | None
    message: str
    gamma: float
    sign: float
    profiles: dict | None = None
    free: tuple = ()
    constants: dict = dataclasses.field(default_factory=dict)

    def chain(self) -> Chain:
        """The optimal swimmer as a :class:`~jaxswim.Chain`: the family's chain at
        ``design`` and ``constants`` (its drag model and wall; ``epsilon``, 0 for a
        leading-order result), with the profiles (if any), driven by :attr:`waveform`."""
        ch = design_chain(self.family, self.design, self.constants, self.gamma, self.epsilon)
        if self.profiles is not None:
            names = self.free or _held_names(self.family.links)
            ch = apply_profiles(ch, _groups(self.family.links, names),
                                jnp.asarray(self.profiles["y"]))
        return ch.replace(waveform=self.waveform)

    @property
    def waveform(self) -> Waveform:
        """The optimal shape as a :class:`~jaxswim.Waveform` (apply it with the model's
        ``epsilon``)."""
        return Waveform(self.a, self.b, actuation=self.actuation)

    def to_dict(self) -> dict:
        """The CLI's JSON object: the optimiser's usual keys, then ``waveform``, ``sinusoid``
        and ``gain``. ``waveform.a, b`` are the applied coefficients (``epsilon`` times the
        shape: rad, or ``B0`` for coils) for the full model, the shape for the leading
        order."""
        fam = self.family
        out = {"case": fam.case} if isinstance(fam, PaperCase) else {"links": fam.links}
        out.update(objective=self.objective, model=self.model, **self.design)
        out.update(value=self.value, V=self.V, X=self.X, P=self.P, eta=self.eta,
                   iterations=self.iterations, converged=self.converged,
                   at_bound=self.at_bound, status=self.status,
                   reason=self.reason, method=self.method, evaluations=self.evaluations,
                   epsilon=self.epsilon, gamma=self.gamma)
        scale = 1.0 if self.epsilon is None else self.epsilon
        out["waveform"] = {
            "a": [scale * float(v) for v in self.a], "b": [scale * float(v) for v in self.b],
            "harmonics": self.harmonics, "actuation": self.actuation,
            "constraint": self.constraint, "parity": self.parity,
            "peak": scale * self.peak, "rms": scale * self.rms,
            "units": ("shape per unit epsilon" if self.epsilon is None else
                      ("rad" if self.actuation == "direction" else "B0"))}
        out["sinusoid"] = self.sinusoid
        out["gain"] = self.gain
        if self.profiles is not None:
            out.update(free=list(self.free), profiles={k: self.profiles[k] for k in ("k", "h")})
        out.update(drag_json(fam))
        return out


def _check_choice(name, value, options):
    if value not in options:
        raise ValueError(f"{name} must be one of {', '.join(options)}; got {name}={value!r}")
    return value


def _peak_matrix(K, sel, G):
    """``E`` (G, 2m): ``w(tau_g) = E @ c`` at ``G`` equispaced phases."""
    tau = 2 * math.pi * np.arange(G) / G
    return np.concatenate([np.sin(np.outer(tau, sel)), np.cos(np.outer(tau, sel))], axis=1)


def _onto_bound(c, K, sel, constraint):
    """``c`` scaled so that the constraint is active (peak 1, or unit norm)."""
    if constraint == "rms":
        return c / np.linalg.norm(c)
    m = sel.size
    a, b = np.zeros(K), np.zeros(K)
    a[sel - 1], b[sel - 1] = c[:m], c[m:]
    return c / peak(a, b)


def _feasible(c, K, sel, constraint):
    """``c`` divided by ``max(1, size)``: the exact peak (Newton) or the norm."""
    m = sel.size
    a, b = np.zeros(K), np.zeros(K)
    a[sel - 1], b[sel - 1] = c[:m], c[m:]
    size = peak(a, b) if constraint == "peak" else float(np.linalg.norm(c))
    return c / max(1.0, size)


def _coefficient_starts(K, sel, constraint, n_starts, seed):
    m = sel.size
    starts, kinds = [], []
    c = np.zeros(2 * m)
    c[0] = 1.0  # sin(tau): k = 1 is always selected
    starts.append(c)
    kinds.append("sinusoid")
    if K > 1 and len(starts) < n_starts:
        sq = np.where(sel % 2 == 1, 4 / (math.pi * sel), 0.0)
        starts.append(_onto_bound(np.concatenate([sq, np.zeros(m)]), K, sel, constraint))
        kinds.append("square")
    rng = np.random.default_rng(seed)
    while len(starts) < n_starts:
        c = rng.normal(size=2 * m) / np.sqrt(np.concatenate([sel, sel]))
        starts.append(_onto_bound(c, K, sel, constraint))
        kinds.append("random")
    return starts, kinds


def iteration_limit(max_iterations, n: int) -> int:
    """SLSQP's iteration limit for ``n`` variables: ``max_iterations``, or by default
    (``None``) 200, or 10 per variable where that is more (a quasi-Newton method gains its
    curvature one direction per iteration: the 16-link profiles with a 5-harmonic waveform
    needed 231)."""
    return max(200, 10 * int(n)) if max_iterations is None else int(max_iterations)


def _run_slsqp(vg, args, x0, K, sel, constraint, llo, lhi, max_iterations, ftol, lock,
               groups=(), ratio=(0.1, 10.0), held=False):
    """SLSQP (:func:`jaxswim._solver.slsqp`) from ``x0 = (c, log p, y)`` (coefficients where
    ``lock`` held at zero; the profiles ``y`` of ``groups`` within ``ratio`` and on their
    budgets, equality constraints, or with ``held`` fixed at their values in ``x0``);
    returns ``(x, code, message, iterations, evaluations)``."""
    m = 2 * sel.size
    nx = x0.size
    off = m + len(llo)  # where the profiles start

    def value_and_grad(x):
        (val, _), g = vg(jnp.asarray(x), *args)
        return val, g

    if constraint == "peak":
        E = _peak_matrix(K, sel, max(256, 64 * K))
        cons = [{"type": "ineq", "fun": lambda x: 1.0 - (E @ x[:m]) ** 2,
                 "jac": lambda x: np.concatenate(
                     [-2 * (E @ x[:m])[:, None] * E, np.zeros((E.shape[0], nx - m))], axis=1)}]
    else:
        cons = [{"type": "ineq", "fun": lambda x: np.array([1.0 - x[:m] @ x[:m]]),
                 "jac": lambda x: np.concatenate([-2 * x[:m], np.zeros(nx - m)])[None]}]
    for g in () if held else groups:
        if g.sigma == 0:
            continue
        sl = slice(off + g.start, off + g.start + g.size)

        def budget(x, g=g, sl=sl):
            return np.array([np.sum(np.exp(g.sigma * x[sl])) / g.count - 1.0])

        def budget_jac(x, g=g, sl=sl):
            J = np.zeros((1, nx))
            J[0, sl] = g.sigma * np.exp(g.sigma * x[sl]) / g.count
            return J
        cons.append({"type": "eq", "fun": budget, "jac": budget_jac})
    ny = nx - off
    bounds = ([(0.0, 0.0) if lk else (-2.0, 2.0) for lk in lock] + list(zip(llo, lhi))
              + ([(float(v), float(v)) for v in x0[off:]] if held
                 else [(math.log(ratio[0]), math.log(ratio[1]))] * ny))
    # (fixed body parameters have lo = hi)
    return slsqp(value_and_grad, x0, bounds=bounds, constraints=cons,
                 max_iterations=max_iterations, ftol=ftol, failed=_FAILED)


def pose_waveform(objective="V", case="i", *, links=None, harmonics=7, constraint="peak",
                  actuation="direction", parity="all", model="leading-order", epsilon=None,
                  gamma=3.0, fix=None, bounds=None, constants=None, free=None,
                  bounds_ratio=DEFAULT_RATIO, profiles=None) -> dict:
    """Check a waveform problem (the owner of its rules; :class:`jaxswim.Problem` calls it at
    construction, :func:`optimize_waveform` before it compiles anything): a dict with ``K``,
    the ``family``, ``epsilon`` and the collocation's node count ``n``, the profile
    ``groups`` and ``ratio`` bounds, whether profiles are ``held`` (and their ``held_k``,
    ``held_h``), the body's ``fix``, ``fixed`` values and bounds ``lo``, ``hi``, and the
    constants (``consts``, ``cvec``); ``ValueError`` naming what is wrong."""
    K = _check_harmonics(harmonics)
    _check_choice("constraint", constraint, CONSTRAINTS)
    _check_choice("actuation", actuation, ACTUATIONS)
    _check_choice("parity", parity, PARITIES)
    _check_choice("objective", objective, OBJECTIVES)
    family = family_of(case, links)
    PARAMS = family.design
    epsilon, n = check_model(model, epsilon)
    if model == "full":
        n = waveform_nodes(epsilon, K, actuation)  # the drive's peak is at most epsilon
    for k, v in (("fix", fix), ("bounds", bounds), ("constants", constants)):
        if v is not None and not isinstance(v, dict):
            raise ValueError(f"{k} must be a dict; got {k}={v!r}")
    groups, ratio = (), check_ratio(bounds_ratio)
    held = profiles is not None  # before free= names its profiles
    held_k = held_h = None
    if free is not None:  # profiles with the waveform: the body is what free names
        if not isinstance(family, Filament):
            raise ValueError("profiles (free=) need a filament: pass links=N; got "
                             f"free={free!r} with {family.describe()}")
        names, body_free = split_free(free, family.links)
        groups = _groups(family.links, names)
        check_names("fix", dict(fix or {}), PARAMS)
        fix = {k: (fix or {}).get(k, family.reference[k]) for k in PARAMS
               if k not in body_free}
    elif bounds_ratio != DEFAULT_RATIO:
        raise ValueError(f"bounds_ratio applies with profiles only (free=); got "
                         f"bounds_ratio={bounds_ratio!r}")
    if held:
        if free is not None:
            raise ValueError("give free= (profiles optimised with the waveform) or profiles= "
                             f"(profiles held), not both; got free={free!r}")
        if not isinstance(family, Filament):
            raise ValueError("profiles= needs a filament: pass links=N; got "
                             f"{family.describe()}")
        held_k, held_h = _held_profiles(profiles, family.links)
        groups = _groups(family.links, _held_names(family.links))
    fixed, lo, hi, _ = resolve_bounds(dict(fix or {}), dict(bounds or {}), family)
    consts, cvec = family_constants(family, constants, float(gamma), epsilon)
    return dict(K=K, family=family, epsilon=epsilon, n=n, groups=groups, ratio=ratio,
                held=held, held_k=held_k, held_h=held_h, fix=fix, fixed=fixed, lo=lo, hi=hi,
                consts=consts, cvec=cvec)


def optimize_waveform(objective="V", case="i", *, links=None, harmonics=7, constraint="peak",
                      actuation="direction", parity="all", model="leading-order",
                      epsilon=None, gamma=3.0, fix=None, bounds=None, constants=None,
                      start=None, n_starts=4, seed=0, max_iterations=None, ftol=1e-12,
                      sinusoid=True, free=None, bounds_ratio=DEFAULT_RATIO, profiles=None,
                      progress: bool | Callable | None = None,
                      throw=True) -> WaveformResult:
    """Maximise ``objective`` over the field waveform (and any free body parameters).

    Called by :func:`~jaxswim.optimize` when its ``waveform`` is given; see the module
    docstring for the variables, the constraints and how they are enforced.

    **Arguments:**

    - ``objective``: ``'V'``, ``'X'`` or ``'eta'`` (default ``'V'``; ``V, X`` in the swimming
      direction, as in :func:`~jaxswim.optimize`).
    - ``case``: ``'i'`` (default), ``'ii'``, ``'iii'``, or a :class:`~jaxswim.PaperCase` or
      :class:`~jaxswim.Filament` (its drag model is the one optimised).
    - ``links``: ``N`` for the ``N``-link filament (default ``None``: the paper's ``case``).
    - ``harmonics``: ``K >= 1`` (default 7); ``constraint``: ``'peak'`` (default) or
      ``'rms'``; ``actuation``: ``'direction'`` (default) or ``'coils'``; ``parity``:
      ``'all'`` harmonics (default; full-period collocation) or ``'odd'`` only (half-wave
      symmetric, the half-period fast path).
    - ``model``: ``'leading-order'`` (default; ``epsilon`` must be None) or ``'full'``
      (needs ``epsilon``); ``epsilon``: the amplitude of the full model [rad] (``B0`` for
      coils): the applied drive is ``epsilon w(tau)`` (default ``None``).
    - ``gamma``: tail slenderness (default 3).
    - ``fix``: body parameters held fixed (the others are free, within ``bounds``, as in
      :func:`~jaxswim.optimize`); ``bounds``: ``{name: (lo, hi)}`` of free body parameters
      in natural units (default: the family's); ``constants``: the family's constants as
      there (a filament's ``mh``, ``kappa0``).
    - ``start``: ``{name: value}`` start of the free body parameters (default: the best
      sinusoid's design, from :func:`~jaxswim.optimize` with the same free parameters; with
      profiles, the uniform filament's for the sinusoid reference, and that reference's
      profiles and design for the ``K`` harmonics).
    - ``n_starts`` (default 4): the sinusoid, the square wave (peak bound) and random
      shapes (``seed``, default 0); ``max_iterations`` (default ``None``: 200, or 10 per
      variable of the problem where that is more: a quasi-Newton method builds its
      curvature one direction per iteration), ``ftol`` (default 1e-12): SLSQP's iteration
      limit and tolerance on the scaled objective.
    - ``sinusoid``: also solve the ``K = 1`` problem for the reference ``gain`` (default
      True).
    - ``free``, ``bounds_ratio``: with a filament, per-link profiles (and any of ``sp, mn,
      delta``) optimised together with the waveform, as in
      :func:`~jaxswim.optimize_profiles` (default ``free=None``: no profiles;
      ``bounds_ratio`` default ``(0.1, 10)``): the body parameters free are then those that
      ``free`` names (the others at ``fix`` or 3, 2, 10), the budgets are equality
      constraints of SLSQP, and the returned profiles are projected onto them exactly.
    - ``profiles``: with a filament, per-link profiles **held** while the waveform (and any
      body parameter not in ``fix``) is optimised: a :class:`~jaxswim.ProfileResult` (its
      ``k``, ``h``), or a mapping with ``"k"`` and ``"h"``, each of shape ``(N,)``, positive,
      in filament units (``k_j`` in ``A / l``, ``k_0`` the attachment; ``h_j`` in ``m l``).
      For a tail that is already made, or to optimise "the profiles, then the waveform"
      (default ``None``: the uniform filament). Not with ``free``.
    - ``progress``: True for a line per start on stderr, or a callable
      ``(start_index, n_starts, best_value)`` (default ``None``: silent); ``throw``: raise
      ``RuntimeError`` (result at ``err.result``) when no start converged (default True).

    **Returns:** a :class:`WaveformResult`: the best converged start (the best finite one if
    none converged and ``throw=False``).
    """
    _config.ensure_x64()
    for k, v in (("n_starts", n_starts), ("max_iterations", max_iterations)):
        if k == "max_iterations" and v is None:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"{k} must be a positive integer; got {k}={v!r}")
    for k, v in (("sinusoid", sinusoid), ("throw", throw)):
        if not isinstance(v, bool):
            raise ValueError(f"{k} must be True or False; got {k}={v!r}")
    posed = pose_waveform(objective, case, links=links, harmonics=harmonics,
                          constraint=constraint, actuation=actuation, parity=parity,
                          model=model, epsilon=epsilon, gamma=gamma, fix=fix, bounds=bounds,
                          constants=constants, free=free, bounds_ratio=bounds_ratio,
                          profiles=profiles)
    K, family, epsilon, n, groups, ratio, held, held_k, held_h, fix = (posed[k] for k in (
        "K", "family", "epsilon", "n", "groups", "ratio", "held", "held_k", "held_h", "fix"))
    fixed, lo, hi, consts, cvec = (posed[k] for k in ("fixed", "lo", "hi", "consts", "cvec"))
    PARAMS = family.design
    sign = swim_sign(family, cvec)
    free_body = np.array([p not in fixed for p in PARAMS])
    pfix = np.array([fixed.get(k, 1.0) for k in PARAMS])
    case_id = CASES.index(family.case) if isinstance(family, PaperCase) else 0

    # the free body parameters' start: given, the uniform filament's (with profiles), or
    # the best sinusoid's design
    if free_body.any():
        if start is not None:
            if not isinstance(start, dict):
                raise ValueError(f"start must be a dict of parameter values; got "
                                 f"start={start!r}")
            check_names("start", start, PARAMS)
            body = {k: positive_finite(f"start[{k!r}]", start.get(k, family.reference[k]))
                    for k in PARAMS}
        elif groups:
            body = dict(family.reference)
        else:
            ref = optimize_params(objective, family, model=model, epsilon=epsilon,
                                  gamma=gamma, fix=fix, bounds=bounds, constants=constants,
                                  throw=False)
            body = dict(ref.design)
        p0 = np.array([fixed.get(k, body[k]) for k in PARAMS])
    else:
        p0 = pfix
    ny = sum(g.size for g in groups)
    y0 = y_of(groups, held_k, held_h, consts["kappa0"]) if held else np.zeros(ny)
    x_body = np.concatenate([np.log(np.clip(p0, lo, hi)), y0])
    llo, lhi = np.log(lo), np.log(hi)
    index = OBJECTIVES.index(objective)
    fam_key = (dataclasses.replace(family, case="i") if isinstance(family, PaperCase)
               else family)
    report = _reporter(progress)

    sel = _selected(K, parity)
    vg = _build(fam_key, model, n if model == "full" else 0, K, tuple(int(v) for v in sel),
                actuation, parity, groups)
    base = (jnp.asarray(pfix), jnp.asarray(free_body), jnp.asarray(cvec),
            jnp.asarray(case_id, jnp.int32), jnp.asarray(sign), jnp.asarray(index, jnp.int32))
    msel = sel.size
    kb = len(PARAMS)

    def evaluate(x):
        (_, mt), _ = vg(jnp.asarray(x), *base, jnp.asarray(1.0))
        return {k: float(v) if k != "status" else int(v) for k, v in mt.items()}

    def feasible(x):
        """The waveform scaled onto its bound, the profiles projected onto their budgets:
        the constraints hold on what is evaluated and returned, to rounding."""
        c = _feasible(x[:2 * msel], K, sel, constraint)
        y = x[2 * msel + kb:]
        if groups and not held:
            y = np.asarray(project(jnp.asarray(y), groups, ratio[0], ratio[1]))
        return np.concatenate([c, x[2 * msel:2 * msel + kb], y])

    def solve(n_starts_, label, sinusoid_only=False):
        lock = np.zeros(2 * msel, bool)
        if sinusoid_only:
            lock[:] = True
            lock[0] = lock[msel] = False  # a_1, b_1
        cs, kinds = _coefficient_starts(K, sel, constraint, n_starts_, seed)
        m0 = evaluate(np.concatenate([cs[0], x_body]))
        f0 = {"V": sign * m0["V"], "X": sign * m0["X"], "eta": m0["eta"]}[objective]
        if int(m0["status"]) != 0 or not math.isfinite(f0) or f0 == 0:
            raise ValueError(f"the sinusoidal start has no valid steady state (status "
                             f"{RESULTS.name(int(m0['status']))}, {objective} = {f0!r}) at "
                             f"{dict(zip(PARAMS, p0))}")
        args = base + (jnp.asarray(abs(f0)),)
        runs = []
        for i, c0 in enumerate(cs):
            x0 = np.concatenate([c0, x_body])
            iters = iteration_limit(max_iterations, x0.size)
            try:
                x, code, message, nit, evals = _run_slsqp(
                    vg, args, x0, K, sel, constraint, llo, lhi, iters, ftol, lock, groups,
                    ratio, held)
            except KeyboardInterrupt:
                if not runs:
                    raise
                # keep what the finished starts computed
                print(f"optimize waveform ({label}): interrupted; returning the best of the "
                      f"{len(runs)} finished start(s) of {len(cs)}", file=sys.stderr)
                break
            xf = feasible(x)
            mt = evaluate(xf)
            value = {"V": sign * mt["V"], "X": sign * mt["X"], "eta": mt["eta"]}[objective]
            if mt["status"] != 0:
                code = mt["status"]
            elif not math.isfinite(value):
                code = RESULTS.nonfinite
            runs.append(dict(x=xf, m=mt, value=value if mt["status"] == 0 else math.nan,
                             converged=code == RESULTS.successful, code=code,
                             message=message, nit=nit, evals=evals, kind=kinds[i]))
            report(label, i, len(cs), max((r["value"] for r in runs
                                           if math.isfinite(r["value"])), default=math.nan))
        conv = [r for r in runs if r["converged"]]
        pool = conv or [r for r in runs if math.isfinite(r["value"])]
        if not pool:
            raise RuntimeError(f"every start of the waveform optimisation failed (K={K}, "
                               f"{constraint}, {model}): statuses "
                               f"{[RESULTS.name(r['code']) for r in runs]}")
        return max(pool, key=lambda r: r["value"]), runs

    def design_of(x):
        return {k: float(v) for k, v in zip(
            PARAMS, np.where(free_body, np.exp(x[2 * msel:2 * msel + kb]), pfix))}

    sin_ref = None
    if sinusoid:
        best1, _ = solve(1, "sinusoid", sinusoid_only=True)
        sin_ref = dict(value=best1["value"], V=best1["m"]["V"], X=best1["m"]["X"],
                       P=best1["m"]["P"], eta=best1["m"]["eta"],
                       converged=best1["converged"],
                       a=float(best1["x"][0]), b=float(best1["x"][msel]),
                       design=design_of(best1["x"]))
        if groups:
            sin_ref["profiles"] = _profile_lists(family, groups, best1["x"][2 * msel + kb:],
                                                 consts)
        if groups and start is None:
            # with profiles, the K-harmonic starts take the sinusoid optimum's profiles and
            # body (as without profiles they take the best sinusoid's design): the sinusoid
            # start is then the reference itself (up to a time shift, which changes nothing),
            # so the result is at least the reference
            x_body = best1["x"][2 * msel:]
    best, runs = solve(int(n_starts), f"K={K}")
    a, b = np.zeros(K), np.zeros(K)
    a[sel - 1], b[sel - 1] = best["x"][:msel], best["x"][msel:2 * msel]
    xb = best["x"][2 * msel:2 * msel + kb]
    at_bound = [k for j, k in enumerate(PARAMS) if free_body[j] and (
        abs(xb[j] - llo[j]) < REPORT_AT_BOUND or abs(xb[j] - lhi[j]) < REPORT_AT_BOUND)]
    code = best["code"]
    result = WaveformResult(
        objective=objective, model=model, family=family, harmonics=K, constraint=constraint,
        actuation=actuation, parity=parity, design=design_of(best["x"]), fixed=fixed, a=a,
        b=b, peak=peak(a, b), rms=float(math.sqrt(0.5 * (a @ a + b @ b))),
        value=best["value"], V=best["m"]["V"], X=best["m"]["X"], P=best["m"]["P"],
        eta=best["m"]["eta"], sinusoid=sin_ref,
        gain=(best["value"] / sin_ref["value"]) if sin_ref else None,
        converged=best["converged"], status=RESULTS.name(code),
        reason=RESULTS.message(code), message=best["message"], iterations=best["nit"],
        evaluations=int(best["evals"]),
        starts=dict(value=np.array([r["value"] for r in runs]),
                    converged=np.array([r["converged"] for r in runs]),
                    kind=[r["kind"] for r in runs]),
        epsilon=epsilon, gamma=float(gamma), sign=sign, at_bound=at_bound,
        profiles=(_profile_lists(family, groups, best["x"][2 * msel + kb:], consts)
                  if groups else None),
        free=() if held else tuple(g.name for g in groups), method="slsqp", history=None,
        constants={k: v for k, v in consts.items() if k not in ("gamma", "epsilon")})
    if throw and not result.converged:
        err = RuntimeError(f"optimize did not converge: no start converged (best: SLSQP "
                           f"{result.message!r}, status {result.status}); pass throw=False "
                           "to get the result (also at err.result)")
        err.result = result
        raise err
    return result


def _held_names(links: int) -> tuple:
    """The profiles that held ``k``, ``h`` set: every one a ``links``-link tail has (a
    single link has no interior joint, so no stiffness profile)."""
    return (("magnetisation", "attachment") if links == 1
            else ("magnetisation", "stiffness", "attachment"))


def _held_profiles(profiles, links: int):
    """``(k, h)`` of ``profiles`` (a :class:`~jaxswim.ProfileResult` or a mapping with
    ``"k"`` and ``"h"``) as float arrays of shape ``(links,)``, positive and finite, or
    ``ValueError`` naming the problem."""
    try:
        k, h = ((profiles.k, profiles.h) if hasattr(profiles, "k") and hasattr(profiles, "h")
                else (profiles["k"], profiles["h"]))
    except (TypeError, KeyError, IndexError):
        raise ValueError("profiles must be a ProfileResult or a mapping with 'k' and 'h'; got "
                         f"profiles={profiles!r}") from None
    out = []
    for name, v in (("k", k), ("h", h)):
        a = np.asarray(v)
        if (a.dtype.kind not in "iuf" or a.shape != (links,)
                or not np.all(np.isfinite(a)) or not np.all(a > 0)):
            raise ValueError(f"profiles[{name!r}] must be {links} positive finite numbers (one "
                             f"per {'joint' if name == 'k' else 'link'}); got "
                             f"profiles[{name!r}]={v!r}")
        out.append(a.astype(float))
    return tuple(out)


def _profile_lists(family, groups, y, consts):
    from ._profiles import profiles_of

    prof = profiles_of(family.links, groups, y, consts["kappa0"])
    return {"k": [float(v) for v in prof["k"]], "h": [float(v) for v in prof["h"]],
            "y": [float(v) for v in y]}


def _reporter(progress):
    if progress is None or progress is False:
        return lambda *a: None
    if callable(progress):
        return lambda label, i, n, best: progress(i, n, best)
    t0 = time.time()

    def line(label, i, n, best):
        print(f"optimize waveform ({label}): start {i + 1}/{n}, best {best:.6g}, "
              f"{time.time() - t0:.1f} s", file=sys.stderr)
    return line
