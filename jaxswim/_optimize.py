"""``Problem`` and ``optimize``: one way to pose a planar design problem, one entry point
to solve it, and the paper's Table I.

A :class:`Problem` is the problem as data, checked when it is made by the owners of its
rules (``pose_params``, ``pose_profiles``, ``pose_waveform``); :func:`optimize` solves it
(and builds it from its arguments when it is given none), handing it to the solver that
owns it: the model parameters (:mod:`jaxswim._params`), the tail profiles with any filament
parameters (:mod:`jaxswim._profiles`), the field waveform with any body parameters or
profiles (:mod:`jaxswim._waveforms`). All of them build the swimmer from the family's
chain with :meth:`Chain.replace <jaxswim.Chain.replace>` (so no model field, the drag
model included, is lost), and the projected problems share one loop
(:mod:`jaxswim._solver`). Dependencies point one way: ``_optimize`` -> ``_waveforms`` ->
``_profiles`` -> ``_params`` -> ``_problem``, ``_solver``.
"""

from __future__ import annotations

import csv
import dataclasses
import os
from typing import Callable

from . import _closed_form as _cf
from . import _config
from ._design import Filament
from ._params import (DEFAULT_BOUNDS, START_BOX, OptimizeResult,  # noqa: F401  (re-exported)
                      optimize_params)
from ._problem import family_constants, swim_sign as _sign  # noqa: F401  (re-exported)
from ._batch import planar_family
from ._problem import family_of
from ._profiles import DEFAULT_RATIO, check_ratio, optimize_profiles, pose_profiles
from ._params import pose_params
from ._waveforms import optimize_waveform, pose_waveform


#: the arguments of :func:`optimize` that pose the problem, with their defaults (the
#: fields of :class:`Problem`, ``case`` and ``links`` giving its ``family``)
_POSING = dict(case="i", links=None, model="leading-order", epsilon=None, gamma=3.0,
               fix=None, bounds=None, constants=None, free=None, bounds_ratio=None,
               waveform=None, constraint=None, actuation=None, parity=None, profiles=None)


def _is_default(value, default):
    if default is None or value is None:
        return value is default
    return type(value) in (int, float, str) and value == default


@dataclasses.dataclass(frozen=True)
class Problem:
    """A planar design problem, as data: what is optimised, over what, within what, and
    with which model. Checked when it is made (``ValueError`` naming the field and value),
    by the rules' owners (the family's ranges, the optimisers' ``pose_*`` checks), so a
    problem that exists can be solved; :func:`optimize` (``optimize(problem, **options)``)
    or :meth:`solve` solves it; :meth:`replace` makes a changed one (checked again).

    The design variables follow from the fields (``kind``): the family's parameters not in
    ``fix`` (``"parameters"``); with ``free`` naming profiles, those profiles and the
    parameters ``free`` names (``"profiles"``); with ``waveform=K``, the ``2K`` Fourier
    coefficients of the field's shape, with the body parameters not in ``fix`` or the
    profiles ``free`` names (``"waveform"``). Every model field of the family (the drag
    model, the wall) is carried into the model evaluated: the swimmer of a design is the
    family's chain changed by :meth:`Chain.replace <jaxswim.Chain.replace>`.

    **Fields:** (the arguments of :func:`optimize` of the same names, which documents each)

    - ``objective``: ``'V'`` (default), ``'X'``, ``'eta'``, or a callable of the metrics
      (the parameter problem only); maximised, ``V`` and ``X`` in the swimming direction.
    - ``family``: ``'i'`` (default), ``'ii'``, ``'iii'``, a :class:`~jaxswim.PaperCase` or a
      :class:`~jaxswim.Filament` (with its drag model and wall); stored as the family.
    - ``model``: ``'leading-order'`` (default; ``epsilon`` None) or ``'full'`` (``epsilon``,
      the amplitude [rad], required); ``gamma``: the tail's slenderness (default 3).
    - ``fix``, ``bounds``, ``constants``: ``{name: value}``, ``{name: (lo, hi)}`` (natural
      units) and the family's constants (a filament's ``mh``, ``kappa0``); copied.
    - ``free``, ``bounds_ratio``: the profiles (and filament parameters) optimised, and the
      ratio bounds (default ``(0.1, 10)``).
    - ``waveform``, ``constraint``, ``actuation``, ``parity``, ``profiles``: the waveform
      problem's harmonics ``K``, its bound (``'peak'`` or ``'rms'``), its actuation, its
      harmonics' parity, and profiles held while the waveform is optimised.

    The designs in space have their own problems (:func:`~jaxswim.optimize_helix`,
    :func:`~jaxswim.optimize_in_space`); a family in space is refused here.

    Example: the profiles and the drive of a 16-link tail together, under the bead model::

        problem = js.Problem("V", js.Filament(16, "beads"),
                             free="stiffness,magnetisation", waveform=5)
        res = js.optimize(problem)        # or problem.solve()
        res.chain()                       # the optimal swimmer, a Chain
    """

    objective: object = "V"
    family: object = "i"
    model: str = "leading-order"
    epsilon: float | None = None
    gamma: float = 3.0
    fix: dict | None = None
    bounds: dict | None = None
    constants: dict | None = None
    free: object = None
    bounds_ratio: tuple | None = None
    waveform: int | None = None
    constraint: str | None = None
    actuation: str | None = None
    parity: str | None = None
    profiles: object = None

    def __post_init__(self):
        family = planar_family(self.family)
        object.__setattr__(self, "family", family)
        kind = self.kind
        common = dict(model=self.model, epsilon=self.epsilon, gamma=self.gamma, fix=self.fix,
                      bounds=self.bounds, constants=self.constants)
        if kind == "waveform":
            if callable(self.objective):
                raise ValueError("a waveform optimisation takes objective 'V', 'X' or 'eta'; "
                                 "got a callable")
            given = dict(constraint=self.constraint, actuation=self.actuation,
                         parity=self.parity, free=self.free, bounds_ratio=self.bounds_ratio,
                         profiles=self.profiles)
            pose_waveform(self.objective, family, harmonics=self.waveform, **common,
                          **{k: v for k, v in given.items() if v is not None})
        else:
            for name in ("constraint", "actuation", "parity", "profiles"):
                if getattr(self, name) is not None:
                    raise ValueError(f"{name} applies to a waveform optimisation only (pass "
                                     f"waveform=K); got {name}={getattr(self, name)!r}")
            if kind == "profiles":
                if self.free is None:
                    raise ValueError("bounds_ratio applies to profile optimisation only: pass "
                                     f"free=; got bounds_ratio={self.bounds_ratio!r}")
                if not isinstance(family, Filament):
                    raise ValueError("a profile optimisation needs a filament: pass "
                                     "js.Filament(N) (or links=N, and no case); got "
                                     f"{family.describe()}")
                check_ratio(DEFAULT_RATIO if self.bounds_ratio is None else self.bounds_ratio)
                pose_profiles(self.objective, family, self.free, self.fix, self.constants,
                              self.gamma, self.model, self.epsilon, self.bounds)
            else:
                pose_params(self.objective, family, **common)
        for name in ("fix", "bounds", "constants"):  # the problem's own copies
            if getattr(self, name) is not None:
                object.__setattr__(self, name, dict(getattr(self, name)))

    @property
    def kind(self) -> str:
        """``"parameters"``, ``"profiles"`` or ``"waveform"``: the design variables."""
        if self.waveform is not None:
            return "waveform"
        if self.free is not None or self.bounds_ratio is not None:
            return "profiles"
        return "parameters"

    def replace(self, **changes) -> "Problem":
        """A copy with some fields changed (checked again)."""
        return dataclasses.replace(self, **changes)

    def solve(self, **options):
        """``optimize(self, **options)``: the solver's options (``n_starts``, ``gtol``,
        ``method``, ``progress``, ``throw``, ...), as :func:`optimize` documents."""
        return optimize(self, **options)


def optimize(objective="V", case="i", *, model="leading-order", epsilon=None, gamma=3.0,
             fix=None, bounds=None, start=None, n_starts=None, seed=0, learning_rate=None,
             max_iterations=None, gtol=1e-8, memory_size=None, log_objective=None,
             progress: bool | Callable | None = None, links=None,
             constants=None, tolerance: bool = False, method: str = "lbfgs",
             throw: bool = True, free=None, bounds_ratio=None, waveform=None,
             constraint=None, actuation=None, parity=None, profiles=None):
    """Maximise a performance measure over the design of a model family.

    ``optimize(problem, **options)`` solves a :class:`Problem` (the design problem as data,
    checked when it is made); ``optimize(objective, case, **arguments)`` poses the problem
    from the arguments that are :class:`Problem`'s fields (``case`` and ``links`` give its
    ``family``) and solves it with the others (``start``, ``n_starts``, ``seed``,
    ``learning_rate``, ``max_iterations``, ``gtol``, ``memory_size``, ``log_objective``,
    ``progress``, ``tolerance``, ``method``, ``throw``): the two are the same call.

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

    - ``free``, ``bounds_ratio``: **profile optimisation** of the ``links``-link filament
      (or ``case=Filament(N, hydrodynamics)``): ``free`` names per-link profiles among
      ``'stiffness'``, ``'magnetisation'`` and ``'attachment'`` (a tuple, or a
      comma-separated string), and may add filament parameters (``'sp'``, ``'mn'``,
      ``'delta'``) to optimise with them, within ``bounds``; ``fix`` gives the uniform
      filament's values ``{'sp', 'mn', 'delta'}`` (defaults 3, 2, 10; the start of a free
      one) and ``constants`` its ``mh``, ``kappa0``; ``bounds_ratio = (lo, hi)`` bounds every
      ratio to the uniform value (default ``(0.1, 10)``). The magnetic moment and the
      interior joints' total compliance are kept exactly; one start (the uniform filament)
      by default. Returns a :class:`~jaxswim.ProfileResult`; see
      :func:`jaxswim.optimize_profiles`. ``start``, ``learning_rate``, ``log_objective`` and
      ``tolerance`` do not apply there.

    - ``waveform``, ``constraint``, ``actuation``, ``parity``: **waveform optimisation**:
      ``waveform=K`` frees the ``2K`` Fourier coefficients of the field's shape (with the
      body parameters not in ``fix``), under ``constraint='peak'`` (``max|psi| <=
      epsilon``, the default) or ``'rms'``, in ``actuation='direction'`` (default) or
      ``'coils'``, with ``parity='all'`` harmonics (default) or ``'odd'`` ones. Returns a
      :class:`~jaxswim.WaveformResult` with the best sinusoid under the same constraint and
      ``gain``; see :func:`jaxswim.optimize_waveform` (SLSQP with exact gradients).
      ``n_starts`` (default 4), ``start``, ``max_iterations`` apply; ``learning_rate``,
      ``gtol``, ``memory_size``, ``log_objective``, ``tolerance``, ``method`` do not. With
      ``free`` profiles as well (a filament), the profiles and the waveform are optimised
      together (the budgets as equality constraints of SLSQP). ``profiles`` (a
      :class:`~jaxswim.ProfileResult`, or ``{"k": (N,), "h": (N,)}`` in filament units)
      holds a filament's profiles while the waveform is optimised instead.

    **Returns:** an :class:`OptimizeResult`. The best (largest objective) converged start is
    returned; if none converged, the best start with ``converged=False`` (``throw=False``). When the optimum
    lies on a bound, ``at_bound``, ``bound_gain``, ``ascent_direction``, ``supremum`` and
    ``note`` say where the objective would keep increasing (e.g. case i's ``eta`` has no
    interior maximum: it rises as ``omega, alpha -> 0`` at a fixed ratio).
    """
    _config.ensure_x64()
    posing = dict(model=model, epsilon=epsilon, gamma=gamma, fix=fix, bounds=bounds,
                  constants=constants, free=free, bounds_ratio=bounds_ratio,
                  waveform=waveform, constraint=constraint, actuation=actuation,
                  parity=parity, profiles=profiles)
    if isinstance(objective, Problem):
        given = [k for k, v in dict(posing, case=case, links=links).items()
                 if not _is_default(v, _POSING[k])]
        if given:
            raise ValueError(f"{given[0]} is part of the problem: give it to the Problem, not "
                             f"to optimize (or use problem.replace({given[0]}=...)); got "
                             f"{given[0]}={dict(posing, case=case, links=links)[given[0]]!r}")
        problem = objective
    else:
        problem = Problem(objective, family_of(case, links), **posing)
    objective, case, links = problem.objective, problem.family, None
    (model, epsilon, gamma, fix, bounds, constants, free, bounds_ratio, waveform, constraint,
     actuation, parity, profiles) = (getattr(problem, k) for k in posing)
    common = dict(model=model, epsilon=epsilon, gamma=gamma, fix=fix, constants=constants,
                  seed=seed, progress=progress, throw=throw)
    if problem.kind == "waveform":
        for name, value, default in (("learning_rate", learning_rate, None),
                                     ("memory_size", memory_size, None),
                                     ("log_objective", log_objective, None),
                                     ("tolerance", tolerance, False),
                                     ("method", method, "lbfgs"), ("gtol", gtol, 1e-8)):
            if value != default:
                raise ValueError(f"{name} does not apply to a waveform optimisation; got "
                                 f"{name}={value!r}")
        given = dict(constraint=constraint, actuation=actuation, parity=parity,
                     n_starts=n_starts, max_iterations=max_iterations, free=free,
                     bounds_ratio=bounds_ratio, profiles=profiles)
        return optimize_waveform(objective, case, links=links, harmonics=waveform,
                                 bounds=bounds, start=start, **common,
                                 **{k: v for k, v in given.items() if v is not None})
    if problem.kind == "profiles":
        for name, value, default in (("start", start, None),
                                     ("learning_rate", learning_rate, None),
                                     ("log_objective", log_objective, None),
                                     ("tolerance", tolerance, False)):
            if value != default:
                raise ValueError(f"{name} does not apply to a profile optimisation (use "
                                 f"bounds_ratio for the ratio bounds); got {name}={value!r}")
        given = dict(bounds_ratio=bounds_ratio, n_starts=n_starts,
                     max_iterations=max_iterations, memory_size=memory_size)
        return optimize_profiles(objective, case, free=free,
                                 bounds=bounds, gtol=gtol, method=method, **common,
                                 **{k: v for k, v in given.items() if v is not None})
    return optimize_params(objective, case, links=links, bounds=bounds, start=start,
                           n_starts=n_starts, learning_rate=learning_rate,
                           max_iterations=max_iterations, gtol=gtol, memory_size=memory_size,
                           log_objective=log_objective, tolerance=tolerance, method=method,
                           **common)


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
    """Estimate the supremum of the leading-order ``eta`` of ``case``.

    The supremum is approached as ``omega, alpha -> 0`` at a fixed ratio, so the optimum
    with the lower bound of omega at a floor has omega at that floor: at each floor, the
    optimum over ``alpha, delta`` (:func:`optimize` with ``objective='eta'``,
    ``throw=False``) with omega fixed there (alpha between the floor and 1e4) is
    extrapolated linearly in the floor to zero, from the last two floors (the deficit is
    linear in it). (With omega free too, the optimiser stalls short of the bound once the
    gain of the last step there, about 4e-9 of eta at the floor 1e-7, is below the
    objective's rounding: fixing it makes the floor exact.)

    **Arguments:**

    - ``case``: ``'i'`` (default), ``'ii'`` or ``'iii'``.
    - ``gamma``: tail slenderness (default 3).
    - ``floors``: the lower bounds of ``omega`` and ``alpha`` tried, in the natural units of
      the case, at least two (default ``(1e-6, 1e-7)``).

    **Returns:** ``(estimate, results)``: the extrapolated supremum (the ``epsilon**2``
    coefficient of ``eta``, in the paper's normalised units of the case) and the
    :class:`OptimizeResult` of each floor, a list.
    """
    res = [optimize("eta", case, gamma=gamma, throw=False, fix={"omega": fl},
                    bounds={"alpha": (fl, 1e4)}) for fl in floors]
    (s1, f1), (s2, f2) = [(fl, r.eta) for fl, r in zip(floors[-2:], res[-2:])]
    return f2 + (f2 - f1) * s2 / (s1 - s2), res


def table1(gamma=3.0, progress=None):
    """The nine optima of Table I (leading order), beside the paper's printed case (i).

    For each case: ``V`` with ``omega, alpha, delta`` free; ``X`` at ``alpha = alpha_v`` of
    that case with ``omega, delta`` free; ``eta`` with all free (which has only a supremum:
    its optimum is at the lower bound of ``omega``, and a supremum row extrapolates the
    limit, by :func:`eta_supremum`).

    **Arguments:**

    - ``gamma``: tail slenderness (default 3).
    - ``progress``: a callable given a message (``"case (i): V"``, ...) before each
      optimisation, or ``None`` (default: silent).

    **Returns:** a list of row dicts: ``case, objective, quantity, model, paper, rel_diff,
    note`` (``model`` the computed value; ``paper`` the printed one, ``"withheld"`` for
    cases ii and iii, ``''`` where none is printed; ``rel_diff`` the relative difference of
    ``|model|`` from it, or ``None``); :func:`write_table1` writes them to CSV.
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