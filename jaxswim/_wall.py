"""A plane no-slip wall under the swimmer: the drag of spheres and slender links near it.

``docs/theory/wall.md`` derives what is used here. The wall is the plane ``z = 0``; a planar
swimmer strokes in the plane ``z = wall`` parallel to it (``Chain.wall``, the height of the
stroke plane: of joint 0, the cargo's centre and the tail's centreline), and stays there: its
bodies translate parallel to the wall and turn about the wall's normal only (the forces and
torques that hold it so are the wall's reaction, not the swimmer's).

- **A sphere** of radius ``a`` with its centre at height ``h``: Swan & Brady's self-mobility
  (Phys. Fluids 19, 113306, 2007; the method of reflections to ``(a/h)^5``), in units of
  ``1/(6 pi mu a)`` (translation), ``1/(6 pi mu a^3)`` (rotation, bulk ``3/4``) and
  ``1/(6 pi mu a^2)`` (coupling): :func:`wall_self_mobility`. Held parallel to the wall,
  the sphere's translation couples to the torque about the in-plane axis that holds it from
  rolling, so its resistance to translation is ``6 pi mu a mu_rot_par / (mu_par mu_rot_par -
  c^2)``, and to rotation about the normal ``6 pi mu a^3 / mu_rot_perp``
  (:func:`sphere_wall_factors`).
- **A slender link** of radius ``a`` parallel to the wall at height ``h``: Katz, Blake &
  Paveri-Fontana (J. Fluid Mech. 72, 529, 1975) give ``c_t = 2 pi mu / log(2 h / a)`` and
  ``c_n = 2 c_t`` for ``a << h << L``; far from the wall the bulk ``log(L / a) = gamma``
  holds. The two are joined by ``gamma_wall = gamma + log(2 h / (L + 2 h))``
  (:func:`slender_log_factor`): ``log(2 h / a)`` for ``h << L``, ``gamma - L / (2 h)`` for
  ``h >> L``, monotone between.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from ._checks import _is_concrete


def _swan_brady(x):
    """The five normalised self-mobilities at ``x = h / a`` (arrays)."""
    par = 1 - 9 / (16 * x) + 2 / (16 * x**3) - 1 / (16 * x**5)
    perp = 1 - 9 / (8 * x) + 4 / (8 * x**3) - 1 / (8 * x**5)
    rot_par = 0.75 - 15 / (64 * x**3)
    rot_perp = 0.75 - 3 / (32 * x**3)
    coupling = 3 / (32 * x**4)
    return par, perp, rot_par, rot_perp, coupling


def wall_self_mobility(h_over_a):
    """Swan & Brady's self-mobility of one sphere above a no-slip wall, normalised.

    **Arguments:**

    - ``h_over_a``: the height of the sphere's centre over its radius, ``>= 1`` (``1``:
      touching the wall); a number or an array (traced values allowed).

    **Returns:** ``(parallel, perpendicular, rotation_parallel, rotation_perpendicular,
    coupling)``: translation parallel and normal to the wall in units of
    ``1/(6 pi mu a)`` (bulk 1), rotation about an in-plane axis and about the normal in
    units of ``1/(6 pi mu a^3)`` (bulk ``3/4``), and the translation-rotation coupling
    (``u_x`` from a torque ``T_y``, and ``omega_y`` from ``F_x``, up to sign) in units of
    ``1/(6 pi mu a^2)`` (bulk 0). A concrete ``h_over_a`` below 1 or not finite raises
    ``ValueError``.
    """
    if _is_concrete(h_over_a):  # traced values cannot be checked here
        try:
            arr = np.asarray(h_over_a, dtype=float)
        except (TypeError, ValueError):
            arr = np.asarray(np.nan)
        if isinstance(h_over_a, (bool, str, bytes)) or not np.all(np.isfinite(arr)) \
                or np.any(arr < 1):
            raise ValueError("h_over_a must be finite and >= 1 (a sphere cannot overlap the "
                             f"wall); got h_over_a={h_over_a!r}")
    x = jnp.asarray(h_over_a, dtype=jnp.float64)
    return _swan_brady(x)


def sphere_wall_factors(height, radius):
    """Resistance factors of a sphere of ``radius`` with its centre at ``height`` over the
    wall, held parallel to it, relative to the bulk: ``(translation, rotation about the
    normal)``; both ``1`` for an infinite height or a zero radius (no sphere), with zero
    derivatives there. Translation: ``mu_rot_par / (mu_par mu_rot_par - c^2)``; rotation:
    ``(3/4) / mu_rot_perp`` (:func:`wall_self_mobility`)."""
    h = jnp.asarray(height, dtype=jnp.float64)
    a = jnp.asarray(radius, dtype=jnp.float64)
    far = jnp.isinf(h) | (a <= 0)
    # no inf or 0/0 reaches an expression, not even in the branch a where() drops (its
    # derivative would be nan)
    x = jnp.where(far, 2.0, h) / jnp.where(far, 1.0, a)
    par, _, rot_par, rot_perp, c = _swan_brady(x)
    trans = rot_par / (par * rot_par - c**2)
    rot = 0.75 / rot_perp
    return jnp.where(far, 1.0, trans), jnp.where(far, 1.0, rot)


def slender_log_factor(gamma, length, height):
    """``gamma_wall = gamma + log(2 h / (L + 2 h))``: the RFT log factor of a slender link
    of total tail length ``L`` at height ``h`` over the wall (``gamma`` far away, Katz &
    Blake's ``log(2 h / a)`` with ``a = L e^-gamma`` close to it; ``inf`` height: ``gamma``).
    """
    h = jnp.asarray(height, dtype=jnp.float64)
    far = jnp.isinf(h)
    hh = jnp.where(far, 1.0, h)
    return jnp.where(far, gamma, gamma + jnp.log(2 * hh / (length + 2 * hh)))


# ------------------------------------------------------- spheres in space: Rotne-Prager-Blake
_MIRROR = np.array([1.0, 1.0, -1.0])
_E3 = np.array([0.0, 0.0, 1.0])
#: the Levi-Civita symbol, eps[i, j, k]
_EPS = np.zeros((3, 3, 3))
for _i, _j, _k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _EPS[_i, _j, _k], _EPS[_i, _k, _j] = 1.0, -1.0


def _oseen(r):
    """``8 pi mu`` times the Oseen tensor at separation ``r`` (3,): ``I/|r| + r r^T/|r|^3``."""
    d = jnp.sqrt(r @ r)
    return jnp.eye(3) / d + jnp.outer(r, r) / d**3


def blake_image(x, y):
    """``8 pi mu`` times the image part of Blake's tensor (Blake 1971): the velocity at ``x``
    (3,) above the wall ``z = 0`` from a unit point force at ``y`` (3,, ``y[2] > 0``), less
    the free-space Oseen tensor; regular for ``x, y`` above the wall, ``x = y`` included.
    With ``R = x - y*``, ``y* = (y_1, y_2, -y_3)`` the mirror point and ``h = y_3``:
    ``-O(R) + 2 h D(R) diag(1, 1, -1)``, ``D[i, k] = d/dR_k (h R_i/|R|^3 - (delta_i3/|R| +
    R_i R_3/|R|^3))`` (``docs/theory/wall.md``, "Spheres in space")."""
    h = y[2]
    R = x - y * _MIRROR

    def phi(R):
        d = jnp.sqrt(R @ R)
        return h * R / d**3 - (_E3 / d + R * R[2] / d**3)

    return -_oseen(R) + 2 * h * jax.jacfwd(phi)(R) * _MIRROR[None, :]


def _laplacian(f, argnum):
    """``x, y -> sum_k d^2 f / d z_k^2`` (``z`` argument ``argnum``) of a (3, 3) field, by
    forward mode over forward mode along each axis (a program several times smaller than
    ``jax.hessian``'s reverse mode, nested as the Faxen operators nest it)."""
    def g(x, y):
        def along(e):
            def line(t):
                return f(x + t * e, y) if argnum == 0 else f(x, y + t * e)
            first = lambda t: jax.jvp(line, (t,), (jnp.ones_like(t),))[1]  # noqa: E731
            t0 = jnp.zeros((), x.dtype)
            return jax.jvp(first, (t0,), (jnp.ones_like(t0),))[1]
        return jnp.sum(jax.vmap(along)(jnp.eye(3, dtype=x.dtype)), axis=0)
    return g


def _curl_x(f):
    """``(1/2) curl_x`` of a (3, 3) field ``f(x, y)`` column by column: the rotation at ``x``
    from the unit forces at ``y``."""
    def g(x, y):
        J = jax.jacfwd(f, argnums=0)(x, y)  # J[l, j, k] = d f_lj / d x_k
        return 0.5 * jnp.einsum("ikl,ljk->ij", _EPS, J)
    return g


def _curl_y(f):
    """``f``'s rows curled in ``y``, halved: the velocity at ``x`` from unit torques at ``y``."""
    def g(x, y):
        J = jax.jacfwd(f, argnums=1)(x, y)  # J[i, l, k] = d f_il / d y_k
        return 0.5 * jnp.einsum("jkl,ilk->ij", _EPS, J)
    return g


def rpb_blocks(kernel, x, y, ai, aj):
    """The 6x6 mobility block ``[[tt, tr], [rt, rr]]`` (times ``8 pi mu``) of sphere ``i``
    (centre ``x``, radius ``ai``) from the forces and torques on sphere ``j`` (``y``,
    ``aj``) by the flow ``kernel(x, y)`` (3, 3): ``tt = F_i F_j G``, ``tr = F_i curl_y G / 2``,
    ``rt = curl_x F_j G / 2``, ``rr = curl_x curl_y G / 4``, ``F`` the Faxen operators
    ``1 + a^2/6 lap``. With ``kernel`` the Oseen tensor and spheres apart this is the
    Rotne-Prager-Yamakawa tensor; with :func:`blake_image` it is the wall's part of the
    Rotne-Prager-Blake mobility (Swan & Brady 2007), to be added to the free-space one."""
    fy = _laplacian(kernel, 1)
    fj = lambda x, y: kernel(x, y) + aj**2 / 6 * fy(x, y)  # noqa: E731  (F_j G)
    tt = fj(x, y) + ai**2 / 6 * _laplacian(fj, 0)(x, y)
    ty = _curl_y(kernel)
    tr = ty(x, y) + ai**2 / 6 * _laplacian(ty, 0)(x, y)
    rt = _curl_x(fj)(x, y)
    rr = _curl_x(ty)(x, y)
    return jnp.block([[tt, tr], [rt, rr]])


def _free_space(x, y):
    return _oseen(x - y)


def wall_grand_mobility(x, a, mu=1.0):
    """The Rotne-Prager-Blake grand mobility ``M`` (6n, 6n) of ``n`` spheres above the
    no-slip wall ``z = 0``: centres ``x`` (n, 3), all ``x[:, 2] > a``, radii ``a`` (n,),
    viscosity ``mu``; order ``(u, omega)`` per sphere, ``(F, T)`` likewise. Pairs must not
    overlap (``|x_i - x_j| >= a_i + a_j``; the free-space part is then the RPY tensor), and
    no sphere the wall. Self terms: the free-space ``1/(6 pi mu a)``, ``1/(8 pi mu a^3)`` plus
    the Faxen-corrected image, which is Swan & Brady's self-mobility exactly
    (``tests/test_wall.py``)."""
    if _is_concrete(x) and _is_concrete(a):
        xc, ac = np.asarray(x, float), np.asarray(a, float)
        if xc.ndim != 2 or xc.shape[1] != 3 or ac.shape != (xc.shape[0],):
            raise ValueError(f"x must be (n, 3) and a (n,); got x of shape {xc.shape}, a of "
                             f"shape {ac.shape}")
        if not (np.all(ac > 0) and np.all(xc[:, 2] >= ac)):
            raise ValueError("every sphere must lie above the wall (x[:, 2] >= a > 0); got "
                             f"x[:, 2]={xc[:, 2].tolist()}, a={ac.tolist()}")
        gap = np.linalg.norm(xc[:, None] - xc[None], axis=-1) - (ac[:, None] + ac[None])
        if np.any(gap[~np.eye(len(ac), dtype=bool)] < 0):
            raise ValueError("spheres must not overlap (|x_i - x_j| >= a_i + a_j); the "
                             "overlapping branch of the free-space tensor is not built here")
    x = jnp.asarray(x, jnp.float64)
    a = jnp.asarray(a, jnp.float64)
    n = x.shape[0]
    image = jax.vmap(jax.vmap(lambda xi, xj, ai, aj: rpb_blocks(blake_image, xi, xj, ai, aj),
                              (None, 0, None, 0)), (0, None, 0, None))(x, x, a, a)
    eye = np.eye(n, dtype=bool)
    # free space between distinct spheres; the diagonal gets a harmless stand-in separation
    shift = jnp.where(eye[..., None], jnp.array([1.0, 0.0, 0.0]), 0.0)
    pair = jax.vmap(jax.vmap(lambda xi, xj, s, ai, aj: rpb_blocks(_free_space, xi + s, xj,
                                                                  ai, aj),
                             (None, 0, 0, None, 0)), (0, None, 0, 0, None))(x, x, shift, a, a)
    self6 = jax.vmap(lambda ai: jnp.diag(jnp.concatenate(
        [jnp.full(3, 8 * math.pi / (6 * math.pi * ai)),
         jnp.full(3, 8 * math.pi / (8 * math.pi * ai**3))])))(a)
    blocks = image + jnp.where(eye[..., None, None], self6[:, None], pair)
    return jnp.transpose(blocks, (0, 2, 1, 3)).reshape(6 * n, 6 * n) / (8 * math.pi * mu)


__all__ = ["wall_self_mobility", "sphere_wall_factors", "slender_log_factor",
           "wall_grand_mobility", "blake_image", "rpb_blocks", "math"]
