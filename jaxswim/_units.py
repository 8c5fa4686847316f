"""SI units in, SI (and convenient) units out: the one place where physical values meet the
model's normalised units.

A :class:`PhysicalSwimmer` holds the physical parameters of a real swimmer, in SI:

=========  ==========  ==============================================================
name       unit        meaning
=========  ==========  ==============================================================
B0         T           field magnitude
epsilon    rad         angular amplitude of the field oscillation
r          m           cargo radius
l          m           tail length (or give ``delta = l / r``; any two of r, l, delta)
a          m           tail cross-sectional radius (only needed for ``gamma='geometry'``)
h          A m^2       magnetic moment (cases i and iii: tail, resp. head; constant)
m          A m         moment per tail length (case ii: ``h = m l``)
k          N m / rad   joint stiffness; ``None`` when unknown (it is then optimised)
mu         Pa s        viscosity (default 1e-3, water)
f          Hz          drive frequency (``omega = 2 pi f``)
gamma      1           tail slenderness: a number (default 3, as the paper uses throughout),
                       or ``'geometry'`` for ``gamma = ln(l / a)`` (resistive-force theory's
                       ``log(L/a)`` with the characteristic length ``L`` taken as ``l``)
=========  ==========  ==============================================================

and turns them into the nondimensional swimmer of its case (Table I of Gutman & Or 2016):
the length unit ``L`` is ``r`` (cases i, ii) or ``l`` (case iii), the time unit is ``t_m``
(``t'_m = 8 pi mu r^2 / (3 B0 m)`` in case ii). The conversion itself is delegated to
:meth:`jaxswim.Swimmer.scales` (one set of formulas in the package); this module adds
nothing but ``omega = 2 pi f`` and the unit factors below.

**The same physical values at another size ratio** (:meth:`PhysicalSwimmer.with_delta`):
the length that is the unit of the case is kept and the other one changes; the moment that
the case holds constant is kept (``h`` in cases i and iii, ``m`` in case ii), and so are
``B0, mu, f, epsilon, gamma`` (a geometric ``gamma`` is evaluated once, at the swimmer's own
``l``). Because every case's ``t_m`` is independent of the length that varies, the
normalised frequency ``omega = 2 pi f t_m`` is the same for every ``delta``: optimising the
size ratio "at the same physical values and f" is optimising ``delta`` at fixed ``omega``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple


from ._model import Nondimensional, Scales, Swimmer, canonical_case

#: Convenient units, in SI.
UM = 1e-6  # micrometre [m]
MT = 1e-3  # millitesla [T]
WATER = 1e-3  # viscosity of water [Pa s]

#: Table II's input columns, in order (``h_or_m`` is ``h`` or ``m`` by case).
INPUTS = ("B0", "epsilon", "r", "delta", "a", "h_or_m", "mu", "f")


def um_per_s(v):
    """m/s -> µm/s."""
    return None if v is None else v / UM


def um(x):
    """m -> µm."""
    return None if x is None else x / UM


def _number(name, value, *, positive=True, allow_zero=False):
    if value is None:
        return None
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a number; got {name}={value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number; got {name}={value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite; got {name}={value!r}")
    if positive and not (v > 0 or (allow_zero and v == 0)):
        rule = "non-negative" if allow_zero else "positive"
        raise ValueError(f"{name} must be {rule}; got {name}={value!r}")
    if not positive and not allow_zero and v == 0:
        raise ValueError(f"{name} must be non-zero; got {name}={value!r}")
    return v


def _close(a, b):
    return abs(a - b) <= 1e-9 * max(abs(a), abs(b))


@dataclasses.dataclass(frozen=True)
class PhysicalSwimmer:
    """A swimmer in SI units; build it with :func:`physical_swimmer` (validated).

    Any input may be ``None`` (unknown); :attr:`missing` names them, and whatever needs one
    raises ``ValueError`` naming it. ``l``, ``delta`` and ``r`` are completed from each
    other where two are known; ``h`` and ``m`` likewise in case ii.

    **Fields:**

    - ``case``: ``"i"``, ``"ii"`` or ``"iii"``, the paper's magnetisation case.
    - ``B0``: field magnitude [T]; ``epsilon``: angular amplitude of the field oscillation
      [rad].
    - ``r``: cargo radius [m]; ``l``: tail length [m]; ``delta``: the size ratio ``l / r``.
    - ``a``: tail cross-sectional radius [m].
    - ``h``: magnetic moment [A m^2] (the tail's in case i, the head's in case iii; ``m l``
      in case ii); ``m``: moment per tail length [A m] (case ii only, else ``None``).
    - ``k``: joint stiffness [N m/rad]; ``None`` when unknown (it is then optimised).
    - ``mu``: viscosity [Pa s]; ``f``: drive frequency [Hz] (``omega = 2 pi f``).
    - ``gamma``: tail slenderness (``None`` for ``gamma='geometry'`` without ``a`` and
      ``l``).
    - ``gamma_rule``: ``"given"`` (default: ``gamma`` was a number) or ``"geometry"``
      (``gamma = ln(l / a)``).
    - ``name``: a label for tables (default ``""``).
    """

    case: str
    B0: float | None
    epsilon: float | None
    r: float | None
    l: float | None
    delta: float | None
    a: float | None
    h: float | None
    m: float | None
    k: float | None
    mu: float | None
    f: float | None
    gamma: float | None
    gamma_rule: str = "given"
    name: str = ""

    # ------------------------------------------------------------------ bookkeeping
    @property
    def missing(self) -> tuple:
        """Absent Table II inputs (``k`` is not one: unknown stiffness is optimised)."""
        out = []
        for key in INPUTS:
            if key == "h_or_m":
                if self.h is None and self.m is None:
                    out.append("m" if self.case == "ii" else "h")
            elif key == "delta":
                if self.delta is None and self.l is None:
                    out.append("delta")
            elif getattr(self, key) is None:
                out.append(key)
        return tuple(out)

    @property
    def required_missing(self) -> tuple:
        """The absent inputs that the model's predictions need."""
        need = []
        for key in ("B0", "epsilon", "mu", "f"):
            if getattr(self, key) is None:
                need.append(key)
        if self.r is None:
            need.append("r")
        if self.l is None and self.r is not None:
            need.append("l")
        if self.h is None:
            need.append("m" if self.case == "ii" else "h")
        if self.gamma is None:
            need.append("a")
        return tuple(need)

    def _require(self, what):
        need = self.required_missing
        if need:
            raise ValueError(f"{what} needs {', '.join(need)}, missing for swimmer "
                             f"{self.name or '(unnamed)'}; got " +
                             ", ".join(f"{n}=None" for n in need))

    @property
    def length_unit(self) -> float:
        """``L``: ``r`` in cases i and ii, ``l`` in case iii [m]."""
        return self.l if self.case == "iii" else self.r

    # ------------------------------------------------------------------ conversions
    def swimmer(self, k=None) -> Swimmer:
        """The model swimmer in SI units (``omega = 2 pi f``), with stiffness ``k``
        [N m/rad] (default: this swimmer's own; ``ValueError`` if it is unknown)."""
        self._require("the model swimmer")
        k = self.k if k is None else _number("k", k, allow_zero=True)
        if k is None:
            raise ValueError("k (joint stiffness) is unknown for swimmer "
                             f"{self.name or '(unnamed)'}; got k=None (give k, or alpha)")
        ht, hh = (0.0, self.h) if self.case == "iii" else (self.h, 0.0)
        return Swimmer(r=self.r, l=self.l, gamma=self.gamma, mu=self.mu, k=k, h_tail=ht,
                       h_head=hh, B0=self.B0, omega=2 * math.pi * self.f,
                       epsilon=self.epsilon)

    def scales(self) -> Scales:
        """Units of the case (SI): ``length`` [m], ``time = t_m`` [s], ``t_k`` [s] (inf
        when ``k`` is unknown), ``mu``; ``.speed`` [m/s], ``.power`` [W]."""
        return self.swimmer(k=0.0 if self.k is None else self.k).scales(self.case)

    @property
    def omega(self) -> float:
        """The normalised frequency ``2 pi f t_m`` of the case."""
        return float(2 * math.pi * self.f * self.scales().time)

    def nondimensional(self, alpha=None) -> Nondimensional:
        """``(case, omega, alpha, delta, gamma, epsilon)``; ``alpha`` from ``k``, or the
        given ``alpha``, or NaN when both are unknown."""
        nd = self.swimmer(k=0.0 if self.k is None else self.k).to_nondimensional(self.case)
        if alpha is not None:
            a = _number("alpha", alpha, allow_zero=True)
        elif self.k is not None:
            a = float(nd.alpha)
        else:
            a = math.nan
        return Nondimensional(case=self.case, omega=float(nd.omega), alpha=a,
                              delta=float(nd.delta), gamma=float(nd.gamma),
                              epsilon=float(nd.epsilon))

    def model(self, alpha=None) -> Swimmer:
        """The nondimensional model swimmer (:meth:`Swimmer.nondimensional`) of this one."""
        nd = self.nondimensional(alpha)
        if math.isnan(nd.alpha):
            raise ValueError("alpha is unknown (k=None); got alpha=None")
        return Swimmer.nondimensional(nd.case, nd.omega, nd.alpha, nd.delta, nd.gamma,
                                      nd.epsilon)

    def alpha(self, k) -> float:
        """The nondimensional stiffness of ``k`` [N m/rad]."""
        return float(self.swimmer(k=k).to_nondimensional(self.case).alpha)

    def stiffness(self, alpha) -> float:
        """``k`` [N m/rad] of the nondimensional stiffness ``alpha = t_m / t_k``."""
        alpha = _number("alpha", alpha, allow_zero=True)
        s = self.scales()
        # t_k = pi mu L^3 / (6 k) and alpha = t_m / t_k: invert the case's own t_k
        k_unit = float(self.swimmer(k=1.0).scales(self.case).t_k)  # t_k at k = 1 N m
        return alpha * k_unit / float(s.time)

    def with_delta(self, delta) -> "PhysicalSwimmer":
        """The same physical values and f at size ratio ``delta`` (see the module doc)."""
        delta = _number("delta", delta)
        if self.case == "iii":
            l, r = self.l, (None if self.l is None else self.l / delta)
        else:
            r, l = self.r, (None if self.r is None else self.r * delta)
        h = self.m * l if (self.case == "ii" and self.m is not None and l is not None) \
            else self.h
        return dataclasses.replace(self, r=r, l=l, delta=delta, h=h)

    def with_stiffness(self, k) -> "PhysicalSwimmer":
        return dataclasses.replace(self, k=_number("k", k, allow_zero=True))

    def to_si(self, nd_value, kind: str, *, epsilon2: bool = False) -> float:
        """A normalised metric of this swimmer's case in SI: ``kind`` is ``'V'`` [m/s],
        ``'X'`` [m], ``'P'`` [W] or ``'eta'`` [m^2/(s^2 W)]; ``epsilon2=True`` multiplies a
        leading-order coefficient by ``epsilon**2``."""
        s = self.scales()
        unit = {"V": s.speed, "X": s.length, "P": s.power, "eta": s.efficiency}
        if kind not in unit:
            raise ValueError(f"kind must be one of V, X, P, eta; got kind={kind!r}")
        e2 = self.epsilon**2 if epsilon2 else 1.0
        return float(nd_value) * e2 * float(unit[kind])

    def as_dict(self) -> dict:
        """SI inputs (the keys of :func:`physical_swimmer`)."""
        d = {k: getattr(self, k) for k in ("case", "B0", "epsilon", "r", "l", "delta", "a",
                                           "h", "m", "k", "mu", "f")}
        d["gamma"] = "geometry" if self.gamma_rule == "geometry" else self.gamma
        d["name"] = self.name
        return d

    # ------------------------------------------------------------------ inverse
    @classmethod
    def from_nondimensional(cls, nd: Nondimensional, *, length, B0, moment, mu=WATER,
                            a=None, name="") -> "PhysicalSwimmer":
        """The SI swimmer with nondimensional design ``nd`` and physical ``length`` (the
        case's unit: ``r`` in i, ii; ``l`` in iii) [m], ``B0`` [T], ``moment`` (``h`` [A m^2]
        in i, iii; ``m`` [A m] in ii) and ``mu`` [Pa s]. Inverse of :meth:`nondimensional`."""
        case = canonical_case(nd.case)
        length = _number("length", length)
        delta = _number("delta", float(nd.delta))
        kw = dict(r=length, delta=delta) if case != "iii" else dict(l=length, delta=delta)
        kw.update({"m" if case == "ii" else "h": moment})
        ref = physical_swimmer(case, B0=B0, epsilon=float(nd.epsilon), mu=mu, f=1.0, a=a,
                               gamma=float(nd.gamma), name=name, **kw)
        s = ref.scales()
        f = float(nd.omega) / (2 * math.pi * float(s.time))
        sw = dataclasses.replace(ref, f=_number("f", f))
        return sw.with_stiffness(sw.stiffness(float(nd.alpha)))


def physical_swimmer(case, *, B0=None, epsilon=None, r=None, l=None, delta=None, a=None,
                     h=None, m=None, k=None, mu=WATER, f=None, gamma=3.0,
                     name="") -> PhysicalSwimmer:
    """Validate SI inputs (see the module docstring) and build a :class:`PhysicalSwimmer`.

    Every input is in SI units and may be ``None`` (default, unknown) except ``case``;
    any two of ``r``, ``l``, ``delta`` give the third.

    **Arguments:**

    - ``case``: ``"i"``, ``"ii"`` or ``"iii"``, the paper's magnetisation case.
    - ``B0``: field magnitude [T]; ``epsilon``: angular amplitude of the field [rad], != 0.
    - ``r``: cargo radius [m]; ``l``: tail length [m]; or ``delta``: the size ratio ``l / r``.
    - ``a``: tail radius [m] (with ``gamma="geometry"``: ``gamma = ln(l / a)``).
    - ``h``: magnetic moment [A m^2] (the tail's in case i, the head's in case iii; in
      case ii ``m l``) or ``m``: moment per length [A m] (case ii only).
    - ``k``: joint stiffness [N m / rad], >= 0; ``None`` (default): unknown (the
      predictions optimise it).
    - ``mu``: viscosity [Pa s], default ``1e-3`` (water); ``f``: field frequency [Hz].
    - ``gamma``: the slenderness factor, default 3 (the paper's), or ``"geometry"``.
    - ``name``: a label for tables (default ``""``).

    **Returns:** a :class:`PhysicalSwimmer`. Raises ``ValueError`` naming the parameter for
    a non-number, non-finite, non-positive (``k``: negative; ``epsilon``: zero) or
    inconsistent value.
    """
    case = canonical_case(case)
    B0 = _number("B0", B0)
    epsilon = _number("epsilon", epsilon, positive=False)
    r, l, delta, a = (_number(n, v) for n, v in (("r", r), ("l", l), ("delta", delta),
                                                  ("a", a)))
    h, m, mu, f = (_number(n, v) for n, v in (("h", h), ("m", m), ("mu", mu), ("f", f)))
    k = _number("k", k, allow_zero=True)
    if r is not None and l is not None:
        if delta is not None and not _close(delta, l / r):
            raise ValueError(f"delta must equal l/r = {l / r!r}; got delta={delta!r}")
        delta = l / r
    elif delta is not None and r is not None:
        l = delta * r
    elif delta is not None and l is not None:
        r = l / delta
    if case == "ii":
        if h is not None and m is not None and l is not None and not _close(h, m * l):
            raise ValueError(f"h must equal m*l = {m * l!r} in case ii; got h={h!r}")
        if m is None and h is not None and l is not None:
            m = h / l
        if m is not None and l is not None:
            h = m * l
    elif m is not None:
        raise ValueError(f"case {case!r} takes the moment h [A m^2] (constant), not the "
                         f"moment per length m; got m={m!r}")
    rule = "given"
    if isinstance(gamma, str):
        if gamma.strip().lower() not in ("geometry", "log(l/a)", "ln(l/a)"):
            raise ValueError(f"gamma must be a number or 'geometry' (ln(l/a)); got "
                             f"gamma={gamma!r}")
        rule = "geometry"
        if a is not None and l is not None:
            if not l > a:
                raise ValueError(f"gamma='geometry' needs l > a; got a={a!r}, l={l!r}")
            gamma = math.log(l / a)
        else:
            gamma = None
    else:
        gamma = _number("gamma", gamma)
    return PhysicalSwimmer(case=case, B0=B0, epsilon=epsilon, r=r, l=l, delta=delta, a=a,
                           h=h, m=m, k=k, mu=mu, f=f, gamma=gamma, gamma_rule=rule,
                           name=str(name))


class SIResult(NamedTuple):
    """Metrics in SI: ``V`` [m/s], ``X`` [m], ``P`` [W]; ``V_um_s``, ``X_um`` convenient."""

    V: float
    X: float
    P: float

    @property
    def V_um_s(self):
        return um_per_s(self.V)

    @property
    def X_um(self):
        return um(self.X)
