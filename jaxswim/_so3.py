"""Rotations in space: skew matrices, the exponential map of SO(3), quaternions, and an
implicit-function root that is differentiable to every order (``docs/theory/helix.md``).

Pure ``jax.numpy`` functions of single vectors; ``vmap`` them for batches.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

#: Below this squared angle the exponential map uses its Taylor series (to theta^8): exact to
#: round-off there, and its derivatives at theta = 0 of every order up to 7 are exact.
_SMALL = 1e-3


def hat(v):
    """The skew matrix ``[v]x`` (3, 3) of a 3-vector, ``[v]x w = v x w``."""
    x, y, z = v[0], v[1], v[2]
    o = jnp.zeros_like(x)
    return jnp.array([[o, -z, y], [z, o, -x], [-y, x, o]])


def expso3(v):
    """The rotation matrix ``exp([v]x)`` (3, 3) of a rotation vector ``v`` (Rodrigues'
    formula; a Taylor series near 0, so that ``jax`` derivatives of every order are finite
    and exact at ``v = 0``, where the implicit-function tangents evaluate it)."""
    t2 = v @ v
    small = t2 < _SMALL
    s2 = jnp.where(small, 1.0, t2)  # the double-where: no 0/0 in either branch's derivative
    t = jnp.sqrt(s2)
    a = jnp.where(small, 1 - t2 / 6 * (1 - t2 / 20 * (1 - t2 / 42 * (1 - t2 / 72))),
                  jnp.sin(t) / t)
    b = jnp.where(small, 0.5 * (1 - t2 / 12 * (1 - t2 / 30 * (1 - t2 / 56 * (1 - t2 / 90)))),
                  (1 - jnp.cos(t)) / s2)
    K = hat(v)
    return jnp.eye(3) + a * K + b * (K @ K)


def rot_z(angle):
    """The rotation by ``angle`` [rad] about ``e_z`` (3, 3)."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    o, i = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.array([[c, -s, o], [s, c, o], [o, o, i]])


def quat_to_matrix(q):
    """The rotation matrix (3, 3) of a quaternion ``q = (w, x, y, z)``, normalised first."""
    q = q / jnp.sqrt(q @ q)
    w, x, y, z = q[0], q[1], q[2], q[3]
    return jnp.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def quat_rate(q, omega):
    """``dq/dt = (0, omega) q / 2`` for the angular velocity ``omega`` (3,) in the fixed
    frame (``dQ/dt = [omega]x Q``), quaternion product with ``q = (w, x, y, z)``."""
    w, v = q[0], q[1:]
    return 0.5 * jnp.concatenate([-(omega @ v)[None], w * omega + jnp.cross(omega, v)])


@functools.partial(jax.custom_jvp, nondiff_argnums=(0,))
def implicit_root(residual, x_c, p):
    """The root ``x_c`` of ``residual(x, p) = 0`` as a function of ``p``, differentiable to
    every order, forward and reverse, by the implicit-function theorem.

    ``x_c`` is a converged root found without derivatives (``stop_gradient``); the tangent
    ``x' = -(dR/dx)^-1 dR/dp p'`` is written in terms of this same function, so that its
    own derivatives (Hessians and higher) differentiate the Jacobian and the root inside it.
    ``residual`` must be a hashable callable (a module-level function); ``x`` is a vector.
    """
    return x_c


@implicit_root.defjvp
def _implicit_root_jvp(residual, primals, tangents):
    x_c, p = primals
    p_dot = tangents[1]
    x = implicit_root(residual, x_c, p)  # carries the higher-order tangents
    J = jax.jacfwd(residual, argnums=0)(x, p)
    r_dot = jax.jvp(lambda pp: residual(x, pp), (p,), (p_dot,))[1]
    return x, -jnp.linalg.solve(J, r_dot)


def quat_mul(a, b):
    """The quaternion product ``a b`` (the rotation ``b`` first, then ``a``)."""
    aw, av, bw, bv = a[0], a[1:], b[0], b[1:]
    return jnp.concatenate([(aw * bw - av @ bv)[None], aw * bv + bw * av + jnp.cross(av, bv)])


def quat_of_vector(v):
    """The unit quaternion of the rotation vector ``v`` (smooth at 0)."""
    t2 = v @ v
    small = t2 < _SMALL
    s2 = jnp.where(small, 1.0, t2)
    t = jnp.sqrt(s2)
    half_sinc = jnp.where(small, 0.5 * (1 - t2 / 24 * (1 - t2 / 80 * (1 - t2 / 168))),
                          jnp.sin(0.5 * t) / t)
    half_cos = jnp.where(small, 1 - t2 / 8 * (1 - t2 / 48 * (1 - t2 / 120)), jnp.cos(0.5 * t))
    return jnp.concatenate([half_cos[None], half_sinc * v])


def vee_asym(M):
    """``vee((M - M^T) / 2)``: the rotation vector of a rotation ``M`` near the identity
    (``sin|v| v/|v|``): zero exactly at ``M = I``, with the exact Jacobian there."""
    return 0.5 * jnp.stack([M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]])


#: expm: Taylor degree on the scaled matrix (||A / 2^s||_1 <= 1) and the most squarings
_EXPM_DEGREE = 18
_EXPM_MAX_SQUARINGS = 40


def expm(A):
    """``exp(A)`` of a small square matrix by scaling and squaring: a degree-18 Taylor
    polynomial of ``A / 2^s`` (``s`` the least with ``||A / 2^s||_1 <= 1``: truncation
    below ``1 / 19! = 8e-18`` relative), then ``s`` squarings in a fixed-length ``scan`` (the ones
    past ``s`` are skipped by ``where``). Cheaper to compile than
    ``jax.scipy.linalg.expm`` and differentiable to every order (``s`` is a constant of
    the derivatives)."""
    norm = jax.lax.stop_gradient(jnp.max(jnp.sum(jnp.abs(A), axis=0)))
    s = jnp.maximum(0.0, jnp.ceil(jnp.log2(jnp.maximum(norm, 1e-300))))
    s = jnp.minimum(s, _EXPM_MAX_SQUARINGS)
    X = A * (2.0 ** -s)
    eye = jnp.eye(A.shape[0], dtype=A.dtype)
    P = eye
    for k in range(_EXPM_DEGREE, 0, -1):  # Horner: I + X/1 (I + X/2 (I + ...))
        P = eye + (X @ P) / k

    def square(M, k):
        return jnp.where(k < s, M @ M, M), None

    return jax.lax.scan(square, P, jnp.arange(_EXPM_MAX_SQUARINGS, dtype=A.dtype))[0]
