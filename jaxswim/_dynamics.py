"""Equations of motion from the force and torque balance, eqs. (2)-(6) of the paper.

Generalised coordinates ``q = (x, y, theta, phi)``: ``(x, y)`` is the joint, ``theta`` the
cargo's orientation and ``phi`` the joint angle. The cargo centre is at
``(x, y) - r (cos theta, sin theta)`` and the tail centre at
``(x, y) + (l/2) (cos(theta+phi), sin(theta+phi))``; at rest the tail points along ``+x``.

The balance is written once, as a function :func:`balance` that is affine in ``qdot``;
``A(q)`` is its Jacobian in ``qdot`` (taken by autodiff, never typed in) and ``b(t, q)`` minus
its value at ``qdot = 0``. Rows are scaled by ``gamma / (2 pi mu)`` and signed as in eq. (6):

1-2. total force on the swimmer, negated;
3.   total torque about the joint, negated;
4.   torque about the joint on the cargo alone (drag) equals the spring torque ``-k phi``
     minus the torque of the field on the cargo.

The angle dynamics do not depend on ``(x, y)`` and form a closed 2-D system
``(theta, phi)' = f(theta, phi, psi)``; :func:`angle_rates` solves for it with a
structure-aware block elimination (two 2x2 solves by Cramer's rule), cheaper in large vmapped
batches than a generic 4x4 ``jnp.linalg.solve``.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from ._model import Swimmer


def psi(sw: Swimmer, t):
    """Field direction ``psi(t) = epsilon sin(omega t)`` [rad]."""
    return sw.epsilon * jnp.sin(sw.omega * t)


def _kinematics(sw: Swimmer, q, qdot):
    """Velocities of the cargo and tail centres, angular velocities, lever arms, tail axes."""
    _, _, th, ph = q
    xd, yd, thd, phd = qdot
    c, s = jnp.cos(th), jnp.sin(th)
    ct, st = jnp.cos(th + ph), jnp.sin(th + ph)
    r, l = sw.r, sw.l
    r_r = jnp.stack([-r * c, -r * s])  # joint -> cargo centre
    r_l = jnp.stack([0.5 * l * ct, 0.5 * l * st])  # joint -> tail centre
    w_r = thd
    w_l = thd + phd
    v_r = jnp.stack([xd, yd]) + w_r * jnp.stack([-r_r[1], r_r[0]])
    v_l = jnp.stack([xd, yd]) + w_l * jnp.stack([-r_l[1], r_l[0]])
    t_hat = jnp.stack([ct, st])
    n_hat = jnp.stack([-st, ct])
    return r_r, r_l, v_r, v_l, w_r, w_l, t_hat, n_hat


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def drag(sw: Swimmer, q, qdot):
    """Viscous forces and torques (eqs. 3-4) on the tail and cargo.

    **Returns:** ``(f_l, M_l, f_r, M_r, v_l, w_l, v_r, w_r, r_l, r_r)``.
    """
    r_r, r_l, v_r, v_l, w_r, w_l, t_hat, n_hat = _kinematics(sw, q, qdot)
    c_t = 2 * math.pi * sw.mu / sw.gamma
    c_n = 2 * c_t
    f_l = -c_t * sw.l * jnp.dot(v_l, t_hat) * t_hat - c_n * sw.l * jnp.dot(v_l, n_hat) * n_hat
    M_l = -c_n * sw.l**3 / 12 * w_l
    f_r = -6 * math.pi * sw.mu * sw.r * v_r
    M_r = -8 * math.pi * sw.mu * sw.r**3 * w_r
    return f_l, M_l, f_r, M_r, v_l, w_l, v_r, w_r, r_l, r_r


def magnetic_torques(sw: Swimmer, q, psi_t):
    """Field torques about z on the tail and on the cargo (eq. 2 and case iii) [N m]."""
    _, _, th, ph = q
    M_tail = sw.h_tail * sw.B0 * jnp.sin(psi_t - th - ph)
    M_head = sw.h_head * sw.B0 * jnp.sin(psi_t - th)
    return M_tail, M_head


def balance(sw: Swimmer, q, qdot, psi_t):
    """Residual ``G = A(q) qdot - b`` of the four balance equations (5), scaled as eq. (6).

    Affine in ``qdot``; zero on solutions. Shape ``(4,)``.
    """
    f_l, M_l, f_r, M_r, *_, r_l, r_r = drag(sw, q, qdot)
    M_tail, M_head = magnetic_torques(sw, q, psi_t)
    spring = -sw.k * q[3]  # tau = -k phi
    force = f_l + f_r
    torque_total = M_r + M_tail + M_head + M_l + _cross(r_l, f_l) + _cross(r_r, f_r)
    torque_cargo = M_r + _cross(r_r, f_r) - spring + M_head
    scale = sw.gamma / (2 * math.pi * sw.mu)
    return scale * jnp.stack([-force[0], -force[1], -torque_total, torque_cargo])


def assemble(sw: Swimmer, q, psi_t):
    """``A(q)`` (4x4) and ``b`` (4,) of eq. (6), from the force balance by autodiff."""
    q = jnp.asarray(q, dtype=jnp.float64)
    zero = jnp.zeros(4, dtype=q.dtype)
    G = lambda qd: balance(sw, q, qd, psi_t)  # noqa: E731
    return jax.jacfwd(G)(zero), -G(zero)


def _solve2(M, v):
    """Solve a 2x2 system by Cramer's rule. ``M`` (2,2), ``v`` (2,) or (2,k)."""
    det = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    inv = jnp.stack([jnp.stack([M[1, 1], -M[0, 1]]), jnp.stack([-M[1, 0], M[0, 0]])]) / det
    return inv @ v


def solve_rates(A, b):
    """Solve ``A qdot = b`` by block elimination of the translational rows.

    ``A = [[P, Q], [R, S]]`` with ``P`` the 2x2 translational drag block (positive definite):
    ``(S - R P^-1 Q) adot = b_a - R P^-1 b_x`` and ``xdot = P^-1 (b_x - Q adot)``.
    Returns ``qdot`` (4,).
    """
    P, Q, R, S = A[:2, :2], A[:2, 2:], A[2:, :2], A[2:, 2:]
    bx, ba = b[:2], b[2:]
    PinvQ = _solve2(P, Q)
    Pinvb = _solve2(P, bx)
    adot = _solve2(S - R @ PinvQ, ba - R @ Pinvb)
    xdot = Pinvb - PinvQ @ adot
    return jnp.concatenate([xdot, adot])


def rates(sw: Swimmer, q, psi_t):
    """``qdot`` (4,) at state ``q`` (4,) and field direction ``psi_t``."""
    A, b = assemble(sw, q, psi_t)
    return solve_rates(A, b)


def rates_given_angle_rates(sw: Swimmer, a, adot, psi_t):
    """Full ``qdot`` (4,) when the angle rates ``adot`` (2,) are known (translation from the
    force rows of eq. 6: ``P xdot = b_x - Q adot``). Used where ``adot`` is available more
    accurately than from the torque rows (the spectral derivative on a periodic orbit)."""
    q = jnp.concatenate([jnp.zeros(2, dtype=jnp.float64), jnp.asarray(a, jnp.float64)])
    A, b = assemble(sw, q, psi_t)
    xdot = _solve2(A[:2, :2], b[:2] - A[:2, 2:] @ adot)
    return jnp.concatenate([xdot, adot])


def angle_rates(sw: Swimmer, a, psi_t):
    """``(theta, phi)'`` (2,) of the closed angle dynamics; ``a = (theta, phi)``."""
    q = jnp.concatenate([jnp.zeros(2, dtype=jnp.float64), jnp.asarray(a, jnp.float64)])
    return rates(sw, q, psi_t)[2:]


def magnetic_power(sw: Swimmer, q, qdot, psi_t):
    """Power delivered by the field, ``M_tail (theta+phi)' + M_head theta'`` (eq. 14)."""
    M_tail, M_head = magnetic_torques(sw, q, psi_t)
    return M_tail * (qdot[2] + qdot[3]) + M_head * qdot[2]


def dissipation(sw: Swimmer, q, qdot):
    """Rate of viscous dissipation, ``-(f_l.v_l + M_l w_l + f_r.v_r + M_r w_r)`` (>= 0)."""
    f_l, M_l, f_r, M_r, v_l, w_l, v_r, w_r, *_ = drag(sw, q, qdot)
    return -(jnp.dot(f_l, v_l) + M_l * w_l + jnp.dot(f_r, v_r) + M_r * w_r)


def vector_field(t, y, sw: Swimmer):
    """diffrax vector field of the augmented state ``y = (x, y, theta, phi, W, E)``.

    ``W`` is the work done by the field and ``E`` the energy dissipated by viscosity since
    ``t0``. Pure, jit/vmap/grad-able; ``sw`` travels as ``args``.
    """
    q = y[:4]
    p = psi(sw, t)
    qdot = rates(sw, q, p)
    return jnp.concatenate([
        qdot,
        jnp.stack([magnetic_power(sw, q, qdot, p), dissipation(sw, q, qdot)]),
    ])
