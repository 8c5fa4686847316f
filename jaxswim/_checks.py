"""The checks of concrete parameter values, written once, for every model module.

Traced values (inside ``jit``/``vmap``/``grad``) cannot be checked when a model is built and
pass through; the engines turn a traced invalid value into the status ``invalid``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from . import _config


def _is_concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


def check_value(name: str, value, *, positive: bool = False, nonnegative: bool = False):
    """Check a parameter that is concrete (not traced); raise ``ValueError`` naming it.

    Traced values (inside ``jit``/``vmap``/``grad``) cannot be checked at trace time and are
    passed through; the batch API validates its inputs before tracing instead.
    """
    if not _is_concrete(value):
        return
    arr = _real_array(name, value)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite; got {name}={_show(value)}")
    if positive and not np.all(arr > 0):
        raise ValueError(f"{name} must be positive; got {name}={_show(value)}")
    if nonnegative and not np.all(arr >= 0):
        raise ValueError(f"{name} must be non-negative; got {name}={_show(value)}")


# Nondimensional ranges where the model's float64 results neither underflow nor overflow
# (found by property-based tests: e.g. delta = 5e16 makes P underflow to 0 and eta infinite).
RANGES = {"omega": (1e-12, 1e12), "alpha": (0.0, 1e12), "delta": (1e-6, 1e6),
          "gamma": (1e-3, 1e3)}


#: Largest field amplitude |epsilon| [rad] the steady-state engine accepts: the collocation's
#: node count grows with it (172 half-period nodes at 10 rad; ``default_nodes``).
EPSILON_MAX = 10.0
EPSILON_RULE = (f"within [-{EPSILON_MAX:g}, {EPSILON_MAX:g}] rad (the collocation's node count "
                "grows with |epsilon|)")


def check_epsilon(value) -> None:
    """Raise ``ValueError`` if a concrete amplitude is beyond :data:`EPSILON_MAX`."""
    if not _is_concrete(value):
        return
    arr = np.asarray(value, dtype=float)
    if np.any(np.abs(arr) > EPSILON_MAX):
        raise ValueError(f"epsilon must be {EPSILON_RULE}; got epsilon={_show(value)}")


def check_range(name: str, value) -> None:
    """Raise ``ValueError`` if a concrete nondimensional parameter is outside ``RANGES``."""
    if not _is_concrete(value):
        return
    lo, hi = RANGES[name]
    arr = np.asarray(value, dtype=float)
    if np.any(arr < lo) or np.any(arr > hi):
        raise ValueError(f"{name} must lie in [{lo:g}, {hi:g}] (beyond it float64 results "
                         f"under- or overflow); got {name}={_show(value)}")


def _real_array(name, value) -> np.ndarray:
    """``value`` as a float array, or ``ValueError`` naming ``name`` for complex numbers,
    strings, dicts and other non-numbers (never a silent truncation)."""
    if isinstance(value, (str, bytes, dict, set)) or value is None:
        raise ValueError(f"{name} must be a real number or array; got {name}={value!r}")
    try:
        arr = np.asarray(value)
    except Exception:
        raise ValueError(f"{name} must be a real number or array; got {name}={value!r}") from None
    if arr.dtype.kind == "b":  # True is not an amplitude, a length or a frequency
        raise ValueError(f"{name} must be a real number, not a boolean; got {name}={value!r}")
    if arr.dtype.kind not in "iuf":
        raise ValueError(f"{name} must be a real number or array; got {name}={value!r}")
    return arr.astype(float)


def _real(name):
    """An ``eqx.field`` converter to float64 that refuses non-real input, naming ``name``."""
    def convert(x):
        _config.ensure_x64()
        if _is_concrete(x):
            _real_array(name, x)
        elif jnp.iscomplexobj(x):
            raise ValueError(f"{name} must be real; got a traced {x.dtype} value")
        return jnp.asarray(x, dtype=jnp.float64)
    return convert


def _show(value):
    arr = np.asarray(value, dtype=float)
    return repr(float(arr)) if arr.ndim == 0 else np.array2string(arr, threshold=6)


#: A rule is (kind, lo, hi): kind "pos" (> 0), "nonneg" (>= 0), "real" (finite),
#: "pos_or_inf" (> 0, inf allowed); lo, hi the float64-safe range (None: unbounded).
def rule_reasons(params, rules, arrays) -> np.ndarray:
    """Per-design reason string ('' when valid) of the ``rules`` (``{name: rule}``) for
    equal-length (broadcastable) arrays of ``params``: the first parameter's reason wins."""
    n = np.broadcast(*[np.asarray(arrays[k]) for k in params]).size
    reason = np.full(n, "", dtype=object)
    for name in params[::-1]:  # the first parameter's reason wins
        kind, lo, hi = rules[name]
        v = np.broadcast_to(np.asarray(arrays[name], dtype=float), (n,))
        finite = np.isfinite(v)
        if kind == "pos":
            bad, rule = ~(finite & (v > 0)), "positive and finite"
        elif kind == "nonneg":
            bad, rule = ~(finite & (v >= 0)), "non-negative and finite"
        elif kind == "pos_or_inf":
            bad, rule = ~(v > 0), "positive (inf allowed)"
        else:
            bad, rule = ~finite, "finite"
        for i in np.flatnonzero(bad):
            reason[i] = f"{name} must be {rule}; got {name}={float(v[i])!r}"
        out = np.zeros(n, bool)
        if lo is not None:
            out |= v < lo
        if hi is not None:
            out |= finite & (v > hi)
        for i in np.flatnonzero(~bad & out):
            if name == "epsilon":
                rule = f"be {EPSILON_RULE}"
            else:
                span = (f"lie in [{lo:g}, {hi:g}]" if lo is not None and hi is not None
                        else f"be at most {hi:g}" if lo is None else f"be at least {lo:g}")
                rule = f"{span} (beyond it float64 results under- or overflow)"
            reason[i] = f"{name} must {rule}; got {name}={float(v[i])!r}"
    return reason

