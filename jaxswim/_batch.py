"""Many designs at once: validated, vmapped, chunked, with a per-design status."""

from __future__ import annotations

import math
import sys
import time
from typing import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import _config
from ._collocation import Collocation, collocation_steady_state, default_nodes
from ._metrics import CONVERGED, INVALID, NOT_CONVERGED, STATUS_NAMES
from ._model import RANGES, Swimmer, canonical_case

_SAFE = dict(omega=1.0, alpha=1.0, delta=1.0, gamma=3.0, epsilon=0.1)
METRICS = ("V", "X", "P", "eta")


def nondimensional_metrics(case, omega, alpha, delta, gamma=3.0, epsilon=0.4, config=None):
    """``(V, X, P, eta, status)`` of the full steady state of one nondimensional design.

    A thin, differentiable wrapper: ``jax.grad`` / ``jax.jacfwd`` in ``omega, alpha, delta,
    gamma, epsilon`` give the exact time-averaged gradients (implicit-function theorem).
    Results are in the paper's normalised units of ``case``. When ``config`` is ``None`` and
    ``epsilon`` is concrete (a number, even inside ``jit``), the node count is chosen from it
    here, before it would become a traced value.
    """
    if config is None and not isinstance(epsilon, jax.core.Tracer):
        config = Collocation(n=default_nodes(np.max(np.abs(np.asarray(epsilon)))))
    sw = Swimmer.nondimensional(case, omega, alpha, delta, gamma, epsilon)
    ss = collocation_steady_state(sw, config)
    return ss.V, ss.X, ss.P, ss.eta, ss.status


def invalid_reason(omega, alpha, delta, gamma, epsilon) -> np.ndarray:
    """Per-design reason string ('' when valid) for arrays of nondimensional parameters."""
    arrays = dict(omega=omega, alpha=alpha, delta=delta, gamma=gamma, epsilon=epsilon)
    n = np.broadcast(*arrays.values()).size
    reason = np.full(n, "", dtype=object)
    rules = [("omega", "> 0"), ("alpha", ">= 0"), ("delta", "> 0"), ("gamma", "> 0"),
             ("epsilon", "finite")]
    for name, rule in rules[::-1]:
        v = np.broadcast_to(np.asarray(arrays[name], dtype=float), (n,))
        bad = ~np.isfinite(v)
        if rule == "> 0":
            bad |= ~(v > 0)
        elif rule == ">= 0":
            bad |= ~(v >= 0)
        for i in np.flatnonzero(bad):
            reason[i] = f"{name} must be {rule}; got {name}={float(v[i])!r}"
        if name in RANGES:
            lo, hi = RANGES[name]
            for i in np.flatnonzero(~bad & ((v < lo) | (v > hi))):
                reason[i] = f"{name} must lie in [{lo:g}, {hi:g}]; got {name}={float(v[i])!r}"
    return reason


@eqx.filter_jit
def _chunk_eval(case, omega, alpha, delta, gamma, epsilon, config):
    def one(w, a, d, g, e):
        sw = Swimmer.nondimensional(case, w, a, d, g, e)
        ss = collocation_steady_state(sw, config)
        return ss.V, ss.X, ss.P, ss.eta, ss.status

    return jax.vmap(one)(omega, alpha, delta, gamma, epsilon)


PARAMS = ("omega", "alpha", "delta", "gamma", "epsilon")
_BLOCK = 8


def sanitize(omega, alpha, delta, gamma, epsilon):
    """Broadcast the five parameter arrays to ``(n,)``, find invalid designs, and replace them
    by a safe design so a batch never fails as a whole.

    **Returns:** ``(original, safe, reason)``: two lists of five float arrays and the per-design
    reason string ('' when valid).
    """
    arrs = np.broadcast_arrays(*[np.atleast_1d(np.asarray(x, dtype=float))
                                 for x in (omega, alpha, delta, gamma, epsilon)])
    original = [a.ravel().copy() for a in arrs]
    reason = invalid_reason(*original)
    invalid = reason != ""
    safe = [a.copy() for a in original]
    for a, key in zip(safe, PARAMS):
        a[invalid] = _SAFE[key]
    return original, safe, reason


def config_for(epsilon_values) -> Collocation:
    """The collocation configuration for a batch: nodes chosen from its largest ``|epsilon|``."""
    e = np.asarray(epsilon_values, dtype=float)
    return Collocation(n=default_nodes(float(np.max(np.abs(e))) if e.size else 0.0))


def evaluate_chunk(case, safe, config, size, devices=None) -> dict:
    """Evaluate ``m <= size`` (already sanitised) designs as one padded call of ``size``
    designs, split evenly over ``devices`` (default: this process's local devices).

    Each device gets the same shape, so every chunk of a sweep reuses one compilation per
    device. The calls are dispatched asynchronously, so the devices run at the same time.
    **Returns:** numpy arrays ``V, X, P, eta`` and ``status`` of the ``m`` designs.
    """
    devices = jax.local_devices() if devices is None else list(devices)
    m = safe[0].size
    k = len(devices)
    per = -(-max(size, m) // k)  # ceil: designs per device
    # A fixed multiple keeps each design's arithmetic independent of the chunk size and of
    # the number of devices (XLA's CPU code differs between small and vector-sized batches):
    # results are bit-identical however a sweep is cut.
    per = -(-per // _BLOCK) * _BLOCK
    pending = []
    for i, dev in enumerate(devices):
        part = []
        for a, key in zip(safe, PARAMS):
            piece = a[i * per:(i + 1) * per]
            piece = np.concatenate([piece, np.full(per - piece.size, _SAFE[key])])
            part.append(jnp.asarray(piece) if k == 1 else jax.device_put(piece, dev))
        pending.append(_chunk_eval(case, *part, config))
    res = [np.concatenate([np.asarray(p[j]) for p in pending])[:m] for j in range(5)]
    out = dict(zip(METRICS, res[:4]))
    out["status"] = res[4].astype(np.int32)
    return out


def finish_status(out: dict, reason: np.ndarray) -> None:
    """Apply per-design status rules in place: invalid -> INVALID and NaN values; a non-finite
    value without a failure status -> NOT_CONVERGED; every failure gets a reason."""
    invalid = reason != ""
    status = out["status"]
    for k in METRICS:
        out[k][invalid] = np.nan
    nonfinite = ~invalid & ~np.all(np.isfinite(np.stack([out[k] for k in METRICS])), axis=0)
    status[nonfinite] = NOT_CONVERGED
    status[invalid] = INVALID
    for i in np.flatnonzero(status == NOT_CONVERGED):
        reason[i] = "collocation did not converge (Newton step or harmonic tail too large)"
    out["reason"] = reason


def steady_state_batch(case, omega, alpha, delta, gamma=3.0, epsilon=0.4, *, config=None,
                       chunk: int = 2048, progress: bool | Callable | None = None,
                       devices=None) -> dict:
    """Steady-state metrics of many nondimensional designs.

    **Arguments:**

    - ``case``: ``'i'``, ``'ii'`` or ``'iii'``.
    - ``omega, alpha, delta, gamma, epsilon``: arrays broadcast to one shape ``(n,)``.
    - ``config``: a :class:`Collocation`; by default its node count is chosen once from the
      largest valid ``|epsilon|``, so every chunk reuses one compilation.
    - ``chunk``: designs per vmapped call (the last is padded); memory is bounded by it.
    - ``progress``: ``True`` for a progress line on stderr, or a callable ``(done, total)``.
    - ``devices``: the devices to spread each chunk over (default: all local devices).

    **Returns:** a dict of numpy arrays ``V, X, P, eta`` (float64, NaN only where ``status``
    is ``INVALID``), ``status`` (int: 0 converged, 1 not converged, 2 invalid) and
    ``reason`` (object array of strings, '' when valid). Invalid designs never raise.
    """
    _config.ensure_x64()
    case = canonical_case(case)
    if int(chunk) < 1:
        raise ValueError(f"chunk must be a positive integer; got chunk={chunk!r}")
    chunk = int(chunk)
    _, safe, reason = sanitize(omega, alpha, delta, gamma, epsilon)
    n = safe[0].size
    config = config_for(safe[4]) if config is None else config
    out = {k: np.empty(n) for k in METRICS}
    out["status"] = np.empty(n, dtype=np.int32)
    report = _progress_reporter(progress, n)
    size = min(chunk, n)
    for start in range(0, n, chunk):
        stop = min(start + chunk, n)
        res = evaluate_chunk(case, [a[start:stop] for a in safe], config, size, devices)
        for k, v in res.items():
            out[k][start:stop] = v
        report(stop)
    finish_status(out, reason)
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
           "NOT_CONVERGED", "INVALID"]
