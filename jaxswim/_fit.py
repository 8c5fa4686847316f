"""From measurements to a model: fit a swimmer's unknown parameters to measured speeds.

The data are mean speeds ``V_i`` [m/s] measured at field frequencies ``omega_i`` [rad/s]
(optionally with their own ``B0_i`` [T] and ``epsilon_i`` [rad], and one standard deviation
``V_err_i`` each). The model is the paper's swimmer (``paper-i``, ``paper-ii``,
``paper-iii``) or the filament (``filament``, ``N`` links), in SI: every parameter is free or
fixed by its physical name (:data:`MODEL_PARAMS`). The free ones are fitted in log space by
weighted least squares (maximum likelihood for Gaussian errors),

    chi2(x) = sum_i ((V(omega_i; x) - V_i) / V_err_i)^2,   x = log(parameters),

with a Levenberg-Marquardt method whose Jacobian comes through the periodic steady state
exactly (forward mode through the collocation's implicit function; no finite differences),
from several starts. The uncertainty (``docs/theory/fitting.md``):

- the **Fisher information** of Gaussian errors, ``F = J^T W J`` in log parameters, is exact
  (it needs first derivatives only); its inverse is the Laplace covariance, giving standard
  errors (delta method) and the correlation matrix;
- a **profile-likelihood 95% interval** for each parameter: the values at which the
  minimum of ``chi2`` over the other free parameters rises by the 95% quantile of
  ``chi2_1`` (with estimated noise: of ``F(1, dof)``, in units of the estimated variance).
  A side that never rises so far within a factor :data:`PROFILE_RANGE` of the estimate is
  reported unbounded (``None``): the data do not bound it;
- **identifiability**: an eigen-direction of ``F`` (in log parameters) along which one
  standard deviation exceeds a factor 10, or whose eigenvalue is below ``1e-10`` of the
  largest, is a combination the data do not determine; it is named as a product of powers
  of the parameters.

Without ``V_err`` the noise is one unknown standard deviation, estimated from the
residuals (``s^2 = chi2 / dof`` with unit weights); the result says so (``noise``).
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._checks import EPSILON_MAX
from ._collocation import Collocation, _collocation_jit
from ._design import Filament, PaperCase
from ._hydro import Hydrodynamics, as_hydrodynamics, hydro_json
from ._leading_order import _leading_order_jit
from ._metrics import RESULTS
from ._programs import stored

MODELS = ("paper-i", "paper-ii", "paper-iii", "filament")
ORDERS = ("full", "leading")

#: Every parameter of each model: (unit, meaning, default or None, may be free).
#: ``B0`` and ``epsilon`` may also come from the data, row by row.
_COMMON = {
    "B0": ("T", "field magnitude", None, False),
    "mu": ("Pa s", "viscosity", 1e-3, False),
    "epsilon": ("rad", "field amplitude", None, False),
}
_PAPER = {
    "k": ("N m/rad", "joint stiffness", None, True),
    "r": ("m", "cargo radius", None, True),
    "l": ("m", "tail length", None, True),
    "gamma": ("1", "tail slenderness log(l/a)", 3.0, True),
}
MODEL_PARAMS = {
    "paper-i": {**_PAPER, "h": ("A m^2", "tail moment", None, True), **_COMMON},
    "paper-ii": {**_PAPER, "m": ("A m", "tail moment per length", None, True), **_COMMON},
    "paper-iii": {**_PAPER, "h": ("A m^2", "head moment", None, True), **_COMMON},
    "filament": {
        "bending_stiffness": ("N m^2", "tail bending stiffness A", None, True),
        "magnetisation": ("A m", "tail moment per length", None, True),
        "length": ("m", "tail length L", None, True),
        "cargo_radius": ("m", "cargo radius (0: no cargo)", None, True),
        "gamma": ("1", "tail slenderness", 3.0, True),
        "head_moment": ("A m^2", "cargo moment along the tail", 0.0, False),
        "kappa0": ("1", "base spring, in units A / l", 2.0, False),
        **_COMMON,
    },
}

#: A profile side that stays below the threshold over this factor is unbounded.
PROFILE_RANGE = 1e3
#: An eigen-direction with a standard deviation above this factor is not determined.
IDENTIFIABLE_FACTOR = 10.0
_CODES = {RESULTS.name(c): c for c in RESULTS.codes()}


# ---------------------------------------------------------------------------- data
@dataclasses.dataclass(frozen=True)
class FitData:
    """Measured mean speeds, in SI; build it with :func:`fit_data` or :func:`load_fit_data`.
    The columns are float64 arrays of shape ``(n,)`` (``None`` where not measured).

    **Fields:**

    - ``omega``: field angular frequency [rad/s], ``> 0``.
    - ``V``: measured mean speed [m/s].
    - ``V_err``: one standard deviation of ``V`` [m/s], ``> 0``; ``None``: unknown (the noise
      is then estimated from the residuals).
    - ``B0``: field magnitude per row [T]; ``epsilon``: amplitude per row [rad].
    - ``source``: where the data came from (a path, or ``""``).
    """

    omega: np.ndarray
    V: np.ndarray
    V_err: np.ndarray | None = None
    B0: np.ndarray | None = None
    epsilon: np.ndarray | None = None
    source: str = ""

    def __len__(self):
        return len(self.omega)


def _column(name, values, where):
    try:
        arr = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{where}column {name} must hold numbers; got {name}="
                         f"{values!r}") from None
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise ValueError(f"{where}column {name} must be finite; got {name}={arr[bad[0]]!r} "
                         f"in row {bad[0] + 1}")
    return arr


def fit_data(*, V, omega=None, f=None, V_err=None, B0=None, epsilon=None,
             source="") -> FitData:
    """Checked :class:`FitData` from columns (sequences or arrays, one value per row).

    **Arguments:**

    - ``V``: measured mean speeds [m/s].
    - ``omega``: field angular frequencies [rad/s], or
    - ``f``: field frequencies [Hz] (``omega = 2 pi f``); exactly one of the two.
    - ``V_err``: one standard deviation of each ``V`` [m/s] (default ``None``: unknown).
    - ``B0``: field magnitude per row [T]; ``epsilon``: amplitude per row [rad] (default
      ``None``: fixed in the fit instead).
    - ``source``: a label, e.g. the file name (default ``""``).

    **Returns:** a :class:`FitData`. Raises ``ValueError`` naming the column and the row of
    the first bad value.
    """
    where = f"{source}: " if source else ""
    if (f is None) == (omega is None):
        raise ValueError(f"{where}give the frequency as column f [Hz] or omega [rad/s], "
                         f"exactly one; got {'both' if f is not None else 'neither'}")
    if f is not None:
        w = 2 * math.pi * _column("f", f, where)
        name = "f"
    else:
        w = _column("omega", omega, where)
        name = "omega"
    v = _column("V", V, where)
    if w.size == 0:
        raise ValueError(f"{where}no data rows; got 0 rows")
    cols = {"V_err": V_err, "B0": B0, "epsilon": epsilon}
    out = {}
    for key, val in cols.items():
        out[key] = None if val is None else _column(key, val, where)
    for key, arr in (("V", v), *((k, a) for k, a in out.items() if a is not None)):
        if arr.shape != w.shape:
            raise ValueError(f"{where}column {key} must have one value per row ({w.size}); "
                             f"got {arr.size}")
    for key, arr, rule in ((name, w, "positive"), ("V_err", out["V_err"], "positive"),
                           ("B0", out["B0"], "positive")):
        if arr is None:
            continue
        test = arr if key != name else w
        bad = np.flatnonzero(test <= 0)
        if bad.size:
            shown = (w[bad[0]] / (2 * math.pi)) if key == "f" else arr[bad[0]]
            raise ValueError(f"{where}column {key} must be {rule}; got {key}={shown!r} in "
                             f"row {bad[0] + 1}")
    if out["epsilon"] is not None:
        bad = np.flatnonzero(np.abs(out["epsilon"]) > EPSILON_MAX)
        if bad.size:
            raise ValueError(f"{where}column epsilon must be within +-{EPSILON_MAX} rad; got "
                             f"epsilon={out['epsilon'][bad[0]]!r} in row {bad[0] + 1}")
    return FitData(omega=w, V=v, source=source, **out)


def load_fit_data(path) -> FitData:
    """Read measured speeds from a CSV file.

    **Arguments:**

    - ``path``: a CSV file with a header row: ``f`` [Hz] or ``omega`` [rad/s], ``V`` [m/s],
      and optionally ``V_err`` [m/s], ``B0`` [T], ``epsilon`` [rad]. Blank lines and lines
      starting with ``#`` are skipped.

    **Returns:** a :class:`FitData`. ``ValueError`` (one line, naming the file, column and
    line) for a missing, unknown or non-numeric column, a non-positive frequency, an empty
    file.
    """
    path = os.fspath(path)
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            lines = [ln for ln in fh if ln.strip() and not ln.lstrip().startswith("#")]
    except OSError as e:
        raise ValueError(f"cannot read data file {path!r}: {e.strerror}") from None
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a text (UTF-8) CSV file") from None
    if not lines:
        raise ValueError(f"{path}: empty data file; expected a header row (f or omega, V, ...) "
                         "and data rows")
    rows = list(csv.reader(lines))
    header = [h.strip() for h in rows[0]]
    known = ("f", "omega", "V", "V_err", "B0", "epsilon")
    for h in header:
        if h not in known:
            raise ValueError(f"{path}: unknown column {h!r}; expected f or omega, V, and "
                             "optionally V_err, B0, epsilon")
    if len(set(header)) != len(header):
        raise ValueError(f"{path}: a column is given twice; got header {header}")
    if "V" not in header:
        raise ValueError(f"{path}: missing column V (the measured speed, m/s); got header "
                         f"{header}")
    cols = {h: [] for h in header}
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise ValueError(f"{path}: line {i} has {len(row)} fields, the header {len(header)}")
        for h, cell in zip(header, row):
            try:
                cols[h].append(float(cell))
            except ValueError:
                raise ValueError(f"{path}: column {h} must hold numbers; got {cell.strip()!r} "
                                 f"on line {i}") from None
    return fit_data(source=path, **cols)


def as_fit_data(data) -> FitData:
    """``data`` as :class:`FitData`: one already, a path to a CSV file, or a mapping of
    columns (``f`` or ``omega``, ``V``, optional ``V_err``, ``B0``, ``epsilon``)."""
    if isinstance(data, FitData):
        return data
    if isinstance(data, (str, os.PathLike)):
        return load_fit_data(data)
    if isinstance(data, dict):
        extra = sorted(set(data) - {"f", "omega", "V", "V_err", "B0", "epsilon"})
        if extra:
            raise ValueError(f"unknown data column {extra[0]!r}; expected f or omega, V, and "
                             "optionally V_err, B0, epsilon")
        if "V" not in data:
            raise ValueError("data needs column V (the measured speed, m/s)")
        return fit_data(**data)
    raise ValueError(f"data must be FitData, a CSV path or a dict of columns; got "
                     f"data={type(data).__name__}")


# --------------------------------------------------------------------------- model
def _family(model, links, hydrodynamics):
    if model == "filament":
        return Filament(links, hydrodynamics)
    return PaperCase(model.split("-")[1], hydrodynamics)


def nondimensional(model, p, omega, B0, epsilon):
    """The family's nondimensional parameters of the SI parameters ``p`` (a dict) at one
    data row, and the speed unit [m/s] (traced values allowed).

    - ``filament``: ``zeta_n = 4 pi mu / gamma``, ``Sp = L (zeta_n omega / A)^(1/4)``,
      ``Mn = m B0 L^2 / A``, ``delta = L / r`` (``inf`` for ``r = 0``),
      ``Mh = h_head B0 L / A``; speed unit ``L omega``.
    - ``paper-*``: Table I: ``t_m = 8 pi mu L_c^3 / (3 B0 h)`` (case ii:
      ``8 pi mu r^2 / (3 B0 m)``), ``alpha = 6 k t_m / (pi mu L^3)``, ``omega t_m``,
      ``delta = l / r``; speed unit ``L / t_m`` (``L = r`` in cases i, ii; ``l`` in iii).
    """
    mu = p["mu"]
    if model == "filament":
        A, L, r = p["bending_stiffness"], p["length"], p["cargo_radius"]
        zeta = 4 * math.pi * mu / p["gamma"]
        nd = dict(sp=L * (zeta * omega / A) ** 0.25, mn=p["magnetisation"] * B0 * L**2 / A,
                  delta=jnp.where(r > 0, L / jnp.where(r > 0, r, 1.0), jnp.inf),
                  mh=p["head_moment"] * B0 * L / A, kappa0=p["kappa0"], gamma=p["gamma"],
                  epsilon=epsilon)
        return nd, L * omega
    r, l = p["r"], p["l"]
    if model == "paper-i":
        L, t_m = r, 8 * math.pi * mu * r**3 / (3 * B0 * p["h"])
    elif model == "paper-ii":
        L, t_m = r, 8 * math.pi * mu * r**2 / (3 * B0 * p["m"])
    else:
        L, t_m = l, 8 * math.pi * mu * l**3 / (3 * B0 * p["h"])
    nd = dict(omega=omega * t_m, alpha=6 * p["k"] * t_m / (math.pi * mu * L**3),
              delta=l / r, gamma=p["gamma"], epsilon=epsilon)
    return nd, L / t_m


class _Spec(eqx.Module):
    """The static part of one fit's program: model, free names, order, nodes."""

    model: str = eqx.field(static=True)
    family: object = eqx.field(static=True)
    names: tuple = eqx.field(static=True)
    free: tuple = eqx.field(static=True)
    order: str = eqx.field(static=True)
    nodes: int = eqx.field(static=True)


def _speed(spec, config, values, omega, B0, epsilon):
    p = dict(zip(spec.names, values))
    nd, unit = nondimensional(spec.model, p, omega, B0, epsilon)
    chain = spec.family.chain(nd)
    if spec.order == "leading":
        lo = _leading_order_jit(chain)
        V = lo.V * epsilon**2
        status = jnp.where(jnp.isfinite(V), RESULTS.successful, RESULTS.nonfinite)
    else:
        ss = _collocation_jit(chain, config, spec.nodes, False)
        V, status = ss.V, ss.status
    return V * unit, status


@stored("fit-model")
def _evaluate(spec, config, logx, values, omega, B0, epsilon):
    """Model speeds [m/s], their Jacobian in the free log parameters and the statuses at
    every row: shapes ``(n,)``, ``(n, k)``, ``(n,)``. Stored (``jaxswim/_programs.py``): a
    repeated CLI call skips tracing as well as compiling."""
    idx = [spec.names.index(n) for n in spec.free]

    def row(w, b, e):
        def f(lx):
            vals = values.at[jnp.asarray(idx)].set(jnp.exp(lx)) if idx else values
            V, st = _speed(spec, config, vals, w, b, e)
            return V, (V, st)

        J, (V, st) = jax.jacfwd(f, has_aux=True)(logx)
        return V, J, st

    return jax.vmap(row)(omega, B0, epsilon)


def _bucket(n):
    """Rows padded to a canonical count (8, 16, 32, ...): one program serves many data sets."""
    return max(8, 1 << (int(n) - 1).bit_length())


def model_speeds(model, params, omega, *, B0=None, epsilon=None, links=8,
                 hydrodynamics=None, order="full", collocation=None):
    """The model's mean speeds [m/s] at frequencies ``omega`` [rad/s], with every parameter
    given in SI (the forward model of :func:`fit`; e.g. to make synthetic data or to plan
    an experiment).

    **Arguments:**

    - ``model``: as in :func:`fit`.
    - ``params``: a dict of SI values of every parameter without a default
      (:data:`MODEL_PARAMS`), ``B0`` and ``epsilon`` included unless given below.
    - ``omega``: field angular frequencies [rad/s], 1-D.
    - ``B0``, ``epsilon``: per-frequency values (arrays of ``omega``'s shape, or numbers;
      default ``None``: from ``params``).
    - ``links``, ``hydrodynamics``, ``order``, ``collocation``: as in :func:`fit`.

    **Returns:** ``(V, status)``: float64 speeds and :class:`~jaxswim.RESULTS` codes, of
    ``omega``'s shape (1-D).
    """
    if model not in MODELS:
        raise ValueError(f"model must be one of {', '.join(MODELS)}; got model={model!r}")
    if order not in ORDERS:
        raise ValueError(f"order must be 'full' or 'leading'; got order={order!r}")
    omega = _column("omega", omega, "")
    if omega.size == 0 or np.any(omega <= 0):
        raise ValueError(f"omega must be positive (at least one value); got omega={omega!r}")
    params = dict(params)
    rows = {}
    for name, given in (("B0", B0), ("epsilon", epsilon)):
        if given is not None:
            if name in params:
                raise ValueError(f"{name} given twice (in params and as an argument)")
            rows[name] = np.broadcast_to(_column(name, given, ""), omega.shape).copy()
        elif name in params:
            rows[name] = np.full(omega.shape, float(params.pop(name)))
        else:
            raise ValueError(f"{name} is needed: give it in params or as an argument")
    data = FitData(omega=omega, V=np.zeros_like(omega))
    _, fixed, _ = _check_names(model, (), params, None,
                                  dataclasses.replace(data, B0=rows["B0"],
                                                      epsilon=rows["epsilon"]),
                                  allow_empty=True)
    hyd = as_hydrodynamics(Hydrodynamics() if hydrodynamics is None else hydrodynamics)
    names = tuple(MODEL_PARAMS[model])
    values = np.array([fixed.get(n, MODEL_PARAMS[model][n][2] if MODEL_PARAMS[model][n][2]
                                 is not None else 1.0) for n in names], float)
    config = Collocation() if collocation is None else collocation
    spec = _Spec(model=model, family=_family(model, links, hyd), names=names, free=(),
                 order=order, nodes=config.nodes_for(float(np.max(np.abs(rows["epsilon"])))))
    V, _, status = _Program(spec, config, values).evaluate_rows(
        np.zeros(0), omega, rows["B0"], rows["epsilon"])
    return V, status


# ------------------------------------------------------------------------- results
@dataclasses.dataclass(frozen=True)
class FitResult:
    """The result of :func:`fit`: parameters by name, in SI (:data:`MODEL_PARAMS` gives the
    units).

    **Fields:**

    - ``model``, ``free`` (tuple), ``fixed`` (dict), ``order`` (``"full"``/``"leading"``),
      ``hydrodynamics`` (the drag model, as in the CLI's JSON).
    - ``estimate``: the fitted values; ``stderr``: Laplace standard errors (delta method
      from the log-parameter covariance; ``None`` where the Fisher matrix is singular).
    - ``interval_95``: profile-likelihood intervals ``[lo, hi]``, a side ``None`` where the
      data do not bound it; ``interval_wald``: ``exp(log x +- q sd)`` for comparison.
    - ``correlation``: the correlation matrix of the log parameters (``k x k`` lists).
    - ``covariance_log``: their covariance.
    - ``chi2`` (weighted; with estimated noise: in units of the estimated variance, so that
      it equals ``dof``), ``dof`` (rows minus free parameters).
    - ``residuals``: ``(V_model - V) / V_err`` per row (normalised; with estimated noise by
      the estimated ``sigma``); ``prediction``: ``V_model`` [m/s] per row.
    - ``noise``: ``"given"`` (from ``V_err``) or ``"estimated"``; ``sigma``: the estimated
      standard deviation [m/s] (``None`` when given).
    - ``status``: a :class:`~jaxswim.RESULTS` name; ``reason``: its message plus detail.
    - ``identifiable``: ``{"all": bool, "undetermined": [...], "determined": [...],
      "fisher_eigenvalues": [...]}``, the combinations named in parameter terms.
    - ``iterations``, ``starts`` (per start: ``chi2``, ``status``, ``iterations``),
      ``seconds`` (``{"total", "fit", "intervals"}``).
    - ``data``: the :class:`FitData` fitted; ``_program``: the compiled model (internal,
      used by :meth:`predict`).
    """

    model: str
    free: tuple
    fixed: dict
    order: str
    hydrodynamics: dict
    estimate: dict
    stderr: dict
    interval_95: dict
    interval_wald: dict
    correlation: list
    covariance_log: list
    chi2: float
    dof: int
    residuals: list
    prediction: list
    noise: str
    sigma: float | None
    status: str
    reason: str
    identifiable: dict
    iterations: int
    starts: list
    seconds: dict
    data: FitData = dataclasses.field(repr=False, default=None)
    _program: object = dataclasses.field(repr=False, default=None)

    @property
    def converged(self) -> bool:
        return self.status == "converged"

    def to_dict(self) -> dict:
        """The CLI's JSON object (non-finite numbers as ``None``)."""
        out = {k: getattr(self, k) for k in (
            "model", "free", "fixed", "order", "hydrodynamics", "estimate", "stderr",
            "interval_95", "interval_wald", "correlation", "chi2", "dof", "residuals",
            "prediction", "noise", "sigma", "status", "reason", "identifiable", "iterations",
            "starts", "seconds")}
        out["free"] = list(self.free)
        out["units"] = {n: MODEL_PARAMS[self.model][n][0] for n in
                        list(self.free) + list(self.fixed)}
        return _finite(out)

    def predict(self, omega, *, band=True):
        """Model speeds [m/s] at frequencies ``omega`` [rad/s] (fixed ``B0`` and
        ``epsilon``: the fit's, or its data's first row) and, with ``band``, the standard
        deviation of the prediction from the fit's covariance (delta method).

        **Returns:** ``(V, sd)`` arrays of shape ``omega.shape`` (``sd`` ``None`` without
        ``band``)."""
        omega = np.atleast_1d(np.asarray(omega, float))
        B0 = self.fixed.get("B0", None)
        eps = self.fixed.get("epsilon", None)
        B0 = float(self.data.B0[0]) if B0 is None else B0
        eps = float(self.data.epsilon[0]) if eps is None else eps
        prog = self._program
        V, J, _ = prog.evaluate_rows(prog.log_of(self.estimate), omega,
                                     np.full_like(omega, B0), np.full_like(omega, eps))
        if not band:
            return V, None
        C = np.asarray(self.covariance_log, float)
        if not np.all(np.isfinite(C)):  # a direction without information: no finite band
            return V, np.full_like(V, np.inf)
        return V, np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", J, C, J), 0.0))


def _finite(x):
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


# -------------------------------------------------------------------------- solver
class _Program:
    """One fit's compiled evaluation: rows padded to a canonical count."""

    def __init__(self, spec, config, values):
        self.spec, self.config = spec, config
        self.values = jnp.asarray(values, jnp.float64)
        self.calls = 0

    def log_of(self, estimate):
        return np.log([estimate[n] for n in self.spec.free])

    def evaluate_rows(self, logx, omega, B0, epsilon):
        n = len(omega)
        size = _bucket(n) if n <= 64 else 64
        Vs, Js, Ss = [], [], []
        for s in range(0, n, size):
            sl = slice(s, min(n, s + size))
            pad = size - (sl.stop - sl.start)
            cols = [np.pad(np.asarray(a[sl], float), (0, pad), mode="edge")
                    for a in (omega, B0, epsilon)]
            V, J, st = _evaluate(self.spec, self.config, jnp.asarray(logx, jnp.float64),
                                 self.values, *map(jnp.asarray, cols))
            self.calls += 1
            keep = sl.stop - sl.start
            Vs.append(np.asarray(V)[:keep])
            Js.append(np.asarray(J)[:keep])
            Ss.append(np.asarray(st)[:keep])
        return np.concatenate(Vs), np.concatenate(Js), np.concatenate(Ss)


class _Problem:
    """Weighted residuals of one data set: ``r = (V_model - V) / w``."""

    def __init__(self, program, data, w, B0, epsilon):
        self.program, self.data, self.w = program, data, w
        self.B0, self.epsilon = B0, epsilon

    def residuals(self, logx):
        V, J, st = self.program.evaluate_rows(logx, self.data.omega, self.B0, self.epsilon)
        r = (V - self.data.V) / self.w
        ok = bool(np.all(st == RESULTS.successful)) and bool(np.all(np.isfinite(J)))
        bad = np.flatnonzero(st != RESULTS.successful)
        return r, J / self.w[:, None], ok, (int(st[bad[0]]), int(bad[0])) if bad.size else None, V


def _lm(problem, x0, active, *, max_iterations=100, xtol=1e-9, beat=math.inf, unit=None):
    """Levenberg-Marquardt on ``|r|^2`` over the ``active`` entries of ``x`` (log
    parameters): Marquardt's diagonal scaling, Nielsen's damping update (gain ratio), steps
    capped at a factor ``e^2`` per parameter. It stops when the Gauss-Newton step is below
    ``xtol`` in every log parameter, or its predicted decrease of ``chi2`` is at rounding
    (``1e-13 chi2``) or statistically nil (``1e-10`` of the ``chi2`` of one standard
    deviation, ``unit``: 1 with given errors, ``chi2 / dof`` with estimated noise, the
    default): the parameters are then within ``1e-5`` standard deviations of the minimum. A start whose ``chi2`` stays above ``beat`` (the best of the earlier
    starts, plus 10) while falling by less than 1% over three iterations is abandoned
    (status ``"abandoned"``): it is on its way to a worse minimum.
    Returns ``(x, chi2, r, J, status, iterations, detail)``."""
    x = np.array(x0, float)
    r, J, ok, fail, _ = problem.residuals(x)
    if not ok:
        return x, math.inf, r, J, "model_failed", 0, fail
    chi2 = float(r @ r)
    a = np.asarray(active, bool)
    if not a.any():
        return x, chi2, r, J, "converged", 0, None
    lam, nu = 1e-3, 2.0
    trail = [chi2]
    for it in range(max_iterations):
        if len(trail) > 3 and chi2 > beat and trail[-4] - chi2 < 0.01 * chi2:
            return x, chi2, r, J, "abandoned", it, None
        Ja = J[:, a]
        g, H = Ja.T @ r, Ja.T @ Ja
        d = np.maximum(np.diag(H), 1e-12 * max(1e-300, np.max(np.diag(H))))
        try:
            gn = -np.linalg.lstsq(Ja, r, rcond=1e-12)[0]
        except np.linalg.LinAlgError:
            gn = np.full(a.sum(), np.inf)
        pred = float(-2 * g @ gn - gn @ H @ gn)
        one_sd = unit if unit is not None else chi2 / max(len(r) - int(a.sum()), 1)
        if np.max(np.abs(gn)) <= xtol or pred <= max(1e-13 * chi2, 1e-10 * one_sd) \
                or chi2 == 0:
            return x, chi2, r, J, "converged", it, None
        while True:
            try:
                step = -np.linalg.solve(H + lam * np.diag(d), g)
            except np.linalg.LinAlgError:
                step = np.full(a.sum(), np.nan)
            if np.all(np.isfinite(step)):
                big = np.max(np.abs(step))
                if big > 2.0:
                    step *= 2.0 / big
                xn = x.copy()
                xn[a] += step
                rn, Jn, okn, _, _ = problem.residuals(xn)
                chi2n = float(rn @ rn) if okn else math.inf
                model = float(-2 * g @ step - step @ H @ step)
                rho = (chi2 - chi2n) / model if model > 0 else -1.0
                if rho > 0:
                    x, r, J, chi2 = xn, rn, Jn, chi2n
                    lam *= max(1 / 3, 1 - (2 * rho - 1) ** 3)
                    nu = 2.0
                    trail.append(chi2)
                    break
            lam *= nu
            nu *= 2.0
            if lam > 1e16:  # no step along the gradient lowers chi2: at rounding
                return x, chi2, r, J, "line_search_failed", it, None
    return x, chi2, r, J, "max_iterations", max_iterations, None


def _quantiles(dof, noise):
    from scipy import stats

    if noise == "given" or dof <= 0:
        return float(stats.chi2.ppf(0.95, 1)), float(stats.norm.ppf(0.975))
    return float(stats.f.ppf(0.95, 1, dof)), float(stats.t.ppf(0.975, dof))


def _profile_side(problem, x_hat, chi2_min, i, sign, sd, threshold, scale):
    """The profile-likelihood endpoint of parameter ``i`` on one side (log units), or
    ``None`` where the profile stays below ``chi2_min + threshold`` up to
    :data:`PROFILE_RANGE`. ``scale``: the estimated variance (1 with given errors)."""
    active = np.ones(len(x_hat), bool)
    active[i] = False
    limit = math.log(PROFILE_RANGE)

    def profile(t, start):
        x = start.copy()
        x[i] = x_hat[i] + sign * t
        x, chi2, *_ = _lm(problem, x, active, max_iterations=40, unit=scale)
        return (chi2 - chi2_min) / scale, x

    z = math.sqrt(threshold)
    t_lo, f_lo, x_lo = 0.0, 0.0, x_hat.copy()
    t = min(z * sd, limit) if math.isfinite(sd) and sd > 0 else 0.5
    t = max(t, 1e-6)
    for _ in range(25):
        f, x = profile(t, x_lo)
        if not math.isfinite(f):
            return math.nan  # the model fails before the profile rises: not bounded by data
        if f >= threshold:
            break
        if t >= limit:
            return None
        t_lo, f_lo, x_lo = t, f, x
        t = min(limit, t * 2.0)
    else:
        return None
    t_hi, f_hi = t, f
    # secant on the signed root sqrt(delta chi2), nearly linear in t near a minimum
    for _ in range(30):
        g_lo, g_hi = math.sqrt(max(f_lo, 0)) - z, math.sqrt(max(f_hi, 0)) - z
        tm = t_lo - g_lo * (t_hi - t_lo) / (g_hi - g_lo) if g_hi != g_lo else 0.5 * (t_lo + t_hi)
        tm = min(max(tm, t_lo + 0.01 * (t_hi - t_lo)), t_hi - 0.01 * (t_hi - t_lo))
        fm, xm = profile(tm, x_lo)
        if not math.isfinite(fm):
            return math.nan
        if fm >= threshold:
            t_hi, f_hi = tm, fm
        else:
            t_lo, f_lo, x_lo = tm, fm, xm
        if abs(math.sqrt(max(fm, 0)) - z) <= 1e-4 or t_hi - t_lo <= 1e-7 * max(1.0, t_hi):
            return x_hat[i] + sign * tm
    return x_hat[i] + sign * 0.5 * (t_lo + t_hi)


def _combination(names, v):
    """A direction ``v`` in log parameters as a product of powers, e.g. ``'m / k'``."""
    v = np.asarray(v, float)
    j = int(np.argmax(np.abs(v)))
    v = v / v[j]
    parts = []
    for name, e in zip(names, v):
        if abs(e) < 0.02:
            continue
        q = round(e * 4) / 4
        e = q if abs(q - e) < 0.02 else round(e, 2)
        parts.append(name if e == 1 else f"{name}^{e:g}")
    return " * ".join(parts)


def _identifiability(names, F):
    lam, vec = np.linalg.eigh(F)
    top = max(float(lam[-1]), 1e-300)
    und, det = [], []
    for k in range(len(lam)):
        sd = 1 / math.sqrt(lam[k]) if lam[k] > 0 else math.inf
        weak = lam[k] <= 1e-10 * top or sd > math.log(IDENTIFIABLE_FACTOR)
        (und if weak else det).append(_combination(names, vec[:, k]))
    out = {"all": not und, "undetermined": und, "determined": det,
           "fisher_eigenvalues": [float(x) for x in lam]}
    if und:
        out["message"] = ("the data do not determine " + "; ".join(und) +
                          (" (only " + "; ".join(det) + " is determined)" if det else ""))
    return out


def _default_guess(model, values, names, free, guess, data, B0, eps):
    """Starting values: the user's ``guess``, else the value making a typical design at the
    median frequency (filament Sp = 3, Mn = 2, delta = 10; paper omega t_m = 1, alpha = 1,
    delta = 2)."""
    v = dict(zip(names, values))
    v.update({k: float(x) for k, x in guess.items()})
    w = float(np.median(data.omega))
    b = float(np.median(B0))
    need = [n for n in free if n not in guess]

    def fill(name, value):
        if name in need:
            v[name] = value

    if model == "filament":
        if "length" in need and "cargo_radius" in need:
            raise ValueError("give a starting value for length or cargo_radius "
                             "(guess={'length': ...} or --guess length=...); got neither")
        if "length" in need:
            fill("length", 10 * v["cargo_radius"] if v["cargo_radius"] > 0 else math.nan)
        fill("cargo_radius", v["length"] / 10)
        fill("gamma", 3.0)
        zeta = 4 * math.pi * v["mu"] / v["gamma"]
        fill("bending_stiffness", zeta * w * v["length"] ** 4 / 3.0**4)
        fill("magnetisation", 2.0 * v["bending_stiffness"] / (b * v["length"] ** 2))
    else:
        if "r" in need and "l" in need:
            raise ValueError("give a starting value for r or l (guess={'r': ...} or --guess "
                             "r=...); got neither")
        fill("r", v["l"] / 2)
        fill("l", 2 * v["r"])
        fill("gamma", 3.0)
        mom = "m" if model == "paper-ii" else "h"
        L = v["l"] if model == "paper-iii" else v["r"]
        Lc = v["r"] ** 2 if model == "paper-ii" else L**3
        fill(mom, 8 * math.pi * v["mu"] * Lc * w / (3 * b))  # omega t_m = 1
        t_m = 8 * math.pi * v["mu"] * Lc / (3 * b * v[mom])
        fill("k", math.pi * v["mu"] * L**3 / (6 * t_m))  # alpha = 1
    x = np.array([v[n] for n in free], float)
    bad = [n for n, val in zip(free, x) if not (math.isfinite(val) and val > 0)]
    if bad:
        raise ValueError(f"no positive starting value for {bad[0]}; give one with "
                         f"guess={{'{bad[0]}': ...}} (--guess {bad[0]}=...)")
    return np.log(x)


def _check_names(model, free, fixed, guess, data, allow_empty=False):
    params = MODEL_PARAMS[model]
    if isinstance(free, str):
        free = tuple(s.strip() for s in free.split(",") if s.strip())
    free = tuple(free)
    if not free and not allow_empty:
        raise ValueError("free must name at least one parameter; got free=()")
    for n in free:
        if n not in params:
            raise ValueError(f"unknown parameter {n!r} for model {model!r}; choose from "
                             + ", ".join(params))
        if not params[n][3]:
            raise ValueError(f"{n} cannot be fitted (it is fixed or read from the data); "
                             f"free parameters of {model!r}: " +
                             ", ".join(k for k, p in params.items() if p[3]))
    if len(set(free)) != len(free):
        raise ValueError(f"free names a parameter twice; got free={free}")
    fixed = dict(fixed or {})
    for n, value in list(fixed.items()):
        if n not in params:
            raise ValueError(f"unknown parameter {n!r} for model {model!r}; choose from "
                             + ", ".join(params))
        if n in free:
            raise ValueError(f"{n} is both free and fixed; got fixed {n}={value!r}")
        if isinstance(value, bool):
            raise ValueError(f"{n} must be a number; got {n}={value!r}")
        try:
            fixed[n] = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"{n} must be a number; got {n}={value!r}") from None
        v = fixed[n]
        zero_ok = n in ("cargo_radius", "head_moment", "kappa0")
        if n == "epsilon":
            if not (math.isfinite(v) and abs(v) <= EPSILON_MAX):
                raise ValueError(f"epsilon must be finite, within +-{EPSILON_MAX} rad; got "
                                 f"epsilon={value!r}")
        elif not math.isfinite(v) or (v < 0 if zero_ok else v <= 0):
            raise ValueError(f"{n} must be {'non-negative' if zero_ok else 'positive'} and "
                             f"finite; got {n}={value!r}")
    guess = dict(guess or {})
    for n, value in guess.items():
        if n not in free:
            raise ValueError(f"guess names {n!r}, which is not free; free: {', '.join(free)}")
        try:
            g = float(value)
        except (TypeError, ValueError):
            g = math.nan
        if not (math.isfinite(g) and g > 0) or isinstance(value, bool):
            raise ValueError(f"guess {n} must be a positive number; got {n}={value!r}")
    for n in ("B0", "epsilon"):
        col = getattr(data, n)
        if col is not None and n in fixed:
            raise ValueError(f"{n} is both fixed and a data column; give it once")
        if col is None and n not in fixed:
            raise ValueError(f"{n} is needed: fix it ({n}=...) or give a data column {n}")
    for n, p in params.items():
        if n not in free and n not in fixed and n not in ("B0", "epsilon") and p[2] is None:
            raise ValueError(f"{n} [{p[0]}] ({p[1]}) must be fixed or free for model "
                             f"{model!r}; got neither")
    return free, fixed, guess


def fit(data, model, free, fixed=None, *, guess=None, links=8, hydrodynamics=None,
        order="full", collocation=None, starts=4, seed=0, intervals=True,
        max_iterations=100, progress=None) -> FitResult:
    """Fit a swimmer model's free parameters to measured mean speeds.

    **Arguments:**

    - ``data``: the measurements: a :class:`FitData`, a CSV path (:func:`load_fit_data`)
      or a dict of columns (:func:`fit_data`). SI units.
    - ``model``: ``"paper-i"``, ``"paper-ii"``, ``"paper-iii"`` (Gutman & Or's swimmer,
      magnetisation case i, ii, iii) or ``"filament"`` (``links`` links).
    - ``free``: the parameters to fit, by name (a sequence, or one comma-separated string);
      each is positive and fitted in log space. Names and units: :data:`MODEL_PARAMS`.
    - ``fixed``: the other parameters' values (SI), a dict; those with a default
      (``mu = 1e-3``, ``gamma = 3``, filament ``kappa0 = 2``, ``head_moment = 0``) may be
      left out, and ``B0`` and ``epsilon`` may come from the data instead.
    - ``guess``: starting values of free parameters (default: a typical design at the
      median frequency, see :func:`_default_guess`).
    - ``links``: the filament's number of links (default 8).
    - ``hydrodynamics``: the drag model (default RFT), as everywhere.
    - ``order``: ``"full"`` (default: the periodic steady state by collocation) or
      ``"leading"`` (the ``epsilon^2`` leading order: fast, for small amplitudes).
    - ``collocation``: a :class:`~jaxswim.Collocation` (default: nodes for the largest
      amplitude of the data).
    - ``starts``: number of Levenberg-Marquardt starts (default 4): the best by ``chi2`` of
      the guess and ``max(32, 4 starts)`` points log-uniform within a factor ``e^3 = 20`` of it,
      drawn with ``seed``.
    - ``intervals``: compute the profile-likelihood intervals (default ``True``).
    - ``max_iterations``: Levenberg-Marquardt iterations per start (default 100).
    - ``progress``: a callable of one string, told of each start and interval.

    **Returns:** a :class:`FitResult`. Failures are statuses, not exceptions: a model that
    fails at every start is ``status`` of the model's failure, with the reason.
    """
    t_start = time.perf_counter()
    if model not in MODELS:
        raise ValueError(f"model must be one of {', '.join(MODELS)}; got model={model!r}")
    if order not in ORDERS:
        raise ValueError(f"order must be 'full' or 'leading'; got order={order!r}")
    for name, value, lo in (("starts", starts, 1), ("max_iterations", max_iterations, 1)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < lo:
            raise ValueError(f"{name} must be an integer >= {lo}; got {name}={value!r}")
    data = as_fit_data(data)
    free, fixed, guess = _check_names(model, free, fixed, guess, data)
    if len(data) < 1:
        raise ValueError("no data rows")
    hyd = as_hydrodynamics(Hydrodynamics() if hydrodynamics is None else hydrodynamics)
    params = MODEL_PARAMS[model]
    names = tuple(params)
    values = np.array([fixed.get(n, params[n][2] if params[n][2] is not None else 1.0)
                       for n in names], float)
    n = len(data)
    B0 = data.B0 if data.B0 is not None else np.full(n, fixed["B0"])
    eps = data.epsilon if data.epsilon is not None else np.full(n, fixed["epsilon"])
    if model == "filament" and "cargo_radius" in fixed and fixed["cargo_radius"] == 0 \
            and fixed.get("head_moment", 0.0) != 0:
        raise ValueError("a magnetic head needs a cargo: cargo_radius = 0 requires "
                         f"head_moment = 0; got head_moment={fixed['head_moment']!r}")
    if np.all(eps == 0):
        raise ValueError("epsilon is 0 in every row: a swimmer does not swim without a drive")
    config = Collocation() if collocation is None else collocation
    if not isinstance(config, Collocation):
        raise ValueError(f"collocation must be a Collocation; got collocation={config!r}")
    nodes = config.nodes_for(float(np.max(np.abs(eps))))
    spec = _Spec(model=model, family=_family(model, links, hyd), names=names, free=free,
                 order=order, nodes=nodes)
    program = _Program(spec, config, values)
    if data.V_err is not None:
        w, noise = data.V_err, "given"
    else:
        w, noise = np.full(n, max(float(np.sqrt(np.mean(data.V**2))), 1e-300)), "estimated"
    problem = _Problem(program, data, w, B0, eps)
    x0 = _default_guess(model, values, names, free, guess, data, B0, eps)
    rng = np.random.default_rng(seed)
    spread = 3.0  # starts within a factor e^3 = 20 of the guess, log-uniform
    tried, best = [], None
    active = np.ones(len(free), bool)
    # screening: chi2 at the guess and at max(32, 4 starts) log-uniform points within a
    # factor e^3 of it (one evaluation each); Levenberg-Marquardt from the best ``starts``
    cand = [x0] + [x0 + rng.uniform(-spread, spread, size=x0.shape)
                   for _ in range(max(32, 4 * starts))]
    scores = []
    for xc in cand:
        rc, _, okc, _, _ = problem.residuals(xc)
        scores.append(float(rc @ rc) if okc else math.inf)
    order_ = np.argsort(scores, kind="stable")
    picks = [cand[i] for i in order_[:starts]]
    if progress is not None:
        progress(f"screened {len(cand)} points: best chi2 {scores[order_[0]]:.6g}")
    for s, xs in enumerate(picks):
        beat = best[1] + 10.0 if best is not None and best[4] == "converged" else math.inf
        x, chi2, r, J, status, its, detail = _lm(problem, xs, active,
                                                 max_iterations=max_iterations, beat=beat,
                                                 unit=1.0 if noise == "given" else None)
        tried.append({"chi2": chi2, "status": status, "iterations": its,
                      "estimate": dict(zip(free, np.exp(x).tolist()))})
        if progress is not None:
            progress(f"start {s + 1}/{starts}: chi2 {chi2:.6g}, {status}, {its} iterations")
        if status != "abandoned" and (best is None or chi2 < best[1]
                                      or not math.isfinite(best[1])):
            best = (x, chi2, r, J, status, its, detail)
    x, chi2, r, J, status, its, detail = best
    t_fit = time.perf_counter() - t_start
    dof = n - len(free)
    reason = ""
    est = dict(zip(free, np.exp(x).tolist()))
    fixed_out = {k: float(v) for k, v in zip(names, values) if k not in free}
    if data.B0 is not None:
        fixed_out.pop("B0", None)
    if data.epsilon is not None:
        fixed_out.pop("epsilon", None)
    if status == "model_failed":
        code, row = detail
        nan = {k: None for k in free}
        return FitResult(model=model, free=free, fixed=fixed_out, order=order,
                         hydrodynamics=hydro_json(hyd), estimate=est, stderr=nan,
                         interval_95=nan, interval_wald=nan, correlation=[], covariance_log=[],
                         chi2=math.inf, dof=dof, residuals=[], prediction=[], noise=noise,
                         sigma=None, status=RESULTS.name(code),
                         reason=f"the model failed at every start (row {row + 1}, omega = "
                         f"{data.omega[row]:.6g} rad/s): {RESULTS.message(code)}",
                         identifiable={}, iterations=0, starts=tried,
                         seconds={"total": time.perf_counter() - t_start, "fit": t_fit,
                                  "intervals": 0.0}, data=data, _program=program)
    scale = 1.0
    sigma = None
    if noise == "estimated":
        if dof > 0:
            scale = chi2 / dof
            sigma = float(math.sqrt(scale) * w[0])
        else:
            scale = math.nan
    F = J.T @ J / scale if math.isfinite(scale) and scale > 0 else J.T @ J
    lam, vec = np.linalg.eigh(F)
    top = max(float(lam[-1]), 1e-300)
    inv = np.where(lam > 1e-10 * top, 1.0 / np.where(lam > 0, lam, 1.0), np.inf)
    with np.errstate(invalid="ignore"):
        C = (vec * inv) @ vec.T
        C[~np.isfinite(C)] = np.inf
        singular = not np.all(lam > 1e-10 * top)
        if singular:  # a direction with no information: every variance touching it is inf
            weak = np.any(np.abs(vec[:, lam <= 1e-10 * top]) > 1e-8, axis=1)
            C = np.where(weak[:, None] | weak[None, :], np.inf, C)
        sd_log = np.sqrt(np.diag(C))
        corr = C / np.outer(sd_log, sd_log)
    thr, q = _quantiles(dof, noise)
    wald = {k: [float(np.exp(x[i] - q * sd_log[i])), float(np.exp(x[i] + q * sd_log[i]))]
            for i, k in enumerate(free)}
    stderr = {k: float(est[k] * sd_log[i]) for i, k in enumerate(free)}
    t_int = time.perf_counter()
    prof = {k: [None, None] for k in free}
    if intervals and status == "converged" and math.isfinite(scale) and dof >= 0:
        for i, k in enumerate(free):
            for side, sign in ((0, -1.0), (1, 1.0)):
                e = _profile_side(problem, x, chi2, i, sign, sd_log[i], thr,
                                  scale if noise == "estimated" else 1.0)
                prof[k][side] = None if e is None or not math.isfinite(e) else float(np.exp(e))
            if progress is not None:
                progress(f"interval of {k}: {prof[k]}")
    elif not intervals:
        prof = {k: None for k in free}
    t_int = time.perf_counter() - t_int
    ident = _identifiability(list(free), F)
    if status != "converged":
        reason = RESULTS.message(_CODES[status])
    elif not ident["all"]:
        reason = ident["message"]
    pred = (r * w + data.V).tolist()
    res_norm = (r / math.sqrt(scale)).tolist() if noise == "estimated" and scale > 0 else \
        r.tolist()
    return FitResult(
        model=model, free=free, fixed=fixed_out, order=order, hydrodynamics=hydro_json(hyd),
        estimate=est, stderr=stderr, interval_95=prof, interval_wald=wald,
        correlation=corr.tolist(), covariance_log=C.tolist(),
        chi2=float(chi2 / scale) if math.isfinite(scale) and scale > 0 else float(chi2),
        dof=dof, residuals=res_norm, prediction=pred, noise=noise, sigma=sigma,
        status=status, reason=reason, identifiable=ident, iterations=its, starts=tried,
        seconds={"total": time.perf_counter() - t_start, "fit": t_fit, "intervals": t_int},
        data=data, _program=program)


def plot_fit(res: FitResult, path):
    """Draw the data (with error bars), the fitted curve and its 95% band to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = res.data
    f = d.omega / (2 * math.pi)
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    err = None if d.V_err is None else d.V_err * 1e6
    ax.errorbar(f, d.V * 1e6, yerr=err, fmt="o", ms=4, color="k", label="data")
    varying = d.B0 is not None and np.ptp(d.B0) > 0 or d.epsilon is not None and \
        np.ptp(d.epsilon) > 0
    if varying:  # per-row drives: the model at the rows, not one curve
        ax.plot(f, np.asarray(res.prediction) * 1e6, "s", mfc="none", label="fit")
    else:
        grid = np.geomspace(f.min() / 1.3, f.max() * 1.3, 64) if f.min() > 0 else \
            np.linspace(0, f.max() * 1.3, 64)
        V, sd = res.predict(2 * math.pi * grid, band=res.status == "converged")
        _, q = _quantiles(res.dof, res.noise)
        ax.plot(grid, V * 1e6, "-", color="C0", label="fit")
        if sd is not None and np.all(np.isfinite(sd)):
            ax.fill_between(grid, (V - q * sd) * 1e6, (V + q * sd) * 1e6, color="C0",
                            alpha=0.25, lw=0, label="95% band")
        ax.set_xscale("log")
    ax.set_xlabel("f [Hz]")
    ax.set_ylabel("V [µm/s]")
    ax.set_title(f"{res.model}: " + ", ".join(
        f"{k} = {v:.3g}" for k, v in res.estimate.items()), fontsize=8)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def format_fit(res: FitResult) -> str:
    """A readable report of a :class:`FitResult`."""
    units = MODEL_PARAMS[res.model]
    lines = [f"fit of {res.model} ({res.order} model) to {len(res.data)} speeds"
             + (f" from {res.data.source}" if res.data.source else ""),
             f"status: {res.status}" + (f" ({res.reason})" if res.reason else "")]
    lines.append(f"{'parameter':<18} {'estimate':>12} {'stderr':>11}  95% profile interval")
    for k in res.free:
        iv = res.interval_95.get(k) if res.interval_95 else None
        if iv is None:
            shown = "(not computed)"
        else:
            lo = "unbounded" if iv[0] is None else f"{iv[0]:.4g}"
            hi = "unbounded" if iv[1] is None else f"{iv[1]:.4g}"
            shown = f"[{lo}, {hi}]"
        se = res.stderr.get(k)
        se = "inf" if se is None or not math.isfinite(se) else f"{se:.3g}"
        lines.append(f"{k:<18} {res.estimate[k]:>12.5g} {se:>11}  {shown}  {units[k][0]}")
    noise = ("errors given (V_err)" if res.noise == "given" else
             f"noise estimated from the residuals: sigma = {res.sigma:.3g} m/s"
             if res.sigma is not None else "noise estimated (no degrees of freedom left)")
    lines.append(f"chi2 = {res.chi2:.4g} for {res.dof} degrees of freedom; {noise}")
    if len(res.free) > 1 and res.correlation:
        c = np.asarray(res.correlation, float)
        pairs = [f"{res.free[i]}/{res.free[j]} {c[i, j]:+.3f}" for i in range(len(res.free))
                 for j in range(i + 1, len(res.free))]
        lines.append("correlation (log parameters): " + ", ".join(pairs))
    if res.identifiable and not res.identifiable["all"]:
        lines.append("NOT IDENTIFIABLE: " + res.identifiable["message"])
    lines.append(f"time: {res.seconds['total']:.1f} s (fit {res.seconds['fit']:.1f} s, "
                 f"intervals {res.seconds['intervals']:.1f} s)")
    return "\n".join(lines)
