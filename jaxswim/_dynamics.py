"""Equations of motion of the chain from its force and torque balance (``docs/theory/chain.md``).

Generalised coordinates ``q = (x, y, theta, phi_1 .. phi_N)`` (``N + 3``): ``(x, y)`` is
joint 0 (where link 1 meets the cargo's surface), ``theta`` the cargo's orientation and
``phi_j`` the relative angle at joint ``j - 1``. The absolute angle of link ``j`` is
``beta_j = theta + phi_1 + .. + phi_j``; at rest every link points along ``+x``.

The balance is written once, as :func:`balance`, affine in ``qdot``; ``A(q)`` is its Jacobian
in ``qdot`` (autodiff, never typed in) and ``b(t, q)`` minus its value at ``qdot = 0``. Rows,
scaled by ``gamma / (2 pi mu)`` and signed as eq. (6) of the paper for ``N = 1``:

1-2.        total force on the swimmer, negated;
3.          total torque about joint 0, negated;
4..N+3.     for each joint ``j = 0..N-1``: torque about joint ``j`` on everything in front of
            it (the cargo and links ``1..j``), drag and field, plus the spring torque
            ``k_j phi_{j+1}`` it receives from the body behind (zero: the joint's balance).

Without a cargo (``r = 0``, which requires ``h_head = 0``) joint 0 joins link 1 to a massless,
drag-free point: its spring holds ``phi_1`` at 0 at once, so row 4 becomes ``phi_1' = 0``
(``docs/theory/chain.md``, "No cargo").

The angle dynamics do not depend on ``(x, y)`` and form a closed system
``a' = f(a, psi)`` with ``a = (theta, phi_1..phi_N)``; :func:`solve_rates` eliminates the
translational rows first (a 2x2 solve by Cramer's rule) and solves the ``(N+1)``-square
Schur complement (Cramer's rule again for ``N = 1``, LU otherwise).

Every public function takes a :class:`~jaxswim.Chain` or a :class:`~jaxswim.Swimmer` (its
``N = 1`` preset).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from . import _config
from ._chain import Chain, as_chain
from ._drive import shape_values
from ._hydro import bead_drag, tabulated_drag
from ._linalg import solve2
from ._wall import slender_log_factor, sphere_wall_factors


def drive_value(model, s):
    """The drive at shape value ``s = epsilon w(tau)``: the field direction ``psi = s`` [rad]
    (scalar: the sinusoid and the ``"direction"`` actuation), or the field vector
    ``(B_x, B_y) / B0 = (1, s)`` (shape ``(2,)``: the ``"coils"`` actuation)."""
    w = as_chain(model).waveform
    if w is None or w.actuation == "direction":
        return s
    return jnp.stack([jnp.ones_like(s), s], axis=-1)


def drive(model, tau):
    """The drive at phase ``tau = omega t`` (:func:`drive_value` of ``epsilon w(tau)``;
    ``epsilon sin(tau)`` without a waveform). ``tau`` scalar or (n,): a value per phase."""
    ch = as_chain(model)
    w = ch.waveform
    s = ch.epsilon * (jnp.sin(tau) if w is None else shape_values(w.a, w.b, tau))
    return drive_value(ch, s)


@_config.x64_only
def psi(model, t):
    """The drive at time ``t``: the field direction ``psi(t) = epsilon sin(omega t)`` [rad]
    of the sinusoid, or the waveform's drive (:func:`drive`)."""
    return drive(model, model.omega * t)


def _torque_factor(psi_t, beta):
    """``(B / B0) x e(beta)`` along z, the field torque per unit ``h B0`` on a moment along
    the direction ``beta``: ``sin(psi - beta)`` for a direction ``psi``, or
    ``b_y cos(beta) - b_x sin(beta)`` for a field vector ``(b_x, b_y)``."""
    if jnp.ndim(psi_t) == 0:
        return jnp.sin(psi_t - beta)
    return psi_t[1] * jnp.cos(beta) - psi_t[0] * jnp.sin(beta)


#: the signs of ``e_z x a = (-a_y, a_x)`` on the reversed components ``(a_y, a_x)``. The
#: 2-vector products are written with a reversal (one operation each) rather than component
#: by component: the component slices and their transposes (pads) made a tenth of the
#: program under the leading order's nested derivatives, and every equation costs tracing
#: and compiling time (docs/benchmarks.md, "Start-up"); a reversal fuses like the slices, so
#: the compiled loops run as fast (a product with a 2x2 matrix did not: 26% slower)
_PERP_SIGN = np.array([-1.0, 1.0])


def _cross(a, b):
    """z-component of ``a x b = a . (-e_z x b)`` for 2-vectors along the last axis."""
    return -jnp.sum(a * _perp(b), axis=-1)


def _perp(a):
    """``e_z x a`` (rotation by +90 degrees) along the last axis."""
    return jnp.flip(a, axis=-1) * _PERP_SIGN


def _cumsum(x):
    """Cumulative sum along the first (link) axis (the identity for ``N = 1``, which XLA would
    otherwise lower to a reduce-window)."""
    return x if x.shape[0] == 1 else jnp.cumsum(x, axis=0)


def _sum(x):
    """Sum along the first (link) axis (an index for ``N = 1``: no reduction op)."""
    return x[0] if x.shape[0] == 1 else jnp.sum(x, axis=0)


def _exclusive_cumsum(x):
    """``sum_{i<j} x_i`` along the first axis (zero for ``N = 1``)."""
    return jnp.zeros_like(x) if x.shape[0] == 1 else jnp.cumsum(x, axis=0) - x


class _Bodies:
    """Kinematics and drag of every body at ``(q, qdot)`` (arrays over links first)."""

    def __init__(self, ch: Chain, q, qdot):
        th, phi = q[2], q[3:]
        xd, thd, phid = qdot[:2], qdot[2], qdot[3:]
        beta = th + _cumsum(phi)  # absolute link angles (N,)
        betad = thd + _cumsum(phid)
        t_hat = jnp.stack([jnp.cos(beta), jnp.sin(beta)], axis=-1)  # (N, 2)
        n_hat = _perp(t_hat)
        seg = ch.l[:, None] * t_hat
        start = _exclusive_cumsum(seg)  # link starts relative to joint 0 (N, 2)
        centre = start + 0.5 * seg
        dseg = ch.l[:, None] * betad[:, None] * n_hat  # d/dt of each segment
        v = xd + _exclusive_cumsum(dseg) + 0.5 * dseg  # centre velocities (N, 2)
        # cargo
        e = jnp.stack([jnp.cos(th), jnp.sin(th)])
        self.r_c = -ch.r * e  # joint 0 -> cargo centre
        self.v_c = xd + thd * _perp(self.r_c)
        if ch.hydrodynamics.kind == "rft":
            wall = getattr(ch, "wall", None)
            # a wall under the stroke plane (jaxswim/_wall.py): Katz & Blake's log factor for
            # the links, Swan & Brady's sphere held parallel to it for the cargo; without
            # one (None) nothing is added to the program
            gamma = ch.gamma if wall is None else slender_log_factor(
                ch.gamma, jnp.sum(ch.l), wall)
            c_t = 2 * math.pi * ch.mu / gamma
            c_n = 2 * c_t
            vt = jnp.sum(v * t_hat, axis=-1)
            vn = jnp.sum(v * n_hat, axis=-1)
            self.f = -(c_t * ch.l * vt)[:, None] * t_hat - (c_n * ch.l * vn)[:, None] * n_hat
            self.M = -c_n * ch.l**3 / 12 * betad
            self.f_c = -6 * math.pi * ch.mu * ch.r * self.v_c
            self.M_c = -8 * math.pi * ch.mu * ch.r**3 * thd
            if wall is not None:
                k_t, k_r = sphere_wall_factors(wall, ch.r)
                self.f_c = k_t * self.f_c
                self.M_c = k_r * self.M_c
        elif getattr(ch, "drag_table", None) is not None:  # tabulated (jaxswim/_hydro.py)
            self.f, self.M, self.f_c, self.M_c = tabulated_drag(
                ch.drag_table, ch, th, phi[0], self.v_c, thd, v, betad)
        else:  # the bead model (jaxswim/_hydro.py)
            self.f, self.M, self.f_c, self.M_c = bead_drag(
                ch, ch.hydrodynamics, start, t_hat, n_hat, centre, betad, xd, self.r_c,
                self.v_c, thd)
        self.beta, self.betad, self.v, self.start, self.centre = beta, betad, v, start, centre
        self.th, self.thd = th, thd


@_config.x64_only
def magnetic_torques(model, q, psi_t):
    """Field torques about z: ``(on each link (N,), on the cargo)`` [N m]. ``psi_t``: the
    drive value (:func:`drive`): a field direction [rad] or a field vector (2,) [B0]."""
    ch = as_chain(model)
    beta = q[2] + _cumsum(q[3:])
    return (ch.h * ch.B0 * _torque_factor(psi_t, beta),
            ch.h_head * ch.B0 * _torque_factor(psi_t, q[2]))


@_config.x64_only
def balance(model, q, qdot, psi_t):
    """Residual ``G = A(q) qdot - b`` of the ``N + 3`` balance equations (see the module
    docstring). Affine in ``qdot``; zero on solutions.

    **Arguments:**

    - ``model``: a :class:`~jaxswim.Chain` or :class:`~jaxswim.Swimmer` (one design).
    - ``q``: the state ``(x, y, theta, phi_1..phi_N)`` ([length], then [rad]), shape (N+3,).
    - ``qdot``: its rate ``dq/dt`` ([length / time], then [rad / time]), shape (N+3,).
    - ``psi_t``: the drive value (:func:`drive`): the field direction [rad] (a scalar), or
      for the ``"coils"`` actuation the field vector ``(B_x, B_y) / B0``, shape (2,).

    **Returns:** ``G``, shape ``(N + 3,)``: the forces and torques of the module docstring's
    rows, negated as there and scaled by ``gamma / (2 pi mu)``.
    """
    ch = as_chain(model)
    B = _Bodies(ch, q, qdot)
    M_mag, M_head = magnetic_torques(ch, q, psi_t)
    force = B.f_c + _sum(B.f)
    link_torque = B.M + M_mag + _cross(B.centre, B.f)  # about joint 0, per link
    cargo_torque = B.M_c + M_head + _cross(B.r_c, B.f_c)
    total = cargo_torque + _sum(link_torque)
    # torque about joint j (at start[j]) on the cargo and links 1..j
    front_f = B.f_c + _exclusive_cumsum(B.f)
    front = cargo_torque + _exclusive_cumsum(link_torque) - _cross(B.start, front_f)
    joints = front + ch.k * q[3:]
    # no cargo: joint 0's spring holds phi_1 = 0 (module docstring); scaled like the others
    joints = joints.at[0].set(jnp.where(ch.r > 0, joints[0], qdot[3] * ch.l[0] ** 3))
    scale = ch.gamma / (2 * math.pi * ch.mu)
    return scale * jnp.concatenate([-force, -total[None], joints])


@_config.x64_only
def assemble(model, q, psi_t):
    """``A(q)`` (N+3, N+3) and ``b`` (N+3,), from the force balance by autodiff.

    ``A`` is the Jacobian of :func:`balance` in ``qdot`` and ``b`` minus its value at
    ``qdot = 0``, so that the rates solve ``A qdot = b``.

    **Arguments:**

    - ``model``: a :class:`~jaxswim.Chain` or :class:`~jaxswim.Swimmer` (one design).
    - ``q``: the state ``(x, y, theta, phi_1..phi_N)`` ([length], then [rad]), shape (N+3,).
    - ``psi_t``: the drive value (:func:`drive`): the field direction [rad] (a scalar), or
      for the ``"coils"`` actuation the field vector ``(B_x, B_y) / B0``, shape (2,).

    **Returns:** ``(A, b)``: ``A`` shape (N+3, N+3), ``b`` shape (N+3,) (the balance's
    scaling, ``gamma / (2 pi mu)``).
    """
    ch = as_chain(model)
    q = jnp.asarray(q, dtype=jnp.float64)
    zero = jnp.zeros(q.shape, dtype=q.dtype)
    G = lambda qd: balance(ch, q, qd, psi_t)  # noqa: E731
    return jax.jacfwd(G)(zero), -G(zero)


def factor_rates(A):
    """What :func:`solve_factored` needs from ``A`` (N+3, N+3): the translational rows are
    eliminated first (``A = [[P, Q], [R, S]]``, ``P`` the 2x2 translational drag block, positive
    definite, by Cramer's rule), leaving the ``(N+1)``-square Schur complement
    ``S - R P^-1 Q``; for ``N = 1`` (the paper's swimmer) its inverse by Cramer's rule."""
    P, Q, R, S = A[:2, :2], A[:2, 2:], A[2:, :2], A[2:, 2:]
    Pinv = solve2(P, jnp.eye(2, dtype=A.dtype))
    PinvQ = Pinv @ Q
    schur = S - R @ PinvQ
    return Pinv, PinvQ, R, (solve2(schur, jnp.eye(2, dtype=A.dtype)) if schur.shape[0] == 2
                            else schur)


def solve_factored(factors, b):
    """Solve ``A qdot = b`` from :func:`factor_rates`'s output; ``b`` (N+3,) or (N+3, k). The
    Schur system is solved by Cramer's rule for ``N = 1`` and by LU (LAPACK) otherwise."""
    Pinv, PinvQ, R, schur = factors
    Pinvb = Pinv @ b[:2]
    rhs = b[2:] - R @ Pinvb
    adot = schur @ rhs if schur.shape[0] == 2 else jnp.linalg.solve(schur, rhs)
    xdot = Pinvb - PinvQ @ adot
    return jnp.concatenate([xdot, adot])


def solve_rates(A, b):
    """Solve ``A qdot = b`` (N+3,) by block elimination of the translational rows
    (:func:`factor_rates`). Returns ``qdot`` (N+3,)."""
    return solve_factored(factor_rates(A), b)


@_config.x64_only
def rates(model, q, psi_t):
    """``qdot`` (N+3,) at state ``q`` (N+3,) and field direction ``psi_t``.

    Solves the balance ``A(q) qdot = b`` (:func:`assemble`) by block elimination of the
    translational rows.

    **Arguments:**

    - ``model``: a :class:`~jaxswim.Chain` or :class:`~jaxswim.Swimmer` (one design).
    - ``q``: the state ``(x, y, theta, phi_1..phi_N)`` ([length], then [rad]), shape (N+3,).
    - ``psi_t``: the drive value (:func:`drive`): the field direction [rad] (a scalar), or
      for the ``"coils"`` actuation the field vector ``(B_x, B_y) / B0``, shape (2,).

    **Returns:** ``qdot = (x', y', theta', phi_1'..phi_N')`` ([length / time], then
    [rad / time]), shape (N+3,).
    """
    A, b = assemble(model, q, psi_t)
    return solve_rates(A, b)


@_config.x64_only
def angle_rates_and_jacobian(model, a, psi_t):
    """``f(a, psi)`` (N+1,) of the angle dynamics and ``df/da`` (N+1, N+1).

    The balance ``G(q, qdot) = A(q) qdot - b(q)`` is affine in ``qdot``, so at the solution
    ``dqdot/da = -A^-1 dG/da`` with ``qdot`` held: one forward pass of the balance per angle
    and one solve with ``N + 1`` right-hand sides, instead of differentiating the solve.
    """
    ch = as_chain(model)
    q = _state(a)
    A, b = assemble(ch, q, psi_t)
    factors = factor_rates(A)
    qdot = solve_factored(factors, b)
    G_a = jax.jacfwd(lambda aa: balance(ch, _state(aa), qdot, psi_t))(q[2:])  # (N+3, d)
    dq = -solve_factored(factors, G_a)
    return qdot[2:], dq[2:]


def _state(a):
    a = jnp.asarray(a, jnp.float64)
    return jnp.concatenate([jnp.zeros(2, dtype=a.dtype), a])


@_config.x64_only
def rates_given_angle_rates(model, a, adot, psi_t, *, with_solved: bool = False):
    """Full ``qdot`` (N+3,) when the angle rates ``adot`` (N+1,) are known (translation from
    the force rows: ``P xdot = b_x - Q adot``). Used where ``adot`` is available more
    accurately than from the torque rows (the spectral derivative on a periodic orbit).
    ``with_solved``: also return ``x'`` from the full solve of the rates with the same
    ``A, b`` (an evaluation that rounds differently, for error estimates)."""
    A, b = assemble(model, _state(a), psi_t)
    xdot = solve2(A[:2, :2], b[:2] - A[:2, 2:] @ adot)
    qdot = jnp.concatenate([xdot, adot])
    return (qdot, solve_rates(A, b)[0]) if with_solved else qdot


@_config.x64_only
def angle_rates(model, a, psi_t):
    """``(theta, phi_1..phi_N)'`` (N+1,) of the closed angle dynamics at angles ``a``.

    The right-hand side ``f(a, psi)`` of ``a' = f(a, psi)``, which does not depend on
    ``(x, y)``.

    **Arguments:**

    - ``model``: a :class:`~jaxswim.Chain` or :class:`~jaxswim.Swimmer` (one design).
    - ``a``: the angles ``(theta, phi_1..phi_N)`` [rad], shape (N+1,).
    - ``psi_t``: the drive value (:func:`drive`): the field direction [rad] (a scalar), or
      for the ``"coils"`` actuation the field vector ``(B_x, B_y) / B0``, shape (2,).

    **Returns:** the angle rates [rad / time], shape (N+1,).
    """
    return rates(model, _state(a), psi_t)[2:]


@_config.x64_only
def magnetic_power(model, q, qdot, psi_t):
    """Power delivered by the field, ``sum_j M_j beta_j' + M_head theta'``.

    ``M_j`` and ``M_head`` are the field's torques on link ``j`` and on the cargo, and
    ``beta_j = theta + phi_1 + .. + phi_j`` the absolute link angles.

    **Arguments:**

    - ``model``: a :class:`~jaxswim.Chain` or :class:`~jaxswim.Swimmer` (one design).
    - ``q``: the state ``(x, y, theta, phi_1..phi_N)`` ([length], then [rad]), shape (N+3,).
    - ``qdot``: its rate ``dq/dt`` ([length / time], then [rad / time]), shape (N+3,).
    - ``psi_t``: the drive value (:func:`drive`): the field direction [rad] (a scalar), or
      for the ``"coils"`` actuation the field vector ``(B_x, B_y) / B0``, shape (2,).

    **Returns:** the power [energy / time], a scalar.
    """
    M_mag, M_head = magnetic_torques(model, q, psi_t)
    betad = qdot[2] + _cumsum(qdot[3:])
    return jnp.sum(M_mag * betad) + M_head * qdot[2]


@_config.x64_only
def dissipation(model, q, qdot):
    """Rate of viscous dissipation, ``-sum over bodies (f . v + M w)`` (>= 0).

    ``f``, ``M`` are the drag force and torque on each body (the links and the cargo) and
    ``v``, ``w`` its velocity and angular velocity, in the model's drag model.

    **Arguments:**

    - ``model``: a :class:`~jaxswim.Chain` or :class:`~jaxswim.Swimmer` (one design).
    - ``q``: the state ``(x, y, theta, phi_1..phi_N)`` ([length], then [rad]), shape (N+3,).
    - ``qdot``: its rate ``dq/dt`` ([length / time], then [rad / time]), shape (N+3,).

    **Returns:** the dissipated power [energy / time], a scalar ``>= 0``.
    """
    B = _Bodies(as_chain(model), q, qdot)
    return -(jnp.sum(B.f * B.v) + jnp.sum(B.M * B.betad) + jnp.dot(B.f_c, B.v_c)
             + B.M_c * B.thd)


@_config.x64_only
def elastic_power(model, q, qdot):
    """Rate of change of the springs' energy, ``sum_j k_j phi_j phi_j'``.

    **Arguments:**

    - ``model``: a :class:`~jaxswim.Chain` or :class:`~jaxswim.Swimmer` (one design).
    - ``q``: the state ``(x, y, theta, phi_1..phi_N)`` ([length], then [rad]), shape (N+3,).
    - ``qdot``: its rate ``dq/dt`` ([length / time], then [rad / time]), shape (N+3,).

    **Returns:** the power [energy / time], a scalar.
    """
    ch = as_chain(model)
    return jnp.sum(ch.k * q[3:] * qdot[3:])


@_config.x64_only
def vector_field(t, y, model):
    """diffrax vector field of the augmented state ``y = (q, W, E)`` (N+5,).

    ``W`` is the work done by the field and ``E`` the energy dissipated by viscosity since
    ``t0``. Pure, jit/vmap/grad-able; the model travels as ``args``, e.g.
    ``diffrax.diffeqsolve(diffrax.ODETerm(vector_field), ..., args=model)``.

    **Arguments:**

    - ``t``: time [time]; the drive is ``psi(t)`` (:func:`psi`).
    - ``y``: the augmented state ``(x, y, theta, phi_1..phi_N, W, E)`` ([length], [rad],
      then [energy]), shape (N+5,).
    - ``model``: a :class:`~jaxswim.Chain` or :class:`~jaxswim.Swimmer` (one design), its
      drive included.

    **Returns:** ``dy/dt = (qdot, P_field, P_dissipation)``, shape (N+5,):
    :func:`rates`, :func:`magnetic_power` and :func:`dissipation` at ``(t, q)``.
    """
    ch = as_chain(model)
    q = y[:-2]
    p = psi(ch, t)
    qdot = rates(ch, q, p)
    return jnp.concatenate([
        qdot,
        jnp.stack([magnetic_power(ch, q, qdot, p), dissipation(ch, q, qdot)]),
    ])


@_config.x64_only
def bodies(model, q):
    """Positions for drawing: ``(cargo centre (2,), link start points (N+1, 2))`` at ``q``,
    in the lab frame (joint 0 at ``q[:2]``).

    **Arguments:**

    - ``model``: a :class:`~jaxswim.Chain` or :class:`~jaxswim.Swimmer` (one design).
    - ``q``: the state ``(x, y, theta, phi_1..phi_N)`` ([length], then [rad]), shape (N+3,).

    **Returns:** ``(centre, points)`` [length]: the cargo's centre, shape (2,), and the
    joints ``0..N-1`` followed by the tail's free end, shape (N+1, 2).
    """
    ch = as_chain(model)
    B = _Bodies(ch, q, jnp.zeros_like(q))
    ends = jnp.concatenate([B.start, B.start[-1:] + ch.l[-1] * jnp.stack(
        [jnp.cos(B.beta[-1]), jnp.sin(B.beta[-1])])[None]], axis=0)
    return q[:2] + B.r_c, q[:2] + ends
