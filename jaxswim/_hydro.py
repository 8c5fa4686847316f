"""Hydrodynamics of the chain: resistive-force theory, or a bead model with the generalised
Rotne-Prager-Yamakawa mobility (``docs/theory/hydrodynamics.md``, "Hydrodynamic interaction").

Three drag models, chosen by :class:`Hydrodynamics` (static: one compilation each):

- ``"rft"`` (default): resistive-force theory for the links and Stokes drag for the cargo;
  each body feels only its own motion (the paper's model).
- ``"interacting"``: the cargo is one sphere of radius ``r``, each link a row of ``beads``
  spheres of radius ``a = L exp(-gamma)`` (``L`` the tail length, so ``gamma = log(L/a)``
  as in RFT), spread evenly along it (:func:`bead_arclength`; they overlap where closer
  than ``2 a``). All spheres interact through the generalised Rotne-Prager-Yamakawa
  mobility for spheres of different radii, overlapping or not, with translation-rotation
  coupling (Wajnryb et al. 2013; Zuk et al. 2014). Every sphere moves with its body; the
  forces follow from ``F = -M^-1 U`` and act on the bodies as a force and a torque each.
- ``"beads"``: the same discretisation with every mobility block between the cargo and
  the tail removed, so the cargo and the tail each feel only their own motion (the tail's
  spheres, of all its links, still see each other: the tail's own hydrodynamics, which
  RFT approximates locally, is kept); ``"interacting"`` minus ``"beads"`` is the effect of
  the cargo-tail interaction alone.

Motion is planar (centres in ``z = 0``, forces in the plane, torques about ``z``): by the
reflection symmetry ``z -> -z`` the in-plane block of the 3D mobility is exact, so each
sphere carries ``(u_x, u_y, omega_z)`` and the grand mobility is ``3 n``-square. Over a
no-slip wall (``Chain.wall``) that symmetry is gone: each pair's block is built in space
with the wall's image part and the out-of-plane motion held at zero
(:func:`wall_grand_mobility_planar`; ``docs/theory/wall.md``, "Bead models over the wall").
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import jax.scipy.linalg as jsl
import numpy as np

KINDS = ("rft", "beads", "interacting")
DEFAULT_BEADS = 12
#: the tabulated drag covers bends ``|phi| <= TABLE_RANGE`` (the link tangent to the cargo)
TABLE_RANGE = 0.5 * math.pi


class Hydrodynamics(NamedTuple):
    """The drag model of a :class:`~jaxswim.Chain` or :class:`~jaxswim.Swimmer` (module
    docstring). Hashable and static: it selects the code path at trace time, so a batch
    shares one drag model. A model's ``hydrodynamics`` field also takes a kind name
    (``"interacting"``: ``Hydrodynamics("interacting")``); the values are checked there
    (``ValueError`` naming a bad one).

    **Fields:**

    - ``kind``: ``"rft"`` (default: resistive-force theory), ``"beads"`` or
      ``"interacting"``.
    - ``beads``: spheres per link (an int from 1 to 512; default 12, ``DEFAULT_BEADS``;
      unused by ``"rft"``).
    - ``table``: ``0`` (default) evaluates the bead model's mobility at every
      configuration; ``n > 0`` (at most 256; two-body swimmer only) tabulates the bodies'
      resistance once per design at ``n`` Chebyshev nodes in the bend ``phi`` over
      ``|phi| <= TABLE_RANGE`` (pi/2) and interpolates it (:func:`resistance_table`;
      ``docs/theory/hydrodynamics.md``, "Tabulated drag"). The collocation steady state
      (``steady_state``, batches, sweeps, full-model optimisation) uses the table;
      ``leading_order``, ``simulate`` and shooting evaluate directly. An orbit that bends
      past the range gets status ``outside_table``. Bead models only.
    - ``extrapolate``: ``True`` uses the Richardson extrapolation ``(4 R_2m - R_m) / 3`` of
      the resistance (tabulated with a table) at ``m = beads`` and ``2 m`` spheres per link,
      the limit of infinitely many spheres to the next order (the bead model converges at
      second order in ``1 / m``; ``docs/theory/hydrodynamics.md``, "Tabulated drag");
      ``beads=24`` gives ``V`` within 2e-5 (median over 64 designs) of the extrapolation at
      96 per link. The direct evaluations (no table; and with one, the leading order and
      shooting) use the same combination of the forces, for any number of links. Default
      ``False``; bead models only, with ``2 * beads <= 512``.
    """

    kind: str = "rft"
    beads: int = DEFAULT_BEADS
    table: int = 0
    extrapolate: bool = False

    def __repr__(self):
        if self.kind == "rft":
            return "Hydrodynamics('rft')"
        tab = f", table={self.table}" if self.table else ""
        ext = ", extrapolate=True" if self.extrapolate else ""
        return f"Hydrodynamics({self.kind!r}, beads={self.beads}{tab}{ext})"


def as_hydrodynamics(value) -> Hydrodynamics:
    """``value`` as a checked :class:`Hydrodynamics`: one already, a kind name, or ``None``
    (RFT). ``ValueError`` names a bad kind or resolution."""
    if value is None:
        return Hydrodynamics()
    if isinstance(value, str):
        value = Hydrodynamics(value)
    if not isinstance(value, Hydrodynamics):
        raise ValueError("hydrodynamics must be one of " + ", ".join(map(repr, KINDS))
                         + f" or a jaxswim.Hydrodynamics; got hydrodynamics={value!r}")
    if value.kind not in KINDS:
        raise ValueError("hydrodynamics must be one of " + ", ".join(map(repr, KINDS))
                         + f"; got hydrodynamics={value.kind!r}")
    beads = value.beads
    if isinstance(beads, (bool, np.bool_)) or not isinstance(beads, (int, np.integer)):
        raise ValueError(f"beads must be a positive integer (spheres per link); got "
                         f"beads={beads!r}")
    if not 1 <= int(beads) <= 512:
        raise ValueError(f"beads must be between 1 and 512 (spheres per link); got "
                         f"beads={beads!r}")
    table = value.table
    if isinstance(table, (bool, np.bool_)) or not isinstance(table, (int, np.integer)) or not (
            0 <= int(table) <= 256):
        raise ValueError(f"table must be an integer from 0 (no table) to 256 (Chebyshev nodes "
                         f"in phi); got table={table!r}")
    if value.kind == "rft" and table:
        raise ValueError(f"table applies to the bead models ('beads', 'interacting'), not to "
                         f"'rft'; got table={table!r}")
    ext = value.extrapolate
    if not isinstance(ext, (bool, np.bool_)):
        raise ValueError(f"extrapolate must be True or False; got extrapolate={ext!r}")
    if ext and value.kind == "rft":
        raise ValueError(f"extrapolate applies to the bead models ('beads', 'interacting'), "
                         f"not to 'rft'; got extrapolate={ext!r}")
    if ext and 2 * int(beads) > 512:
        raise ValueError(f"extrapolate uses 2 * beads spheres per link, at most 512; got "
                         f"beads={beads!r}")
    return Hydrodynamics(value.kind, int(beads), int(table), bool(ext))


def hydro_json(hyd: Hydrodynamics) -> dict:
    """The drag model as the CLI's JSON reports it: ``{"kind", "beads"}`` (``beads`` None for
    RFT), with ``table`` and ``extrapolate`` where set."""
    hyd = as_hydrodynamics(hyd)
    if hyd.kind == "rft":
        return {"kind": "rft", "beads": None}
    return {"kind": hyd.kind, "beads": hyd.beads, **({"table": hyd.table} if hyd.table else {}),
            **({"extrapolate": True} if hyd.extrapolate else {})}


def hydro_label(hyd: Hydrodynamics) -> dict:
    """What names a non-RFT drag model in files (sweep columns and manifests):
    ``{"hydrodynamics": "interacting:12"}`` (kind and spheres per link), or ``{}`` for RFT,
    so that RFT files are as they were before the bead model existed."""
    hyd = as_hydrodynamics(hyd)
    if hyd.kind == "rft":
        return {}
    tab = f":table{hyd.table}" if hyd.table else ""
    ext = ":extrapolated" if hyd.extrapolate else ""
    return {"hydrodynamics": f"{hyd.kind}:{hyd.beads}{tab}{ext}"}


def bead_radius(ch):
    """Radius ``a = L exp(-gamma)`` of the tail's spheres (``L`` the tail length)."""
    return jnp.sum(ch.l, axis=-1) * jnp.exp(-ch.gamma)


def _perp(v):
    return jnp.stack([-v[..., 1], v[..., 0]], axis=-1)


def pair_coefficients(R, ai, aj):
    """Scalar coefficients of the generalised RPY mobility of sphere ``i`` (radius ``ai``)
    and sphere ``j`` (radius ``aj``) at centre distance ``R > 0`` (arrays broadcast), for
    ``mu = 1``: ``(tI, tR, rI, c)`` with

    - translation: ``u_i = (tI I + tR rr^T) F_j``, ``r = (x_i - x_j) / R``;
    - rotation about z: ``omega_i = rI T_j``;
    - coupling: ``u_i = c T_j perp(r)``, ``perp(r) = (-r_y, r_x)`` (asymmetric in radii:
      ``aj`` is the sphere that carries the torque).

    Three branches (Zuk et al. 2014): apart (``R >= ai + aj``, the Rotne-Prager-Yamakawa
    tensor), overlapping (``|ai - aj| < R < ai + aj``) and one inside the other. Continuous
    across both boundaries.
    """
    # the powers of R, ai, aj formed once (each ``**`` is a primitive whose derivatives of
    # every order the leading order's nested differentiation would expand separately)
    R2 = R * R
    R3 = R2 * R
    a2, b2 = ai * ai, aj * aj
    s2 = a2 + b2
    inv8R = 1 / (8 * math.pi * R)
    far = (inv8R * (1 + s2 / (3 * R2)),
           inv8R * (1 - s2 / R2),
           -1 / (16 * math.pi * R3),
           inv8R / R)
    d = ai - aj
    d2 = d * d
    close_t = 1 / (6 * math.pi * ai * aj * 32 * R3)
    close_r = 1 / (8 * math.pi * (a2 * ai) * (b2 * aj) * 64 * R3)
    cA = (R2 * (R2 * (5 * R2 - 27 * s2) + 32 * R * (a2 * ai + b2 * aj) - 9 * (a2 - b2) ** 2)
          - d2 * d2 * (s2 + 4 * ai * aj))
    sq = d2 + 3 * R2
    dR = d2 - R2
    ajR = aj - R
    close = (close_t * (16 * R3 * (ai + aj) - sq * sq),
             close_t * 3 * (dR * dR),
             close_r * cA,
             (aj - ai + R) ** 2 * (a2 + 2 * ai * (aj + R) - 3 * (ajR * ajR))
             / (16 * math.pi * (b2 * aj) * ai * 8 * R2))
    big = jnp.maximum(ai, aj)
    inside = (1 / (6 * math.pi * big), jnp.zeros_like(R), 1 / (8 * math.pi * big**3),
              jnp.zeros_like(R))
    apart = R >= ai + aj
    within = R <= jnp.abs(d)
    return tuple(jnp.where(apart, f, jnp.where(within, i, c))
                 for f, c, i in zip(far, close, inside))


def pair_rotation_rr(R, ai, aj):
    """The ``r r^T`` coefficient ``rR`` of the generalised RPY rotation mobility of sphere
    ``i`` from sphere ``j`` at centre distance ``R > 0`` (``mu = 1``): ``omega_i = (rI I +
    rR r r^T) T_j`` in space (``rI`` of :func:`pair_coefficients`). It does not enter the
    planar motion (``r`` in the plane, torques about its normal) but does the out-of-plane
    block that a wall couples to it. Apart: ``3 / (16 pi R^3)``; overlapping (Zuk et al.
    2014): ``3 ((ai - aj)^2 - R^2)^2 (ai^2 + aj^2 + 4 ai aj - R^2) / (512 pi ai^3 aj^3
    R^3)``, which is Wajnryb et al.'s ``(9 R / 32 a - 3 R^3 / 64 a^3) / (8 pi a^3)`` for
    equal radii; one inside the other: 0. Continuous across both boundaries."""
    R2 = R * R
    R3 = R2 * R
    d = ai - aj
    dR = d * d - R2
    far = 3 / (16 * math.pi * R3)
    close = 3 * dR * dR * (ai * ai + aj * aj + 4 * ai * aj - R2) / (
        512 * math.pi * (ai * ai * ai) * (aj * aj * aj) * R3)
    apart = R >= ai + aj
    within = R <= jnp.abs(d)
    return jnp.where(apart, far, jnp.where(within, jnp.zeros_like(R), close))


#: the planar motion's components of a sphere's ``(u, omega)`` in space, and the others
_IN_PLANE, _OUT_OF_PLANE = np.array([0, 1, 5]), np.array([2, 3, 4])


def _space_blocks(d, same, ai, aj, height):
    """The 6x6 mobility blocks ``[[tt, tr], [rt, rr]]`` (``mu = 1``) in space of sphere ``i``
    (radius ``ai``) from sphere ``j`` (``aj``), both centres at ``height`` over the wall,
    ``d`` (..., 2) = ``x_i - x_j`` in the plane, ``same`` (...) where ``i`` is ``j``: the
    generalised RPY tensor (overlaps included) plus the wall's image part
    (:func:`jaxswim._wall_image.image_entries`, turned from the pair's frame into the
    lab's); ``height = inf``: the RPY tensor alone. Order ``(u, omega)`` from ``(F, T)``."""
    from ._wall_image import image_entries

    rho = jnp.sqrt(jnp.sum(d**2, axis=-1) + same)  # 1 for i = j: no 0/0 in gradients
    ex = jnp.where(same, 1.0, d[..., 0] / rho)
    ey = jnp.where(same, 0.0, d[..., 1] / rho)
    tI, tR, rI, c_ij = pair_coefficients(rho, ai, aj)  # u_i from T_j: c_ij T_j x r
    c_ji = pair_coefficients(rho, aj, ai)[3]  # u_j from T_i, whose transpose is omega_i
    rR = pair_rotation_rr(rho, ai, aj)
    tI = jnp.where(same, 1 / (6 * math.pi * ai), tI)
    rI = jnp.where(same, 1 / (8 * math.pi * ai**3), rI)
    tR, rR, c_ij, c_ji = (jnp.where(same, 0.0, v) for v in (tR, rR, c_ij, c_ji))
    zero, one = jnp.zeros_like(ex), jnp.ones_like(ex)
    r3 = jnp.stack([ex, ey, zero], -1)
    rr = r3[..., :, None] * r3[..., None, :]
    cross = jnp.stack([jnp.stack([zero, zero, ey], -1), jnp.stack([zero, zero, -ex], -1),
                       jnp.stack([-ey, ex, zero], -1)], -2)  # cross @ v = r x v
    I3 = jnp.eye(3)
    free = jnp.concatenate([
        jnp.concatenate([tI[..., None, None] * I3 + tR[..., None, None] * rr,
                         -c_ij[..., None, None] * cross], -1),
        jnp.concatenate([-c_ji[..., None, None] * cross,
                         rI[..., None, None] * I3 + rR[..., None, None] * rr], -1)], -2)
    far = jnp.isinf(height)
    h = jnp.where(far, 1.0, height)  # no inf reaches the closed form
    X = jnp.where(same, 0.0, rho)
    B = jnp.stack([jnp.broadcast_to(v, X.shape) for v in image_entries(X, h, ai, aj)],
                  -1).reshape(X.shape + (6, 6)) / (8 * math.pi)
    turn = jnp.stack([jnp.stack([ex, -ey, zero], -1), jnp.stack([ey, ex, zero], -1),
                      jnp.stack([zero, zero, one], -1)], -2)  # the pair's frame -> the lab's
    Q = jnp.zeros(X.shape + (6, 6), d.dtype).at[..., :3, :3].set(turn).at[..., 3:, 3:].set(
        turn)
    return free + jnp.where(far, 0.0, Q @ B @ jnp.swapaxes(Q, -1, -2))


def wall_grand_mobility_planar(x, a, mask, mu, height):
    """The planar grand mobility (3n, 3n) of ``n`` spheres with their centres in the plane
    ``z = height`` over a no-slip wall, held in it (``docs/theory/wall.md``, "Bead models
    over the wall"): centres ``x`` (n, 2), radii ``a`` (n,), ``mask`` (n, n) a factor on
    each pair's blocks (1: coupled, 0: not; the diagonal 1). Order ``(u_x, u_y, omega_z)``
    per sphere as :func:`grand_mobility`.

    In space each pair's 6x6 block is the generalised RPY tensor (overlapping spheres
    included) plus the wall's image part (:func:`_space_blocks`: the Rotne-Prager-Blake
    tensor of Swan & Brady 2007 for spheres at one height). The wall couples the planar
    motion to the out-of-plane one (``u_z, omega_x, omega_y``), which the wall's reaction
    holds at zero; the planar forces are then the in-plane block of the resistance
    ``M^-1``, i.e. this mobility is the Schur complement ``M_pp - M_po M_oo^-1 M_op``. For
    one sphere it is Swan & Brady's sphere held parallel to the wall
    (:func:`jaxswim._wall.sphere_wall_factors`). ``height = inf``: no wall."""
    n = x.shape[0]
    eye = np.eye(n, dtype=bool)
    M = _space_blocks(x[:, None, :] - x[None, :, :], eye, a[:, None], a[None, :],
                      height) * mask[..., None, None] / mu

    def part(rows, cols):
        blk = M[:, :, rows][:, :, :, cols]  # (n, n, 3, 3)
        return jnp.transpose(blk, (0, 2, 1, 3)).reshape(3 * n, 3 * n)

    pp, po, oo = part(_IN_PLANE, _IN_PLANE), part(_IN_PLANE, _OUT_OF_PLANE), part(
        _OUT_OF_PLANE, _OUT_OF_PLANE)
    eff = pp - po @ spd_solve(oo, po.T)
    return 0.5 * (eff + eff.T)


def grand_mobility(x, a, body, interacting: bool, mu):
    """The planar grand mobility ``M`` (3n, 3n) of ``n`` spheres: centres ``x`` (n, 2),
    radii ``a`` (n,), ``body`` (n,) the index of the body each belongs to (static numpy).
    Order ``(u_x, u_y, omega_z)`` per sphere; ``M (F_x, F_y, T_z) = (u_x, u_y, omega_z)``.
    Without ``interacting``, blocks between the cargo (``body == -1``) and the tail
    (``body >= 0``) are zero."""
    n = x.shape[0]
    eye = jnp.eye(n, dtype=x.dtype)
    d = x[:, None, :] - x[None, :, :]
    R = jnp.sqrt(jnp.sum(d**2, axis=-1) + eye)  # 1 on the diagonal: no 0/0 in gradients
    rhat = d / R[..., None]
    tI, tR, rI, c = pair_coefficients(R, a[:, None], a[None, :])
    # self terms
    tI = jnp.where(eye > 0, 1 / (6 * math.pi * a)[:, None], tI)
    tR = jnp.where(eye > 0, 0.0, tR)
    rI = jnp.where(eye > 0, 1 / (8 * math.pi * a**3)[:, None], rI)
    c = jnp.where(eye > 0, 0.0, c)
    if not interacting:
        tail = body >= 0
        same = jnp.asarray(tail[:, None] == tail[None, :], x.dtype)
        tI, tR, rI, c = tI * same, tR * same, rI * same, c * same
    tt = tI[..., None, None] * jnp.eye(2) + tR[..., None, None] * rhat[..., :, None] * rhat[
        ..., None, :]
    ut = c[..., None] * _perp(rhat)  # u_i from T_j (n, n, 2)
    top = jnp.concatenate([tt, ut[..., None]], axis=-1)  # (n, n, 2, 3)
    bottom = jnp.concatenate([jnp.swapaxes(ut, 0, 1)[..., None, :], rI[..., None, None]],
                             axis=-1)  # omega_i from F_j: (u_j from T_i)^T
    blocks = jnp.concatenate([top, bottom], axis=-2)  # (n, n, 3, 3)
    return jnp.transpose(blocks, (0, 2, 1, 3)).reshape(3 * n, 3 * n) / mu


def spd_solve(M, b):
    """``M^-1 b`` for a symmetric positive definite ``M`` (n, n), ``b`` (n,) or (n, k).

    Cholesky, differentiated implicitly (``lax.custom_linear_solve``): the tangent is
    ``M^-1 (b' - M' x)``, one more solve with the same factor, to every order, instead of the
    derivative of the factorisation itself (a program several times larger under the nested
    forward and reverse derivatives of the leading order and its gradient)."""
    factor = jsl.cho_factor(jax.lax.stop_gradient(M), lower=True)
    return jax.lax.custom_linear_solve(lambda x: M @ x, b,
                                       lambda _, y: jsl.cho_solve(factor, y), symmetric=True)


def bead_layout(links: int, beads: int):
    """Static bookkeeping of the tail's spheres: ``link`` (links * beads,), the link each
    belongs to, and ``index`` (links * beads,), its place ``0..beads-1`` along the link."""
    return np.repeat(np.arange(links), beads), np.tile(np.arange(beads), links)


def bead_arclength(l, a, beads: int):
    """Arc length of each sphere's centre along its link (..., beads): spread evenly over
    ``[c, l - c]`` with ``c = min(a, l / 4)``, so a link at least ``4 a`` long ends flush
    with its end spheres' surfaces at both joints, and ``c`` (hence the shape that the
    spheres resolve) does not depend on ``beads``; one sphere sits at the link's centre."""
    l = jnp.asarray(l)[..., None]
    if beads == 1:
        return 0.5 * l
    c = jnp.minimum(a, 0.25 * l)
    return c + (l - 2 * c) * (np.arange(beads) / (beads - 1))


def _swimmer_spheres(ch, r_c, xb, a):
    """The swimmer's spheres, cargo first: centres (n, 2) (the cargo's ``r_c``, the tail's
    ``xb``), radii (n,) (a stand-in of the bead radius ``a`` without a cargo) and ``keep``
    (1, or 0 without a cargo: ``r = 0``)."""
    has_cargo = ch.r > 0
    radii = jnp.concatenate([jnp.where(has_cargo, ch.r, a)[None], jnp.full((xb.shape[0],), a)])
    return jnp.concatenate([r_c[None], xb], axis=0), radii, jnp.where(has_cargo, 1.0, 0.0)


def _wall_pair_mask(hyd, n: int, keep):
    """Each pair's factor (n, n) on its blocks over the wall: the cargo's pairs with the
    tail ``keep`` with the interacting model and 0 with ``"beads"``, every other pair 1."""
    cargo = np.arange(n) == 0
    factor = 1.0 if hyd.kind == "interacting" else 0.0
    return jnp.where(cargo[:, None] ^ cargo[None, :], factor * keep, 1.0)


def _swimmer_mobility(ch, hyd: Hydrodynamics, r_c, xb, a, link):
    """The grand mobility of the cargo sphere (centre ``r_c``) and the tail's spheres
    (centres ``xb`` (n, 2), radius ``a``, ``link`` (n,) their links), cargo first, and
    ``keep`` (1, or 0 without a cargo: ``r = 0``). Without a cargo a stand-in sphere of
    radius ``a`` keeps the algebra finite and is decoupled from the tail; its force is to
    be dropped (times ``keep``)."""
    x, radii, keep = _swimmer_spheres(ch, r_c, xb, a)
    if getattr(ch, "wall", None) is not None:  # over a wall (docs/theory/wall.md)
        return wall_grand_mobility_planar(x, radii, _wall_pair_mask(hyd, x.shape[0], keep),
                                          ch.mu, ch.wall), keep
    M = grand_mobility(x, radii, np.concatenate([[-1], link]), hyd.kind == "interacting",
                       ch.mu)
    cargo_rows = jnp.asarray(np.arange(3 * x.shape[0]) < 3)
    return M * jnp.where(cargo_rows[:, None] ^ cargo_rows[None, :], keep, 1.0), keep


def bead_drag(ch, hyd: Hydrodynamics, start, t_hat, n_hat, centre, betad, xd, r_c, v_c, thd):
    """Forces and torques of the bead model on each body (module docstring).

    Arguments are the chain's kinematics relative to joint 0 (``_dynamics._Bodies``):
    link ``start``, ``t_hat``, ``n_hat``, ``centre`` (N, 2), angular rates ``betad`` (N,),
    joint 0's velocity ``xd`` (2,), cargo centre ``r_c``, velocity ``v_c`` (2,) and rate
    ``thd``. Returns ``(f (N, 2), M (N,) about each link's centre, f_c (2,), M_c)``.
    With ``r = 0`` (no cargo) the cargo sphere is removed (zero force and torque). With
    ``hyd.extrapolate``, the Richardson combination ``(4 F_2m - F_m) / 3`` of the forces at
    ``m = beads`` and ``2 m`` spheres per link (linear in the resistance, so the same model
    as the extrapolated table).
    """
    args = (start, t_hat, n_hat, centre, betad, xd, r_c, v_c, thd)
    if hyd.extrapolate:
        coarse = _bead_drag(ch, hyd, hyd.beads, *args)
        fine = _bead_drag(ch, hyd, 2 * hyd.beads, *args)
        return tuple((4 * f - c) / 3 for f, c in zip(fine, coarse))
    return _bead_drag(ch, hyd, hyd.beads, *args)


def _tail_spheres(ch, beads, start, t_hat, n_hat, betad, xd):
    """The tail's spheres: ``(link (n,), radius a, centres (n, 2), velocities (n, 2))``."""
    N = ch.l.shape[0]
    link, index = bead_layout(N, beads)
    a = bead_radius(ch)
    s = bead_arclength(ch.l, a, beads)[link, index]
    xb = start[link] + s[:, None] * t_hat[link]
    dseg = ch.l[:, None] * betad[:, None] * n_hat
    before = jnp.cumsum(dseg, axis=0) - dseg
    ub = xd + before[link] + (s * betad[link])[:, None] * n_hat[link]
    return link, a, xb, ub


def bead_wall_reaction(ch, hyd: Hydrodynamics, start, t_hat, n_hat, betad, xd, r_c, v_c, thd):
    """The fluid's force along the wall's normal and its torques about the in-plane axes
    ``x`` and ``y`` through joint 0, ``(F_z, T_x, T_y)`` (3,), on a bead-model swimmer held
    in its stroke plane over the wall (``ch.wall``; ``docs/theory/wall.md``, "Bead models
    over the wall"): the out-of-plane parts of ``F = -M^-1 U`` of all ``6 n`` rates, the
    out-of-plane velocities held at zero. The force that holds the swimmer at its height is
    its negative. Arguments as :func:`bead_drag`'s (relative to joint 0); with
    ``hyd.extrapolate`` the same Richardson combination."""
    def one(beads):
        link, a, xb, ub = _tail_spheres(ch, beads, start, t_hat, n_hat, betad, xd)
        x, radii, keep = _swimmer_spheres(ch, r_c, xb, a)
        n = x.shape[0]
        cargo = np.arange(n) == 0
        mask = _wall_pair_mask(hyd, n, keep)
        M = _space_blocks(x[:, None] - x[None], np.eye(n, dtype=bool), radii[:, None],
                          radii[None], ch.wall) * mask[..., None, None] / ch.mu
        M = jnp.transpose(M, (0, 2, 1, 3)).reshape(6 * n, 6 * n)
        U = jnp.zeros((n, 6), x.dtype).at[0, _IN_PLANE].set(
            jnp.concatenate([v_c, thd[None]])).at[1:, :2].set(ub).at[1:, 5].set(betad[link])
        W = -spd_solve(M, U.reshape(-1)).reshape(n, 6)
        W = W * jnp.where(cargo, keep, 1.0)[:, None]  # a stand-in cargo carries nothing
        Fz = W[:, 2]
        return jnp.stack([jnp.sum(Fz), jnp.sum(x[:, 1] * Fz + W[:, 3]),
                          jnp.sum(-x[:, 0] * Fz + W[:, 4])])

    if hyd.extrapolate:
        return (4 * one(2 * hyd.beads) - one(hyd.beads)) / 3
    return one(hyd.beads)


def _bead_drag(ch, hyd, beads, start, t_hat, n_hat, centre, betad, xd, r_c, v_c, thd):
    N = ch.l.shape[0]
    link, a, xb, ub = _tail_spheres(ch, beads, start, t_hat, n_hat, betad, xd)
    M, keep = _swimmer_mobility(ch, hyd, r_c, xb, a, link)
    U = jnp.concatenate([jnp.concatenate([v_c, thd[None]]),
                         jnp.concatenate([ub, betad[link][:, None]], axis=1).reshape(-1)])
    W = -spd_solve(M, U).reshape(-1, 3)
    f_c, M_c = keep * W[0, :2], keep * W[0, 2]
    F, T = W[1:, :2], W[1:, 2]
    arm = xb - centre[link]
    torque = T + arm[:, 0] * F[:, 1] - arm[:, 1] * F[:, 0]
    f = jnp.zeros((N, 2), F.dtype).at[link].add(F)
    Mz = jnp.zeros((N,), F.dtype).at[link].add(torque)
    return f, Mz, f_c, M_c


# ------------------------------------------------------------------------ tabulated drag
def frame_resistance(ch, phi, beads: int | None = None):
    """The two-body swimmer's resistance ``R`` (6, 6) in the cargo's frame (``theta = 0``)
    at bend ``phi``: ``(f_c, M_c, f, M) = -R (v_c, theta', v, beta')``, with ``f_c, M_c``
    the cargo's force and torque about its centre, ``f, M`` the link's about its centre
    and ``v_c, v`` the centres' velocities. ``R = K^T M^-1 K`` with ``K`` the rigid-body
    map from these six rates to the spheres' ``(u_x, u_y, omega_z)``: the same forces as
    :func:`bead_drag`. Symmetric positive definite (power). ``beads``: spheres per link
    (default ``ch.hydrodynamics.beads``)."""
    hyd = ch.hydrodynamics
    m = hyd.beads if beads is None else int(beads)
    a = bead_radius(ch)
    s = bead_arclength(ch.l[0], a, m)  # (m,)
    t_hat = jnp.stack([jnp.cos(phi), jnp.sin(phi)])
    n_hat = _perp(t_hat)
    M, keep = _swimmer_mobility(ch, hyd, jnp.stack([-ch.r, jnp.zeros_like(ch.r)]),
                                s[:, None] * t_hat, a, np.zeros(m, int))
    arm = s - 0.5 * ch.l[0]
    zero, one = jnp.zeros((m,)), jnp.ones((m,))
    tail = jnp.stack([jnp.stack([zero, zero, zero, one, zero, arm * n_hat[0]], -1),
                      jnp.stack([zero, zero, zero, zero, one, arm * n_hat[1]], -1),
                      jnp.stack([zero, zero, zero, zero, zero, one], -1)], axis=1)
    K = jnp.concatenate([keep * jnp.eye(3, 6), tail.reshape(3 * m, 6)], axis=0)
    return K.T @ spd_solve(M, K)


def _row_mobility(h, m: int, a, mu):
    """The grand mobility (3m, 3m) of ``m`` spheres of radius ``a`` evenly spaced by ``h``
    along ``+x``: block ``(i, j)`` depends only on ``i - j``, so ``m`` pair evaluations
    build it (:func:`grand_mobility` makes ``m^2``). Block of ``(u_x, u_y, omega)`` from
    ``(F_x, F_y, T)``: ``[[tI + tR, 0, 0], [0, tI, c s], [0, -c s, rI]]``, ``s`` the sign
    of ``i - j`` (``r_hat = s e_x``)."""
    k = np.arange(m)
    R = jnp.where(k > 0, k * h, 1.0)
    tI, tR, rI, c = pair_coefficients(R, a, a)
    tI = jnp.where(k > 0, tI, 1 / (6 * math.pi * a))
    tR, c = jnp.where(k > 0, tR, 0.0), jnp.where(k > 0, c, 0.0)
    rI = jnp.where(k > 0, rI, 1 / (8 * math.pi * a**3))
    off = np.subtract.outer(k, k)
    idx, sgn = np.abs(off), np.sign(off)
    z = jnp.zeros((m, m), R.dtype)
    cs = c[idx] * sgn
    blocks = jnp.stack([jnp.stack([tI[idx] + tR[idx], z, z], -1),
                        jnp.stack([z, tI[idx], cs], -1),
                        jnp.stack([z, -cs, rI[idx]], -1)], -2)  # (m, m, 3, 3)
    return jnp.transpose(blocks, (0, 2, 1, 3)).reshape(3 * m, 3 * m) / mu


def _cargo_row_blocks(xc, r, xb, a, mu):
    """The cargo's rows of the grand mobility against the tail's spheres: (3, 3m), the
    cargo (centre ``xc``, radius ``r``) first as in :func:`grand_mobility`."""
    d = xc[None, :] - xb  # (m, 2): r_hat from sphere j to the cargo
    R = jnp.sqrt(jnp.sum(d**2, axis=-1))
    e = d / R[:, None]
    tI, tR, rI, c_ij = pair_coefficients(R, r, a)  # u_cargo from T_j: c_ij perp(e)
    c_ji = pair_coefficients(R, a, r)[3]  # u_j from T_cargo: c_ji perp(-e)
    ex, ey = e[:, 0], e[:, 1]
    blocks = jnp.stack([jnp.stack([tI + tR * ex * ex, tR * ex * ey, -c_ij * ey], -1),
                        jnp.stack([tR * ex * ey, tI + tR * ey * ey, c_ij * ex], -1),
                        jnp.stack([c_ji * ey, -c_ji * ex, rI], -1)], -2)  # (m, 3, 3)
    return jnp.transpose(blocks, (1, 0, 2)).reshape(3, -1) / mu


def frame_resistances(ch, phis, beads: int | None = None):
    """:func:`frame_resistance` at every bend of ``phis`` (k,): ``(k, 6, 6)``, the same
    matrices at a fraction of the cost. In the tail's own frame only the cargo moves with
    ``phi``, so the tail's mobility block ``D`` (3m, 3m, evenly spaced spheres: built from
    ``m`` pair evaluations, :func:`_row_mobility`; factored at unit length, where it depends
    on ``gamma`` alone, and scaled) is factored once, ``D = L L^T``, and each
    bend needs only the cargo's rows ``B(phi)`` (3, 3m) and the 3x3 Schur complement
    ``S = A - Z^T Z`` of the block inverse, ``Z = L^-1 B^T`` (one triangular solve for all
    bends; ``docs/theory/hydrodynamics.md``, "Tabulated drag"): with ``Y = L^-1 K``, ``R'_cc = S^-1``,
    ``R'_ct = -S^-1 Z^T Y``, ``R'_tt = Y^T Y + (Z^T Y)^T S^-1 Z^T Y``, turned into the
    cargo's frame by ``phi``."""
    hyd = ch.hydrodynamics
    m = hyd.beads if beads is None else int(beads)
    if getattr(ch, "wall", None) is not None:
        return _frame_resistances_wall(ch, jnp.asarray(phis), m)
    length, a, s, r, keep, xb = _table_row(ch, m)
    # D = S D1 S / mu, D1 that of the tail scaled to unit length (it depends on gamma
    # alone), S = diag(l^-1/2, l^-1/2, l^-3/2) per sphere: so D = L L^T with
    # L = S L1 / sqrt(mu), and L1 is computed once for a batch that shares gamma (vmap
    # leaves what does not depend on the batched parameters unbatched)
    a1 = jnp.exp(-ch.gamma)
    s1 = bead_arclength(jnp.ones_like(a1), a1, m)
    L1 = jnp.linalg.cholesky(_row_mobility(s1[1] - s1[0] if m > 1 else 1.0, m, a1, 1.0))
    Sinv = jnp.tile(jnp.stack([jnp.sqrt(length), jnp.sqrt(length), length**1.5]), m)

    def half_solve(X):  # L^-1 X
        return jnp.sqrt(ch.mu) * jsl.solve_triangular(L1, Sinv[:, None] * X, lower=True)

    arm = s - 0.5 * length
    zero, one = jnp.zeros((m,)), jnp.ones((m,))
    K = jnp.stack([jnp.stack([one, zero, zero], -1), jnp.stack([zero, one, arm], -1),
                   jnp.stack([zero, zero, one], -1)], axis=1).reshape(3 * m, 3)
    Y = half_solve(K)
    R0 = Y.T @ Y  # the tail alone
    A = jnp.diag(jnp.stack([1 / (6 * math.pi * r), 1 / (6 * math.pi * r),
                            1 / (8 * math.pi * r**3)])) / ch.mu
    phis = jnp.asarray(phis)
    c, sn = jnp.cos(phis), jnp.sin(phis)
    xc = jnp.stack([-r * c, r * sn], -1)  # (k, 2): the cargo's centre in the tail's frame
    if hyd.kind == "interacting":
        B = keep * jax.vmap(lambda x: _cargo_row_blocks(x, r, xb, a, ch.mu))(xc)  # (k,3,3m)
    else:  # no cargo-tail coupling
        B = jnp.zeros((phis.shape[0], 3, 3 * m), xc.dtype)
    nb = phis.shape[0]
    Z = half_solve(jnp.transpose(B, (2, 0, 1)).reshape(3 * m, 3 * nb)).reshape(
        3 * m, nb, 3).transpose(1, 0, 2)  # (k, 3m, 3)
    Si = jnp.linalg.inv(A - jnp.einsum("kia,kib->kab", Z, Z))
    ZY = jnp.einsum("kia,ib->kab", Z, Y)  # B D^-1 K
    SZY = Si @ ZY
    Rp = jnp.concatenate([
        jnp.concatenate([keep**2 * Si, -keep * SZY], -1),
        jnp.concatenate([-keep * jnp.swapaxes(SZY, 1, 2),
                         R0 + jnp.swapaxes(ZY, 1, 2) @ SZY], -1)], -2)
    return _to_cargo_frame(Rp, c, sn)


def _table_row(ch, m: int):
    """What the drag table's block inverse needs of one link of ``m`` spheres, in the tail's
    frame: the link's length, the bead radius, the beads' arclengths (m,), the cargo's radius
    (the bead radius without a cargo), ``keep`` (1 with a cargo, 0 without) and the beads'
    centres (m, 2)."""
    length = ch.l[0]
    a = bead_radius(ch)
    s = bead_arclength(length, a, m)
    has_cargo = ch.r > 0
    r = jnp.where(has_cargo, ch.r, a)
    keep = jnp.where(has_cargo, 1.0, 0.0)
    return length, a, s, r, keep, jnp.stack([s, jnp.zeros_like(s)], -1)


def _frame_resistances_wall(ch, phis, m: int):
    """:func:`frame_resistances` over the wall. The same block inverse in the tail's frame,
    with each sphere's six rates in space (:func:`_space_blocks`): the tail's block ``D``
    (6m, 6m) is factored once per design, each bend needs the cargo's rows ``B(phi)`` (6,
    6m) and the 6x6 Schur complement; the planar rates enter through the in-plane rows
    only (the out-of-plane ones are held at zero by the wall's reaction), so the planar
    resistance is the in-plane block of ``M^-1`` as in :func:`wall_grand_mobility_planar`.
    """
    hyd = ch.hydrodynamics
    length, a, s, r, keep, xb = _table_row(ch, m)
    eye = np.eye(m, dtype=bool)
    D = _space_blocks(xb[:, None] - xb[None], eye, a, a, ch.wall) / ch.mu  # (m, m, 6, 6)
    L = jnp.linalg.cholesky(jnp.transpose(D, (0, 2, 1, 3)).reshape(6 * m, 6 * m))

    def half_solve(X):  # L^-1 X
        return jsl.solve_triangular(L, X, lower=True)

    arm = s - 0.5 * length
    zero, one = jnp.zeros((m,)), jnp.ones((m,))
    K = jnp.stack([jnp.stack([one, zero, zero], -1), jnp.stack([zero, one, arm], -1),
                   jnp.stack([zero, zero, zero], -1), jnp.stack([zero, zero, zero], -1),
                   jnp.stack([zero, zero, zero], -1), jnp.stack([zero, zero, one], -1)],
                  axis=1).reshape(6 * m, 3)
    Y = half_solve(K)
    R0 = Y.T @ Y  # the tail alone
    A = _space_blocks(jnp.zeros(2), np.True_, r, r, ch.wall) / ch.mu  # the cargo's own
    c, sn = jnp.cos(phis), jnp.sin(phis)
    xc = jnp.stack([-r * c, r * sn], -1)  # (k, 2): the cargo's centre in the tail's frame
    nb = phis.shape[0]
    if hyd.kind == "interacting":
        B = keep * jax.vmap(lambda x: jnp.transpose(_space_blocks(
            x[None] - xb, np.zeros(m, bool), r, a, ch.wall), (1, 0, 2)).reshape(6, 6 * m)
        )(xc) / ch.mu  # (k, 6, 6m)
    else:  # no cargo-tail coupling
        B = jnp.zeros((nb, 6, 6 * m), xc.dtype)
    Z = half_solve(jnp.transpose(B, (2, 0, 1)).reshape(6 * m, 6 * nb)).reshape(
        6 * m, nb, 6).transpose(1, 0, 2)  # (k, 6m, 6)
    Si = jnp.linalg.inv(A - jnp.einsum("kia,kib->kab", Z, Z))  # (k, 6, 6)
    ZY = jnp.einsum("kia,ib->kab", Z, Y)  # (k, 6, 3): B D^-1 K
    SZY = Si @ ZY
    Rp = jnp.concatenate([
        jnp.concatenate([keep**2 * Si[:, _IN_PLANE][:, :, _IN_PLANE],
                         -keep * SZY[:, _IN_PLANE]], -1),
        jnp.concatenate([-keep * jnp.swapaxes(SZY[:, _IN_PLANE], 1, 2),
                         R0 + jnp.swapaxes(ZY, 1, 2) @ SZY], -1)], -2)
    return _to_cargo_frame(Rp, c, sn)


def _to_cargo_frame(Rp, c, sn):
    """The resistances ``Rp`` (k, 6, 6) in the tail's frame turned into the cargo's by the
    bends' cosines ``c`` and sines ``sn`` (k,)."""
    nb = c.shape[0]
    zk, ok = jnp.zeros_like(c), jnp.ones_like(c)
    rot = jnp.stack([jnp.stack([c, -sn, zk], -1), jnp.stack([sn, c, zk], -1),
                     jnp.stack([zk, zk, ok], -1)], -2)  # (k, 3, 3)
    Q = jnp.zeros((nb, 6, 6), c.dtype).at[:, :3, :3].set(rot).at[:, 3:, 3:].set(rot)
    return Q @ Rp @ jnp.swapaxes(Q, 1, 2)


def _chebyshev(x, n: int):
    """``T_0(x) .. T_{n-1}(x)`` (n,) by the three-term recurrence."""
    T = [jnp.ones_like(x), x]
    for _ in range(n - 2):
        T.append(2 * x * T[-1] - T[-2])
    return jnp.stack(T[:n])


def resistance_table(ch):
    """Chebyshev coefficients (n, 6, 6) of :func:`frame_resistance` over
    ``|phi| <= TABLE_RANGE``: interpolation at the ``n = table`` Chebyshev points
    ``phi_j = TABLE_RANGE cos(pi (j + 1/2) / n)`` (``docs/theory/hydrodynamics.md``, "Tabulated drag");
    with ``extrapolate``, of ``(4 R_2m - R_m) / 3`` (Richardson, ``m`` spheres per link)."""
    hyd = ch.hydrodynamics
    n = hyd.table
    x = np.cos(np.pi * (np.arange(n) + 0.5) / n)  # x[n - 1 - j] = -x[j]
    # the reflection y -> -y maps phi to -phi: R(-phi) = S R(phi) S, so only the nodes with
    # phi >= 0 are computed (the middle one, phi = 0, too for odd n)
    half = (n + 1) // 2
    phis = jnp.asarray(TABLE_RANGE * x[:half])
    computed = frame_resistances(ch, phis)
    if hyd.extrapolate:  # second order in 1 / m: the next term is removed
        computed = (4 * frame_resistances(ch, phis, 2 * hyd.beads) - computed) / 3
    S = np.array([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])
    mirrored = (S[:, None] * S[None, :]) * computed[: n - half][::-1]
    values = jnp.concatenate([computed, mirrored], axis=0)
    T = np.cos(np.outer(np.arange(n), np.arccos(x))) * (2.0 / n)
    T[0] *= 0.5
    return jnp.einsum("kj,jab->kab", T, values)


def tabulated_drag(C, ch, th, phi, v_c, thd, v, betad):
    """Forces of the tabulated model (:func:`bead_drag`'s outputs for ``N = 1``) from the
    coefficients ``C`` of :func:`resistance_table`: the cargo-frame resistance at ``phi``,
    applied to the velocities turned into that frame and the forces turned back. Past the
    range the resistance is held at its edge value (bounded, so that Newton's iterates that
    stray there can come back; an orbit that ends there is flagged ``outside_table``)."""
    x = jnp.clip(phi / TABLE_RANGE, -1.0, 1.0)
    R = jnp.tensordot(_chebyshev(x, C.shape[0]), C, axes=1)
    c, s = jnp.cos(th), jnp.sin(th)
    rot = jnp.array([[c, -s], [s, c]])
    U = jnp.concatenate([rot.T @ v_c, thd[None], rot.T @ v[0], betad])
    W = -R @ U
    return (rot @ W[3:5])[None], W[5:], rot @ W[:2], W[2]
