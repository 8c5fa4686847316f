"""The chain swimmer: a spherical cargo followed by ``N`` rigid slender magnetic links.

This is the one physical model of jaxswim; the paper's two-body swimmer (:class:`Swimmer`)
is its ``N = 1`` preset and the uniform elastic filament (:meth:`Chain.filament`) its
many-link preset. The equations are derived in ``docs/theory/chain.md`` (section "The chain").

Bodies front to back: the cargo (radius ``r``; ``r = 0`` means no cargo), then links
``j = 1..N`` of lengths ``l_j``. Link 1 starts at joint 0 on the cargo's surface, on the
cargo's axis; link ``j + 1`` starts where link ``j`` ends. Joint 0 (cargo-link 1) and joint
``j`` (link j - link j+1) carry torsion springs ``k_j`` (``k[0]`` .. ``k[N-1]``) on the
relative angles ``phi_1 .. phi_N``. Each link carries a magnetic moment ``h_j`` along its
axis and the cargo ``h_head`` along its own axis. Drag: resistive-force theory for the links
(``c_t = 2 pi mu / gamma``, ``c_n = 2 c_t``, rotation ``c_n l^3 / 12`` about the centre),
Stokes drag for the cargo. Field: magnitude ``B0``, direction ``psi(t) = epsilon sin(omega t)``,
or any periodic :class:`~jaxswim.Waveform` (``waveform``; ``jaxswim/_drive.py``).
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import _config  # noqa: F401  (switches on float64)
from ._drive import Waveform, check_waveform
from ._hydro import Hydrodynamics, as_hydrodynamics
from ._checks import (EPSILON_MAX, RANGES, _is_concrete, _real, _show, check_epsilon, check_value,
                      rule_reasons)


def _f64(x):
    return jnp.asarray(x, dtype=jnp.float64)


def _optional_real(name):
    """A converter like ``_real(name)`` that keeps ``None`` (an absent optional field)."""
    convert = _real(name)
    return lambda x: None if x is None else convert(x)


def _check_number(name, value, *, positive=False, nonnegative=False, allow_inf=False):
    """Validate a concrete real scalar or array; raise ``ValueError`` naming it."""
    if not _is_concrete(value):
        return
    if isinstance(value, (dict, str, bytes)) or value is None:
        raise ValueError(f"{name} must be a real number; got {name}={value!r}")
    arr = np.asarray(value)
    if np.iscomplexobj(arr) or arr.dtype == object or arr.dtype.kind == "b":
        raise ValueError(f"{name} must be a real number; got {name}={value!r}")
    arr = arr.astype(float)
    bad = np.isnan(arr) | (np.isinf(arr) & (not allow_inf or np.isneginf(arr)))
    if np.any(bad):
        raise ValueError(f"{name} must be {'a real number' if allow_inf else 'finite'}; "
                         f"got {name}={_show(value)}")
    if positive and not np.all(arr > 0):
        raise ValueError(f"{name} must be positive; got {name}={_show(value)}")
    if nonnegative and not np.all(arr >= 0):
        raise ValueError(f"{name} must be non-negative; got {name}={_show(value)}")


#: The bodies a wall must be above: ``(what, short name)`` of the cargo and the tail's radius.
WALL_SIZES = (("r", "r"), ("the tail's radius L exp(-gamma)", "L exp(-gamma)"))


def wall_size_reason(which, wall, size) -> str:
    """The message of a wall at or below a body: ``which`` one of :data:`WALL_SIZES`,
    ``wall`` and ``size`` as shown."""
    what, short = which
    return (f"wall must be above {what} (no body may touch or overlap the wall); got "
            f"wall={wall}, {short}={size}")


class Chain(eqx.Module):
    """A cargo followed by ``N`` links: the geometry, drag, springs, moments and drive.

    Any consistent unit system may be used. One design has scalar ``r, h_head, gamma, mu,
    B0, omega, epsilon`` and per-link arrays ``l, k, h`` of shape ``(N,)``; a batch of
    designs adds leading axes (use ``jax.vmap`` over them, or the batch API).

    **Fields:**

    - ``r``: cargo radius [length], ``>= 0`` (``0``: no cargo; then ``h_head`` must be 0).
    - ``l``: link lengths [length], shape ``(N,)``, ``> 0``.
    - ``k``: joint stiffnesses [torque / rad], shape ``(N,)``, ``>= 0``: ``k[0]`` is joint 0
      (cargo - link 1), ``k[j]`` joint ``j`` (link ``j`` - link ``j + 1``).
    - ``h``: link moments along their axes [A m^2], shape ``(N,)``.
    - ``h_head``: cargo moment along its axis [A m^2].
    - ``gamma``: slenderness factor ``log(l/a)`` of the links, ``> 0``.
    - ``mu``: viscosity, ``> 0``; ``B0``: field magnitude, ``> 0``.
    - ``omega``: drive frequency [rad / time], ``> 0``; ``epsilon``: amplitude [rad].
    - ``waveform``: ``None`` (the sinusoid ``psi = epsilon sin(omega t)``) or a
      :class:`~jaxswim.Waveform`: the drive is ``epsilon`` times its shape (a direction
      [rad] or a coil field [``B0``]).
    - ``hydrodynamics``: the drag model (static), ``"rft"`` (default: resistive-force
      theory), ``"interacting"`` (a bead model with the Rotne-Prager-Yamakawa mobility: the
      cargo and the tail see each other's flow) or ``"beads"`` (the same beads, no
      interaction between bodies), or a :class:`~jaxswim.Hydrodynamics` with the
      resolution (``jaxswim/_hydro.py``).
    - ``wall``: ``None`` (the default: no wall) or the height [length] of the stroke plane
      over a no-slip wall parallel to it (``inf`` is allowed and equals no wall, so that a
      batch can mix both). Above ``r`` and above the tail's radius ``L e^-gamma``;
      every drag model has it (``jaxswim/_wall.py``, ``docs/theory/wall.md``). The
      swimmer is held in its plane. ``None`` adds nothing to the traced programs.

    Generalised coordinates ``q = (x, y, theta, phi_1, .., phi_N)`` (``N + 3``): joint 0,
    the cargo's orientation and the joint angles. Construction checks every concrete value
    and raises ``ValueError`` naming the parameter.
    """

    r: jax.Array = eqx.field(converter=_real("r"))
    l: jax.Array = eqx.field(converter=_real("l"))
    k: jax.Array = eqx.field(converter=_real("k"))
    h: jax.Array = eqx.field(converter=_real("h"))
    h_head: jax.Array = eqx.field(converter=_real("h_head"))
    gamma: jax.Array = eqx.field(converter=_real("gamma"))
    mu: jax.Array = eqx.field(converter=_real("mu"))
    B0: jax.Array = eqx.field(converter=_real("B0"))
    omega: jax.Array = eqx.field(converter=_real("omega"))
    epsilon: jax.Array = eqx.field(converter=_real("epsilon"))
    waveform: Waveform | None = None
    hydrodynamics: Hydrodynamics = eqx.field(static=True, default=Hydrodynamics(),
                                             converter=as_hydrodynamics)
    wall: jax.Array | None = eqx.field(converter=_optional_real("wall"), default=None)

    def __check_init__(self):
        _config.ensure_x64()
        check_waveform(self.waveform)
        if self.l.ndim < 1:
            raise ValueError(f"l must be an array of link lengths, shape (N,); got "
                             f"l={_show(self.l)}")
        n = self.l.shape[-1]
        if n < 1:
            raise ValueError("a chain needs at least one link; got l of shape "
                             f"{self.l.shape}")
        if self.hydrodynamics.table and n != 1:
            raise ValueError(f"a tabulated drag (Hydrodynamics(table=...)) needs the two-body "
                             f"swimmer (one link); got table={self.hydrodynamics.table} for "
                             f"a chain of {n} links")
        for name in ("k", "h"):
            shape = getattr(self, name).shape
            if shape[-1:] != (n,):
                raise ValueError(f"{name} must have one value per link, shape (..., {n}); got "
                                 f"{name}.shape={shape}")
        for name in ("l", "gamma", "mu", "B0", "omega"):
            check_value(name, getattr(self, name), positive=True)
        check_value("r", self.r, nonnegative=True)
        check_value("k", self.k, nonnegative=True)
        for name in ("h", "h_head", "epsilon"):
            check_value(name, getattr(self, name))
        check_epsilon(self.epsilon)
        self._check_wall()
        if _is_concrete(self.r) and _is_concrete(self.h_head):
            r, hh = np.asarray(self.r), np.asarray(self.h_head)
            if np.any((r == 0) & (hh != 0)):
                raise ValueError("a magnetic head needs a cargo: r = 0 (no cargo) requires "
                                 f"h_head = 0; got r={_show(r)}, h_head={_show(hh)}")
        if _is_concrete(self.h) and _is_concrete(self.h_head):
            none = np.all(np.asarray(self.h) == 0, axis=-1) & (np.asarray(self.h_head) == 0)
            if np.any(none):
                raise ValueError("at least one magnetic moment must be non-zero; got "
                                 f"h={_show(self.h)}, h_head={_show(self.h_head)}")

    def _check_wall(self):
        if self.wall is None or not _is_concrete(self.wall):
            return
        _check_number("wall", self.wall, positive=True, allow_inf=True)
        w = np.asarray(self.wall, float)
        if not np.any(np.isfinite(w)):
            return
        sizes = []
        if _is_concrete(self.r):
            sizes.append((WALL_SIZES[0], np.asarray(self.r, float)))
        if _is_concrete(self.l) and _is_concrete(self.gamma):
            a = np.sum(np.asarray(self.l, float), axis=-1) * np.exp(-np.asarray(self.gamma))
            sizes.append((WALL_SIZES[1], a))
        for which, size in sizes:
            if np.any(np.isfinite(w) & (w <= size)):
                raise ValueError(wall_size_reason(which, _show(w), _show(size)))

    def invalid(self) -> jax.Array:
        """The construction rules of :meth:`__check_init__` as a traced boolean (shape: the
        batch shape), ``True`` where a design breaks one. Under ``jit``/``vmap`` the values
        are traced and cannot be checked when the model is built; the engines turn this into
        the status ``invalid`` (or raise it with ``throw=True``), never a number."""
        fin = jnp.isfinite
        per_link = jnp.all(fin(self.l) & (self.l > 0) & fin(self.k) & (self.k >= 0)
                           & fin(self.h), axis=-1)
        ok = (per_link & fin(self.r) & (self.r >= 0) & fin(self.h_head)
              & fin(self.epsilon) & (jnp.abs(self.epsilon) <= EPSILON_MAX)
              & ~((self.r == 0) & (self.h_head != 0))
              & ~(jnp.all(self.h == 0, axis=-1) & (self.h_head == 0)))
        for v in (self.gamma, self.mu, self.B0, self.omega):
            ok = ok & fin(v) & (v > 0)
        if self.wall is not None:
            a = jnp.sum(self.l, axis=-1) * jnp.exp(-self.gamma)
            ok = ok & ~jnp.isnan(self.wall) & (self.wall > self.r) & (self.wall > a)
        return ~ok

    @property
    def links(self) -> int:
        """``N``, the number of links (static: from the shape of ``l``)."""
        return self.l.shape[-1]

    @property
    def length(self):
        """Total tail length ``sum_j l_j``."""
        return jnp.sum(self.l, axis=-1)

    def replace(self, **changes) -> "Chain":
        """A copy with some fields changed (validated again)."""
        fields = {f: getattr(self, f) for f in self.__dataclass_fields__}
        fields.update(changes)
        return type(self)(**fields)

    # ------------------------------------------------------------------ filament preset
    @classmethod
    def filament(cls, links, sp, mn, delta, mh=0.0, kappa0=2.0, gamma=3.0,
                 epsilon=0.0, wall=None) -> "Chain":
        """A uniform elastic, uniformly magnetised tail of ``links`` equal links, with a cargo.

        Nondimensional (``docs/theory/chain.md``, "The filament preset"): tail length ``L = 1``,
        ``omega = 1``, normal drag per length ``zeta_n = c_n = 1`` (``mu = gamma / 4 pi``),
        ``B0 = 1``. Bending stiffness ``A = Sp^-4``, moment per length ``m = Mn A``.

        **Arguments:**

        - ``links``: ``N >= 1`` (a Python int: the shape of the model).
        - ``sp``: sperm number ``L (zeta_n omega / A)^(1/4)``, ``> 0``.
        - ``mn``: magnetoelastic number ``m B0 L^2 / A``.
        - ``delta``: ``L / r``, ``> 0``; ``inf`` means no cargo.
        - ``mh``: head moment ``h_head B0 L / A`` (default 0; must be 0 without a cargo).
        - ``kappa0``: base spring ``k_0 = kappa0 A / l`` (default 2; 0 is a free hinge).
        - ``gamma``: slenderness (default 3); ``epsilon``: field amplitude [rad].
        - ``wall``: height of the stroke plane over a no-slip wall, in units of ``L``
          (default ``None``: no wall; see :class:`Chain`).

        **Returns:** a :class:`Chain` with ``h_j = m l``, ``k_j = A / l`` (``j >= 1``),
        ``k_0 = kappa0 A / l``, ``l = 1 / N``. Outputs are in units ``L omega`` (speed),
        ``L`` (displacement) and ``zeta_n L^3 omega^2`` (power).
        """
        n = check_links(links)
        values = dict(sp=sp, mn=mn, delta=delta, mh=mh, kappa0=kappa0, gamma=gamma,
                      epsilon=epsilon)
        if all(_is_concrete(v) for v in values.values()):
            # the filament's rules, the same as the Filament family's (one owner: here);
            # what is not a real number at all is said by _check_number below
            try:
                reason = filament_reasons({k: np.asarray(v, float) for k, v in values.items()
                                           if not np.iscomplexobj(v)})
            except (TypeError, ValueError, KeyError):
                reason = ()
            bad = [r for r in reason if r]
            if bad:
                raise ValueError(bad[0])
        for name, value in values.items():
            _check_number(name, value, allow_inf=name == "delta")
        ch = filament_chain(n, sp, mn, delta, mh, kappa0, gamma, epsilon)
        return ch if wall is None else ch.replace(wall=wall)


#: The filament preset's parameters, in order, and their rules (``_checks.rule_reasons``):
#: the one statement of what a valid filament is, used by :meth:`Chain.filament` and by the
#: :class:`~jaxswim.Filament` family (batches, sweeps, optimisers, the CLI).
FILAMENT_PARAMS = ("sp", "mn", "delta", "mh", "kappa0", "gamma", "epsilon")
FILAMENT_RULES = {"sp": ("pos", 1e-3, 1e3), "mn": ("real", -1e6, 1e6),
                  "delta": ("pos_or_inf", 1e-6, 1e6), "mh": ("real", -1e6, 1e6),
                  "kappa0": ("nonneg", None, 1e6), "gamma": ("pos",) + RANGES["gamma"],
                  "epsilon": ("real", -EPSILON_MAX, EPSILON_MAX)}


def filament_reasons(arrays, reason=None, n=None) -> np.ndarray:
    """Per-design reason strings ('' when valid) of filament parameters ``arrays``
    (broadcastable): :data:`FILAMENT_RULES`, then the rules that tie parameters together (a
    magnetic head needs a cargo; some moment must be non-zero). With ``reason``, the
    parameter-wise reasons already found, only the cross rules are added to it."""
    if reason is None:
        n = np.broadcast(*[np.asarray(arrays[k]) for k in FILAMENT_PARAMS]).size
        reason = rule_reasons(FILAMENT_PARAMS, FILAMENT_RULES, arrays)
    d = np.broadcast_to(np.asarray(arrays["delta"], float), (n,))
    mh = np.broadcast_to(np.asarray(arrays["mh"], float), (n,))
    mn = np.broadcast_to(np.asarray(arrays["mn"], float), (n,))
    for i in np.flatnonzero((reason == "") & np.isinf(d) & (mh != 0)):
        reason[i] = f"a magnetic head needs a cargo: delta = inf requires mh = 0; got mh={float(mh[i])!r}"
    for i in np.flatnonzero((reason == "") & (mn == 0) & (mh == 0)):
        reason[i] = "at least one magnetic moment must be non-zero; got mn=0.0, mh=0.0"
    return reason


def check_links(links) -> int:
    """``links`` as a positive Python int, or ``ValueError`` naming it."""
    if isinstance(links, (bool, str, bytes)):
        raise ValueError(f"links must be a positive integer; got links={links!r}")
    if not isinstance(links, (int, np.integer)):
        try:
            ok = float(links) == int(links)
        except (TypeError, ValueError, OverflowError):
            ok = False
        if not ok or isinstance(links, bool):
            raise ValueError(f"links must be a positive integer; got links={links!r}")
    n = int(links)
    if n < 1:
        raise ValueError(f"links must be a positive integer; got links={links!r}")
    if n > 4096:
        raise ValueError(f"links must be at most 4096; got links={links!r}")
    return n


def filament_chain(n: int, sp, mn, delta, mh, kappa0, gamma, epsilon) -> Chain:
    """The filament preset, unchecked (traced parameters allowed; ``n`` static)."""
    sp, mn, delta, mh, kappa0, gamma, epsilon = map(
        _f64, (sp, mn, delta, mh, kappa0, gamma, epsilon))
    A = sp ** -4.0
    l = 1.0 / n
    ones = jnp.ones(jnp.shape(sp) + (n,), jnp.float64)
    k = (A / l)[..., None] * ones
    k = k.at[..., 0].multiply(kappa0)
    h = (mn * A * l)[..., None] * ones
    return Chain(r=1.0 / delta, l=l * ones, k=k, h=h, h_head=mh * A, gamma=gamma,
                 mu=gamma / (4 * math.pi), B0=jnp.ones_like(sp), omega=jnp.ones_like(sp),
                 epsilon=epsilon)


class TabulatedChain(Chain):
    """Internal: a two-body :class:`Chain` carrying its tabulated drag
    (:func:`jaxswim._hydro.resistance_table`), made by :func:`tabulate` from the chain's
    own fields inside a computation, so that derivatives reach the table. Never returned
    to users; :meth:`replace` tabulates again."""

    drag_table: jax.Array = None

    def replace(self, **changes) -> "Chain":
        return tabulate(Chain(**{**_chain_fields(self), **changes}))


def _chain_fields(ch: Chain) -> dict:
    return {f: getattr(ch, f) for f in Chain.__dataclass_fields__}


def tabulate(ch: Chain) -> Chain:
    """``ch`` with its drag tabulated when ``ch.hydrodynamics.table > 0`` (a chain with a
    table has one link: :class:`Chain` refuses others); ``ch`` itself otherwise."""
    from ._hydro import resistance_table

    if isinstance(ch, TabulatedChain) or ch.hydrodynamics.table == 0:
        return ch
    return TabulatedChain(**_chain_fields(ch), drag_table=resistance_table(ch))


def outside_table(ch: Chain, A):
    """Whether the orbit's bends (angles ``A`` (n, 2) at the nodes) leave a tabulated
    drag's range (``False`` without a table)."""
    from ._hydro import TABLE_RANGE

    if getattr(ch, "drag_table", None) is None:
        return False
    return ~(jnp.max(jnp.abs(A[:, 1])) <= TABLE_RANGE)


def as_chain(model) -> Chain:
    """The :class:`Chain` of ``model`` (a :class:`Chain`, or a :class:`Swimmer`: its ``N = 1``
    preset, or any model whose ``chain()`` gives one); ``ValueError`` for anything else."""
    if isinstance(model, Chain):
        return model
    to_chain = getattr(model, "chain", None)
    if isinstance(model, eqx.Module) and callable(to_chain):
        ch = to_chain()
        if isinstance(ch, Chain):
            return ch
    raise ValueError(f"expected a jaxswim Swimmer or Chain; got {type(model).__name__} "
                     f"{model!r:.60}")


def single_design(model, where: str) -> Chain:
    """``as_chain(model)`` for ONE design: a batched model (leading axes) raises ``ValueError``
    (use ``jax.vmap`` or ``steady_state_batch``). Checked at trace time, so it costs nothing."""
    ch = as_chain(model)
    extra = {"l": 1, "k": 1, "h": 1}  # per-link vectors: one axis for one design
    batched = [f"{f}.shape={jnp.shape(getattr(ch, f))}" for f in
               ("r", "l", "k", "h", "h_head", "gamma", "mu", "B0", "omega", "epsilon")
               if jnp.ndim(getattr(ch, f)) != extra.get(f, 0)]
    if ch.waveform is not None and ch.waveform.a.ndim != 1:
        batched.append(f"waveform.a.shape={ch.waveform.a.shape}")
    if batched:  # name the fields that carry a batch axis, not the ones that do not
        raise ValueError(f"{where} takes one design; got a batched model ({', '.join(batched)})"
                         ": use jax.vmap, or steady_state_batch for many designs")
    return ch
