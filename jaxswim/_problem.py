"""A design problem's parts, written once: the checks of its inputs, and the model it evaluates.

The optimisers (:mod:`~jaxswim._params`, :mod:`~jaxswim._profiles`,
:mod:`~jaxswim._waveforms`) all pose their problem through this module: the model family
gives the parameter names, bounds and rules (``jaxswim/_design.py``); :func:`family_chain`
builds the swimmer of a design from the family, and the other design variables (profiles,
waveform) change that chain with :meth:`Chain.replace <jaxswim.Chain.replace>`, which keeps
every other field (the drag model included) and checks again; :func:`model_metrics`
evaluates it with the leading order or the full model.
"""

from __future__ import annotations

import dataclasses
import math

import jax.numpy as jnp
import numpy as np

from ._batch import design_leading_order, planar_family
from ._collocation import Collocation, collocation_steady_state, default_nodes
from ._design import Filament, PaperCase
from ._hydro import Hydrodynamics
from ._leading_order import leading_order
from ._metrics import RESULTS
from ._model import CASES

OBJECTIVES = ("V", "X", "eta")
MODELS = ("leading-order", "full")


class DesignResult:
    """What every optimiser's result has (:class:`~jaxswim.OptimizeResult`,
    :class:`~jaxswim.ProfileResult`, :class:`~jaxswim.WaveformResult`): the fields
    :data:`DesignResult.FIELDS` and ``to_dict()`` (the CLI's JSON object), and the optimal
    design's parameters by name (``res.omega``, ``res.sp``).

    - ``objective``, ``model``, ``epsilon``: the problem solved;
    - ``design``: the family's parameters at the optimum (free or fixed), a dict;
    - ``value``: the objective there, as maximised; ``V, X, P, eta``: the metrics there;
    - ``converged``, ``status``, ``reason``: a :class:`~jaxswim.RESULTS` name and message;
    - ``iterations``, ``evaluations``, ``method``: of the returned start;
    - ``at_bound``: the design variables that end on a bound;
    - ``starts``: per-start arrays; ``history``: ``None`` unless requested.
    """

    FIELDS = ("objective", "model", "epsilon", "design", "value", "V", "X", "P", "eta",
              "converged", "status", "reason", "iterations", "evaluations", "method",
              "at_bound", "starts", "history")

    def __getattr__(self, name):
        if name == "design":
            raise AttributeError(name)
        design = self.design
        if name in design:
            return design[name]
        raise AttributeError(name)


@dataclasses.dataclass(frozen=True)
class SolvedDesign(DesignResult):
    """:data:`DesignResult.FIELDS` as dataclass fields, in that order: the one base of every
    optimiser's result (:class:`~jaxswim.OptimizeResult`, :class:`~jaxswim.ProfileResult`,
    :class:`~jaxswim.WaveformResult`, :class:`~jaxswim.HelixDesignResult`,
    :class:`~jaxswim.SpaceDesignResult`), which add their problem's data after them."""

    objective: str
    model: str
    epsilon: None
    design: dict
    value: float
    V: float
    X: float
    P: float
    eta: float
    converged: bool
    status: str
    reason: str
    iterations: int
    evaluations: int
    method: str
    at_bound: list
    starts: dict
    history: None


def family_chain(family, q, case_id=None):
    """The :class:`~jaxswim.Chain` of ``family`` at the parameters ``q`` (a dict, traced
    values allowed); for a :class:`~jaxswim.PaperCase` the case is ``case_id`` (traced: one
    compilation serves the three cases), else the family's own."""
    if isinstance(family, PaperCase):
        cid = CASES.index(family.case) if case_id is None else case_id
        return PaperCase.chain_of_case(cid, q, family.hydrodynamics, family.wall)
    return family.chain(q)


def design_chain(family, design, constants, gamma, epsilon):
    """The family's chain at a result's ``design`` and ``constants`` (the family's constants
    other than ``gamma`` and ``epsilon``), with ``epsilon`` 0 for a leading-order result
    (``None``): the swimmer an optimiser evaluated, before profiles and drive."""
    q = dict(design, **constants, gamma=gamma, epsilon=0.0 if epsilon is None else epsilon)
    return family_chain(family, q)


def family_of(case, links=None):
    """The planar family that ``case`` (``'i'``, ``'ii'``, ``'iii'``, a
    :class:`~jaxswim.PaperCase` or a :class:`~jaxswim.Filament`) and ``links`` (``N``: the
    ``N``-link filament, with ``case`` left at ``'i'`` or the same filament) name, or
    ``ValueError``."""
    if links is None:
        return planar_family(case)
    if isinstance(case, Filament):
        if links != case.links:
            raise ValueError(f"give either links or a Filament, not both; got links={links!r}, "
                             f"case={case!r}")
        return case
    if not (isinstance(case, str) and case == "i"):
        raise ValueError(f"give either links or case, not both; got links={links!r}, "
                         f"case={case!r}")
    return Filament(links)


def model_metrics(ch, model, n):
    """``{V, X, P, eta, status}`` of the chain ``ch``: the ``epsilon**2`` coefficients of
    the leading order (``model='leading-order'``) or the full periodic steady state by
    collocation with ``n`` nodes (``model='full'``, ``throw=False``); the status is
    ``invalid`` where the chain breaks one of its rules."""
    if model == "leading-order":
        # the leading order has no status of its own: a design that breaks a rule of the
        # chain's (traced, not checked at construction; e.g. a wall through a body) is invalid
        lo = leading_order(ch)
        status = jnp.where(ch.invalid(), RESULTS.invalid_input, 0).astype(jnp.int32)
        return dict(V=lo.V, X=lo.X, P=lo.P, eta=lo.eta, status=status)
    ss = collocation_steady_state(ch, Collocation(n=max(int(n), 2)), throw=False)
    return dict(V=ss.V, X=ss.X, P=ss.P, eta=ss.eta, status=ss.status)


def objective_value(objective, m, sign, index):
    """The maximised objective: a callable ``objective(m)``, or the built-in one picked by
    the traced ``index`` into ``(sign V, sign X, eta)`` (one compilation for all three)."""
    if callable(objective):
        return jnp.asarray(objective(m), jnp.float64)
    return jnp.stack([sign * m["V"], sign * m["X"], m["eta"]])[index]


def check_objective(objective, allow_callable=True):
    """The objective's name, or ``ValueError``."""
    if callable(objective) and allow_callable:
        return getattr(objective, "__name__", "callable")
    if isinstance(objective, str) and objective in OBJECTIVES:
        return objective
    extra = " or a callable" if allow_callable else ""
    raise ValueError(f"objective must be one of {', '.join(OBJECTIVES)}{extra}; got "
                     f"objective={objective!r}")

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
def positive_finite(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number; got {name}={value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be positive and finite; got {name}={value!r}")
    return v


def check_names(kind, mapping, names):
    for name in mapping:
        if name not in names:
            raise ValueError(f"{kind} names must be among {', '.join(names)}; "
                             f"got {kind}[{name!r}]")


def resolve_bounds(fix, bounds, family=PaperCase("i")):
    PARAMS = family.design
    check_names("fix", fix, PARAMS)
    check_names("bounds", bounds, PARAMS)
    fixed = {k: positive_finite(k, v) for k, v in fix.items()}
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
            a = positive_finite(f"bounds[{name!r}] lower", a)
            c = positive_finite(f"bounds[{name!r}] upper", c)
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




def swim_sign(family, consts):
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


def draw_starts(start, n_starts, seed, lo, hi, fixed, family=PaperCase("i")):
    PARAMS, START_BOX = family.design, family.start_box
    if start is not None:
        if not isinstance(start, dict):
            raise ValueError(f"start must be a dict of parameter values; got start={start!r}")
        check_names("start", start, PARAMS)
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

