"""Predictions for real swimmers (Table II): the engines applied to the SI presets.

The presets and unit conversions (``_presets``, ``_units``) hold data and formulas only;
everything that computes a leading order, a steady state or an optimum lives here, so the
dependencies point one way: data -> engines -> predictions -> CLI.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ._presets import DELTA_BOUNDS, PRESETS, Preset, preset
from ._units import PhysicalSwimmer, SIResult, um, um_per_s


def leading_order_si(sw: PhysicalSwimmer, alpha=None) -> SIResult:
    """Leading-order ``V, X, P`` of ``sw`` in SI at its own ``epsilon`` (``eps^2`` times the
    coefficients), at its stiffness ``k`` or at nondimensional ``alpha``."""
    from ._leading_order import leading_order

    lo = leading_order(sw.model(alpha))
    return SIResult(*(sw.to_si(getattr(lo, q), q, epsilon2=True) for q in ("V", "X", "P")))


def steady_state_si(sw: PhysicalSwimmer, alpha=None) -> SIResult:
    """Full nonlinear steady-state ``V, X, P`` of ``sw`` in SI (``RuntimeError`` if the
    collocation does not converge)."""
    from ._collocation import collocation_steady_state

    from ._metrics import RESULTS

    ss = collocation_steady_state(sw.model(alpha), throw=False)
    if int(np.asarray(ss.status)) != 0:
        raise RuntimeError(f"steady state of swimmer {sw.name or '(unnamed)'} failed: "
                           f"{RESULTS.message(ss.status)}")
    return SIResult(*(sw.to_si(getattr(ss, q), q) for q in ("V", "X", "P")))


@dataclasses.dataclass(frozen=True)
class Prediction:
    """Table II predictions of one swimmer (SI: m/s, m); ``None`` where unavailable.

    Returned by :func:`predict`: the optimum over the stiffness ``alpha`` at the swimmer's
    own normalised frequency ``omega`` (and over the size ratio ``delta`` too, within
    :data:`DELTA_BOUNDS`). Speeds are magnitudes in the swimming direction.

    **Fields:**

    - ``name``: the preset's key (or the swimmer's name); ``case``: ``'i'``, ``'ii'`` or
      ``'iii'``; ``model``: ``'leading-order'`` or ``'full'``.
    - ``swimmer``: the :class:`PhysicalSwimmer` (SI inputs).
    - ``V_alpha`` [m/s], ``X_alpha`` [m]: speed and displacement per cycle (``V / f``) with
      the stiffness ``alpha`` optimal, at the swimmer's own ``delta``.
    - ``delta_opt``: the size ratio (nondimensional) that maximises ``V`` with ``alpha``
      optimal too, at the same physical values and ``f``
      (:meth:`PhysicalSwimmer.with_delta`).
    - ``V_alpha_delta`` [m/s], ``X_alpha_delta`` [m]: with both ``alpha`` and ``delta``
      optimal.
    - ``measured_V`` [m/s], ``measured_X`` [m]: the measured values (``None`` if unknown).
    - ``missing``: the absent Table II inputs (:attr:`PhysicalSwimmer.missing`).
    - ``unavailable``: ``''`` (default), or ``"unavailable: needs ..."`` naming the absent
      inputs that the predictions need (every prediction is then ``None``).
    - ``omega``: the normalised frequency ``2 pi f t_m`` (default ``None``).
    - ``alpha_opt`` (nondimensional), ``k_opt`` [N m/rad]: the optimal stiffness of
      ``V_alpha``; ``alpha_opt_delta``, ``k_opt_delta`` [N m/rad]: that of
      ``V_alpha_delta`` (at ``delta_opt``); default ``None``.
    - ``flags``: messages for optima at a search bound or not converged (default ``()``).
    - ``claims``: the paper's statements about the row with their check,
      ``((text, True | False | None), ...)`` (``None``: not checkable; default ``()``).
    """

    name: str
    case: str
    model: str
    swimmer: PhysicalSwimmer
    V_alpha: float | None
    X_alpha: float | None
    delta_opt: float | None
    V_alpha_delta: float | None
    X_alpha_delta: float | None
    measured_V: float | None
    measured_X: float | None
    missing: tuple
    unavailable: str = ""
    omega: float | None = None
    alpha_opt: float | None = None
    k_opt: float | None = None
    alpha_opt_delta: float | None = None
    k_opt_delta: float | None = None
    flags: tuple = ()
    claims: tuple = ()  # ((text, bool | None), ...)

    def as_json(self) -> dict:
        """The stable CLI object: :data:`KEYS`, speeds in µm/s and displacements in µm."""
        return {"name": self.name, "case": self.case, "V_alpha": um_per_s(self.V_alpha),
                "X_alpha": um(self.X_alpha), "delta_opt": self.delta_opt,
                "V_alpha_delta": um_per_s(self.V_alpha_delta),
                "X_alpha_delta": um(self.X_alpha_delta),
                "measured_V": um_per_s(self.measured_V), "measured_X": um(self.measured_X),
                "missing": list(self.missing)}


def _optimum(sw: PhysicalSwimmer, model, fix_delta, n_starts, hydrodynamics=None):
    from ._design import PaperCase
    from ._optimize import optimize

    fix = {"omega": sw.omega}
    bounds = {}
    if fix_delta:
        fix["delta"] = sw.delta
    else:
        bounds["delta"] = DELTA_BOUNDS
    eps = sw.epsilon if model == "full" else None
    res = optimize("V", PaperCase(sw.case, hydrodynamics), model=model, epsilon=eps,
                   gamma=sw.gamma, fix=fix, bounds=bounds, n_starts=n_starts, throw=False)
    return res


def predict(p, model="leading-order", *, n_starts=6, hydrodynamics=None) -> Prediction:
    """Table II predictions of the preset or user swimmer ``p`` (a :class:`Preset`, a preset
    name, or a :class:`PhysicalSwimmer`) with ``model`` ``'leading-order'`` or ``'full'``,
    and the drag model ``hydrodynamics`` (default RFT, the paper's; a
    :class:`~jaxswim.Hydrodynamics` or its kind name).

    **Arguments:**

    - ``p``: a :class:`Preset`, a preset name (:data:`PRESETS`) or a
      :class:`PhysicalSwimmer` (SI units).
    - ``model``: ``"leading-order"`` (default, as the paper) or ``"full"`` (the nonlinear
      steady state at the swimmer's own ``epsilon``).
    - ``n_starts``: optimiser starts for the optimal ``alpha`` and ``delta`` (default 6).
    - ``hydrodynamics``: the drag model, a :class:`~jaxswim.Hydrodynamics` or its kind name
      (default ``None``: RFT, the paper's).

    **Returns:** a :class:`Prediction`: speeds in m/s, displacements in m, with the
    measured values beside them.
    """
    if isinstance(p, str):
        p = preset(p)
    elif isinstance(p, PhysicalSwimmer):
        p = Preset(key=p.name, title=p.name, source="", swimmer=p, measured_V=None,
                   measured_X=None)
    if model not in ("leading-order", "full"):
        raise ValueError(f"model must be 'leading-order' or 'full'; got model={model!r}")
    sw = p.swimmer
    base = dict(name=p.key, case=sw.case, model=model, swimmer=sw, measured_V=p.measured_V,
                measured_X=p.measured_X, missing=sw.missing)
    need = sw.required_missing
    if need:
        return Prediction(V_alpha=None, X_alpha=None, delta_opt=None, V_alpha_delta=None,
                          X_alpha_delta=None,
                          unavailable=f"unavailable: needs {', '.join(need)}",
                          claims=tuple((t, None) for t, _ in p.claims), **base)
    e2 = model == "leading-order"
    flags = []
    ra = _optimum(sw, model, True, n_starts, hydrodynamics)
    rd = _optimum(sw, model, False, n_starts, hydrodynamics)
    for tag, r in (("alpha-optimum", ra), ("alpha,delta-optimum", rd)):
        if not r.converged:
            flags.append(f"{tag} not converged ({r.status})")
        if r.at_bound:
            flags.append(f"{tag} at the bound of {', '.join(r.at_bound)}")
    sd = sw.with_delta(rd.delta)
    Va = abs(sw.to_si(ra.sign * ra.V, "V", epsilon2=e2))
    Vd = abs(sd.to_si(rd.sign * rd.V, "V", epsilon2=e2))
    pred = Prediction(V_alpha=Va, X_alpha=Va / sw.f, delta_opt=float(rd.delta),
                      V_alpha_delta=Vd, X_alpha_delta=Vd / sw.f, omega=sw.omega,
                      alpha_opt=ra.alpha, k_opt=sw.stiffness(ra.alpha),
                      alpha_opt_delta=rd.alpha, k_opt_delta=sd.stiffness(rd.alpha),
                      flags=tuple(flags), **base)
    claims = tuple((text, check(pred)) for text, check in p.claims)
    return dataclasses.replace(pred, claims=claims)


def table2(model="leading-order", names=None, *, n_starts=6, progress=None,
           hydrodynamics=None) -> list:
    """:func:`predict` for every preset (or ``names``), in Table II's order.

    **Arguments:**

    - ``model``: ``'leading-order'`` (default, as the paper) or ``'full'`` (the nonlinear
      steady state at each swimmer's own ``epsilon``).
    - ``names``: the preset names to predict, in that order (default ``None``: every preset
      of :data:`PRESETS`).
    - ``n_starts``: optimiser starts for the optimal ``alpha`` and ``delta`` (default 6).
    - ``progress``: a callable given a message (``"dreyfus (leading-order)"``) before each
      swimmer, or ``None`` (default: silent).
    - ``hydrodynamics``: the drag model, a :class:`~jaxswim.Hydrodynamics` or its kind name
      (default ``None``: RFT, the paper's).

    **Returns:** a list of :class:`Prediction`, one per swimmer.
    """
    out = []
    for key in (names or list(PRESETS)):
        if progress:
            progress(f"{key} ({model})")
        out.append(predict(key, model, n_starts=n_starts, hydrodynamics=hydrodynamics))
    return out


def _r(x, digits=4):
    return "" if x is None else f"{x:.{digits}g}"


def format_prediction(p: Prediction) -> str:
    """Readable lines for ``jaxswim swimmer``."""
    sw = p.swimmer
    lines = [f"{p.name}: case ({p.case}), {p.model} model"
             + (f", epsilon = {sw.epsilon:g} rad" if sw.epsilon is not None else "")]
    lines.append("  inputs (SI): " + ", ".join(
        f"{k}={v:.4g}" for k, v in (("B0", sw.B0), ("r", sw.r), ("l", sw.l),
                                    ("delta", sw.delta), ("a", sw.a), ("h", sw.h),
                                    ("m", sw.m), ("mu", sw.mu), ("f", sw.f),
                                    ("gamma", sw.gamma)) if v is not None))
    if p.missing:
        lines.append(f"  missing inputs: {', '.join(p.missing)}")
    if p.unavailable:
        lines.append(f"  predictions {p.unavailable}")
    else:
        lines.append(f"  normalised frequency omega = 2 pi f t_m = {p.omega:.5g}")
        lines.append(f"  V_alpha       {_r(um_per_s(p.V_alpha)):>10} µm/s   X_alpha       "
                     f"{_r(um(p.X_alpha)):>10} µm   (alpha = {p.alpha_opt:.4g}, k = "
                     f"{p.k_opt:.3g} N m/rad)")
        lines.append(f"  delta_opt     {_r(p.delta_opt):>10}        (alpha = "
                     f"{p.alpha_opt_delta:.4g}, k = {p.k_opt_delta:.3g} N m/rad)")
        lines.append(f"  V_alpha_delta {_r(um_per_s(p.V_alpha_delta)):>10} µm/s   "
                     f"X_alpha_delta {_r(um(p.X_alpha_delta)):>10} µm")
    if p.measured_V is not None:
        lines.append(f"  measured V    {_r(um_per_s(p.measured_V)):>10} µm/s   measured X    "
                     f"{_r(um(p.measured_X)):>10} µm")
    for fl in p.flags:
        lines.append(f"  note: {fl}")
    for text, ok in p.claims:
        verdict = {True: "consistent", False: "DIFFERS from jaxswim", None: "not checkable"}
        lines.append(f"  paper: \"{text}\": {verdict[ok]}")
    return "\n".join(lines)
