"""Model families: where a design's parameter names, rules and presets are written, once.

A *family* maps a dict of nondimensional parameters (floats or arrays, traced or not) to a
:class:`~jaxswim.Chain`, and says which parameters there are, which of them an optimiser
may free (``design``), what a valid value is, and a safe value to put in place of an invalid
one in a batch. Batches, sweeps, gradients, the optimiser and the CLI take their parameter
names from the family instead of spelling them out.

- :class:`PaperCase` (``case`` = ``'i'``, ``'ii'``, ``'iii'``): the paper's two-body swimmer,
  parameters ``omega, alpha, delta, gamma, epsilon`` (Table I units; ``docs/theory/chain.md``,
  "The paper's swimmer as N = 1").
- :class:`Filament` (``links`` = N): the uniform elastic magnetic tail with a cargo,
  parameters ``sp, mn, delta, mh, kappa0, gamma, epsilon`` (``docs/theory/chain.md``, "The filament
  preset").

Families are frozen dataclasses (hashable, so they can be static arguments of ``jit``).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from ._chain import (FILAMENT_RULES, WALL_SIZES, Chain, check_links,
                     filament_chain, filament_reasons, wall_size_reason)
from ._checks import rule_reasons
from ._hydro import Hydrodynamics, as_hydrodynamics, hydro_label
from ._model import (CASES, EPSILON_MAX, RANGES, canonical_case,
                     preset_swimmer)

#: A rule is (kind, lo, hi): kind "pos" (> 0), "nonneg" (>= 0), "real" (finite),
#: "pos_or_inf" (> 0, inf allowed); lo, hi the float64-safe range (None: unbounded).
_Rule = tuple


@dataclasses.dataclass(frozen=True)
class Family:
    """Base class of a model family (see the module docstring)."""

    #: every parameter, in column order
    params = ()
    #: the parameters an optimiser may free (all positive)
    design = ()
    #: default values (None: required)
    defaults = {}
    bounds = {}
    start_box = {}
    reference = {}
    #: a valid design to put in place of an invalid one in a batch
    safe = {}
    rules = {}

    def chain(self, p: dict) -> Chain:
        """The :class:`Chain` of parameters ``p`` (unchecked: traced values allowed)."""
        raise NotImplementedError

    def angles(self) -> int:
        """The joint angles of one design (sizes a sweep's chunk to the free memory): from
        the shapes alone (no rule checked: the safe design may be invalid over a wall)."""
        return jax.eval_shape(self.chain, self.safe).links + 1

    @property
    def constants(self) -> tuple:
        """Parameters that are not design parameters (held fixed by the optimiser)."""
        return tuple(k for k in self.params if k not in self.design)

    @property
    def label(self) -> dict:
        """What identifies the family in files (sweep manifests, CSV columns)."""
        raise NotImplementedError

    # -------------------------------------------------------------- validation
    def check(self, p: dict) -> dict:
        """Validate concrete parameters; return them as floats (defaults filled in) or raise
        ``ValueError`` naming the first bad one."""
        out = {}
        for name in self.params:
            value = p.get(name, self.defaults.get(name))
            if value is None:
                raise ValueError(f"{name} is required; got {name}=None")
            out[name] = _number(name, value)
        extra = sorted(set(p) - set(self.params))
        if extra:
            raise ValueError(f"unknown parameter {extra[0]!r} for {self.describe()}; "
                             f"choose from {', '.join(self.params)}")
        reason = self.invalid_reason({k: np.asarray([v]) for k, v in out.items()})[0]
        if reason:
            raise ValueError(reason)
        return out

    def invalid_reason(self, arrays: dict) -> np.ndarray:
        """Per-design reason string ('' when valid) for equal-length arrays of parameters."""
        n = np.broadcast(*[np.asarray(arrays[k]) for k in self.params]).size
        reason = rule_reasons(self.params, self.rules, arrays)
        self._extra_rules(arrays, reason, n)
        return reason

    def _extra_rules(self, arrays, reason, n):
        pass

    def describe(self) -> str:
        raise NotImplementedError


def check_family_wall(wall):
    """A family's ``wall``: ``None``, or a positive height as a float (``inf`` allowed and
    stored as ``None``, the same model). ``ValueError`` names a bad value."""
    if wall is None:
        return None
    h = _number("wall", wall)
    if not h > 0 or math.isnan(h):
        raise ValueError(f"wall must be a positive height (or None: no wall); got wall={wall!r}")
    if math.isinf(h):
        return None
    return h


def _sizes(family, arrays):
    ch = family.chain(arrays)
    return ch.r, jnp.sum(ch.l, axis=-1) * jnp.exp(-ch.gamma)


def wall_reasons(family, arrays, reason, n):
    """Add the wall's rule (:class:`~jaxswim.Chain`'s, the same message: above the cargo and
    the tail's radius) to the per-design ``reason`` of a family with a wall; the sizes come
    from the family's own chain, traced (so that no rule raises), one program per family."""
    if family.wall is None:
        return
    ok = reason == ""
    if not ok.any():
        return
    sizes = _sizes_jit(family, {k: np.asarray(v, float) for k, v in arrays.items()})
    h = family.wall
    for which, size in zip(WALL_SIZES, sizes):
        size = np.broadcast_to(np.asarray(size), (n,))
        for i in np.flatnonzero((reason == "") & (h <= size)):
            reason[i] = wall_size_reason(which, repr(h), repr(float(size[i])))


_sizes_jit = jax.jit(_sizes, static_argnums=0)


def wall_label(wall) -> dict:
    """What names a family's wall in files: ``{"wall": h}``, or ``{}`` without one (files
    without a wall are as they were before it existed)."""
    return {} if wall is None else {"wall": wall}


def drag_json(family) -> dict:
    """The JSON keys of a family's drag model: ``"hydrodynamics"`` (its
    :func:`~jaxswim._hydro.hydro_json`) and ``"wall"`` where the family has one."""
    from ._hydro import hydro_json

    return {"hydrodynamics": hydro_json(family.hydrodynamics),
            **wall_label(getattr(family, "wall", None))}


def _number(name, value) -> float:
    if isinstance(value, (bool, str, bytes, dict, list, tuple)) or value is None:
        raise ValueError(f"{name} must be a real number; got {name}={value!r}")
    if np.iscomplexobj(value):
        raise ValueError(f"{name} must be a real number; got {name}={value!r}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number; got {name}={value!r}") from None
    if arr.ndim != 0:
        raise ValueError(f"{name} must be one number here; got {name} of shape {arr.shape}")
    return float(arr)


@dataclasses.dataclass(frozen=True)
class PaperCase(Family):
    """The paper's swimmer (Gutman & Or 2016) in the normalised units of ``case``.

    Parameters ``omega, alpha, delta, gamma, epsilon`` (``gamma`` default 3, ``epsilon``
    default 0); an optimiser frees ``omega, alpha, delta``.

    **Fields:**

    - ``case``: ``'i'``, ``'ii'`` or ``'iii'`` (or ``1``, ``2``, ``3``; stored as the
      canonical name), the magnetisation preset of Table I (default ``'i'``).
    - ``hydrodynamics``: the drag model, a :class:`~jaxswim.Hydrodynamics` or a kind name
      (``"rft"``, ``"beads"``, ``"interacting"``); default ``Hydrodynamics()``, RFT.
    - ``wall``: ``None`` (default: no wall) or the height of the stroke plane over a no-slip
      wall, in the case's length unit (:attr:`Chain.wall <jaxswim.Chain>`; every drag
      model). A fixed value of the problem, not a design parameter: each height is
      its own compiled program.
    """

    case: str = "i"
    hydrodynamics: Hydrodynamics = Hydrodynamics()
    wall: float | None = None
    params = ("omega", "alpha", "delta", "gamma", "epsilon")
    design = ("omega", "alpha", "delta")
    defaults = {"gamma": 3.0, "epsilon": 0.0}
    safe = dict(omega=1.0, alpha=1.0, delta=1.0, gamma=3.0, epsilon=0.1)
    #: optimiser defaults: bounds, the box of random starts, the design at which the
    #: swimming direction is read
    bounds = {"omega": (1e-6, 1e3), "alpha": (1e-6, 1e4), "delta": (0.05, 50.0)}
    start_box = {"omega": (1e-2, 10.0), "alpha": (1e-1, 1e2), "delta": (0.3, 10.0)}
    reference = {"omega": 0.5, "alpha": 10.0, "delta": 2.0}
    rules = {"omega": ("pos",) + RANGES["omega"], "alpha": ("nonneg", None, RANGES["alpha"][1]),
             "delta": ("pos",) + RANGES["delta"], "gamma": ("pos",) + RANGES["gamma"],
             "epsilon": ("real", -EPSILON_MAX, EPSILON_MAX)}

    def __post_init__(self):
        object.__setattr__(self, "case", canonical_case(self.case))
        object.__setattr__(self, "hydrodynamics", as_hydrodynamics(self.hydrodynamics))
        object.__setattr__(self, "wall", check_family_wall(self.wall))

    def chain(self, p):
        return self.chain_of_case(CASES.index(self.case), p, self.hydrodynamics, self.wall)

    @staticmethod
    def chain_of_case(case_index, p, hydrodynamics=Hydrodynamics(), wall=None):
        """The chain of case ``case_index`` (0, 1, 2; may be traced, so that one compilation
        serves all three cases) at parameters ``p``, with the drag model ``hydrodynamics``
        over the wall at height ``wall`` (``None``: none)."""
        return preset_swimmer(case_index, p["omega"], p["alpha"], p["delta"], p["gamma"],
                              p["epsilon"]).chain().replace(hydrodynamics=hydrodynamics,
                                                            wall=wall)

    def _extra_rules(self, arrays, reason, n):
        wall_reasons(self, arrays, reason, n)

    @property
    def label(self):
        return {"case": self.case, **hydro_label(self.hydrodynamics), **wall_label(self.wall)}

    def describe(self):
        return f"case ({self.case})"


@dataclasses.dataclass(frozen=True)
class Filament(Family):
    """The uniform magnetic filament of ``links`` links with a cargo (or none: ``delta=inf``).

    Parameters ``sp, mn, delta, mh, kappa0, gamma, epsilon`` (defaults ``mh = 0``,
    ``kappa0 = 2``, ``gamma = 3``, ``epsilon = 0``; ``docs/theory/chain.md``, "The filament
    preset"); an optimiser frees ``sp, mn, delta``.

    **Fields:**

    - ``links``: the number of links ``N`` of the filament (a positive int; default 16).
    - ``hydrodynamics``: the drag model, a :class:`~jaxswim.Hydrodynamics` or a kind name
      (``"rft"``, ``"beads"``, ``"interacting"``); default ``Hydrodynamics()``, RFT.
    - ``wall``: ``None`` (default: no wall) or the height of the stroke plane over a no-slip
      wall, in units of the tail length ``L`` (as :class:`PaperCase`'s).
    """

    links: int = 16
    hydrodynamics: Hydrodynamics = Hydrodynamics()
    wall: float | None = None
    params = ("sp", "mn", "delta", "mh", "kappa0", "gamma", "epsilon")
    design = ("sp", "mn", "delta")
    defaults = {"mh": 0.0, "kappa0": 2.0, "gamma": 3.0, "epsilon": 0.0}
    safe = dict(sp=3.0, mn=2.0, delta=10.0, mh=0.0, kappa0=2.0, gamma=3.0, epsilon=0.1)
    bounds = {"sp": (0.1, 100.0), "mn": (1e-3, 1e3), "delta": (0.05, 1e4)}
    start_box = {"sp": (1.0, 10.0), "mn": (0.5, 8.0), "delta": (1.0, 30.0)}
    reference = {"sp": 3.0, "mn": 2.0, "delta": 10.0}
    rules = FILAMENT_RULES

    def __post_init__(self):
        object.__setattr__(self, "links", check_links(self.links))
        object.__setattr__(self, "hydrodynamics", as_hydrodynamics(self.hydrodynamics))
        object.__setattr__(self, "wall", check_family_wall(self.wall))

    def chain(self, p):
        return filament_chain(self.links, p["sp"], p["mn"], p["delta"], p["mh"], p["kappa0"],
                              p["gamma"], p["epsilon"]).replace(
                                  hydrodynamics=self.hydrodynamics, wall=self.wall)

    def _extra_rules(self, arrays, reason, n):
        filament_reasons(arrays, reason, n)
        wall_reasons(self, arrays, reason, n)

    @property
    def label(self):
        return {"links": self.links, **hydro_label(self.hydrodynamics),
                **wall_label(self.wall)}

    def describe(self):
        return f"the {self.links}-link filament"


@dataclasses.dataclass(frozen=True)
class ConicalFilament(Family):
    """The filament of ``links`` links in space under a rotating or conical field, for
    batches and sweeps of its synchronous state (:func:`jaxswim.steady_state_in_space`;
    ``docs/theory/helix.md``, "The chain under a conical field").

    Parameters ``sp, mn, delta, mh, kappa0, gamma`` as for :class:`Filament` (no
    ``epsilon``: the field's strength is in ``mn`` and ``mh``), then the field's cone angle
    ``cone`` [rad, within [0, pi]] and frequency ``omega`` (in units of the unit frequency
    of ``sp``; positive). The twist stiffness is the default ratio, 2/3 of the bending
    stiffness. RFT drag only.

    Not a :class:`Filament`: the planar layers (``optimize``, profiles, waveforms) do not
    take it; :func:`jaxswim.optimize_in_space` designs it.

    **Fields:**

    - ``links``: the number of links ``N`` of the filament (a positive int; default 16).
    """

    links: int = 16
    params = ("sp", "mn", "delta", "mh", "kappa0", "gamma", "cone", "omega")
    design = ("sp", "mn", "delta")
    defaults = {"mh": 0.0, "kappa0": 2.0, "gamma": 3.0}
    safe = dict(sp=3.0, mn=0.0, delta=5.0, mh=4.0, kappa0=2.0, gamma=3.0, cone=0.8,
                omega=0.1)
    rules = {**{k: v for k, v in FILAMENT_RULES.items() if k != "epsilon"},
             "cone": ("nonneg", None, None), "omega": ("pos", None, None)}

    def __post_init__(self):
        object.__setattr__(self, "links", check_links(self.links))

    def chain(self, p):
        return filament_chain(self.links, p["sp"], p["mn"], p["delta"], p["mh"], p["kappa0"],
                              p["gamma"], 0.0)

    def _extra_rules(self, arrays, reason, n):
        filament_reasons(arrays, reason, n)
        cone = np.broadcast_to(np.asarray(arrays["cone"], float), (n,))
        for i in np.flatnonzero((reason == "") & (cone > math.pi)):
            reason[i] = f"cone must lie in [0, pi] rad; got cone={float(cone[i])!r}"

    @property
    def label(self):
        return {"links": self.links, "field": "rotating"}

    def describe(self):
        return f"the {self.links}-link filament in space"


@dataclasses.dataclass(frozen=True)
class HelixFamily(Family):
    """Rigid helices (with a cargo) under a rotating or conical field, for sweeps of their
    mean motion (:func:`jaxswim.helix_steady_state`: synchronous, or the slip orbit's
    means where the swimmer has stepped out; ``docs/theory/helix.md``).

    Parameters ``radius`` (> 0), ``pitch`` (non-zero; > 0 right-handed), ``turns`` (> 0),
    ``gamma`` (> 0; default 3), ``cargo`` (the cargo's radius, >= 0; default 0), the
    field's ``B0`` (> 0), ``omega`` (> 0) and ``cone`` (within [0, pi] rad; default pi/2),
    in the helix's units with ``mu = 1``.

    **Fields:**

    - ``moment``: the magnetic moment in the body frame, three floats, not all zero;
      default ``(1, 0, 0)``, across the axis.
    """

    moment: tuple = (1.0, 0.0, 0.0)
    params = ("radius", "pitch", "turns", "gamma", "cargo", "B0", "omega", "cone")
    defaults = {"gamma": 3.0, "cargo": 0.0, "cone": math.pi / 2}
    safe = dict(radius=1.0, pitch=3.0, turns=2.5, gamma=3.0, cargo=0.5, B0=1.0,
                omega=0.005, cone=math.pi / 2)
    rules = {"radius": ("pos", None, None), "pitch": ("real", None, None),
             "turns": ("pos", None, None), "gamma": ("pos", None, None),
             "cargo": ("nonneg", None, None), "B0": ("pos", None, None),
             "omega": ("pos", None, None), "cone": ("nonneg", None, None)}

    def __post_init__(self):
        try:
            m = tuple(float(v) for v in self.moment)
        except (TypeError, ValueError):
            m = ()
        if len(m) != 3 or not all(map(math.isfinite, m)) or not any(m):
            raise ValueError("moment must be three finite numbers, not all zero; got "
                             f"moment={self.moment!r}")
        object.__setattr__(self, "moment", m)

    def chain(self, p):
        raise TypeError("a rigid helix is not a chain: it is evaluated by helix_steady_state")

    def angles(self) -> int:
        return 2

    def _extra_rules(self, arrays, reason, n):
        pitch = np.broadcast_to(np.asarray(arrays["pitch"], float), (n,))
        cone = np.broadcast_to(np.asarray(arrays["cone"], float), (n,))
        for i in np.flatnonzero((reason == "") & (pitch == 0)):
            reason[i] = "pitch must be non-zero (> 0 right-handed); got pitch=0.0"
        for i in np.flatnonzero((reason == "") & (cone > math.pi)):
            reason[i] = f"cone must lie in [0, pi] rad; got cone={float(cone[i])!r}"

    @property
    def label(self):
        return {"model": "helix", "mx": self.moment[0], "my": self.moment[1],
                "mz": self.moment[2]}

    def describe(self):
        return "the rigid helix"


def paper(case) -> PaperCase:
    return PaperCase(case)


def filament(links) -> Filament:
    return Filament(links)


__all__ = ["Family", "PaperCase", "Filament", "ConicalFilament", "HelixFamily", "math"]
