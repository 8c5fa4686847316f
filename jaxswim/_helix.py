"""A rigid magnetic helix, with or without a cargo sphere, under a rotating or conical field
(``docs/theory/helix.md``).

Zero Reynolds number, resistive-force theory along the helix's centreline, a sphere's Stokes
drag for the cargo; the magnetic torque ``m x B`` on a moment fixed in the body. In the frame
that turns with the field a swimmer that keeps up with it is at rest: a relative equilibrium
(``synchronous``), found by Newton's method on SO(3). Above its step-out frequency it slips
(``asynchronous``) and its means are time averages along the motion.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import _config
from ._checks import _is_concrete, _real, _real_array, _show
from ._metrics import RESULTS, StatusNames, raise_failures, redo_subset
from ._so3 import (expm, expso3, hat, implicit_root, quat_mul, quat_of_vector, quat_rate,
                   quat_to_matrix, rot_z, vee_asym)

_EZ = np.array([0.0, 0.0, 1.0])


def _check(name, value, rule):
    """Raise ``ValueError`` naming ``name`` when a concrete ``value`` breaks ``rule``."""
    if not _is_concrete(value):
        return
    arr = _real_array(name, value)
    ok = {"pos": lambda a: np.isfinite(a) & (a > 0),
          "nonneg": lambda a: np.isfinite(a) & (a >= 0),
          "nonzero": lambda a: np.isfinite(a) & (a != 0),
          "cone": lambda a: np.isfinite(a) & (a >= 0) & (a <= math.pi)}[rule](arr)
    what = {"pos": "positive and finite", "nonneg": "non-negative and finite",
            "nonzero": "finite and non-zero (its sign is the handedness)",
            "cone": "within [0, pi] rad"}[rule]
    if not np.all(ok):
        raise ValueError(f"{name} must be {what}; got {name}={_show(value)}")


def _moment(value):
    _config.ensure_x64()
    if _is_concrete(value):
        arr = _real_array("moment", value)
        if arr.ndim < 1 or arr.shape[-1] != 3:
            raise ValueError(f"moment must be a 3-vector (..., 3) in the helix's body frame; "
                             f"got moment={value!r} of shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"moment must be finite; got moment={_show(arr)}")
        if np.any(np.linalg.norm(arr, axis=-1) == 0):
            raise ValueError(f"moment must be non-zero (no moment, no torque); got "
                             f"moment={_show(arr)}")
    return jnp.asarray(value, dtype=jnp.float64)


class Helix(eqx.Module):
    """A rigid helix, optionally towing a spherical cargo, with a magnetic moment fixed in it.

    Body frame: the centreline is ``X(th) = (R cos th, R sin th, P th / (2 pi))``,
    ``th`` in ``[0, 2 pi n]``; the body origin (the reference point of velocities) is on the
    axis at the helix's base, and the cargo's centre at ``(0, 0, -r)``. Any consistent units
    (the nondimensional examples use ``mu = 1``).

    **Fields:**

    - ``radius``: helix radius ``R`` (> 0) [length].
    - ``pitch``: pitch ``P`` (non-zero; ``P > 0`` right-handed, ``P < 0`` left-handed)
      [length per turn].
    - ``turns``: number of turns ``n`` (> 0, any real) [-].
    - ``gamma``: the RFT slenderness, ``c_t = 2 pi mu / gamma`` and ``c_n = 2 c_t`` (> 0)
      [-].
    - ``cargo``: the cargo's radius ``r`` (>= 0; 0: no cargo) [length]; default 0.
    - ``moment``: the magnetic moment ``m``, shape (3,), in the body frame (non-zero)
      [A m^2, torque per field]; default ``(1, 0, 0)``, transverse to the axis.
    - ``mu``: viscosity (> 0) [Pa s]; default 1.

    Every field may carry leading batch dimensions (``moment``: ``(..., 3)``); concrete
    values are checked here, once; traced invalid values give the status ``invalid``.
    """

    radius: jax.Array = eqx.field(converter=_real("radius"))
    pitch: jax.Array = eqx.field(converter=_real("pitch"))
    turns: jax.Array = eqx.field(converter=_real("turns"))
    gamma: jax.Array = eqx.field(converter=_real("gamma"))
    cargo: jax.Array = eqx.field(converter=_real("cargo"), default=0.0)
    moment: jax.Array = eqx.field(converter=_moment, default=(1.0, 0.0, 0.0))
    mu: jax.Array = eqx.field(converter=_real("mu"), default=1.0)

    def __check_init__(self):
        _check("radius", self.radius, "pos")
        _check("pitch", self.pitch, "nonzero")
        _check("turns", self.turns, "pos")
        _check("gamma", self.gamma, "pos")
        _check("cargo", self.cargo, "nonneg")
        _check("mu", self.mu, "pos")

    def valid(self):
        """Traced validity of the design (a boolean per design)."""
        fin = jnp.all(jnp.isfinite(self.moment), axis=-1)
        return ((self.radius > 0) & (self.turns > 0) & (self.gamma > 0) & (self.cargo >= 0)
                & (self.mu > 0) & (self.pitch != 0) & jnp.isfinite(self.pitch)
                & jnp.isfinite(self.radius) & jnp.isfinite(self.turns)
                & jnp.isfinite(self.gamma) & jnp.isfinite(self.cargo) & jnp.isfinite(self.mu)
                & fin & (jnp.sum(self.moment**2, axis=-1) > 0))


class RotatingField(eqx.Module):
    """A uniform field of magnitude ``B0`` turning at ``omega`` about ``e_z`` on a cone:
    ``B(t) = B0 (sin c cos wt, sin c sin wt, cos c)``.

    **Fields:**

    - ``B0``: the field's magnitude (> 0) [T].
    - ``omega``: its angular frequency about ``e_z`` (> 0) [rad / time].
    - ``cone``: the cone angle ``c`` in ``[0, pi]`` [rad]; default ``pi/2`` (the field
      rotates in the x-y plane).

    At ``t = 0`` the rotating part points along ``x``. Every field may carry leading batch
    dimensions; concrete values are checked here.
    """

    B0: jax.Array = eqx.field(converter=_real("B0"))
    omega: jax.Array = eqx.field(converter=_real("omega"))
    cone: jax.Array = eqx.field(converter=_real("cone"), default=math.pi / 2)

    def __check_init__(self):
        _check("B0", self.B0, "pos")
        _check("omega", self.omega, "pos")
        _check("cone", self.cone, "cone")

    def valid(self):
        return ((self.B0 > 0) & (self.omega > 0) & (self.cone >= 0) & (self.cone <= math.pi)
                & jnp.isfinite(self.B0) & jnp.isfinite(self.omega))

    def rotating_frame(self):
        """The field (3,) in the frame turning with it (constant)."""
        c = self.cone
        return self.B0 * jnp.stack([jnp.sin(c), jnp.zeros_like(c), jnp.cos(c)])

    def at(self, t):
        """The field (3,) at time ``t`` in the lab frame."""
        c, wt = self.cone, self.omega * t
        return self.B0 * jnp.stack([jnp.sin(c) * jnp.cos(wt), jnp.sin(c) * jnp.sin(wt),
                                    jnp.cos(c) * jnp.ones_like(wt)])


# --------------------------------------------------------------------------- resistance


def _screw_generator(h):
    """The 6x6 generator ``Xi`` of the helix's screw motion acting on (force, torque)
    couples: ``S(th) = exp(th Xi) = [[Q, 0], [[d]x Q, Q]]``, ``Q = R_z(th)``,
    ``d = h th e_z`` (``docs/theory/helix.md``, "The resistance")."""
    Jz = hat(jnp.array([0.0, 0.0, 1.0]))
    z = jnp.zeros((3, 3))
    return jnp.block([[Jz, z], [h * Jz, Jz]])


def helix_resistance(helix: Helix):
    """The 6x6 resistance ``R`` of the helix alone (no cargo) about the body origin, in the
    body frame: ``(F, T) = -R (U, W)`` for the body's velocity ``U`` at the origin and its
    angular velocity ``W``. RFT integrated exactly (to round-off) along the centreline as
    the Gramian ``int_0^{2 pi n} exp(th Xi) R_0 exp(th Xi)^T d th`` of the screw motion,
    by Van Loan's block exponential (``docs/theory/helix.md``).

    **Arguments:**

    - ``helix``: one (unbatched) :class:`Helix` (``jax.vmap`` it for a batch); its ``cargo``
      and ``moment`` do not enter.

    **Returns:** the resistance ``R``, shape (6, 6), symmetric, in the blocks of ``(U, W)``
    and ``(F, T)``: [N s / m] (force per velocity), [N s] (force per angular velocity and
    torque per velocity), [N m s] (torque per angular velocity).
    """
    R, hp = helix.radius, helix.pitch / (2 * math.pi)
    ell = jnp.sqrt(R**2 + hp**2)
    ct = 2 * math.pi * helix.mu / helix.gamma
    cn = 2 * ct
    t0 = jnp.stack([jnp.zeros_like(R), R, hp]) / ell
    X0 = jnp.stack([R, jnp.zeros_like(R), jnp.zeros_like(R)])
    K0 = cn * jnp.eye(3) - (cn - ct) * jnp.outer(t0, t0)
    J0 = jnp.concatenate([jnp.eye(3), -hat(X0)], axis=1)  # (3, 6): u = J0 (U, W)
    R0 = ell * (J0.T @ K0 @ J0)
    scale = jnp.max(jnp.abs(R0))
    Xi = _screw_generator(hp)
    theta = 2 * math.pi * helix.turns
    C = jnp.block([[-Xi, R0 / scale], [jnp.zeros((6, 6)), Xi.T]]) * theta
    E = expm(C)
    W = E[6:, 6:].T @ E[:6, 6:] * scale
    return 0.5 * (W + W.T)


def cargo_resistance(helix: Helix):
    """The 6x6 resistance of the cargo sphere (radius ``r``, centre ``(0, 0, -r)``) about the
    body origin: Stokes drag ``6 pi mu r`` and rotational drag ``8 pi mu r^3``."""
    r = helix.cargo
    a, b = 6 * math.pi * helix.mu * r, 8 * math.pi * helix.mu * r**3
    P = hat(jnp.stack([jnp.zeros_like(r), jnp.zeros_like(r), -r]))
    return jnp.block([[a * jnp.eye(3), -a * P], [a * P, b * jnp.eye(3) - a * (P @ P)]])


def resistance(helix: Helix):
    """The swimmer's 6x6 resistance about the body origin (helix plus cargo), body frame."""
    return helix_resistance(helix) + cargo_resistance(helix)


class ReducedHelix(eqx.Module):
    """The reduced axisymmetric model of a helix swimmer (the textbook limit): only the axial
    couple of the resistance, ``a = R[U_z, U_z]``, ``b = R[U_z, W_z]``, ``c = R[W_z, W_z]``.

    **Fields:**

    - ``V``: the synchronous speed ``-(b / a) omega`` [length / time];
    - ``step_out_omega``: ``|m_perp| B0 sin(cone) / C_eff``, ``C_eff = c - b^2 / a``
      [rad / time];
    - ``spin``: the mean spin, ``omega`` below step-out and Adler's
      ``omega - sqrt(omega^2 - omega_so^2)`` above it [rad / time];
    - ``V_mean``: ``-(b / a) spin``, the mean speed of the reduced model [length / time];
    - ``a``, ``b``, ``c``: the axial couple of the swimmer's resistance (helix and cargo, about
      the body origin) [N s / m], [N s], [N m s];
    - ``C_eff``: the effective rotational drag ``c - b^2 / a`` [N m s].

    Each has the broadcast batch shape of the helix and the field (scalars for one design).
    """

    V: jax.Array
    step_out_omega: jax.Array
    spin: jax.Array
    V_mean: jax.Array
    a: jax.Array
    b: jax.Array
    c: jax.Array
    C_eff: jax.Array


def helix_reduced(helix: Helix, field: RotatingField) -> ReducedHelix:
    """The reduced axisymmetric model's speed and step-out frequency (``docs/theory/helix.md``,
    "The textbook limit"): a closed form from the exact 6x6 resistance, exact for a helix
    whose axis stays on ``e_z``; a finite helix departs by ``O(n^-2)`` in its turns ``n``.
    Traceable; batched inputs give batched outputs.

    **Arguments:**

    - ``helix``: a :class:`Helix` (its transverse moment ``|m_perp|`` enters).
    - ``field``: a :class:`RotatingField` (its ``B0``, ``omega`` and ``cone``). Either may be
      batched: the result has their broadcast batch shape.

    **Returns:** a :class:`ReducedHelix`.
    """
    _config.ensure_x64()
    _check_pair(helix, field, "helix_reduced")
    shape = _broadcast(helix, field)
    if shape != ():
        h, f = _flatten(helix, field, shape)
        out = jax.vmap(_reduced)(h, f)
        return jax.tree_util.tree_map(lambda x: x.reshape(shape), out)
    return _reduced(helix, field)


def _reduced(helix, field):
    R = resistance(helix)
    a, b, c = R[2, 2], R[2, 5], R[5, 5]
    C_eff = c - b * b / a
    m = helix.moment
    so = jnp.hypot(m[0], m[1]) * field.B0 * jnp.sin(field.cone) / C_eff
    w = field.omega
    spin = jnp.where(w <= so, w, w - jnp.sqrt(jnp.maximum(w**2 - so**2, 0.0)))
    return ReducedHelix(V=-(b / a) * w, step_out_omega=so, spin=spin, V_mean=-(b / a) * spin,
                        a=a, b=b, c=c, C_eff=C_eff)


class _Body(eqx.Module):
    """What the dynamics need of one design: ``G`` (6, 3), the velocities ``(U, W)`` per
    unit torque (the torque columns of the mobility); ``m`` (3,); ``A`` (3, 3) the
    translational resistance; ``R`` (6, 6)."""

    G: jax.Array
    m: jax.Array
    A: jax.Array
    R: jax.Array


def _body(helix: Helix) -> _Body:
    R = resistance(helix)
    G = jnp.linalg.solve(R, jnp.concatenate([jnp.zeros((3, 3)), jnp.eye(3)]))
    return _Body(G=G, m=helix.moment, A=R[:3, :3], R=R)


def _twist(body: _Body, Q, b):
    """Velocity ``U`` and angular velocity ``W`` (fixed-frame coordinates) of the body at
    orientation ``Q`` (body to fixed frame) in the field ``b`` (fixed frame), and the
    magnetic torque ``T`` (fixed frame)."""
    tau_b = jnp.cross(body.m, Q.T @ b)
    tw = body.G @ tau_b
    return Q @ tw[:3], Q @ tw[3:], Q @ tau_b


# ---------------------------------------------------------------- relative equilibrium


def _sync_residual(delta, p):
    """Rotating-frame angular velocity minus nothing: ``W(Q) - omega e_z`` at
    ``Q = exp([delta]x) Q_ref``; zero at a relative equilibrium."""
    helix, field, Q_ref = p
    body = _body(helix)
    _, W, _ = _twist(body, expso3(delta) @ Q_ref, field.rotating_frame())
    return W - field.omega * jnp.asarray(_EZ)


def _magnetic_rate(body: _Body, field: RotatingField):
    """The magnetic rate scale ``|G_W| |m| B0`` [1/time]."""
    return jnp.linalg.norm(body.G[3:]) * jnp.linalg.norm(body.m) * field.B0


def _estimated_step_out(body: _Body, field: RotatingField):
    """The step-out frequency of the axis held on ``e_z``: ``G_zz |m_perp| B0 sin c``
    (``G_zz`` the mobility's spin per axial torque). The starts, the slip period's guess and
    the step-out search's fallback frequency use it; :func:`helix_reduced` is the closed
    form of the textbook limit."""
    m = body.m
    return body.G[5, 2] * jnp.hypot(m[0], m[1]) * field.B0 * jnp.sin(field.cone)


def _aligned_guess(body: _Body, field: RotatingField):
    """The reduced model's equilibrium: the axis along ``e_z``, the transverse moment
    lagging the field by ``asin(omega / omega_so)`` (:func:`_estimated_step_out`)."""
    m = body.m
    beta = jnp.arctan2(m[1], m[0])
    omega_so = _estimated_step_out(body, field)
    ratio = field.omega / jnp.where(omega_so > 0, omega_so, 1.0)
    lag = jnp.where(omega_so > 0, jnp.arcsin(jnp.clip(ratio, 0.0, 1.0)), 0.5 * math.pi)
    return rot_z(-beta - lag)


def _rest_transient(body: _Body, field: RotatingField, steps: int, periods: float):
    """The rotating-frame orientation after ``periods`` magnetic times ``1/rate`` from rest
    (``Q = I``: body frame = lab frame, the field along x at t = 0), by ``steps`` RK4 steps
    of the quaternion (normalised each step)."""
    b = field.rotating_frame()
    rate = _magnetic_rate(body, field)
    h = periods / rate / steps
    ez = jnp.asarray(_EZ)

    def f(q):
        _, W, _ = _twist(body, quat_to_matrix(q), b)
        return quat_rate(q, W - field.omega * ez)

    def step(q, _):
        k1 = f(q)
        k2 = f(q + 0.5 * h * k1)
        k3 = f(q + 0.5 * h * k2)
        k4 = f(q + h * k3)
        q = q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return q / jnp.sqrt(q @ q), None

    q, _ = jax.lax.scan(step, jnp.array([1.0, 0.0, 0.0, 0.0]), None, length=steps)
    return quat_to_matrix(q)


def _newton_sync(body: _Body, field: RotatingField, Q0, tol, max_iterations):
    """Damped Newton on ``W(Q) = omega e_z`` over SO(3) with rotation-vector updates
    ``Q <- exp([s dx]x) Q``, ``s`` the largest of ``1, 1/2, ..., 1/64`` that decreases
    ``|residual|``. Returns ``(Q, |residual| / omega, iterations)``."""
    b = field.rotating_frame()
    ez = jnp.asarray(_EZ)
    scales = 0.5 ** jnp.arange(7.0)

    def F(delta, Q):
        _, W, _ = _twist(body, expso3(delta) @ Q, b)
        return W - field.omega * ez

    def cond(c):
        return (c[1] > tol) & (c[2] < max_iterations)

    def body_fn(c):
        Q, _, it = c
        r0 = F(jnp.zeros(3), Q)
        J = jax.jacfwd(F)(jnp.zeros(3), Q)
        dx = -jnp.linalg.solve(J, r0)
        dx = jnp.where(jnp.all(jnp.isfinite(dx)), dx, 0.0)
        norms = jax.vmap(lambda s: jnp.linalg.norm(F(s * dx, Q)))(scales)
        ok = norms < (1 - 1e-4 * scales) * jnp.linalg.norm(r0)
        k = jnp.where(jnp.any(ok), jnp.argmax(ok), len(scales) - 1)
        Qn = expso3(scales[k] * dx) @ Q
        err = norms[k] / field.omega
        return Qn, jnp.where(jnp.isfinite(err), err, jnp.inf), it + 1

    r = jnp.linalg.norm(F(jnp.zeros(3), Q0)) / field.omega
    return jax.lax.while_loop(cond, body_fn, (Q0, r, jnp.asarray(0)))


class HelixState(StatusNames, eqx.Module):
    """The swimmer's mean motion under a rotating or conical field.

    **Fields:**

    - ``V``: mean speed along the field's axis ``e_z`` [length / time]; ``velocity``, shape
      (3,): the mean velocity, ``(0, 0, V)`` [length / time].
    - ``spin``: mean angular velocity about ``e_z`` (``omega`` when synchronous)
      [rad / time].
    - ``P``: mean power of the field (``T . W``) [W], equal to the mean dissipation
      ``P_dissipation`` [W]; ``eta``: ``V^2 / P`` (the project's normalisation)
      [(length / time)^2 / W] and ``eta_lighthill``: ``C V^2 / P`` [-] with ``C`` the drag
      of the rigid swimmer towed along ``e_z`` without turning.
    - ``synchronous`` (bool): the swimmer turns with the field (a stable relative
      equilibrium); ``regime_name()`` says ``"synchronous"`` or ``"asynchronous"``.
    - ``orientation``, shape (3, 3): the body's orientation (body to turning frame) at the
      equilibrium (synchronous), or at the end of the averaging window (asynchronous).
    - ``eigenvalues``, shape (3,), complex [1 / time]: of the rotating-frame dynamics
      linearised at the equilibrium Newton found (``None`` when not computed); ``stable``
      (bool): all have negative real parts.
    - ``residual``: Newton's last ``|W - omega e_z| / omega`` [-].
    - ``V_error``: the asynchronous mean's error estimate (the change of the orbit's mean
      with a 100x tighter integrator tolerance) [length / time]; 0 for a synchronous state
      (exact up to Newton's tolerance).
    - ``status``: a :class:`~jaxswim.RESULTS` code (int32).
    - ``slip_period``: the period of the slip orbit in the turning frame (asynchronous;
      NaN when synchronous) [time]; ``multipliers``, shape (3,), complex [-]: its Floquet
      multipliers (one is 1, the phase; the orbit is stable when the other two have
      ``|mu| < 1``; NaN when synchronous). Both default to ``None``.
    - ``method`` (static): ``"relative-equilibrium"`` for every state the solver returns
      (one value for a whole batch; ``synchronous`` says which designs stepped out and were
      averaged over their slip orbit); default ``""``.

    A batch (from batched inputs) adds its leading dimensions to every array.
    """

    V: jax.Array
    velocity: jax.Array
    spin: jax.Array
    P: jax.Array
    P_dissipation: jax.Array
    eta: jax.Array
    eta_lighthill: jax.Array
    synchronous: jax.Array
    orientation: jax.Array
    eigenvalues: jax.Array | None
    stable: jax.Array | None
    residual: jax.Array
    V_error: jax.Array
    status: jax.Array
    slip_period: jax.Array | None = None
    multipliers: jax.Array | None = None
    method: str = eqx.field(static=True, default="")

    def regime_name(self):
        """``"synchronous"`` / ``"asynchronous"`` (a list of them for a batch)."""
        s = np.asarray(self.synchronous)
        names = np.where(s, "synchronous", "asynchronous")
        return str(names) if s.ndim == 0 else [str(n) for n in names.ravel()]



def _means(body: _Body, V, velocity, spin, P, P_diss, drag):
    ratio = jnp.where(P > 0, V**2 / jnp.where(P > 0, P, 1.0), 0.0)
    return dict(V=V, velocity=velocity, spin=spin, P=P, P_dissipation=P_diss, eta=ratio,
                eta_lighthill=drag * ratio)


#: Defaults of the synchronous solve: Newton's tolerance on ``|W - omega e_z| / omega`` and
#: iteration limit; the transient from rest (RK4 steps, length in magnetic times).
NEWTON_TOL = 1e-13
NEWTON_MAX_ITERATIONS = 40
TRANSIENT_STEPS = 96
TRANSIENT_LENGTH = 12.0


def _check_start(start):
    """``start``: ``"rest"``, ``"aligned"`` or an orientation (3, 3) in the turning frame."""
    if isinstance(start, str):
        if start not in ("rest", "aligned"):
            raise ValueError(f"start must be 'rest', 'aligned' or a rotation matrix (3, 3); "
                             f"got start={start!r}")
        return start
    arr = _real_array("start", start)
    if arr.shape != (3, 3) or not np.all(np.isfinite(arr)):
        raise ValueError(f"start must be 'rest', 'aligned' or a rotation matrix (3, 3); got "
                         f"an array of shape {arr.shape}")
    if np.max(np.abs(arr.T @ arr - np.eye(3))) > 1e-8 or np.linalg.det(arr) < 0:
        raise ValueError("start must be a rotation matrix (orthogonal, determinant +1, to "
                         "1e-8)")
    return jnp.asarray(arr)


def _synchronous(helix: Helix, field: RotatingField, start, tol, max_iterations):
    """The relative equilibrium from ``start`` (``"rest"``: a transient from rest, then
    Newton; ``"aligned"``: Newton from the reduced model's equilibrium), as a
    :class:`HelixState`, differentiable in the design (implicit function theorem)."""
    helix_c, field_c = jax.lax.stop_gradient((helix, field))
    body_c = _body(helix_c)
    if not isinstance(start, str):
        Q0 = start
    elif start == "rest":
        Q0 = _rest_transient(body_c, field_c, TRANSIENT_STEPS, TRANSIENT_LENGTH)
    else:
        Q0 = _aligned_guess(body_c, field_c)
    Qc, res, it = _newton_sync(body_c, field_c, Q0, tol, max_iterations)
    Qc = jax.lax.stop_gradient(Qc)
    J = jax.jacfwd(_sync_residual)(jnp.zeros(3), (helix_c, field_c, Qc))
    eig = jnp.linalg.eigvals(J)
    stable = jnp.all(jnp.real(eig) < 0)
    # the equilibrium as a function of the design: exact derivatives of every order
    delta = implicit_root(_sync_residual, jnp.zeros(3), (helix, field, Qc))
    Q = expso3(delta) @ Qc
    body = _body(helix)
    U, W, T = _twist(body, Q, field.rotating_frame())
    V = U[2]
    P = T @ W
    tw = jnp.concatenate([Q.T @ U, Q.T @ W])
    P_diss = tw @ body.R @ tw
    drag = (Q @ body.A @ Q.T)[2, 2]
    means = _means(body, V, jnp.stack([jnp.zeros_like(V), jnp.zeros_like(V), V]), W[2],
                   P, P_diss, drag)
    converged = res <= tol
    return means, Q, eig, stable, converged, res


# -------------------------------------------------------------------------- step-out


def _branch_residual(y, p):
    """The equilibrium branch through ``Q_ref`` parametrised by the turn ``theta`` about
    ``e_z``: unknowns ``y = (u_x, u_y, omega)``, ``Q = R_z(theta) exp([u_x, u_y, 0]x) Q_ref``,
    residual ``W(Q) - omega e_z`` (``docs/theory/helix.md``, "Step-out")."""
    helix, field, Q_ref, theta = p
    body = _body(helix)
    Q = rot_z(theta) @ expso3(jnp.stack([y[0], y[1], jnp.zeros_like(y[0])])) @ Q_ref
    _, W, _ = _twist(body, Q, field.rotating_frame())
    return W - y[2] * jnp.asarray(_EZ)


def _newton(residual, y0, p, tol, max_iterations, max_rotation=math.inf):
    """Newton on ``residual(y, p) = 0`` for a small vector ``y`` whose first three entries are
    a rotation vector and whose last is a frequency (no derivatives): each step is limited
    to a rotation of ``max_rotation`` [rad]; stops when the step, ``|d rotation| + |d omega|
    / |omega|``, is below ``tol``. Returns ``(y, last step, iterations)``."""

    def cond(c):
        return (c[1] > tol) & (c[2] < max_iterations)

    def step(c):
        y, _, it = c
        dy = -jnp.linalg.solve(jax.jacfwd(residual)(y, p), residual(y, p))
        dy = jnp.where(jnp.all(jnp.isfinite(dy)), dy, 0.0)
        dy = dy / jnp.maximum(jnp.linalg.norm(dy[:-1]) / max_rotation, 1.0)
        size = jnp.linalg.norm(dy[:-1]) + jnp.abs(dy[-1]) / jnp.abs(y[-1])
        return y + dy, jnp.where(jnp.isfinite(size), size, jnp.inf), it + 1

    return jax.lax.while_loop(cond, step, (y0, jnp.asarray(jnp.inf), jnp.asarray(0)))


def _fold_residual(z, p):
    """The fold of the synchronous branch: ``z = (delta, omega)``, ``Q = exp([delta]x)
    Q_ref``; the equilibrium ``W(Q) - omega e_z = 0`` (3) and the singular Jacobian
    ``det(dW/d delta) / rate^3 = 0`` (1), a regular system at a simple fold
    (``docs/theory/helix.md``, "Step-out")."""
    helix, field, Q_ref = p
    body = _body(helix)
    b = field.rotating_frame()

    def W(d):
        return _twist(body, expso3(d) @ Q_ref, b)[1]

    d = z[:3]
    rate = _magnetic_rate(body, field)
    det = jnp.linalg.det(jax.jacfwd(W)(d)) / rate**3
    return jnp.concatenate([W(d) - z[3] * jnp.asarray(_EZ), det[None]])


#: The march along the branch towards its fold: turn per step [rad], step limit; the fold's
#: Newton iterations.
STEP_OUT_TURN = 0.05
STEP_OUT_MAX_STEPS = 200
FOLD_ITERATIONS = 30


class StepOut(StatusNames, eqx.Module):
    """The step-out frequency of the branch a swimmer is on.

    **Fields:**

    - ``omega``: the step-out frequency (the fold where the synchronous branch ends)
      [rad / time]; differentiable in the design to every order (the implicit-function
      theorem on the fold's equations).
    - ``orientation``, shape (3, 3): the body's orientation (body to turning frame) at the
      fold.
    - ``V``: the synchronous speed at the fold (the fastest the swimmer goes on its branch)
      [length / time].
    - ``start_omega``: the frequency where the branch was entered (the field's own, or
      ``0.3`` of the reduced model's step-out where the swimmer had stepped out there)
      [rad / time].
    - ``status``: a :class:`~jaxswim.RESULTS` code (int32); ``steps``: the number of march
      steps along the branch (at most ``STEP_OUT_MAX_STEPS``).

    A batch (from batched inputs) adds its leading dimensions to every array.
    """

    omega: jax.Array
    orientation: jax.Array
    V: jax.Array
    start_omega: jax.Array
    status: jax.Array
    steps: jax.Array


def _step_out(helix, field, start, tol):
    """One design's :class:`StepOut` (traceable)."""
    helix_c, field_c = jax.lax.stop_gradient((helix, field))
    est = _estimated_step_out(_body(helix_c), field_c)
    low = eqx.tree_at(lambda f: f.omega, field_c, 0.3 * jnp.abs(est))
    both = jax.tree_util.tree_map(lambda a, b: jnp.stack([a, b]), field_c, low)
    sync = jax.vmap(lambda f: _sync_state(helix_c, f, start=start, tol=NEWTON_TOL,
                                          max_iterations=NEWTON_MAX_ITERATIONS))(both)
    use = sync.synchronous[0]
    Q0 = jnp.where(use, sync.orientation[0], sync.orientation[1])
    om0 = jnp.where(use, field_c.omega, low.omega)
    entered = use | sync.synchronous[1]

    # the way omega increases along the branch: one turn each way
    def turn(Q_ref, y, th):
        yn, err, _ = _newton(_branch_residual, y, (helix_c, field_c, Q_ref, th), 1e-12, 30)
        Qn = rot_z(th) @ expso3(jnp.stack([yn[0], yn[1], 0.0])) @ Q_ref
        return Qn, yn, err

    y0 = jnp.stack([0.0, 0.0, om0])
    _, ys, _ = jax.vmap(lambda th: turn(Q0, y0, th))(jnp.array([STEP_OUT_TURN,
                                                               -STEP_OUT_TURN]))
    dth = jnp.where(ys[0, 2] > ys[1, 2], STEP_OUT_TURN, -STEP_OUT_TURN)

    # march in turns of STEP_OUT_TURN, re-centred at each point, while omega increases
    def cond(c):
        return c[2] & (c[3] < STEP_OUT_MAX_STEPS)

    def step(c):
        Q_ref, y, _, k = c
        Qn, yn, err = turn(Q_ref, y, dth)
        up = (yn[2] > y[2]) & (err < 1e-8)
        return (jnp.where(up, Qn, Q_ref), jnp.where(up, jnp.stack([0.0, 0.0, yn[2]]), y),
                up, k + 1)

    Q_ref, y, _, steps = jax.lax.while_loop(cond, step, (Q0, y0, jnp.asarray(True),
                                                         jnp.asarray(0)))
    # Newton on the fold system from the last point before the fold
    p_c = (helix_c, field_c, Q_ref)

    # (a step of at most one march turn: the fold is within one turn of the start)
    z0 = jnp.concatenate([jnp.zeros(3), y[2:3]])
    z, err, _ = _newton(_fold_residual, z0, p_c, tol, FOLD_ITERATIONS, STEP_OUT_TURN)
    z = jax.lax.stop_gradient(z)
    res = jnp.max(jnp.abs(_fold_residual(z, p_c)[:3])) / jnp.abs(z[3])
    # the fold as a function of the design: exact derivatives of every order
    z = implicit_root(_fold_residual, z, (helix, field, Q_ref))
    Q = expso3(z[:3]) @ Q_ref
    U, _, _ = _twist(_body(helix), Q, field.rotating_frame())
    ok = entered & (err <= tol) & (res < 1e-10) & (steps < STEP_OUT_MAX_STEPS)
    valid = helix.valid() & field.valid()
    status = jnp.where(ok, RESULTS.successful, RESULTS.newton_not_converged)
    status = jnp.where(valid, status, RESULTS.invalid_input).astype(jnp.int32)
    return StepOut(omega=z[3], orientation=Q, V=U[2], start_omega=om0, status=status,
                   steps=steps)


def helix_step_out(helix: Helix, field: RotatingField, *, start="rest",
                   tol: float = 1e-10, throw: bool = False) -> StepOut:
    """The step-out frequency of the synchronous branch the swimmer is on, computed
    directly as the fold of the branch, not by scanning ``omega``.

    The branch is entered at the field's ``omega`` (the equilibrium from ``start``, as in
    :func:`helix_steady_state`; where the swimmer has already stepped out there, at ``0.3``
    of the reduced model's step-out frequency), parametrised by the turn ``theta`` of the
    body about ``e_z`` (``omega(theta)`` is smooth through the fold, where ``omega`` itself
    is not a good parameter), followed the way ``omega`` increases in turns of
    ``STEP_OUT_TURN`` and refined by Newton on ``d omega / d theta = 0`` to ``tol`` [rad].
    The field's ``B0`` and ``cone`` are used; its ``omega`` only selects the branch.

    **Arguments:**

    - ``helix``: a :class:`Helix`; ``field``: a :class:`RotatingField`. Either may be
      batched: the result has their broadcast batch shape.
    - ``start``: the equilibrium the branch is entered from, as in
      :func:`helix_steady_state`: ``"rest"`` (default), ``"aligned"``, or a rotation matrix
      of shape (3, 3), body to turning frame.
    - ``tol``: the fold's Newton tolerance on its step, ``|d rotation| + |d omega| / |omega|``
      [rad]; default ``1e-10``.
    - ``throw``: raise ``RuntimeError`` where a status is not ``successful`` (not under
      ``jit``, ``grad`` or ``vmap``); default False.

    **Returns:** a :class:`StepOut`; derivatives of its ``omega`` in the design are exact.
    """
    _config.ensure_x64()
    _check_pair(helix, field, "helix_step_out")
    start = _check_start(start)
    shape = _broadcast(helix, field)
    if shape != ():
        helix, field = _flatten(helix, field, shape)
        out = _step_out_batch(helix, field, start, float(tol))
        out = jax.tree_util.tree_map(lambda x: x.reshape(shape + x.shape[1:]), out)
    else:
        out = _step_out_single(helix, field, start, float(tol))
    traced = any(isinstance(x, jax.core.Tracer)
                 for x in jax.tree_util.tree_leaves((helix, field)))
    if throw and not traced and np.any(np.asarray(out.status) != RESULTS.successful):
        raise RuntimeError("step-out frequency not found: "
                           f"{RESULTS.message(int(np.max(np.asarray(out.status))))}")
    return out


@eqx.filter_jit
def _step_out_single(helix, field, start, tol):
    return _step_out(helix, field, start, tol)


@eqx.filter_jit
def _step_out_batch(helix, field, start, tol):
    return jax.vmap(lambda h, f: _step_out(h, f, start, tol))(helix, field)


# ------------------------------------------------------------------- time integration


@eqx.filter_jit  # traced once per model structure, however often diffrax calls it
def _lab_vector_field(t, y, args):
    body, field, lam = args
    q = y[3:7]
    U, W, _ = _twist(body, quat_to_matrix(q), field.at(t))
    # (1 - |q|^2) q / 2 pulls the quaternion back onto the unit sphere at the rate lam
    dq = quat_rate(q, W) + lam * (1 - q @ q) * q
    return jnp.concatenate([U, dq])


#: The transient from rest before shooting for the slip orbit [magnetic times].
SETTLE_LENGTH = 40.0


def _slip_period(body: _Body, field: RotatingField):
    """The reduced model's slip period ``2 pi / s``, ``s = sqrt(omega^2 - omega_so^2)``
    (taken at least ``omega / 20``): the shooting's first guess."""
    omega_so = _estimated_step_out(body, field)
    slip = jnp.sqrt(jnp.maximum(field.omega**2 - omega_so**2, (field.omega / 20) ** 2))
    return 2 * math.pi / slip


@eqx.filter_jit  # traced once per model structure, however often diffrax calls it
def _orbit_field(t, y, args):
    """The autonomous rotating-frame dynamics of the quaternion, with the integrands of the
    means (axial velocity, spin, power) as three more states."""
    body, field, lam = args
    q = y[:4]
    U, W, T = _twist(body, quat_to_matrix(q), field.rotating_frame())
    dq = quat_rate(q, W - field.omega * jnp.asarray(_EZ)) + lam * (1 - q @ q) * q
    return jnp.concatenate([dq, U[2:3], W[2:3], (T @ W)[None]])


def _orbit_map(body, field, lam, q0, T, rtol, max_steps):
    """The rotating-frame flow over ``T`` from ``q0``, forward-mode differentiable."""
    import diffrax

    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(_orbit_field), diffrax.Tsit5(), 0.0, T, dt0=None,
        y0=jnp.concatenate([q0, jnp.zeros(3)]), args=(body, field, lam),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=rtol * 1e-3),
        adjoint=diffrax.ForwardMode(), max_steps=max_steps, throw=False)
    return sol.ys[-1], sol.result == diffrax.RESULTS.successful


#: Shooting for the slip orbit: Newton iterations; tolerance on the return (rad).
ORBIT_ITERATIONS = 25
ORBIT_TOL = 1e-10


def _asynchronous(helix: Helix, field: RotatingField, rtol, max_steps):
    """The means of the slipping motion: the periodic orbit of the rotating-frame dynamics
    (``docs/theory/helix.md``, "Stepped out"), by shooting from where a transient from rest
    has arrived. Unknowns: the start's rotation ``exp([d]x) Q_s`` and the period ``T``;
    equations: the orbit returns, ``Q(T) = Q(0)``, and the phase condition ``d_z = 0``.
    The means are integrals over one period (at the last Newton iterate, within
    ``ORBIT_TOL`` of the orbit); their error estimate is the change with a 100x tighter
    ``rtol``."""
    import diffrax

    body = _body(helix)
    rate = _magnetic_rate(body, field)
    lam = rate + field.omega
    t_settle = SETTLE_LENGTH / rate
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(_orbit_field), diffrax.Tsit5(), 0.0, t_settle, dt0=None,
        y0=jnp.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]), args=(body, field, lam),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=rtol * 1e-3),
        max_steps=max_steps, throw=False)
    q_s = sol.ys[-1, :4]
    q_s = q_s / jnp.sqrt(q_s @ q_s)
    settled = sol.result == diffrax.RESULTS.successful
    T0 = _slip_period(body, field)

    def residual(z, q_ref):
        # the return (3) and the phase condition: no turn of the start about e_z (1)
        q0 = quat_mul(quat_of_vector(z[:3]), q_ref)
        yT, ok = _orbit_map(body, field, lam, q0, z[3], rtol, max_steps)
        r = vee_asym(quat_to_matrix(yT[:4]) @ quat_to_matrix(q0).T)
        return jnp.concatenate([r, z[2:3]]), (yT, ok)

    def cond(c):
        return (c[2] > ORBIT_TOL) & (c[3] < ORBIT_ITERATIONS) & c[4]

    def step(c):
        # one forward-mode solve gives the return, its Jacobian and the means at the current
        # start (re-centred each step, so that the Jacobian's first block is M - I exactly);
        # the loop stops once the step is below ORBIT_TOL: the means belong to a start
        # within ORBIT_TOL of the orbit
        q_ref, T, _, it, _, _, _, _ = c
        z = jnp.stack([0.0, 0.0, 0.0, T])
        J, (r, (yT, ok)) = jax.jacfwd(lambda zz: (residual(zz, q_ref)[0],
                                                  residual(zz, q_ref)), has_aux=True)(z)
        dz = -jnp.linalg.solve(J, r)
        good = ok & jnp.all(jnp.isfinite(dz))
        dz = jnp.where(good, dz, 0.0)
        dT = jnp.clip(dz[3], -0.5 * T, T)  # the period stays positive
        size = jnp.linalg.norm(dz[:3]) + jnp.abs(dT) / T
        q_new = quat_mul(quat_of_vector(dz[:3]), q_ref)
        return (q_new / jnp.sqrt(q_new @ q_new), T + dT,
                jnp.where(good, size, jnp.inf), it + 1, good, J, yT, T)

    q_ref, T_new, err, it, good, J, yT, T = jax.lax.while_loop(
        cond, step, (q_s, T0, jnp.asarray(jnp.inf), jnp.asarray(0), settled,
                     jnp.zeros((4, 4)), jnp.zeros(7), T0))
    converged = good & (err <= ORBIT_TOL)
    V, spin, P = yT[4] / T, yT[5] / T, yT[6] / T
    yT_fine, ok_fine = _orbit_map(body, field, lam, q_ref, T_new, rtol * 1e-2, max_steps)
    V_err = jnp.abs(yT_fine[4] / T_new - V)
    # Floquet multipliers: d(return)/d(start) is M - I in rotation-vector coordinates (M the
    # monodromy); one multiplier is 1 (the phase along the orbit)
    mu = jnp.linalg.eigvals(J[:3, :3] + jnp.eye(3))
    far = jnp.argsort(jnp.abs(mu - 1))[1:]
    stable = jnp.all(jnp.abs(mu[far]) < 1)
    Q = quat_to_matrix(q_ref)
    drag = (Q @ body.A @ Q.T)[2, 2]
    zero = jnp.zeros_like(V)
    means = _means(body, V, jnp.stack([zero, zero, V]), spin, P, P, drag)
    failed = ~(ok_fine & settled)
    return means, Q, V_err, failed, converged, stable, mu, T


# ------------------------------------------------------------------------- public API


def _broadcast(helix: Helix, field: RotatingField):
    """The batch shape of a (helix, field) pair: the broadcast of every field's leading
    dimensions (``moment`` without its last axis)."""
    shapes = [jnp.shape(x) for x in (helix.radius, helix.pitch, helix.turns, helix.gamma,
                                     helix.cargo, helix.mu, field.B0, field.omega,
                                     field.cone)]
    shapes.append(jnp.shape(helix.moment)[:-1])
    try:
        return np.broadcast_shapes(*shapes)
    except ValueError:
        raise ValueError("the helix's and the field's arrays must broadcast to one batch "
                         f"shape; got shapes {shapes} (radius, pitch, turns, gamma, cargo, "
                         "mu, B0, omega, cone, moment[:-1])") from None


def _flatten(helix, field, shape):
    n = int(np.prod(shape)) if shape else 1

    def leaf(x, tail=()):
        return jnp.broadcast_to(x, shape + tail).reshape((n,) + tail)

    helix = Helix(leaf(helix.radius), leaf(helix.pitch), leaf(helix.turns),
                  leaf(helix.gamma), leaf(helix.cargo), leaf(helix.moment, (3,)),
                  leaf(helix.mu))
    field = RotatingField(leaf(field.B0), leaf(field.omega), leaf(field.cone))
    return helix, field


def _check_pair(helix, field, fn):
    if not isinstance(helix, Helix):
        raise ValueError(f"{fn}: helix must be a jaxswim.Helix; got helix={helix!r}")
    if not isinstance(field, RotatingField):
        raise ValueError(f"{fn}: field must be a jaxswim.RotatingField; got field={field!r}")


def _sync_state(helix, field, *, start, tol, max_iterations):
    """One design's synchronous attempt as a :class:`HelixState` (traceable): status
    ``successful`` for a stable equilibrium, else ``unstable`` or ``not_converged``."""
    valid = helix.valid() & field.valid()
    means, Q, eig, stable, converged, res = _synchronous(helix, field, start, tol,
                                                         max_iterations)
    sync = converged & stable
    nonfinite = ~jnp.isfinite(means["V"]) | ~jnp.isfinite(means["P"])
    status = jnp.where(sync, RESULTS.successful,
                       jnp.where(converged, RESULTS.unstable, RESULTS.newton_not_converged))
    status = jnp.where(nonfinite & sync, RESULTS.nonfinite, status)
    status = jnp.where(valid, status, RESULTS.invalid_input).astype(jnp.int32)
    return HelixState(**means, synchronous=sync, orientation=Q, eigenvalues=eig,
                      stable=stable, residual=res, V_error=jnp.zeros_like(res),
                      status=status, slip_period=jnp.full_like(res, jnp.nan),
                      multipliers=jnp.full(3, jnp.nan, dtype=jnp.complex128),
                      method="relative-equilibrium")


def _async_state(sync: HelixState, helix, field, *, rtol, max_steps, precision_tol):
    """``sync`` (a failed synchronous attempt) with the means over the slip orbit; status
    ``not_converged`` where shooting fails, ``unstable`` where the orbit is, ``imprecise``
    where ``V_error > precision_tol |V|``."""
    means, Q, V_err, failed, converged, stable, mu, T = _asynchronous(
        jax.lax.stop_gradient(helix), jax.lax.stop_gradient(field), rtol, max_steps)
    nonfinite = ~jnp.isfinite(means["V"]) | ~jnp.isfinite(means["P"])
    status = jnp.where(V_err > precision_tol * jnp.abs(means["V"]), RESULTS.imprecise,
                       RESULTS.successful)
    status = jnp.where(stable, status, RESULTS.unstable)
    status = jnp.where(converged, status, RESULTS.newton_not_converged)
    status = jnp.where(failed, RESULTS.integrator_failed,
                       jnp.where(nonfinite, RESULTS.nonfinite, status))
    status = jnp.where(sync.status == RESULTS.invalid_input, RESULTS.invalid_input, status)
    return eqx.tree_at(lambda s: (s.V, s.velocity, s.spin, s.P, s.P_dissipation, s.eta,
                                  s.eta_lighthill, s.orientation, s.V_error, s.status,
                                  s.slip_period, s.multipliers),
                       sync, (*[means[k] for k in ("V", "velocity", "spin", "P",
                                                    "P_dissipation", "eta",
                                                    "eta_lighthill")],
                              Q, V_err, status.astype(jnp.int32), T, mu))


def _state(helix, field, *, start, tol, max_iterations, asynchronous, rtol, max_steps,
           precision_tol):
    """One design's :class:`HelixState`, traceable (``lax.cond`` between the regimes)."""
    sync = _sync_state(helix, field, start=start, tol=tol, max_iterations=max_iterations)
    if not asynchronous:
        return sync
    go = ~sync.synchronous & (sync.status != RESULTS.invalid_input)
    return jax.lax.cond(go, lambda: _async_state(sync, helix, field, rtol=rtol,
                                                 max_steps=max_steps,
                                                 precision_tol=precision_tol),
                        lambda: sync)


def helix_steady_state(helix: Helix, field: RotatingField, *, start="rest",
                       asynchronous: bool = True, tol: float = NEWTON_TOL,
                       max_iterations: int = NEWTON_MAX_ITERATIONS, rtol: float = 1e-9,
                       max_steps: int = 200_000, precision_tol: float = 1e-3,
                       throw: bool = False) -> HelixState:
    """The mean motion of a rigid helix swimmer under a rotating or conical field.

    Synchronous: the relative equilibrium in the frame turning with the field, by damped
    Newton on SO(3), started from the orientation a transient from rest reaches
    (``start="rest"``, default: body frame = lab frame and the field along ``x`` at
    ``t = 0``, ``TRANSIENT_LENGTH`` magnetic times of RK4), from the reduced model's
    equilibrium (``start="aligned"``: the axis along ``e_z``), or from a given orientation
    (a rotation matrix (3, 3), body to turning frame: to follow another branch, e.g. the
    axis reversed). An equilibrium whose
    rotating-frame eigenvalues are not all in the left half-plane is not the swimmer's
    motion. Where no stable equilibrium is found the swimmer has stepped out: with
    ``asynchronous=True`` (default) the means are those of the slip orbit, the periodic
    orbit of the turning-frame dynamics, found by shooting from where a transient from rest
    arrives (``docs/theory/helix.md``, "Stepped out"; ``rtol`` and ``max_steps`` for
    diffrax), and ``synchronous`` is False (status ``imprecise`` where ``V_error``, the
    change of ``V`` with a 100x tighter ``rtol``, exceeds ``precision_tol |V|``);
    with ``asynchronous=False`` the status says ``unstable`` or ``not_converged`` instead.

    Derivatives (``jax.grad``, ``jax.hessian``) of a synchronous state are exact to every
    order (implicit-function theorem); the asynchronous means are not differentiated.
    Called eagerly on a batch, only the designs that stepped out are time-integrated.

    **Arguments:**

    - ``helix``: a :class:`Helix`; ``field``: a :class:`RotatingField`. Either may be
      batched: the result has their broadcast batch shape.
    - ``start``: where Newton starts: ``"rest"`` (default), ``"aligned"``, or an
      orientation, a rotation matrix of shape (3, 3), body to turning frame.
    - ``asynchronous``: compute the slip orbit's means where the swimmer has stepped out;
      default True.
    - ``tol``: Newton's tolerance on ``|W - omega e_z| / omega`` [-]; default
      ``NEWTON_TOL = 1e-13``.
    - ``max_iterations``: Newton's iteration limit; default ``NEWTON_MAX_ITERATIONS = 40``.
    - ``rtol``: diffrax's relative tolerance for the slip orbit (its absolute tolerance is
      ``rtol * 1e-3``); default ``1e-9``.
    - ``max_steps``: diffrax's step limit per solve of the slip orbit; default 200 000.
    - ``precision_tol``: the relative bound on ``V_error / |V|`` beyond which the status is
      ``imprecise``; default ``1e-3``.
    - ``throw``: raise ``RuntimeError`` on a failed status (not under ``jit``, ``grad`` or
      ``vmap``); default False.

    **Returns:** a :class:`HelixState`.
    """
    _config.ensure_x64()
    _check_pair(helix, field, "helix_steady_state")
    start = _check_start(start)
    shape = _broadcast(helix, field)
    kw = dict(start=start, tol=float(tol), max_iterations=int(max_iterations))
    akw = dict(rtol=float(rtol), max_steps=int(max_steps),
               precision_tol=float(precision_tol))
    traced = any(isinstance(x, jax.core.Tracer)
                 for x in jax.tree_util.tree_leaves((helix, field)))
    if shape != ():
        helix, field = _flatten(helix, field, shape)
    if traced:  # inside jit / grad / vmap: one traceable program, regimes by lax.cond
        def fn(h, f):
            return _state(h, f, asynchronous=bool(asynchronous), **kw, **akw)

        out = (eqx.filter_jit(fn)(helix, field) if shape == ()
               else eqx.filter_jit(jax.vmap(fn))(helix, field))
    elif shape == ():
        out = _sync_single(helix, field, **kw)
        if asynchronous and not bool(out.synchronous) and int(out.status) != 2:
            out = _async_single(out, helix, field, **akw)
    else:
        out = _sync_batch(helix, field, **kw)
        todo = np.flatnonzero(~np.asarray(out.synchronous)
                              & (np.asarray(out.status) != RESULTS.invalid_input))
        if asynchronous and todo.size:
            out = redo_subset(out, todo, lambda o, h, f: _async_batch(o, h, f, **akw), out,
                              helix, field)
    if shape != ():
        out = jax.tree_util.tree_map(lambda x: x.reshape(shape + x.shape[1:]), out)
    if throw and not traced:
        raise_failures(out.status, "helix steady state")
    return out


@eqx.filter_jit
def _sync_single(helix, field, **kw):
    return _sync_state(helix, field, **kw)


@eqx.filter_jit
def _sync_batch(helix, field, **kw):
    return jax.vmap(lambda h, f: _sync_state(h, f, **kw))(helix, field)


@eqx.filter_jit
def _async_single(sync, helix, field, **kw):
    return _async_state(sync, helix, field, **kw)


@eqx.filter_jit
def _async_batch(sync, helix, field, **kw):
    return jax.vmap(lambda s, h, f: _async_state(s, h, f, **kw))(sync, helix, field)


def helix_simulate(helix: Helix, field: RotatingField, t1, *, n_save: int = 201,
                   rtol: float = 1e-11, atol: float = 1e-13, max_steps: int = 1_000_000):
    """The motion from rest in the lab frame (the reference the relative equilibria are
    tested against): body frame = lab frame at ``t = 0``, the body origin at 0.

    The orientation is a quaternion integrated with the stabilising term
    ``lam (1 - |q|^2) q`` (``lam`` the magnetic plus the field's rate), which makes the unit
    sphere attracting, so that drift off SO(3) stays at the integrator's tolerance; the
    rotation matrix is taken of ``q / |q|``. diffrax ``Tsit5`` with a PID controller.

    **Arguments:**

    - ``helix``: one (unbatched) :class:`Helix`; ``field``: one :class:`RotatingField`
      (``jax.vmap`` for a batch).
    - ``t1``: the final time (> 0) [time]; the motion starts at ``t = 0``.
    - ``n_save``: the number of saved times, evenly spaced on ``[0, t1]``; default 201.
    - ``rtol``, ``atol``: diffrax's tolerances; defaults ``1e-11`` and ``1e-13``.
    - ``max_steps``: diffrax's step limit (``RuntimeError`` when reached); default
      1 000 000.

    **Returns:** ``(t, x, Q, drift)``: times (n_save,) [time], positions of the body origin
    (n_save, 3) [length], orientations (n_save, 3, 3) (body to lab frame) and
    ``max | |q| - 1 |`` at the saved times (a scalar).
    """
    _config.ensure_x64()
    _check_pair(helix, field, "helix_simulate")
    if _broadcast(helix, field) != ():
        raise ValueError("helix_simulate integrates one design; vmap it for a batch")
    _check("t1", t1, "pos")
    ts, x, Q, drift, ok = _simulate(helix, field, jnp.asarray(t1, jnp.float64),
                                    int(n_save), float(rtol), float(atol), int(max_steps))
    if not bool(ok):
        raise RuntimeError(f"helix_simulate: the integrator failed before t1={float(t1):g} "
                           f"(max_steps={max_steps} reached, or the step size collapsed); "
                           "raise max_steps or shorten t1")
    return ts, x, Q, drift


@eqx.filter_jit
def _simulate(helix, field, t1, n_save, rtol, atol, max_steps):
    import diffrax

    body = _body(helix)
    lam = _magnetic_rate(body, field) + field.omega
    ts = jnp.linspace(0.0, t1, n_save)
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(_lab_vector_field), diffrax.Tsit5(), 0.0, t1, dt0=None,
        y0=jnp.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]), args=(body, field, lam),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
        saveat=diffrax.SaveAt(ts=ts), max_steps=max_steps, throw=False)
    q = sol.ys[:, 3:]
    Q = jax.vmap(quat_to_matrix)(q)
    drift = jnp.max(jnp.abs(jnp.sqrt(jnp.sum(q**2, axis=1)) - 1))
    return ts, sol.ys[:, :3], Q, drift, sol.result == diffrax.RESULTS.successful
