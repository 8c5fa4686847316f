"""The five experimental swimmers of Table II of Gutman & Or (2016), and the model's
predictions for them (and for any user swimmer in SI units).

Each preset is a :class:`Preset`: its source, the case it is compared with, every input the
table has (:class:`~jaxswim._units.PhysicalSwimmer`, SI) and the measured speed and
displacement per cycle. Inputs the table lost are ``None`` and listed in ``missing``; the
predictions that need them are ``None`` ("unavailable", naming them).

Predictions (:func:`jaxswim.predict`, in ``_predict``: this module only holds data), as in Table II, for the swimmer's own ``f`` (so its own
normalised ``omega = 2 pi f t_m``, which does not depend on the size ratio in any case):

- ``V_alpha``, ``X_alpha``: speed [m/s] and displacement per cycle [m] with the stiffness
  ``alpha`` optimal (the real ``k`` is unknown), at the swimmer's own ``delta``;
- ``delta_opt``: the size ratio that maximises ``V`` (and ``X = V/f``: the same optimum at a
  fixed frequency), ``alpha`` optimal too, at the same physical values and ``f`` (see
  :meth:`PhysicalSwimmer.with_delta`: cases i, ii keep ``r`` and vary the tail; case iii keeps
  the tail ``l`` and varies the cargo ``r = l / delta``);
- ``V_alpha_delta``, ``X_alpha_delta``: with both optimal.

``model='leading-order'`` uses ``epsilon**2`` times the small-amplitude coefficients, as the
paper does; ``model='full'`` the full nonlinear periodic steady state at the swimmer's own
``epsilon`` (the paper could not). Speeds are magnitudes in the swimming direction (case iii
swims head first, its model ``V`` is negative). The size ratio is searched within
:data:`DELTA_BOUNDS`; a ``delta_opt`` at a bound is flagged.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os

from ._units import MT, UM, WATER, PhysicalSwimmer, physical_swimmer

#: Search interval of the size ratio ``delta`` for ``delta_opt``.
DELTA_BOUNDS = (0.05, 1e3)
#: The stable keys of ``jaxswim swimmer --json`` (speeds in µm/s, displacements in µm).
KEYS = ("name", "case", "V_alpha", "X_alpha", "delta_opt", "V_alpha_delta", "X_alpha_delta",
        "measured_V", "measured_X", "missing")


@dataclasses.dataclass(frozen=True)
class Preset:
    """One row of Table II (or a user swimmer, :func:`load_swimmer_file`).

    ``case`` and ``missing`` are the swimmer's (properties).

    **Fields:**

    - ``key``: the CLI name (``jaxswim swimmer KEY``, :func:`preset`).
    - ``title``: a readable title; ``source``: where the values come from (a reference, or
      the file's path).
    - ``swimmer``: the :class:`~jaxswim.PhysicalSwimmer` (SI inputs).
    - ``measured_V`` [m/s], ``measured_X`` [m]: the measured speed and displacement per
      cycle (``None`` if unknown).
    - ``notes``: remarks on the row, strings (default ``()``).
    - ``claims``: the paper's statements about the row, ``(text, check)`` pairs with
      ``check(prediction) -> True | False | None``, checked against the computed
      predictions (default ``()``).
    """

    key: str
    title: str
    source: str
    swimmer: PhysicalSwimmer
    measured_V: float | None
    measured_X: float | None
    notes: tuple = ()
    claims: tuple = ()  # (text, check(prediction) -> bool | None)

    @property
    def case(self):
        return self.swimmer.case

    @property
    def missing(self):
        return self.swimmer.missing


def _ratio(a, b):
    return None if (a is None or b is None or b == 0) else a / b


# The paper's own words about each row (p. 6), checked against what jaxswim computes.
_CLAIMS = {
    "walker": (("a much larger discrepancy than for the planar swimmers (line 1): measured V "
                "at least 3x the model's V_alpha",
                lambda p: None if p.V_alpha is None else p.measured_V >= 3 * p.V_alpha),),
    "dreyfus": (("good agreement in V_alpha and X_alpha: within a factor 2 of the measured "
                 "V and X",
                 lambda p: None if p.V_alpha is None else
                 0.5 <= p.V_alpha / p.measured_V <= 2 and 0.5 <= p.X_alpha / p.measured_X <= 2),
                ("X and V can be slightly improved by increasing the tail's length: "
                 "delta_opt > delta and V_alpha_delta < 1.5 V_alpha",
                 lambda p: None if p.delta_opt is None else
                 p.delta_opt > p.swimmer.delta and p.V_alpha_delta < 1.5 * p.V_alpha)),
    "gao": (("Gao's helical flexible tail outperforms the planar model: measured V > "
             "V_alpha_delta",
             lambda p: None if p.V_alpha_delta is None else p.measured_V > p.V_alpha_delta),),
    "khalil": (("the same order of magnitude as the measurement: V_alpha within a factor 10 "
                "of the measured V",
                lambda p: None if p.V_alpha is None else 0.1 <= p.V_alpha / p.measured_V <= 10),
               ("suboptimal: its tail appears significantly too long, delta_opt < delta / 2",
                lambda p: None if p.delta_opt is None else
                p.delta_opt < p.swimmer.delta / 2)),
}


def _preset(key, title, source, case, measured_V_um_s, notes=(), **inputs):
    sw = physical_swimmer(case, name=key, **inputs)
    f = sw.f
    return Preset(key=key, title=title, source=source, swimmer=sw,
                  measured_V=measured_V_um_s * UM,
                  measured_X=None if f is None else measured_V_um_s * UM / f,
                  notes=tuple(notes), claims=_CLAIMS.get(key, ()))


#: Table II of the paper: each swimmer's inputs, SI units (sources in each row).
PRESETS = {p.key: p for p in (
    _preset("walker", "Walker et al. (rigid helix + cargo)",
            "Walker et al., ref. [21] of Gutman & Or (2016); Table II row 1",
            "i", 10.6, B0=4 * MT, epsilon=1.0, r=0.24 * UM, delta=5.5, a=0.11 * UM,
            h=1.4e-16, mu=WATER, f=80.0,
            notes=("rigid helix: epsilon is irrelevant, the paper sets epsilon = 1 rad",
                   "delta = 5.5 and f = 80 Hz are their speed-optimal values")),
    _preset("tottori", "Tottori et al. (rigid helical microgripper)",
            "Tottori et al., ref. [14] of Gutman & Or (2016); Table II row 2",
            "i", 25.0, B0=None, epsilon=1.0, r=None, delta=19.0, a=None, h=2.2e-11,
            mu=WATER, f=10.0,
            notes=("B0, r and a are lost from the table: no prediction is possible",
                   "rigid helix: epsilon is irrelevant, the paper sets epsilon = 1 rad",
                   "measured V = 25 µm/s is a lower bound")),
    _preset("dreyfus", "Dreyfus et al. (magnetic bead chain + red blood cell)",
            "Dreyfus et al., ref. [1] of Gutman & Or (2016); Table II row 3",
            "ii", 22.0, B0=8.9 * MT, epsilon=1.16, r=3.1 * UM, delta=7.7, a=0.5 * UM,
            m=4e-6, mu=WATER, f=10.0,
            notes=("m estimated by the paper from MyOne Dynabeads (its ref. [28])",
                   "f = 10 Hz is their X-optimal frequency")),
    _preset("gao", "Gao et al. (flexible helix + drug capsule)",
            "Gao et al., ref. [6] of Gutman & Or (2016); Table II row 4",
            "iii", 11.0, B0=1 * MT, epsilon=0.811, r=0.625 * UM, delta=9.28, a=0.2 * UM,
            h=9e-14, mu=WATER, f=10.0,
            notes=("B0 = 1 mT: the table's cell is lost; 1 mT is consistent with the paper's "
                   "own predictions", "delta = 9.28 is their optimum",
                   "viscosity of water assumed by the paper")),
    _preset("khalil", "Khalil et al. (MagnetoSperm)",
            "Khalil et al., ref. [8] of Gutman & Or (2016); Table II row 5", "iii", 158.0, B0=5 * MT, epsilon=math.pi / 4, r=21.3 * UM, delta=15.1,
            a=2.6 * UM, h=1.6e-7, mu=WATER, f=45.0,
            notes=("B0 = 5 mT: the table's cell is lost; 5 mT is consistent with the paper's "
                   "own predictions", "f = 45 Hz is their speed-optimal frequency",
                   "viscosity of water assumed by the paper")),
)}


def preset(name) -> Preset:
    """The preset ``name`` of Table II.

    **Arguments:**

    - ``name``: a key of :data:`PRESETS` (``'walker'``, ``'tottori'``, ``'dreyfus'``,
      ``'gao'``, ``'khalil'``) or the leading part of a preset's title, case-insensitive.

    **Returns:** the :class:`Preset`; ``ValueError`` for an unknown name.
    """
    key = str(name).strip().lower()
    if key in PRESETS:
        return PRESETS[key]
    for p in PRESETS.values():
        if p.title.lower().startswith(key) and key:
            return p
    raise ValueError(f"unknown swimmer {name!r}; presets: {', '.join(PRESETS)}")


# ----------------------------------------------------------------------------- user files
_FILE_KEYS = {"name", "case", "B0", "epsilon", "r", "l", "delta", "a", "h", "m", "k", "mu",
              "f", "gamma", "measured_V", "measured_X"}


def load_swimmer_file(path) -> Preset:
    """A user swimmer from a TOML (``.toml``) or JSON file of SI values.

    The file's keys: ``case`` and ``B0, epsilon, r, l|delta, a, h|m, k, mu, f, gamma`` (see
    :func:`physical_swimmer`), optional ``name`` (default: the file's name without its
    extension) and ``measured_V`` [m/s], ``measured_X`` [m] (default ``measured_V / f``).
    Values may sit at the top level or in a ``[swimmer]`` table.

    **Arguments:**

    - ``path``: the file's path (a string or path-like); a name ending in ``.json`` is read
      as JSON, any other as TOML (which needs Python >= 3.11, or ``tomli``).

    **Returns:** a :class:`Preset` with ``key`` and ``title`` the swimmer's name and
    ``source`` the path. Raises ``ValueError`` naming a bad key or value.
    """
    path = os.fspath(path)
    if not str(path).strip():
        raise ValueError(f"--file needs a file name; got an empty one (--file {path!r})")
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as e:
        raise ValueError(f"cannot read --file {path!r}: {e.strerror}") from None
    if path.lower().endswith(".json"):
        try:
            data = json.loads(raw.decode())
        except (UnicodeDecodeError, json.JSONDecodeError) as e:
            raise ValueError(f"--file {path!r} is not valid JSON: {e}") from None
    else:
        try:
            import tomllib
        except ModuleNotFoundError:  # Python 3.10: tomli if installed, else JSON only
            try:
                import tomli as tomllib  # type: ignore[no-redef]
            except ModuleNotFoundError:
                raise ValueError(f"--file {path!r}: TOML needs Python >= 3.11 (or tomli); "
                                 "give a .json file instead") from None
        try:
            data = tomllib.loads(raw.decode())
        except (UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
            raise ValueError(f"--file {path!r} is not valid TOML: {e}") from None
    if not isinstance(data, dict):
        raise ValueError(f"--file {path!r} must hold a table of SI values; got "
                         f"{type(data).__name__}")
    if isinstance(data.get("swimmer"), dict):
        data = data["swimmer"]
    unknown = sorted(set(data) - _FILE_KEYS)
    if unknown:
        raise ValueError(f"unknown key {unknown[0]!r} in --file {path!r}; allowed: "
                         f"{', '.join(sorted(_FILE_KEYS))}")
    if "case" not in data:
        raise ValueError(f"case is required in --file {path!r} ('i', 'ii' or 'iii'); got "
                         "case=None")
    data = dict(data)
    name = str(data.pop("name", os.path.splitext(os.path.basename(path))[0]))
    mV = data.pop("measured_V", None)
    mX = data.pop("measured_X", None)
    sw = physical_swimmer(data.pop("case"), name=name, **data)
    from ._units import _number

    mV, mX = _number("measured_V", mV), _number("measured_X", mX)
    if mX is None and mV is not None and sw.f is not None:
        mX = mV / sw.f
    return Preset(key=name, title=name, source=path, swimmer=sw, measured_V=mV,
                  measured_X=mX)


# ----------------------------------------------------------------------------- predictions
