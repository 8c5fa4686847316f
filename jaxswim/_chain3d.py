"""The chain in space: the cargo and its ``N`` links as rigid bodies with orientations in
SO(3), joined by rotational springs, under a field in space (``docs/theory/helix.md``, "The
chain in space").

A :class:`~jaxswim.Chain` (RFT drag) is read as a spatial body: link ``j`` is a straight
slender rod along its body ``x`` axis, magnetised along it (``h_j``); the cargo's head moment
``h_head`` is along the cargo's ``x`` axis; the spring at joint ``j`` acts on the relative
rotation of the two bodies it joins, with bending stiffness ``k_j`` about the two axes
normal to the front body's axis and twist stiffness ``twist * k_j`` about it. A link's spin
about its own axis has the rotational drag ``axial_drag * c_n l^3 / 12`` (a stand-in: RFT
gives none; any positive value is exact for motions without spin, the planar ones among
them; equal to the bending drag by default, so that the twist is no stiffer than the bend).

State: joint 0's position ``x`` (3,) and the unit quaternions of the cargo and of every link
(``(N + 1, 4)``, body to lab). The twists solve the ``3 N + 6`` balance equations (the planar
chain's rows, each now a 3-vector): total force, total torque about joint 0, and for every
joint the torque about it on the bodies in front plus the spring's. With every moment, the
field and the state in the x-y plane, the motion stays in the plane and equals the planar
engine's (``tests/test_chain3d.py`` holds the rates to round-off).
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import _config
from ._chain import Chain, as_chain
from ._dynamics import drive
from ._so3 import quat_rate, quat_to_matrix


def _no_wall(ch):
    """The functions of the chain in space without a wall refuse a finite ``Chain.wall``."""
    w = getattr(ch, "wall", None)
    if w is not None and not isinstance(w, jax.core.Tracer) and np.any(np.isfinite(
            np.asarray(w))):
        raise ValueError("this function of the chain in space has no wall yet "
                         "(simulate_in_space, periodic_orbit_in_space and wall_drift_in_space "
                         f"have it); got wall={float(np.max(np.asarray(w)))!r}")


def _log_rotation(R):
    """The rotation vector of a rotation matrix (angle below pi), smooth at the identity."""
    c = jnp.clip(0.5 * (jnp.trace(R) - 1.0), -1.0, 1.0)
    v = 0.5 * jnp.stack([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s2 = v @ v  # sin^2 of the angle
    small = s2 < 1e-6
    s = jnp.sqrt(jnp.where(small, 1.0, s2))
    angle = jnp.arctan2(s, c)
    # angle / sin(angle), with its series near 0
    factor = jnp.where(small, 1.0 + s2 / 6.0 + 3.0 * s2**2 / 40.0, angle / s)
    return factor * v


def _spring_torque(rel, stiff):
    """The torque (front body's frame) of a spring of energy ``rel . (stiff * rel) / 2`` on
    the rotation vector ``rel`` of the back body relative to the front one: ``J_l^-T(rel)
    (stiff * rel)``, ``J_l`` the left Jacobian of SO(3), so that the springs do no net work
    over a closed motion (``docs/theory/helix.md``, "The chain in space"). With ``stiff *
    rel`` parallel to ``rel`` (an isotropic spring, or every rotation about one axis: the
    planar chain) it is ``stiff * rel``."""
    K = stiff * rel
    t2 = rel @ rel
    small = t2 < 1e-3
    s2 = jnp.where(small, 1.0, t2)
    t = jnp.sqrt(s2)
    # (1 / t^2 - (1 + cos t) / (2 t sin t)), with its series near 0
    c = jnp.where(small, 1 / 12 + t2 / 720 + t2**2 / 30240,
                  1 / s2 - (1 + jnp.cos(t)) / (2 * t * jnp.sin(t)))
    a = jnp.cross(rel, K)
    return K + 0.5 * a + c * jnp.cross(rel, a)


def field_in_space(ch: Chain, t):
    """The drive in the lab frame at time ``t``: ``B0 (cos psi, sin psi, 0)`` for a field
    direction ``psi``, ``B0 (b_x, b_y, 0)`` for a coil field."""
    p = drive(ch, ch.omega * t)
    if jnp.ndim(p) == 0:
        return ch.B0 * jnp.stack([jnp.cos(p), jnp.sin(p), jnp.zeros_like(p)])
    return ch.B0 * jnp.stack([p[0], p[1], jnp.zeros_like(p[0])])


#: The joints' default twist stiffness relative to their bending stiffness: an isotropic
#: circular rod has ``GJ / EI = 1 / (1 + nu)``; with Poisson's ratio ``nu = 0.5``, ``2 / 3``.
TWIST_RATIO = 1.0 / (1.0 + 0.5)


def _before(x):
    """``sum_{i < j} x_i`` for every ``j`` (an exclusive prefix sum along axis 0), as a
    product with a strictly lower-triangular matrix: XLA's CPU ``cumsum`` is far slower on
    these short arrays."""
    n = x.shape[0]
    return jnp.tril(jnp.ones((n, n), x.dtype), -1) @ x


def _motion3d(ch: Chain, Qs, twist_rates, B, axial_drag, z0=0.0):
    """Every body's velocity, drag and magnetic torque at orientations ``Qs`` (N + 1, 3, 3)
    for the unknowns ``(U_0, W_c, W_1..W_N)``: a dict of the links' axes ``t`` (N, 3),
    joint positions ``start`` and centres ``centre`` from joint 0, centre velocities ``v``,
    drag forces ``f`` and drag torques ``M`` about their centres, magnetic torques ``T``;
    the cargo's centre ``r_c`` (from joint 0), ``v_c``, ``f_c``, ``M_c``, ``T_c``; and the
    angular velocities ``W`` (N + 1, 3), cargo first. Over a wall (``ch.wall`` not
    ``None``) joint 0 is at the height ``ch.wall + z0`` and the drag is the wall's
    (:func:`_wall_drag`)."""
    N = ch.l.shape[0]
    U0 = twist_rates[:3]
    W = twist_rates[3:].reshape(N + 1, 3)
    Qc, QL = Qs[0], Qs[1:]
    t_hat = QL[:, :, 0]  # link axes (N, 3)
    seg = ch.l[:, None] * t_hat
    start = _before(seg)  # joint j's position from joint 0 (N, 3)
    centre = start + 0.5 * seg
    dseg = ch.l[:, None] * jnp.cross(W[1:], t_hat)
    v = U0 + _before(dseg) + 0.5 * dseg
    r_c = -ch.r * Qc[:, 0]
    v_c = U0 + jnp.cross(W[0], r_c)
    Wt = jnp.sum(W[1:] * t_hat, axis=-1, keepdims=True)
    if getattr(ch, "wall", None) is None:
        c_t = 2 * math.pi * ch.mu / ch.gamma
        c_n = 2 * c_t
        vt = jnp.sum(v * t_hat, axis=-1, keepdims=True)
        f = -ch.l[:, None] * (c_t * vt * t_hat + c_n * (v - vt * t_hat))
        M = -(c_n * ch.l**3 / 12)[:, None] * (W[1:] - Wt * t_hat)
        c_spin = c_n
        f_c = -6 * math.pi * ch.mu * ch.r * v_c
        M_c = -8 * math.pi * ch.mu * ch.r**3 * W[0]
    else:
        f, M, c_spin, f_c, M_c = _wall_drag(ch, t_hat, centre, v, W, r_c, v_c, z0)
    spin_drag = axial_drag * c_spin * ch.l**3 / 12  # a stand-in: RFT has no axial torque
    M = M - spin_drag[:, None] * Wt * t_hat
    return dict(t=t_hat, start=start, centre=centre, v=v, f=f, M=M,
                T=ch.h[:, None] * jnp.cross(t_hat, B), r_c=r_c, v_c=v_c,
                f_c=f_c, M_c=M_c, T_c=ch.h_head * jnp.cross(Qc[:, 0], B), W=W)


#: Gauss-Legendre points on ``[-1/2, 1/2]`` and weights (summing to 1) for a link's drag
#: over a wall, where the drag per length varies with the height along the link.
_GAUSS_S, _GAUSS_W = (0.5 * p for p in np.polynomial.legendre.leggauss(8))


def _wall_drag(ch, t_hat, centre, v, W, r_c, v_c, z0):
    """The drag over the wall, with joint 0 at the height ``ch.wall + z0`` over it
    (``docs/theory/wall.md``, "The chain in space over the wall"): ``(f, M, each link's
    mean c_n (N,), f_c, M_c)``.

    A link's drag per length is resistive-force theory's, ``c_t (t t^T + 2 (I - t t^T))``,
    with the log factor of :func:`jaxswim._wall.slender_log_factor` at the local height
    ``h(s)`` (Gauss-Legendre along the link; exact, with the bulk's closed forms, for a link
    parallel to the wall). The cargo's resistance is the inverse of Swan & Brady's 6 x 6
    self-mobility at its centre's height, translation-rotation coupling included."""
    from ._wall import _swan_brady, slender_log_factor

    wall = jnp.asarray(ch.wall, jnp.float64)
    far = jnp.isinf(wall)
    base = jnp.where(far, 1.0, wall + z0)  # joint 0's height (no inf reaches an expression)
    L = jnp.sum(ch.l)
    l = ch.l[:, None]
    s = jnp.asarray(_GAUSS_S)[None, :] * l  # (N, G) [length]
    h = base + centre[:, 2:3] + s * t_hat[:, 2:3]
    ct = 2 * math.pi * ch.mu / slender_log_factor(ch.gamma, L, jnp.where(far, jnp.inf, h))
    wts = jnp.asarray(_GAUSS_W)[None, :] * l
    C0, C1, C2 = (jnp.sum(wts * ct * s**k, axis=1, keepdims=True) for k in range(3))
    wt = jnp.cross(W[1:], t_hat)  # the velocity along the link per unit s

    def resist(u):  # (t t^T + 2 (I - t t^T)) u, row by row
        return 2 * u - jnp.sum(u * t_hat, axis=-1, keepdims=True) * t_hat

    f = -resist(C0 * v + C1 * wt)
    # torque about the centre: int s t x f ds, and t x resist(u) = 2 t x u
    M = -2 * jnp.cross(t_hat, C1 * v + C2 * wt)
    c_n_mean = 2 * jnp.sum(ct * jnp.asarray(_GAUSS_W)[None, :], axis=1)
    # the cargo: Swan & Brady's mobility at x = h_c / r, inverted
    r = ch.r
    hc = base + r_c[2]
    x = jnp.where(far | (r <= 0), 2.0, hc / jnp.where(r > 0, r, 1.0))
    par, perp, rpar, rperp, cc = _swan_brady(x)
    zero = jnp.zeros_like(par)
    one = jnp.ones_like(par)
    par, perp, rpar, rperp, cc = (jnp.where(far, b, w) for w, b in zip(
        (par, perp, rpar, rperp, cc), (one, one, 0.75 * one, 0.75 * one, zero)))
    # dimensionless blocks: u = Mtt F + Mtr T (units 1 / (6 pi mu r), 1 / (6 pi mu r^2)), ...
    ez = jnp.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])  # [e_z]_x
    Mtt = jnp.diag(jnp.stack([par, par, perp]))
    Mrr = jnp.diag(jnp.stack([rpar, rpar, rperp]))
    Mrt = cc * ez  # omega = c e_z x F
    Mn = jnp.block([[Mtt, Mrt.T], [Mrt, Mrr]])
    Rn = jnp.linalg.inv(Mn)
    rs = jnp.where(r > 0, r, 1.0)
    scale = jnp.concatenate([jnp.ones(3), jnp.full(3, rs)])  # (u, r omega)
    FT = -6 * math.pi * ch.mu * rs * scale * (Rn @ (scale * jnp.concatenate([v_c, W[0]])))
    has = r > 0
    f_c = jnp.where(has, FT[:3], 0.0)
    M_c = jnp.where(has, FT[3:], 0.0)
    return f, M, c_n_mean, f_c, M_c


def power3d(ch: Chain, Qs, twist_rates, B, *, axial_drag=1.0, z0=0.0):
    """``(P, P_dissipation)``: the power of the field on the moments, ``sum T . W``, and the
    power the fluid dissipates, ``-sum (f . v + M . W)`` over the links and the cargo
    (exact for RFT on a rigid link: its force density is linear along it)."""
    m = _motion3d(ch, Qs, twist_rates, B, axial_drag, z0)
    W = m["W"]
    P = jnp.sum(m["T"] * W[1:]) + m["T_c"] @ W[0]
    P_diss = -(jnp.sum(m["f"] * m["v"]) + jnp.sum(m["M"] * W[1:]) + m["f_c"] @ m["v_c"]
               + m["M_c"] @ W[0])
    return P, P_diss


def balance3d(ch: Chain, Qs, twist_rates, B, *, twist=TWIST_RATIO, axial_drag=1.0, z0=0.0):
    """Residual (3N + 6,) of the balance at orientations ``Qs`` (N + 1, 3, 3) (cargo first)
    and unknowns ``twist_rates = (U_0, W_c, W_1..W_N)`` (3N + 6,) in the field ``B`` (3,):
    linear in the unknowns (the rows of :func:`jaxswim._dynamics.balance`, as 3-vectors,
    same scaling); ``z0``: joint 0's height over the reference plane ``z = 0`` (the wall,
    if any, is ``ch.wall`` below that plane)."""
    m = _motion3d(ch, Qs, twist_rates, B, axial_drag, z0)
    W, f, f_c, r_c, start = m["W"], m["f"], m["f_c"], m["r_c"], m["start"]
    link_torque = m["M"] + m["T"] + jnp.cross(m["centre"], f)
    cargo_torque = m["M_c"] + m["T_c"] + jnp.cross(r_c, f_c)
    force = f_c + jnp.sum(f, axis=0)
    total = cargo_torque + jnp.sum(link_torque, axis=0)
    front_f = f_c + _before(f)
    front = cargo_torque + _before(link_torque) - jnp.cross(start, front_f)
    # the spring at joint j on the front body (j: the cargo for j = 0, else link j): its
    # stiffness in the front body's frame (twist about its x axis), on the rotation vector of
    # the back link relative to it
    Qf, QL = Qs[:-1], Qs[1:]
    rel = jax.vmap(lambda a, b: _log_rotation(a.T @ b))(Qf, QL)  # front-body frame (N, 3)
    stiff = jnp.stack([twist * ch.k, ch.k, ch.k], axis=-1)
    spring = jnp.einsum("nij,nj->ni", Qf, jax.vmap(_spring_torque)(rel, stiff))
    joints = front + spring
    # no cargo: joint 0's spring holds link 1 to the cargo's orientation at once (as in the
    # planar engine: the cargo is a drag-free point, its rotation rate that of link 1)
    joints = joints.at[0].set(jnp.where(ch.r > 0, joints[0],
                                        (W[1] - W[0]) * ch.l[0] ** 3))
    scale = ch.gamma / (2 * math.pi * ch.mu)
    return scale * jnp.concatenate([-force, -total, joints.ravel()])


def twists3d(ch: Chain, Qs, B, *, twist=TWIST_RATIO, axial_drag=1.0, z0=0.0):
    """The unknowns ``(U_0, W_c, W_1..W_N)`` (3N + 6,) at orientations ``Qs`` (N+1, 3, 3) in
    the field ``B`` (3,): the balance is linear in them (its matrix by autodiff).

    Differentiated by the implicit-function theorem (``jax.custom_jvp``): a tangent costs
    one pass of the balance and a solve, not a derivative of its matrix; the rule is itself
    differentiable, so every order is exact. ``z0``: as in :func:`balance3d`."""
    return _twists(ch, Qs, B, twist, axial_drag, z0)


def _balance_matrix(ch, Qs, B, twist, axial_drag, z0):
    n = 3 * ch.l.shape[0] + 6
    zero = jnp.zeros(n, dtype=jnp.result_type(Qs.dtype, B.dtype, float))

    def bal(u):
        return balance3d(ch, Qs, u, B, twist=twist, axial_drag=axial_drag, z0=z0)

    return jax.jacfwd(bal)(zero), bal(zero)


@jax.custom_jvp
def _twists(ch, Qs, B, twist, axial_drag, z0):
    A, b0 = _balance_matrix(ch, Qs, B, twist, axial_drag, z0)
    return jnp.linalg.solve(A, -b0)


@_twists.defjvp
def _twists_jvp(primals, tangents):
    ch, Qs, B, twist, axial_drag, z0 = primals
    u = _twists(ch, Qs, B, twist, axial_drag, z0)
    A, _ = _balance_matrix(ch, Qs, B, twist, axial_drag, z0)
    _, r_dot = jax.jvp(lambda c, Q, b, tw, ad, z: balance3d(c, Q, u, b, twist=tw,
                                                             axial_drag=ad, z0=z),
                       primals, tangents)
    return u, -jnp.linalg.solve(A, r_dot)


def rates3d(t, y, args):
    """``(dy, (Qs, u, B))``: the rates of :func:`vector_field3d` with the orientations
    ``Qs`` (N + 1, 3, 3), the twists ``u`` (3 N + 6,) and the field ``B`` (3,) they came
    from (for quantities of the motion along a trajectory, such as the power). ``args``:
    ``(chain, field, twist, axial_drag)``, or with a fifth entry, a drift rate ``d``
    [length / time] subtracted from joint 0's height (:func:`height_offset`)."""
    ch, field, twist, axial_drag = args[:4]
    N = ch.l.shape[0]
    q = y[3:].reshape(N + 1, 4)
    Qs = jax.vmap(quat_to_matrix)(q)
    B = field_in_space(ch, t) if field is None else field.at(t)
    u = twists3d(ch, Qs, B, twist=twist, axial_drag=axial_drag, z0=height_offset(t, y, args))
    W = u[3:].reshape(N + 1, 3)
    lam = ch.omega if field is None else field.omega
    dq = jax.vmap(quat_rate)(q, W) + lam * (1 - jnp.sum(q * q, axis=1, keepdims=True)) * q
    return jnp.concatenate([u[:3], dq.ravel()]), (Qs, u, B)


def height_offset(t, y, args):
    """Joint 0's height over the reference plane that the drag sees: its ``z``, ``y[2]``,
    less ``d t`` when ``args`` has a fifth entry ``d`` (a drift subtracted, so that a
    swimmer drifting at ``d`` towards or away from a wall sees a periodic height: the
    orbits of :func:`jaxswim.periodic_orbit_in_space` over a wall)."""
    return y[2] - args[4] * t if len(args) > 4 else y[2]


@eqx.filter_jit  # traced once per model structure, however often diffrax calls it
def vector_field3d(t, y, args):
    """diffrax vector field of ``y = (x (3), quaternions (N + 1, 4) flattened)``; ``args``:
    ``(chain, field, twist, axial_drag)`` (``field``: ``None`` for the chain's own planar
    drive, or a :class:`~jaxswim.RotatingField`). The quaternions carry the pull
    ``lam (1 - |q|^2) q`` back onto the unit sphere (``lam``: the drive's ``omega``)."""
    return rates3d(t, y, args)[0]


def planar_state(ch: Chain, q):
    """The spatial state of the planar state ``q = (x, y, theta, phi_1..phi_N)``: joint 0 at
    ``(x, y, 0)`` and the bodies turned about ``e_z`` by their absolute angles."""
    beta = jnp.concatenate([q[2:3], q[2] + jnp.cumsum(q[3:])])
    quats = jnp.stack([jnp.cos(beta / 2), jnp.zeros_like(beta), jnp.zeros_like(beta),
                       jnp.sin(beta / 2)], axis=1)
    return jnp.concatenate([q[:2], jnp.zeros(1), quats.ravel()])


def simulate3d(model, t1, *, field=None, y0=None, ts=None, twist=TWIST_RATIO,
               axial_drag=1.0, rtol=1e-11, atol=1e-13, max_steps=1_000_000):
    """Integrate the chain in space from ``y0`` (default: rest, every body along ``+x``) to
    ``t1`` (diffrax Tsit5).

    The state is joint 0's position ``x`` (3,) and the unit quaternions (body to lab) of the
    cargo and of every link, ``(N + 1, 4)`` flattened; the drive is the chain's own, in the
    x-y plane (:func:`jaxswim._chain3d.field_in_space`), or ``field``. RFT drag only.
    The quaternions are renormalised in every evaluation and pulled back onto the unit
    sphere by ``omega (1 - |q|^2) q``.

    **Arguments:**

    - ``model``: a :class:`~jaxswim.Chain` or :class:`~jaxswim.Swimmer` with RFT drag (its
      drive included); with ``Chain.wall = h``, over a no-slip wall with joint 0 at the
      height ``h + z`` (``docs/theory/wall.md``, "The chain in space over the wall"; the drag
      holds for bodies above the wall by more than their radius, which ``Chain`` checks at
      ``t = 0`` only).
    - ``t1``: the final time [time]; the integration starts at ``t = 0``.
    - ``field``: ``None`` (default: the chain's own drive, ``B0``, ``omega``, ``epsilon``,
      its waveform) or a :class:`~jaxswim.RotatingField`, which replaces it.
    - ``y0``: the initial state, shape (3 + 4 (N + 1),); default: rest, joint 0 at the
      origin and every body along ``+x`` (the planar state ``q = 0``).
    - ``ts``: save times, shape (n,) [time]; default ``[0, t1]``.
    - ``twist``: the joints' twist stiffness relative to their bending stiffness ``k_j``
      [-]; default ``TWIST_RATIO = 2/3`` (an isotropic circular rod, Poisson's ratio 0.5).
    - ``axial_drag``: a link's rotational drag for spin about its own axis, in units of its
      bending drag ``c_n l^3 / 12`` (a stand-in: RFT gives none) [-]; default 1.
    - ``rtol``, ``atol``: diffrax's PID tolerances; defaults ``1e-11`` and ``1e-13``.
    - ``max_steps``: diffrax's step limit; default 1 000 000.

    **Returns:** ``(ts, ys)``: the save times (n,) [time] and the states ``ys``,
    shape (n, 3 + 4 (N + 1)).
    """
    import diffrax

    _config.ensure_x64()
    ch = as_chain(model)
    if ch.hydrodynamics.kind != "rft":
        raise ValueError("the chain in space has RFT drag only; got hydrodynamics="
                         f"{ch.hydrodynamics.kind!r}")
    N = ch.l.shape[0]
    if y0 is None:
        y0 = planar_state(ch, jnp.zeros(N + 3))
    t1 = jnp.asarray(t1, jnp.float64)
    ts = jnp.stack([jnp.zeros(()), t1]) if ts is None else jnp.asarray(ts, jnp.float64)
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(vector_field3d), diffrax.Tsit5(), 0.0, t1, dt0=None,
        y0=jnp.asarray(y0, jnp.float64), args=(ch, field, twist, axial_drag),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
        saveat=diffrax.SaveAt(ts=ts), max_steps=max_steps)
    return sol.ts, sol.ys



#: Out-of-plane multipliers within this of |mu| = 1 are neutral.
NEUTRAL_TOL = 1e-9


def _perturbed_start(y0, delta, N):
    """``y0`` with each body turned by the rotation vector ``delta[i]`` (lab frame)."""
    from ._so3 import quat_mul, quat_of_vector

    q = y0[3:].reshape(N + 1, 4)
    q = jax.vmap(lambda d, qi: quat_mul(quat_of_vector(d), qi))(delta.reshape(N + 1, 3), q)
    return jnp.concatenate([y0[:3], q.ravel()])


def planar_orbit_stability_3d(model, *, twist=TWIST_RATIO, axial_drag=1.0, rtol=1e-11):
    """Floquet multipliers of the planar periodic orbit in space: the chain's collocation
    orbit (``steady_state``'s), started as a spatial state at ``t = 0`` and integrated over
    one period by the chain in space, with the monodromy of the bodies' rotation vectors by
    forward-mode differentiation (diffrax ``ForwardMode``).

    The orbit is symmetric under the reflection ``z -> -z``, so the monodromy splits into
    the in-plane block (the ``z`` components: the planar engine's ``N + 1`` multipliers) and
    the out-of-plane block (the ``x, y`` components, ``2 (N + 1)``: tilts of the bodies out
    of the plane and the links' twists). ``stable_3d``: every out-of-plane multiplier has
    ``|mu| < 1``. The twist modes depend on the stand-in ``twist`` and ``axial_drag``; they
    decay for any positive values. Needs a cargo (``r > 0``).

    One out-of-plane multiplier has come out as 1 to round-off in every design tried (its
    eigenvector turns the whole swimmer about its long axis): a neutral mode, on which the
    linear analysis says nothing. ``stable_3d`` is therefore ``True`` when every other
    out-of-plane multiplier has ``|mu| < 1 - NEUTRAL_TOL`` and none exceeds ``1 +
    NEUTRAL_TOL``, ``False`` when one exceeds it, and the count of neutral ones is reported.

    **Arguments:**

    - ``model``: a :class:`~jaxswim.Chain` or :class:`~jaxswim.Swimmer` with RFT drag and a
      cargo (``r > 0``); its drive (``omega``, ``epsilon``) sets the orbit and its period
      ``2 pi / omega``.
    - ``twist``: the joints' twist stiffness relative to their bending stiffness ``k_j``
      [-]; default ``TWIST_RATIO = 2/3`` (an isotropic circular rod, Poisson's ratio 0.5).
    - ``axial_drag``: a link's rotational drag for spin about its own axis, in units of its
      bending drag ``c_n l^3 / 12`` (a stand-in: RFT gives none) [-]; default 1.
    - ``rtol``: diffrax's relative tolerance over the period (its absolute tolerance is
      ``rtol * 1e-2``); default ``1e-11``.

    **Returns:** ``dict(in_plane=(N+1,), out_of_plane=(2N+2,), stable_3d=bool,
    neutral=int, return_error=float, coupling=float)`` (``return_error``: how far the
    integrated orbit is from returning, max over the bodies' rotation vectors;
    ``coupling``: the largest in-plane/out-of-plane entry of the monodromy, 0 by symmetry).
    """
    from ._collocation import default_nodes, periodic_orbit

    _config.ensure_x64()
    ch = as_chain(model)
    _no_wall(ch)
    if ch.hydrodynamics.kind != "rft":
        raise ValueError("the chain in space has RFT drag only; got hydrodynamics="
                         f"{ch.hydrodynamics.kind!r}")
    if not float(ch.r) > 0:
        raise ValueError(f"planar_orbit_stability_3d needs a cargo (r > 0); got r={float(ch.r)!r}")
    N = ch.l.shape[0]
    tau, A, *_ = periodic_orbit(ch, default_nodes(float(ch.epsilon)))
    a0 = A[0]  # tau = 0
    y0 = planar_state(ch, jnp.concatenate([jnp.zeros(2), a0]))
    T = 2 * math.pi / ch.omega
    return _stability(ch, y0, T, twist, axial_drag, rtol, N)


@eqx.filter_jit  # one program per chain structure, whatever the design's values
def _monodromy(ch, y0, T, twist, axial_drag, rtol):
    """The monodromy (3 (N + 1), 3 (N + 1)) of the bodies' rotation vectors over one period
    from ``y0``, by forward mode through diffrax, and the return error of ``y0``."""
    import diffrax

    from ._so3 import vee_asym

    N = ch.l.shape[0]
    Q0 = jax.vmap(quat_to_matrix)(y0[3:].reshape(N + 1, 4))

    def ret(delta):
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(vector_field3d), diffrax.Tsit5(), 0.0, T, dt0=None,
            y0=_perturbed_start(y0, delta, N), args=(ch, None, twist, axial_drag),
            stepsize_controller=diffrax.PIDController(rtol=rtol, atol=rtol * 1e-2),
            adjoint=diffrax.ForwardMode(), max_steps=1_000_000)
        QT = jax.vmap(quat_to_matrix)(sol.ys[-1, 3:].reshape(N + 1, 4))
        return jax.vmap(lambda a, b: vee_asym(a @ b.T))(QT, Q0).ravel()

    zero = jnp.zeros(3 * (N + 1))
    return jax.jacfwd(ret)(zero), jnp.max(jnp.abs(ret(zero)))


def _stability(ch, y0, T, twist, axial_drag, rtol, N):
    M, err = _monodromy(ch, y0, jnp.asarray(T, jnp.float64), float(twist),
                        float(axial_drag), float(rtol))
    err = float(err)
    iz = jnp.arange(N + 1) * 3 + 2
    ixy = jnp.sort(jnp.concatenate([jnp.arange(N + 1) * 3, jnp.arange(N + 1) * 3 + 1]))
    mz = jnp.linalg.eigvals(M[jnp.ix_(iz, iz)])
    mxy = jnp.linalg.eigvals(M[jnp.ix_(ixy, ixy)])
    size = jnp.abs(mxy)
    neutral = jnp.abs(size - 1) <= NEUTRAL_TOL
    return dict(in_plane=mz, out_of_plane=mxy,
                stable_3d=bool(jnp.all(neutral | (size < 1))), neutral=int(jnp.sum(neutral)),
                return_error=err, coupling=float(jnp.max(jnp.abs(M[jnp.ix_(iz, ixy)]))))
