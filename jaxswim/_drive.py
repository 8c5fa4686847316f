"""The drive: a general periodic field waveform (``docs/theory/waveforms.md``, "Field waveforms").

Without a :class:`Waveform` the field has magnitude ``B0`` and direction
``psi(t) = epsilon sin(omega t)`` (the paper's drive). A waveform of ``K`` harmonics replaces
the sinusoid by the periodic shape

    w(tau) = sum_{k=1..K} a_k sin(k tau) + b_k cos(k tau),    tau = omega t,

scaled by the model's ``epsilon``, in one of two actuations:

- ``"direction"``: constant magnitude ``B0``, direction ``psi = epsilon w(tau)`` [rad];
- ``"coils"``: a fixed field ``B0`` along the rest axis ``x`` plus a perpendicular coil
  field ``B_y = B0 epsilon w(tau)`` (magnitude and direction both vary; ``B_y = 0`` is rest,
  and the time unit keeps using ``B0 = B_x``).

``Waveform.sinusoid()`` (``a = (1,)``, ``b = (0,)``) in the ``"direction"`` actuation is the
paper's drive. A drive with odd harmonics only satisfies ``w(tau + pi) = -w(tau)`` and the
orbit is half-wave antisymmetric (the collocation's half-period fast path); any even
harmonic breaks that and the full period is solved (``Waveform.half_wave``).
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import _config

ACTUATIONS = ("direction", "coils")


def _concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


def _coefficients(name, value):
    if isinstance(value, (str, bytes, dict, set)) or value is None:
        raise ValueError(f"{name} must be an array of real coefficients; got {name}={value!r}")
    if _concrete(value):
        arr = np.asarray(value)
        if arr.dtype.kind not in "biuf":
            raise ValueError(f"{name} must be an array of real coefficients; got "
                             f"{name}={value!r}")
        if not np.all(np.isfinite(arr.astype(float))):
            raise ValueError(f"{name} must be finite; got {name}={np.array2string(arr)}")
    return jnp.asarray(value, dtype=jnp.float64)


class Waveform(eqx.Module):
    """A periodic drive shape of ``K`` harmonics (module docstring).

    **Fields:**

    - ``a``: sine coefficients ``a_1..a_K``, shape ``(K,)`` (dimensionless: the drive is
      ``epsilon`` times the shape; ``K >= 1``).
    - ``b``: cosine coefficients ``b_1..b_K``, shape ``(K,)`` (default zeros).
    - ``actuation``: ``"direction"`` (default: the field's direction is ``epsilon w`` [rad])
      or ``"coils"`` (a coil field ``B_y = B0 epsilon w`` across a fixed ``B_x = B0``);
      static.
    - ``half_wave``: whether the drive has odd harmonics only, so that the steady state is
      half-wave antisymmetric and the collocation solves half the period; ``None``
      (default): decided from the coefficients (traced coefficients: ``False``, the full
      period, which is correct for every drive). ``True`` with a non-zero even harmonic
      raises ``ValueError``. Static.

    Leading batch axes are allowed (``(..., K)``) for ``vmap``.
    """

    a: jax.Array
    b: jax.Array
    actuation: str = eqx.field(static=True)
    half_wave: bool = eqx.field(static=True)

    def __init__(self, a, b=None, actuation="direction", half_wave=None):
        _config.ensure_x64()
        if actuation not in ACTUATIONS:
            raise ValueError(f"actuation must be one of {', '.join(ACTUATIONS)}; got "
                             f"actuation={actuation!r}")
        a = _coefficients("a", a)
        b = jnp.zeros_like(a) if b is None else _coefficients("b", b)
        if a.ndim < 1 or a.shape[-1] < 1:
            raise ValueError(f"a must have K >= 1 coefficients, shape (..., K); got "
                             f"a.shape={a.shape}")
        if b.shape != a.shape:
            raise ValueError(f"b must have the shape of a, {a.shape}; got b.shape={b.shape}")
        even = _even_part(a, b)
        if half_wave is None:
            half_wave = bool(_concrete(a) and _concrete(b) and not np.any(np.asarray(even)))
        elif not isinstance(half_wave, bool):
            raise ValueError(f"half_wave must be True, False or None; got half_wave={half_wave!r}")
        elif half_wave and _concrete(a) and _concrete(b) and np.any(np.asarray(even)):
            raise ValueError("half_wave=True needs odd harmonics only; got non-zero even "
                             f"coefficients a={np.asarray(a)}, b={np.asarray(b)}")
        self.a, self.b, self.actuation, self.half_wave = a, b, actuation, half_wave

    @property
    def harmonics(self) -> int:
        """``K``, the number of harmonics (static)."""
        return self.a.shape[-1]

    @classmethod
    def sinusoid(cls, actuation="direction") -> "Waveform":
        """``w = sin(tau)``: the paper's drive (``actuation="direction"``)."""
        return cls(jnp.ones(1), jnp.zeros(1), actuation=actuation)

    @classmethod
    def square(cls, harmonics: int, actuation="direction") -> "Waveform":
        """The ``K``-harmonic truncation of the unit square wave ``sign(sin tau)``,
        ``(4 / pi) sum_{k odd <= K} sin(k tau) / k``, scaled by its peak so that
        ``max |w| = 1`` (the truncation overshoots 1 by Gibbs' phenomenon)."""
        k = np.arange(1, _check_harmonics(harmonics) + 1)
        a = np.where(k % 2 == 1, 4 / (math.pi * k), 0.0)
        return cls(a / peak(a, np.zeros_like(a)), np.zeros_like(a), actuation=actuation)

    def __call__(self, tau):
        """``w(tau)`` (same shape as ``tau``; one waveform)."""
        return shape_values(self.a, self.b, tau)

    def peak(self) -> float:
        """``max_tau |w(tau)|`` (one concrete waveform), to about 1e-14 (:func:`peak`)."""
        return peak(np.asarray(self.a), np.asarray(self.b))

    def rms(self):
        """Root mean square ``sqrt(sum (a_k^2 + b_k^2) / 2)`` of the shape."""
        return jnp.sqrt(0.5 * jnp.sum(self.a**2 + self.b**2, axis=-1))


def _even_part(a, b):
    """The coefficients of the even harmonics (k = 2, 4, ..)."""
    return jnp.concatenate([a[..., 1::2], b[..., 1::2]], axis=-1)


def _check_harmonics(harmonics) -> int:
    if isinstance(harmonics, bool) or not isinstance(harmonics, (int, np.integer)) or \
            harmonics < 1:
        raise ValueError(f"the number of harmonics K must be an integer >= 1; got "
                         f"K={harmonics!r}")
    if harmonics > 64:
        raise ValueError(f"the number of harmonics K must be at most 64; got K={harmonics!r}")
    return int(harmonics)


def shape_values(a, b, tau):
    """``sum_k a_k sin(k tau) + b_k cos(k tau)`` for one coefficient pair ``a, b`` (K,)."""
    tau = jnp.asarray(tau, jnp.float64)
    k = jnp.arange(1, a.shape[-1] + 1, dtype=jnp.float64)
    kt = tau[..., None] * k
    return jnp.sum(a * jnp.sin(kt) + b * jnp.cos(kt), axis=-1)


def peak(a, b, *, grid: int = 512) -> float:
    """``max_tau |w(tau)|`` of one waveform (numpy): the largest of ``grid * K`` equispaced
    samples, then Newton's method on ``w'(tau) = 0`` from the eight largest samples (a
    trigonometric polynomial: the polished maximum is exact to rounding)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    K = a.shape[-1]
    k = np.arange(1, K + 1)
    tau = np.linspace(0.0, 2 * math.pi, grid * K, endpoint=False)
    w = np.sin(np.outer(tau, k)) @ a + np.cos(np.outer(tau, k)) @ b
    best = np.argsort(-np.abs(w))[:8]
    t = tau[best]
    for _ in range(6):
        s, c = np.sin(np.outer(t, k)), np.cos(np.outer(t, k))
        d1 = c @ (k * a) - s @ (k * b)
        d2 = -s @ (k**2 * a) - c @ (k**2 * b)
        step = np.where(d2 != 0, d1 / np.where(d2 != 0, d2, 1.0), 0.0)
        t = t - np.clip(step, -math.pi / (grid * K), math.pi / (grid * K))
    wt = np.sin(np.outer(t, k)) @ a + np.cos(np.outer(t, k)) @ b
    return float(max(np.max(np.abs(wt)), np.max(np.abs(w))))


def check_waveform(waveform):
    """``None`` or a :class:`Waveform`; ``ValueError`` for anything else."""
    if waveform is not None and not isinstance(waveform, Waveform):
        raise ValueError(f"waveform must be a jaxswim Waveform or None; got "
                         f"waveform={waveform!r:.80}")
    return waveform
