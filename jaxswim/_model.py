"""The swimmer: one physical model, three magnetisation presets.

A swimmer is a spherical cargo of radius ``r`` joined at a revolute joint with torsion
stiffness ``k`` to a rigid slender tail of length ``l``; the tail's axial drag coefficient is
``c_t = 2*pi*mu/gamma`` and its normal one ``c_n = 2*c_t`` (resistive-force theory). The tail
carries a magnetic moment ``h_tail`` along its axis and the cargo a moment ``h_head`` along its
own axis (the direction ``theta``); both may be non-zero. The drive is a planar field of
magnitude ``B0`` whose direction is ``psi(t) = epsilon * sin(omega * t)``.

The paper's three cases are presets of this one model (Table I of Gutman & Or 2016):

====  ============================  =============  ==========================================
case  magnetisation                 length unit    time unit ``t_m``
====  ============================  =============  ==========================================
i     tail, ``h`` constant          ``r``          ``8 pi mu r^3 / (3 B0 h)``
ii    tail, ``h = m l``             ``r``          ``8 pi mu r^2 / (3 B0 m)``
iii   head, ``h`` constant          ``l``          ``8 pi mu l^3 / (3 B0 h)``
====  ============================  =============  ==========================================

with ``t_k = pi mu L^3 / (6 k)`` (``L`` the length unit), ``alpha = t_m / t_k`` and
``delta = l / r`` in every case. A swimmer built with :meth:`Swimmer.nondimensional` uses
``mu = B0 = 1``, the length unit ``1`` and ``t_m = 1``, so every metric computed from it is
already in the paper's normalised units of that case.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import _config  # noqa: F401  (switches on float64)
from ._drive import Waveform, check_waveform  # noqa: F401
from ._chain import Chain
from ._checks import (EPSILON_MAX, EPSILON_RULE, RANGES, _is_concrete,  # noqa: F401
                      _real, _real_array, _show, check_epsilon, check_range, check_value)
from ._hydro import Hydrodynamics, as_hydrodynamics

CASES = ("i", "ii", "iii")
_CASE_ALIASES = {
    "i": "i", "1": "i", "ii": "ii", "2": "ii", "iii": "iii", "3": "iii",
}


def canonical_case(case) -> str:
    """Return ``'i'``, ``'ii'`` or ``'iii'``; raise ``ValueError`` for anything else."""
    key = str(case).strip().lower()
    if key not in _CASE_ALIASES:
        raise ValueError(f"case must be one of 'i', 'ii', 'iii'; got case={case!r}")
    return _CASE_ALIASES[key]


def _f64(x):
    return jnp.asarray(x, dtype=jnp.float64)


class Swimmer(eqx.Module):
    """Physical parameters of the cargo-towing two-link swimmer and its drive.

    Any consistent unit system may be used (SI, or the paper's normalised units). All fields
    are float64 arrays (scalars for one design; a leading batch axis under ``vmap``).

    **Fields:**

    - ``r``: cargo radius [length], > 0.
    - ``l``: tail length [length], > 0.
    - ``gamma``: slenderness log-factor of the tail, ``gamma = log(L/a)``, > 0 (dimensionless).
    - ``mu``: dynamic viscosity [pressure * time], > 0.
    - ``k``: torsion stiffness of the joint [torque / rad], >= 0 (0 is allowed).
    - ``h_tail``: magnetic moment of the tail along its axis [A m^2].
    - ``h_head``: magnetic moment of the cargo along its axis [A m^2].
    - ``B0``: field magnitude [T], > 0.
    - ``omega``: angular drive frequency [rad / time], > 0.
    - ``epsilon``: angular amplitude of the field oscillation [rad], finite.
    - ``waveform``: ``None`` (the sinusoid) or a :class:`~jaxswim.Waveform`, whose shape
      ``epsilon`` scales (``jaxswim/_drive.py``).
    - ``hydrodynamics``: the drag model (static): ``"rft"`` (default), ``"interacting"``,
      ``"beads"`` or a :class:`~jaxswim.Hydrodynamics` (see :class:`~jaxswim.Chain`).

    Construction checks every concrete value and raises ``ValueError`` naming the parameter.
    At least one of the two moments must be non-zero.
    """

    r: jax.Array = eqx.field(converter=_real("r"))
    l: jax.Array = eqx.field(converter=_real("l"))
    gamma: jax.Array = eqx.field(converter=_real("gamma"))
    mu: jax.Array = eqx.field(converter=_real("mu"))
    k: jax.Array = eqx.field(converter=_real("k"))
    h_tail: jax.Array = eqx.field(converter=_real("h_tail"))
    h_head: jax.Array = eqx.field(converter=_real("h_head"))
    B0: jax.Array = eqx.field(converter=_real("B0"))
    omega: jax.Array = eqx.field(converter=_real("omega"))
    epsilon: jax.Array = eqx.field(converter=_real("epsilon"))
    waveform: "Waveform | None" = None
    hydrodynamics: Hydrodynamics = eqx.field(static=True, default=Hydrodynamics(),
                                             converter=as_hydrodynamics)

    def __check_init__(self):
        _config.ensure_x64()
        check_waveform(self.waveform)
        for name in ("r", "l", "gamma", "mu", "B0", "omega"):
            check_value(name, getattr(self, name), positive=True)
        check_value("k", self.k, nonnegative=True)
        check_value("h_tail", self.h_tail)
        check_value("h_head", self.h_head)
        check_value("epsilon", self.epsilon)
        check_epsilon(self.epsilon)
        if _is_concrete(self.h_tail) and _is_concrete(self.h_head):
            if np.any((np.asarray(self.h_tail) == 0) & (np.asarray(self.h_head) == 0)):
                raise ValueError(
                    "at least one magnetic moment must be non-zero; got "
                    f"h_tail={_show(self.h_tail)}, h_head={_show(self.h_head)}"
                )

    # ------------------------------------------------------------------ presets
    @classmethod
    def nondimensional(cls, case, omega, alpha, delta, gamma=3.0, epsilon=0.0) -> "Swimmer":
        """Build the swimmer of ``case`` from the paper's nondimensional parameters.

        **Arguments:**

        - ``case``: ``'i'``, ``'ii'`` or ``'iii'`` (see the module docstring).
        - ``omega``: drive frequency in units of ``1/t_m``, > 0.
        - ``alpha``: stiffness ``t_m / t_k``, >= 0.
        - ``delta``: size ratio ``l / r``, > 0.
        - ``gamma``: tail slenderness factor, > 0 (default 3, as in the paper).
        - ``epsilon``: field amplitude [rad].

        **Returns:** a :class:`Swimmer` in the case's normalised units
        (``mu = B0 = 1``, length unit 1, ``t_m = 1``). Differentiable in every argument.
        """
        case = canonical_case(case)
        check_value("omega", omega, positive=True)
        check_value("alpha", alpha, nonnegative=True)
        check_value("delta", delta, positive=True)
        check_value("gamma", gamma, positive=True)
        check_value("epsilon", epsilon)
        for name, value in (("omega", omega), ("alpha", alpha), ("delta", delta),
                            ("gamma", gamma)):
            check_range(name, value)
        sw = _preset_jit(CASES.index(case), omega, alpha, delta, gamma, epsilon)
        sw.__check_init__()  # the Swimmer's own checks, on the values (skipped under jit)
        return sw

    def scales(self, case) -> "Scales":
        """The units of ``case`` for this swimmer (Table I); see :class:`Scales`."""
        case = canonical_case(case)
        _check_preset(self, case)
        if case == "i":
            L = self.r
            t_m = 8 * math.pi * self.mu * self.r**3 / (3 * self.B0 * self.h_tail)
        elif case == "ii":
            L = self.r
            m = self.h_tail / self.l
            t_m = 8 * math.pi * self.mu * self.r**2 / (3 * self.B0 * m)
        else:
            L = self.l
            t_m = 8 * math.pi * self.mu * self.l**3 / (3 * self.B0 * self.h_head)
        t_k = math.pi * self.mu * L**3 / (6 * self.k)  # inf when k = 0
        return Scales(case=case, length=L, time=t_m, t_k=t_k, mu=self.mu)

    def to_nondimensional(self, case) -> "Nondimensional":
        """The nondimensional parameters ``(omega, alpha, delta, gamma, epsilon)`` of ``case``.

        Inverse of :meth:`nondimensional`; raises ``ValueError`` if the swimmer's
        magnetisation is not that of the preset (e.g. a magnetic head for case ``'i'``).
        """
        s = self.scales(case)
        alpha = 6 * self.k * s.time / (math.pi * self.mu * s.length**3)
        return Nondimensional(case=s.case, omega=self.omega * s.time, alpha=alpha,
                              delta=self.l / self.r, gamma=self.gamma, epsilon=self.epsilon)

    def chain(self):
        """This swimmer as the ``N = 1`` :class:`~jaxswim.Chain` (the engines' one model):
        ``l, k, h`` become one-element link arrays, ``h = h_tail``."""
        one = lambda x: x[..., None]  # noqa: E731
        return Chain(r=self.r, l=one(self.l), k=one(self.k), h=one(self.h_tail),
                     h_head=self.h_head, gamma=self.gamma, mu=self.mu, B0=self.B0,
                     omega=self.omega, epsilon=self.epsilon, waveform=self.waveform,
                     hydrodynamics=self.hydrodynamics)

    def replace(self, **changes) -> "Swimmer":
        """A copy with some fields changed (validated again)."""
        fields = {f: getattr(self, f) for f in self.__dataclass_fields__}
        fields.update(changes)
        return type(self)(**fields)


def preset_swimmer(case_index, omega, alpha, delta, gamma, epsilon) -> Swimmer:
    """The presets of Table I, unchecked: ``case_index`` 0, 1, 2 for cases i, ii, iii.

    The index may be a Python int or a traced integer (one compilation then serves all three
    cases); :meth:`Swimmer.nondimensional` is the checked entry point. Normalised units:
    ``mu = B0 = 1``, length unit 1, ``t_m = 1``, so ``B0 h = 8 pi / 3`` and
    ``k = alpha pi / 6`` (``alpha = t_m / t_k = 6 k t_m / (pi mu L^3)``).
    """
    omega, alpha, delta, gamma, epsilon = map(_f64, (omega, alpha, delta, gamma, epsilon))
    one, zero = jnp.ones_like(delta), jnp.zeros_like(delta)
    h0 = 8.0 * math.pi / 3.0
    head = case_index == 2  # case iii: magnetic head, length unit l, r = l / delta
    # case i: tail moment h; case ii: h = m l with B0 m = 8 pi / 3 (length unit r)
    h_tail = jnp.where(head, zero, jnp.where(case_index == 0, h0 * one, h0 * delta))
    return Swimmer(r=jnp.where(head, 1.0 / delta, one), l=jnp.where(head, one, delta),
                   gamma=gamma, mu=one, k=alpha * math.pi / 6.0, h_tail=h_tail,
                   h_head=jnp.where(head, h0 * one, zero), B0=one, omega=omega,
                   epsilon=epsilon)


# one program for the preset's dozen array operations: called eagerly (the CLI), each
# would be its own small executable to load from the compilation cache (about 30 ms each)
_preset_jit = jax.jit(preset_swimmer, static_argnums=0)


def _check_preset(sw: Swimmer, case: str) -> None:
    if not (_is_concrete(sw.h_tail) and _is_concrete(sw.h_head)):
        return
    ht, hh = np.asarray(sw.h_tail), np.asarray(sw.h_head)
    if case in ("i", "ii") and (np.any(hh != 0) or np.any(ht == 0)):
        raise ValueError(
            f"case {case!r} needs a magnetic tail and a non-magnetic head; got "
            f"h_tail={_show(ht)}, h_head={_show(hh)}"
        )
    if case == "iii" and (np.any(ht != 0) or np.any(hh == 0)):
        raise ValueError(
            f"case 'iii' needs a magnetic head and a non-magnetic tail; got "
            f"h_tail={_show(ht)}, h_head={_show(hh)}"
        )


class Scales(NamedTuple):
    """Units of one case: ``length`` [m], ``time`` = t_m [s], ``t_k`` [s], ``mu`` [Pa s].

    A normalised speed is ``V * time / length``; a normalised power ``P * time**2 /
    (mu * length**3)``; a normalised ``eta = V**2 / P`` is ``eta * mu * length``. The units
    are those of the swimmer (SI above); :meth:`Swimmer.scales` builds it. Properties
    ``speed = length / time``, ``power = mu length**3 / time**2`` and
    ``efficiency = speed**2 / power`` are the units of ``V``, ``P`` and ``eta``.

    **Fields:**

    - ``case``: ``'i'``, ``'ii'`` or ``'iii'``.
    - ``length``: the length unit ``L`` [length]: ``r`` (cases i, ii) or ``l`` (case iii).
    - ``time``: the magnetic time unit ``t_m`` [time] (Table I; module docstring).
    - ``t_k``: the elastic time ``pi mu L^3 / (6 k)`` [time] (``inf`` when ``k = 0``).
    - ``mu``: the viscosity [pressure * time].
    """

    case: str
    length: jax.Array
    time: jax.Array
    t_k: jax.Array
    mu: jax.Array

    @property
    def speed(self):
        return self.length / self.time

    @property
    def power(self):
        return self.mu * self.length**3 / self.time**2

    @property
    def efficiency(self):
        return self.speed**2 / self.power


class Nondimensional(NamedTuple):
    """The paper's nondimensional design: ``case, omega, alpha, delta, gamma, epsilon``.

    What :meth:`Swimmer.to_nondimensional` returns; :meth:`Swimmer.nondimensional` is its
    inverse.

    **Fields:**

    - ``case``: ``'i'``, ``'ii'`` or ``'iii'``.
    - ``omega``: drive frequency [1 / t_m] (``omega t_m``).
    - ``alpha``: stiffness ratio ``t_m / t_k`` (dimensionless).
    - ``delta``: size ratio ``l / r`` (dimensionless).
    - ``gamma``: tail slenderness factor ``log(l/a)`` (dimensionless).
    - ``epsilon``: field amplitude [rad].
    """

    case: str
    omega: jax.Array
    alpha: jax.Array
    delta: jax.Array
    gamma: jax.Array
    epsilon: jax.Array
