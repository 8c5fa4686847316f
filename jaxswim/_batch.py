"""Many designs at once: validated, vmapped, chunked, with a per-design status."""

from __future__ import annotations

import math
import sys
import time
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from ._watchdog import watchdog
from . import _config
from ._collocation import Collocation, collocation_steady_state, default_nodes
from ._leading_order import leading_order
from ._metrics import CONVERGED, INVALID, NOT_CONVERGED, RESULTS, STATUS_NAMES, raise_failures
from ._programs import stored
from ._design import ConicalFilament, Family, HelixFamily, PaperCase
from ._model import Swimmer

METRICS = ("V", "X", "P", "eta")
#: parameters of the paper's swimmer (``PaperCase.params``)
PARAMS = PaperCase.params


def nondimensional_metrics(case, omega, alpha, delta, gamma=3.0, epsilon=0.4, config=None):
    """``(V, X, P, eta, status)`` of the full steady state of one nondimensional design.

    A thin, differentiable wrapper: ``jax.grad`` / ``jax.jacfwd`` in ``omega, alpha, delta,
    gamma, epsilon`` give the exact time-averaged gradients (implicit-function theorem).
    Results are in the paper's normalised units of ``case``. When ``config`` is ``None`` and
    ``epsilon`` is concrete (a number, even inside ``jit``), the node count is chosen from it
    here, before it would become a traced value.

    **Arguments:**

    - ``case``: ``"i"``, ``"ii"`` or ``"iii"`` (Table I of the paper).
    - ``omega``: drive frequency [1 / t_m], > 0.
    - ``alpha``: stiffness ratio ``t_m / t_k`` (dimensionless), >= 0.
    - ``delta``: size ratio ``l / r`` (dimensionless), > 0.
    - ``gamma``: tail slenderness factor ``log(l/a)`` (dimensionless; default 3).
    - ``epsilon``: field amplitude [rad] (default 0.4).
    - ``config``: a :class:`~jaxswim.Collocation` (default ``None``: its node count chosen
      from ``epsilon``).

    ``omega``, ``alpha``, ``delta``, ``gamma`` and ``epsilon`` are scalars, or arrays under
    ``vmap``.

    **Returns:** five float64 scalars ``(V, X, P, eta, status)``; ``status`` is a
    :data:`~jaxswim.RESULTS` code (0: converged).
    """
    if config is None and not isinstance(epsilon, jax.core.Tracer):
        config = Collocation(n=default_nodes(np.max(np.abs(np.asarray(epsilon)))))
    sw = Swimmer.nondimensional(case, omega, alpha, delta, gamma, epsilon)
    ss = collocation_steady_state(sw, config, throw=False)
    return ss.V, ss.X, ss.P, ss.eta, ss.status


def design_metrics(family: Family, p: dict, config: Collocation, stability: bool = False):
    """``(V, X, P, eta, status)`` of the steady state of design ``p`` (a dict of the family's
    parameters, traced allowed) of ``family``: pure and differentiable. With ``stability``,
    an orbit with a Floquet multiplier ``|mu| >= 1`` has status ``RESULTS.unstable``.

    A :class:`ConicalFilament`'s design is its synchronous state in space (an unstable one
    is never converged; ``config`` and ``stability`` do not apply), with ``X = 2 pi V /
    omega`` the distance per turn of the field."""
    if isinstance(family, ConicalFilament):
        from ._chain_space import steady_state_in_space
        from ._helix import RotatingField

        ss = steady_state_in_space(family.chain(p), RotatingField(1.0, p["omega"], p["cone"]))
        return ss.V, 2 * jnp.pi * ss.V / p["omega"], ss.P, ss.eta, ss.status
    ss = collocation_steady_state(family.chain(p), config, throw=False, stability=stability)
    return ss.V, ss.X, ss.P, ss.eta, ss.status


def design_leading_order(family: Family, p: dict):
    """``(V, X, P, eta)``: the ``epsilon**2`` coefficients of design ``p`` of ``family``,
    by the automatic expansion (pure, differentiable)."""
    lo = leading_order(family.chain(p))
    return lo.V, lo.X, lo.P, lo.eta


def as_family(case) -> Family:
    """A :class:`Family`, or a paper case name as its :class:`PaperCase`."""
    return case if isinstance(case, Family) else PaperCase(case)


def planar_family(case) -> Family:
    """:func:`as_family` for the planar design problems (``optimize``, waveforms): the
    families in space are refused, naming their own optimiser
    (:func:`jaxswim.optimize_in_space`, :func:`jaxswim.optimize_helix`)."""
    family = as_family(case)
    for kind, name in ((ConicalFilament, "optimize_in_space"), (HelixFamily, "optimize_helix")):
        if isinstance(family, kind):
            raise ValueError(f"{family.describe()} is designed by {name}, not by the planar "
                             f"design problems; got case={family!r}")
    return family


@stored("batch")
def _chunk_eval(family, p, config, stability=False):
    return jax.vmap(lambda q: design_metrics(family, q, config, stability))(p)


_BLOCK = 8


def sanitize(family: Family, designs: dict):
    """Broadcast the family's parameter arrays to ``(n,)``, find invalid designs, and replace
    them by the family's safe design so a batch never fails as a whole.

    **Returns:** ``(original, safe, reason)``: two dicts of float arrays and the per-design
    reason string ('' when valid).
    """
    values = []
    for k in family.params:
        v = designs.get(k, family.defaults.get(k))
        if v is None:
            raise ValueError(f"{k} is required for {family.describe()}; got {k}=None")
        if np.iscomplexobj(v) or isinstance(v, (str, bytes, dict)):
            raise ValueError(f"{k} must be real numbers; got {k}={v!r}")
        try:
            values.append(np.atleast_1d(np.asarray(v, dtype=float)))
        except (TypeError, ValueError):
            raise ValueError(f"{k} must be real numbers; got {k}={v!r}") from None
    extra = sorted(set(designs) - set(family.params))
    if extra:
        raise ValueError(f"unknown parameter {extra[0]!r} for {family.describe()}; choose "
                         f"from {', '.join(family.params)}")
    try:
        arrs = np.broadcast_arrays(*values)
    except ValueError:
        shapes = ", ".join(f"{k}{np.shape(v)}" for k, v in zip(family.params, values))
        raise ValueError(f"parameter arrays must broadcast to one shape; got {shapes}") from None
    original = {k: a.ravel().copy() for k, a in zip(family.params, arrs)}
    reason = family.invalid_reason(original)
    invalid = reason != ""
    safe = {k: a.copy() for k, a in original.items()}
    for k, a in safe.items():
        a[invalid] = family.safe[k]
    return original, safe, reason


def config_for(epsilon_values) -> Collocation:
    """The collocation configuration for a batch: nodes chosen from its largest ``|epsilon|``."""
    e = np.asarray(epsilon_values, dtype=float)
    return Collocation(n=default_nodes(float(np.max(np.abs(e))) if e.size else 0.0))


def evaluate_chunk(family, safe, config, size, devices=None, stability=False) -> dict:
    """Evaluate ``m <= size`` (already sanitised) designs as one padded call of ``size``
    designs, split evenly over ``devices`` (default: this process's local devices).

    Each device gets the same shape, so every chunk of a sweep reuses one compilation per
    device. The calls are dispatched asynchronously, so the devices run at the same time.
    **Returns:** numpy arrays ``V, X, P, eta`` and ``status`` of the ``m`` designs.
    """
    if isinstance(family, HelixFamily):
        return _helix_chunk(family, safe, size)
    devices = jax.local_devices() if devices is None else list(devices)
    m = next(iter(safe.values())).size
    k = len(devices)
    per = -(-max(size, m) // k)  # ceil: designs per device
    # A fixed multiple keeps each design's arithmetic independent of the chunk size and of
    # the number of devices (XLA's CPU code differs between small and vector-sized batches):
    # results are bit-identical however a sweep is cut.
    per = -(-per // _BLOCK) * _BLOCK
    pending = []
    for i, dev in enumerate(devices):
        part = {}
        for key, a in safe.items():
            piece = a[i * per:(i + 1) * per]
            piece = np.concatenate([piece, np.full(per - piece.size, family.safe[key])])
            part[key] = jnp.asarray(piece) if k == 1 else jax.device_put(piece, dev)
        pending.append(_chunk_eval(family, part, config, stability))
    res = [np.concatenate([np.asarray(p[j]) for p in pending])[:m] for j in range(5)]
    out = dict(zip(METRICS, res[:4]))
    out["status"] = res[4].astype(np.int32)
    return out


def _helix_chunk(family, safe, size) -> dict:
    """:func:`evaluate_chunk` for a :class:`HelixFamily`: one eager, padded call of
    :func:`jaxswim.helix_steady_state` on this process's default device (it time-integrates
    only the designs that stepped out); ``X = 2 pi V / omega`` per turn of the field."""
    from ._helix import Helix, RotatingField, helix_steady_state

    m = next(iter(safe.values())).size
    per = -(-max(size, m) // _BLOCK) * _BLOCK
    p = {k: jnp.asarray(np.concatenate([a, np.full(per - a.size, family.safe[k])]))
         for k, a in safe.items()}
    hx = Helix(p["radius"], p["pitch"], p["turns"], p["gamma"], cargo=p["cargo"],
               moment=jnp.broadcast_to(jnp.asarray(family.moment), (per, 3)))
    ss = helix_steady_state(hx, RotatingField(p["B0"], p["omega"], p["cone"]))
    V = np.asarray(ss.V)[:m]
    return dict(V=V, X=2 * np.pi * V / np.asarray(p["omega"])[:m], P=np.asarray(ss.P)[:m],
                eta=np.asarray(ss.eta)[:m], status=np.asarray(ss.status)[:m].astype(np.int32))


def finish_status(out: dict, reason: np.ndarray) -> None:
    """Apply per-design status rules in place: invalid -> ``RESULTS.invalid_input`` and NaN
    values (``reason`` names the parameter); a non-finite value without a failure status ->
    ``RESULTS.nonfinite``; every other failure gets its :class:`RESULTS` message."""
    invalid = reason != ""
    status = out["status"]
    for k in METRICS:
        out[k][invalid] = np.nan
    nonfinite = ~invalid & ~np.all(np.isfinite(np.stack([out[k] for k in METRICS])), axis=0)
    status[nonfinite & (status == CONVERGED)] = RESULTS.nonfinite
    status[invalid] = INVALID
    for i in np.flatnonzero(~invalid & (status != CONVERGED)):
        reason[i] = RESULTS.message(status[i])
    out["reason"] = reason


def steady_state_batch(case, omega=None, alpha=None, delta=None, gamma=3.0, epsilon=0.4, *,
                       config=None, chunk: int = 2048,
                       progress: bool | Callable | None = None, devices=None,
                       throw: bool = False, stability: bool = False, **params) -> dict:
    """Steady-state metrics of many nondimensional designs.

    **Arguments:**

    - ``case``: ``'i'``, ``'ii'`` or ``'iii'`` with arrays ``omega, alpha, delta, gamma,
      epsilon``; or a model family (:class:`~jaxswim.PaperCase`, :class:`~jaxswim.Filament`)
      with its parameters as keywords, e.g. ``steady_state_batch(Filament(16), sp=..., mn=...,
      delta=10.0, epsilon=0.3)`` (``gamma``, ``epsilon`` keep their defaults 3, 0.4).
      Arrays broadcast to one shape ``(n,)``.
    - ``omega``: drive frequency [1 / t_m]; ``alpha``: stiffness ratio ``t_m / t_k``;
      ``delta``: size ratio ``l / r``: a paper case's design, in the normalised units of
      ``case``, each required (default ``None``: given as a keyword instead). A
      :class:`~jaxswim.Filament` takes ``delta`` positionally or as a keyword, and no
      ``omega`` or ``alpha``.
    - ``gamma``: slenderness factor of the tail (default 3); ``epsilon``: field amplitude
      [rad] (default 0.4).
    - ``params``: the family's other parameters as keywords (e.g. ``sp``, ``mn``, ``mh``,
      ``kappa0`` of a :class:`~jaxswim.Filament`), arrays or numbers.
    - ``config``: a :class:`Collocation`; by default its node count is chosen once from the
      largest valid ``|epsilon|``, so every chunk reuses one compilation.
    - ``chunk``: designs per vmapped call (the last is padded); memory is bounded by it
      (default 2048).
    - ``progress``: ``True`` for a progress line on stderr, or a callable ``(done, total)``
      (default ``None``: silent).
    - ``devices``: the devices to spread each chunk over (default: all local devices).
    - ``throw``: ``False`` (the default for batches, which exist to survey designs that may
      fail): return every design's status; ``True``: raise a ``RuntimeError`` naming the
      number of failures and the first one's reason, after all designs are computed.
    - ``stability``: also compute each orbit's Floquet multipliers (``docs/theory/stability.md``,
      "Orbit stability"); an unstable orbit then has status ``unstable`` instead of
      ``converged``. Off by default: without it ``converged`` means the orbit solves the
      equations, not that it is the attractor (the check made a 512-design case-i batch
      9.1x slower on 2 CPU cores).

    **Returns:** a dict of numpy arrays ``V, X, P, eta`` (float64, NaN only where ``status``
    is ``INVALID``), each of shape ``(n,)``; ``status`` (int :class:`~jaxswim.RESULTS` codes:
    0 converged, 1 Newton not converged, 2 invalid, 3 under-resolved, 4 non-finite,
    8 unstable, 9 imprecise, 10 outside the drag table) and ``reason`` (object array of
    strings: the parameter and value for invalid designs, the :class:`~jaxswim.RESULTS`
    message for other failures, '' when converged).
    """
    _config.ensure_x64()
    from ._chain import Chain
    from ._model import Swimmer

    if isinstance(case, (Chain, Swimmer)):
        raise ValueError(
            "steady_state_batch takes a case or a model family with parameter arrays, e.g. "
            "steady_state_batch(Filament(16), sp=[1.0, 3.0], mn=2.0, delta=10.0); for a "
            f"batched {type(case).__name__} use jax.vmap(lambda m: js.steady_state(m, "
            "throw=False))(model), which returns a SteadyState with a status per design")
    family = as_family(case)
    if isinstance(family, PaperCase):
        for k, v in (("omega", omega), ("alpha", alpha), ("delta", delta)):
            if v is not None:
                params[k] = v
    elif any(v is not None for v in (omega, alpha)):
        raise ValueError(f"{family.describe()} takes its parameters ({', '.join(family.params)})"
                         " as keywords; got positional omega/alpha")
    elif delta is not None:
        params["delta"] = delta
    params.setdefault("gamma", gamma)
    params.setdefault("epsilon", epsilon)
    if isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
        raise ValueError(f"chunk must be a positive integer; got chunk={chunk!r}")
    for k, v in (("throw", throw), ("stability", stability)):
        if not isinstance(v, bool):
            raise ValueError(f"{k} must be True or False; got {k}={v!r}")
    if config is not None and not isinstance(config, Collocation):
        raise ValueError(f"config must be a Collocation; got config={config!r}")
    chunk = int(chunk)
    _, safe, reason = sanitize(family, params)
    n = reason.size
    config = config_for(safe["epsilon"]) if config is None else config
    out = {k: np.empty(n) for k in METRICS}
    out["status"] = np.empty(n, dtype=np.int32)
    report = _progress_reporter(progress, n)
    size = min(chunk, n)
    for start in range(0, n, chunk):
        stop = min(start + chunk, n)
        with watchdog("steady_state_batch"):
            res = evaluate_chunk(family, {k: a[start:stop] for k, a in safe.items()}, config,
                                 size, devices, stability)
        for k, v in res.items():
            out[k][start:stop] = v
        report(stop)
    finish_status(out, reason)
    if throw:
        raise_failures(out["status"], "steady_state_batch", out["reason"])
    return out


def _progress_reporter(progress, total):
    if callable(progress):
        return lambda done: progress(done, total)
    if not progress:
        return lambda done: None
    t0 = time.perf_counter()

    def report(done):
        dt = time.perf_counter() - t0
        rate = done / dt if dt > 0 else math.inf
        left = (total - done) / rate if rate > 0 else math.inf
        width = 30
        fill = int(width * done / max(total, 1))
        sys.stderr.write(f"\r[{'#' * fill}{'.' * (width - fill)}] {done}/{total} designs "
                         f"{rate:,.0f}/s, {left:,.0f} s left ")
        if done >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return report


__all__ = ["steady_state_batch", "nondimensional_metrics", "STATUS_NAMES", "CONVERGED",
           "NOT_CONVERGED", "INVALID", "RESULTS"]
