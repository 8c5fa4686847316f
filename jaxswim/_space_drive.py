"""Drives in space: a periodic field with three components, the chain's periodic orbit under
it, and the transverse drive that swims fastest under the coil limit
(``docs/theory/helix.md``, "Drives in space").

**The drive.** :class:`SpaceDrive`: ``B(t) = B0 b(omega t)`` with the ``K``-harmonic vector
shape ``b(tau) = c + sum_k a_k sin(k tau) + b_k cos(k tau)`` (each coefficient a 3-vector).

**The orbit.** Under a periodic field the chain settles, in general, on a periodic orbit:
its shape repeats every period ``T = 2 pi / omega`` while it moves on by a displacement.
Every body is symmetric about its own axis and so is every spring, so turning all bodies
about their own axes by one angle changes nothing (the gauge of the relative equilibria,
:func:`jaxswim.steady_state_in_space`); the orbit therefore returns up to such a turn
``phi``. :func:`periodic_orbit_in_space` finds it by shooting: the unknowns are the bodies'
rotation vectors ``z`` (lab frame) at ``t = 0`` and ``phi``; the equations are
``vee(Q_i(T) R_x(-phi) Q_i(0)^T) = 0`` for every body and the gauge ``z_1 . t_1 = 0``;
Newton's method with the Jacobian by forward-mode differentiation through the integration
(diffrax Tsit5, ``ForwardMode``, at least ``MIN_STEPS`` steps per period), started from the
state reached after ``settle`` periods from rest. The mean velocity is the displacement over
the period; the power is integrated with the motion. The Floquet multipliers are those of
the return map on the shapes (the gauge's multiplier, 1, taken out).

**The design.** :func:`optimize_drive_in_space` maximises the speed ``|V|`` (or ``eta =
|V|^2 / P``) over ``B = B0 (1, epsilon w_y, epsilon w_z)``: the bias along ``x`` held, the
``4 K`` coefficients of the transverse coils free, by SLSQP (:func:`jaxswim._solver.slsqp`)
under ``|w(tau_g)|^2 <= 1`` at ``G = max(256, 64 K)`` phases; the gradient is exact (the
implicit-function theorem on the shooting equations, one forward-mode pass). The returned
drive's transverse part is divided by ``max(1, max_tau |w|)`` (the peak polished by
Newton's method), so the bound holds on the drive applied, not only at the phases. An orbit
that is not stable has no value (SLSQP backs away from it). The planar coil sinusoid ``w =
(sin tau, 0)`` is the scale; the best planar drive (``w_z = 0``) is solved first, then the
drive in space from the planar optimum, the circular drives and random shapes.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import _config
from ._chain import as_chain
from ._chain3d import (TWIST_RATIO, _no_wall, _perturbed_start, height_offset, planar_state,
                       power3d, rates3d)
from ._checks import _is_concrete, _real_array, _show
from ._metrics import RESULTS, StatusNames
from ._so3 import quat_to_matrix, vee_asym

#: Shooting: the periodicity residual (the largest rotation-vector entry [rad]) below which
#: the orbit is converged, the Newton iterations allowed, and the largest body turn [rad] of
#: one Newton step (a longer step is shortened to it).
TOL = 1e-10
MAX_NEWTON = 25
MAX_TURN = 0.5
#: The fewest integration steps per period (the step bound ``T / MIN_STEPS``).
MIN_STEPS = 512
#: Field turns integrated from rest before Newton's method starts.
SETTLE = 10
#: Multipliers within this of 1 in modulus count as not stable.
STABLE_MARGIN = 1e-9


# --------------------------------------------------------------------------- the drive


def _vector(name, value, shape_tail):
    arr = _real_array(name, value)
    if arr.shape[arr.ndim - len(shape_tail):] != shape_tail or arr.ndim < len(shape_tail):
        raise ValueError(f"{name} must have shape (..., {', '.join(map(str, shape_tail))}); "
                         f"got {name}.shape={arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite; got {name}={_show(arr)}")
    return arr


class SpaceDrive(eqx.Module):
    """A periodic field in space: ``B(t) = B0 b(omega t)``, ``b(tau) = c + sum_k a_k sin(k
    tau) + b_k cos(k tau)``.

    **Fields:**

    - ``c``: the constant part of the shape, shape ``(3,)`` [-].
    - ``a``: the sine coefficients, shape ``(K, 3)``: row ``k - 1`` is harmonic ``k``'s
      vector [-].
    - ``b``: the cosine coefficients, shape ``(K, 3)`` (default zeros) [-].
    - ``B0``: the field unit (> 0) [T]; default 1 (the filament preset's).
    - ``omega``: the angular frequency of the fundamental (> 0) [rad / time]; default 1.

    Concrete values are checked here. :meth:`peak` is the field's peak ``max_tau |b(tau)|``
    in units of ``B0`` (what a coil limit bounds).
    """

    c: jax.Array
    a: jax.Array
    b: jax.Array
    B0: jax.Array
    omega: jax.Array

    def __init__(self, c, a, b=None, B0=1.0, omega=1.0):
        _config.ensure_x64()
        if all(_is_concrete(v) for v in (c, a)) and (b is None or _is_concrete(b)):
            c = _vector("c", c, (3,))
            a = _vector("a", a, (3,))
            if a.ndim != 2 or a.shape[0] < 1:
                raise ValueError(f"a must have shape (K, 3) with K >= 1; got a.shape={a.shape}")
            b = np.zeros_like(a) if b is None else _vector("b", b, (3,))
            if b.shape != a.shape:
                raise ValueError(f"b must have the shape of a, {a.shape}; got "
                                 f"b.shape={b.shape}")
        elif b is None:
            b = jnp.zeros_like(a)
        for name, v in (("B0", B0), ("omega", omega)):
            if _is_concrete(v):
                arr = _real_array(name, v)
                if arr.ndim or not (np.isfinite(arr) and arr > 0):
                    raise ValueError(f"{name} must be a positive finite number; got "
                                     f"{name}={_show(v)}")
        self.c = jnp.asarray(c, jnp.float64)
        self.a = jnp.asarray(a, jnp.float64)
        self.b = jnp.asarray(b, jnp.float64)
        self.B0 = jnp.asarray(B0, jnp.float64)
        self.omega = jnp.asarray(omega, jnp.float64)

    @property
    def harmonics(self) -> int:
        """``K`` (static)."""
        return self.a.shape[0]

    def shape(self, tau):
        """``b(tau)`` (3,) at the phase ``tau`` (scalar)."""
        k = jnp.arange(1, self.harmonics + 1)
        return self.c + jnp.sin(k * tau) @ self.a + jnp.cos(k * tau) @ self.b

    def at(self, t):
        """The field (3,) at time ``t`` [T]."""
        return self.B0 * self.shape(self.omega * t)

    def peak(self) -> float:
        """``max_tau |b(tau)|`` (one concrete drive), to about 1e-13 (:func:`shape_peak`)."""
        return shape_peak(np.asarray(self.c), np.asarray(self.a), np.asarray(self.b))

    def vector(self):
        """The coefficients as one vector ``(c, a, b)`` flattened, ``3 (2 K + 1)``."""
        return jnp.concatenate([self.c, self.a.ravel(), self.b.ravel()])

    @classmethod
    def from_vector(cls, x, harmonics: int, B0=1.0, omega=1.0) -> "SpaceDrive":
        """The drive of the coefficient vector ``x = (c, a, b)`` (:meth:`vector`)."""
        K = int(harmonics)
        x = jnp.asarray(x, jnp.float64)
        return cls(x[:3], x[3:3 + 3 * K].reshape(K, 3), x[3 + 3 * K:].reshape(K, 3), B0,
                   omega)


def _basis(K, tau):
    """``(G, 2K + 1)``: the columns ``1, sin(k tau), cos(k tau)`` at the phases ``tau``."""
    k = np.arange(1, K + 1)
    return np.concatenate([np.ones((tau.size, 1)), np.sin(np.outer(tau, k)),
                           np.cos(np.outer(tau, k))], axis=1)


def _coefficient_matrix(c, a, b):
    """``(2K + 1, 3)``: the rows ``c, a_1..a_K, b_1..b_K``."""
    return np.concatenate([np.asarray(c)[None], np.asarray(a), np.asarray(b)], axis=0)


def shape_peak(c, a, b, *, grid: int = 512) -> float:
    """``max_tau |b(tau)|`` of the shape ``(c, a, b)``: the largest of ``grid K`` samples,
    polished by Newton's method on ``d |b|^2 / d tau = 0`` (a few steps; to about 1e-13)."""
    a = np.asarray(a, float)
    K = a.shape[0]
    C = _coefficient_matrix(c, a, b)
    k = np.arange(1, K + 1)
    tau = 2 * math.pi * np.arange(grid * K) / (grid * K)
    v = _basis(K, tau) @ C
    s = np.sum(v * v, axis=1)
    best = float(np.max(s))
    for t in tau[np.argsort(s)[-4:]]:
        for _ in range(8):
            b0 = _basis(K, np.array([t])) @ C
            d1 = np.concatenate([[0.0], k * np.cos(k * t), -k * np.sin(k * t)])[None] @ C
            d2 = np.concatenate([[0.0], -k**2 * np.sin(k * t), -k**2 * np.cos(k * t)])[None] @ C
            g = 2 * float(np.sum(b0 * d1))
            h = 2 * float(np.sum(d1 * d1 + b0 * d2))
            if h >= 0:
                break
            t = t - g / h
        bt = _basis(K, np.array([t])) @ C
        best = max(best, float(np.sum(bt * bt)))
    return math.sqrt(best)


def check_drive(field, fn) -> SpaceDrive | None:
    if field is None or isinstance(field, SpaceDrive):
        return field
    raise ValueError(f"{fn}: field must be None (the chain's own planar drive) or a "
                     f"jaxswim.SpaceDrive; got field={field!r}")


# --------------------------------------------------------------------------- the orbit


class SpaceOrbit(StatusNames, eqx.Module):
    """The periodic orbit of a chain in space under a periodic drive
    (:func:`periodic_orbit_in_space`).

    **Fields:**

    - ``velocity`` (3,): the mean velocity of joint 0 over a period (its displacement over
      ``T``) [length / time]; ``V``: its magnitude, the speed.
    - ``P``: the mean power of the field on the moments [power]; ``P_dissipation``: the mean
      power the fluid dissipates (equal to ``P`` over a period: a check); ``eta``:
      ``V^2 / P``.
    - ``tilt``: the mean elevation of the cargo's axis (from its centre towards joint 0)
      over the plane ``z = 0`` [rad]: over a wall, positive is the tail raised.
    - ``multipliers`` (3 N + 2,): the Floquet multipliers of the shapes (complex; the gauge's
      multiplier 1 taken out); ``stable``: every ``|mu| < 1``.
    - ``spin``: the turn ``phi`` [rad] of every body about its own axis over a period (the
      gauge: it does not change the shape).
    - ``residual``: the periodicity residual at the end [rad]; ``iterations``: Newton's.
    - ``state`` (3 + 4 (N + 1),): the state at ``t = 0`` on the orbit (joint 0 at the origin,
      the bodies' quaternions): a ``start`` that needs no settling.
    - ``status``: a :class:`~jaxswim.RESULTS` code: ``successful``,
      ``newton_not_converged``, ``integrator_failed`` or ``unstable`` (solved, but a
      multiplier has ``|mu| >= 1``).
    """

    velocity: jax.Array
    V: jax.Array
    P: jax.Array
    P_dissipation: jax.Array
    eta: jax.Array
    tilt: jax.Array
    multipliers: jax.Array
    stable: jax.Array
    spin: jax.Array
    residual: jax.Array
    iterations: jax.Array
    state: jax.Array
    status: jax.Array


def _rx(phi):
    c, s = jnp.cos(phi), jnp.sin(phi)
    o, z = jnp.ones_like(phi), jnp.zeros_like(phi)
    return jnp.stack([jnp.stack([o, z, z]), jnp.stack([z, c, -s]), jnp.stack([z, s, c])])


#: The extra components integrated with the motion: the field's power, the power
#: dissipated and the cargo axis's elevation (for their means over the period).
_EXTRA = 3


def _augmented(t, y, args):
    """The chain's rates and, as :data:`_EXTRA` extra components, the field's power, the
    power dissipated and the elevation ``asin(e_z . e_c)`` of the cargo's axis ``e_c``
    (from its centre towards joint 0) [rad]."""
    ch, field, twist, axial_drag = args[:4]
    dy, (Qs, u, B) = rates3d(t, y[:-_EXTRA], args)
    P, Pd = power3d(ch, Qs, u, B, axial_drag=axial_drag, z0=height_offset(t, y, args))
    tilt = jnp.arcsin(jnp.clip(Qs[0, 2, 0], -1.0, 1.0))
    return jnp.concatenate([dy, jnp.stack([P, Pd, tilt])])


def _period_of(ch, field):
    return 2 * math.pi / (ch.omega if field is None else field.omega)


def _walled(ch) -> bool:
    """Whether the chain has a wall (static: ``Chain.wall`` is ``None`` or an array)."""
    return getattr(ch, "wall", None) is not None


def _map(x, ch, field, y_ref, twist, axial_drag, rtol, max_steps):
    """The shooting equations at ``x = (z, phi)`` (over a wall ``x = (z, phi, d)``, ``d``
    the drift rate of joint 0's height) from the reference state ``y_ref``: ``(residual
    (3 N + 4,) (over a wall, with ``displacement_z / T - d`` last), (displacement (3,),
    energy, dissipated, integrator ok, integrated elevation))``."""
    import diffrax

    N = ch.l.shape[0]
    n = 3 * (N + 1)
    z, phi = x[:n], x[n]
    y0 = _perturbed_start(y_ref, z, N).at[:3].set(0.0)
    T = _period_of(ch, field)
    args = (ch, field, twist, axial_drag) + ((x[n + 1],) if _walled(ch) else ())
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(_augmented), diffrax.Tsit5(), 0.0, T, dt0=None,
        y0=jnp.concatenate([y0, jnp.zeros(_EXTRA)]), args=args,
        # the step is bounded: the controller sees the state, not its tangents, and a state
        # at rest (a constant field along the straight chain) would take one step over the
        # period, outside the explicit method's stability region for the perturbations
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=rtol * 1e-2,
                                                  dtmax=T / MIN_STEPS),
        adjoint=diffrax.ForwardMode(), max_steps=max_steps, throw=False)
    yT = sol.ys[-1]
    Q0 = jax.vmap(quat_to_matrix)(y0[3:].reshape(N + 1, 4))
    QT = jax.vmap(quat_to_matrix)(yT[3:3 + 4 * (N + 1)].reshape(N + 1, 4))
    back = _rx(-phi)
    r = jax.vmap(lambda qt, q0: vee_asym(qt @ back @ q0.T))(QT, Q0).ravel()
    gauge = z[3:6] @ jax.vmap(quat_to_matrix)(y_ref[3:].reshape(N + 1, 4))[1, :, 0]
    ok = sol.result == diffrax.RESULTS.successful
    eqs = [r, gauge[None]] + ([(yT[2] / T - x[n + 1])[None]] if _walled(ch) else [])
    E, Ed, tilt = yT[-3], yT[-2], yT[-1]
    return jnp.concatenate(eqs), (yT[:3], E, Ed, ok, tilt)


def _reduced_multipliers(J, y_ref, N):
    """The multipliers of the return map on the shapes: ``M = I + dr/dz`` has the gauge's
    eigenvector (every body turned about its own axis) with multiplier 1; on the orthogonal
    complement ``B`` of it, ``B^T M B`` has the others."""
    n = 3 * (N + 1)
    M = jnp.eye(n) + J[:n, :n]
    t = jax.vmap(quat_to_matrix)(y_ref[3:].reshape(N + 1, 4))[:, :, 0].ravel()
    g = t / jnp.linalg.norm(t)
    _, _, Vt = jnp.linalg.svd(g[None, :])
    Bc = Vt[1:].T
    return jnp.linalg.eigvals(Bc.T @ M @ Bc)


@eqx.filter_jit  # one program per chain structure and drive kind, whatever the values
def _shoot(ch, field, y_ref, twist, axial_drag, rtol, tol, max_steps):
    """Newton's method on the shooting equations from ``y_ref`` (``x = 0``)."""
    N = ch.l.shape[0]
    n = 3 * (N + 1)

    def f(x):
        r, aux = _map(x, ch, field, y_ref, twist, axial_drag, rtol, max_steps)
        return r, (r, aux)

    def evaluate(x):
        J, (r, aux) = jax.jacfwd(f, has_aux=True)(x)
        err = jnp.max(jnp.abs(r[:n]))
        if _walled(ch):  # the drift equation, in length per period
            err = jnp.maximum(err, jnp.abs(r[n + 1]) * _period_of(ch, field))
        err = jnp.where(jnp.isfinite(err) & aux[3], err, jnp.inf)
        return J, r, aux, err

    def cond(c):
        return (c[4] > tol) & (c[5] < MAX_NEWTON) & jnp.isfinite(c[4])

    def step(c):
        x, J, r, _, _, k = c
        dx = -jnp.linalg.solve(J, r)
        size = jnp.max(jnp.abs(dx[:n]))
        dx = jnp.where(size > MAX_TURN, dx * MAX_TURN / size, dx)
        xn = x + jnp.where(jnp.all(jnp.isfinite(dx)), dx, jnp.nan)
        Jn, rn, auxn, errn = evaluate(xn)
        return xn, Jn, rn, auxn, errn, k + 1

    x0 = jnp.zeros(n + 2 if _walled(ch) else n + 1)
    J0, r0, aux0, err0 = evaluate(x0)
    x, J, r, aux, err, k = jax.lax.while_loop(cond, step, (x0, J0, r0, aux0, err0, 0))
    y0 = _perturbed_start(y_ref, x[:n], N).at[:3].set(0.0)
    return x, J, aux, err, k, y0


def _settled(ch, field, start, settle, twist, axial_drag, rtol, max_steps):
    """The state at ``t = 0`` (mod ``T``) to shoot from: ``start`` integrated over
    ``settle`` periods."""
    from ._chain3d import simulate3d

    N = ch.l.shape[0]
    y0 = planar_state(ch, jnp.zeros(N + 3)) if start is None else jnp.asarray(start)
    if settle == 0:
        return y0.at[:3].set(0.0)
    T = _period_of(ch, field)
    if _walled(ch):  # one period at a time from the height itself: the height held
        for _ in range(settle):
            _, ys = simulate3d(ch, T, field=field, y0=y0.at[:3].set(0.0), twist=twist,
                               axial_drag=axial_drag, rtol=max(rtol, 1e-9), atol=1e-11,
                               max_steps=max_steps)
            y0 = ys[-1]
        return y0.at[:3].set(0.0)
    _, ys = simulate3d(ch, settle * T, field=field, y0=y0, twist=twist,
                       axial_drag=axial_drag, rtol=max(rtol, 1e-9), atol=1e-11,
                       max_steps=max_steps)
    return ys[-1].at[:3].set(0.0)


def _orbit(ch, field, y_ref, twist, axial_drag, rtol, tol, max_steps) -> SpaceOrbit:
    N = ch.l.shape[0]
    x, J, aux, err, k, y0 = _shoot(ch, field, y_ref, twist, axial_drag, rtol, tol, max_steps)
    T = _period_of(ch, field)
    disp, E, Ed, ok, tilt = aux
    mu = _reduced_multipliers(J, y0, N)
    stable = jnp.all(jnp.abs(mu) < 1 - STABLE_MARGIN)
    status = jnp.where(~ok, RESULTS.integrator_failed,
                       jnp.where(err > tol, RESULTS.newton_not_converged,
                                 jnp.where(stable, RESULTS.successful, RESULTS.unstable)))
    vel = disp / T
    V = jnp.linalg.norm(vel)
    P = E / T
    return SpaceOrbit(velocity=vel, V=V, P=P, P_dissipation=Ed / T, eta=V**2 / P,
                      tilt=tilt / T, multipliers=mu, stable=stable, spin=x[N * 3 + 3],
                      residual=err,
                      iterations=jnp.asarray(k), state=y0, status=jnp.asarray(status))


def _check_chain(model, fn, wall=False):
    ch = as_chain(model)
    if ch.l.ndim != 1 or np.ndim(ch.r) != 0:
        raise ValueError(f"{fn} takes one design at a time; got link lengths of shape "
                         f"{tuple(ch.l.shape)}")
    if not wall:
        _no_wall(ch)
    elif ch.wall is not None and np.ndim(ch.wall):
        raise ValueError(f"{fn} takes one design at a time; got wall of shape "
                         f"{tuple(np.shape(ch.wall))}")
    if ch.hydrodynamics.kind != "rft":
        raise ValueError(f"{fn}: the chain in space has RFT drag only; got hydrodynamics="
                         f"{ch.hydrodynamics.kind!r}")
    if _is_concrete(ch.r) and not float(ch.r) > 0:
        raise ValueError(f"{fn} needs a cargo (r > 0); got r={float(ch.r)!r}")
    return ch


def _check_positive(name, value, integer=False, allow_zero=False):
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, bool) and math.isfinite(value) and (value >= 0 if allow_zero else value > 0)
    if integer:
        ok = ok and float(value) == int(value)
    if not ok:
        rule = ("a non-negative integer" if allow_zero else "a positive integer") if integer \
            else "a positive finite number"
        raise ValueError(f"{name} must be {rule}; got {name}={value!r}")


def periodic_orbit_in_space(model, field=None, *, start=None, settle: int = SETTLE,
                            twist=TWIST_RATIO, axial_drag=1.0, rtol=1e-10, tol=TOL,
                            max_steps=100_000, throw=True) -> SpaceOrbit:
    """The periodic orbit of the chain in space under a periodic drive, by shooting (module
    docstring; ``docs/theory/helix.md``, "Drives in space").

    **Arguments:**

    - ``model``: a :class:`~jaxswim.Chain` or :class:`~jaxswim.Swimmer` with RFT drag and a
      cargo (``r > 0``). With a wall (``Chain.wall = h``: joint 0's height over it at ``t =
      0``) the orbit is the drift-subtracted one (``docs/theory/wall.md``, "The chain in
      space over the wall"): ``velocity[2]`` is the drift along the wall's normal, an
      unknown of the shooting, and the heights the drag sees repeat every period.
    - ``field``: a :class:`SpaceDrive`, or ``None`` (default: the chain's own planar drive,
      ``B0``, ``omega``, ``epsilon``, its waveform).
    - ``start``: the state ``(3 + 4 (N + 1),)`` to settle from (default: rest, every body
      along ``+x``), e.g. another orbit's ``state``.
    - ``settle``: field periods integrated from ``start`` before Newton's method (default
      10; 0 shoots from ``start`` itself).
    - ``twist``, ``axial_drag``: the joints' twist stiffness over their bending stiffness
      (default 2/3) and a link's spin drag over its bending drag (default 1), as in
      :func:`jaxswim.simulate3d`.
    - ``rtol``: diffrax's relative tolerance over the period (absolute: ``rtol * 1e-2``);
      default ``1e-10``. ``tol``: the periodicity residual to reach [rad]; default
      ``1e-10``. ``max_steps``: the integrator's step limit per period.
    - ``throw``: raise ``RuntimeError`` (naming the status) when the orbit is not found or
      not stable (default); ``False`` returns it with its ``status``.

    **Returns:** a :class:`SpaceOrbit`.
    """
    _config.ensure_x64()
    fn = "periodic_orbit_in_space"
    ch = _check_chain(model, fn, wall=True)
    field = check_drive(field, fn)
    _check_positive("settle", settle, integer=True, allow_zero=True)
    _check_positive("rtol", rtol)
    _check_positive("tol", tol)
    _check_positive("max_steps", max_steps, integer=True)
    _check_positive("twist", twist)
    _check_positive("axial_drag", axial_drag)
    N = ch.l.shape[0]
    if start is not None:
        arr = _real_array("start", start)
        if arr.shape != (3 + 4 * (N + 1),) or not np.all(np.isfinite(arr)):
            raise ValueError(f"start must be a finite state of shape ({3 + 4 * (N + 1)},); "
                             f"got shape {arr.shape}")
    y_ref = _settled(ch, field, start, int(settle), twist, axial_drag, rtol, int(max_steps))
    out = _orbit(ch, field, y_ref, float(twist), float(axial_drag), float(rtol), float(tol),
                 int(max_steps))
    if throw and int(out.status) != RESULTS.successful:
        raise RuntimeError(f"{fn}: {RESULTS.name(int(out.status))}: "
                           f"{RESULTS.message(int(out.status))} (residual "
                           f"{float(out.residual):.3g} rad after {int(out.iterations)} Newton "
                           f"iterations; largest |mu| {float(jnp.max(jnp.abs(out.multipliers))):.6g})")
    return out


@eqx.filter_jit
def _orbit_gradient(ch, x, K, y0, spin, twist, axial_drag, rtol, max_steps):
    """The velocity (3,), power and their gradients in the drive's coefficients ``x`` at the
    orbit through ``y0`` with the turn ``spin`` (the shooting solved there), by the
    implicit-function theorem: one forward-mode pass over ``(z, phi, x)``."""
    N = ch.l.shape[0]
    n = 3 * (N + 1)
    T = 2 * math.pi / ch.omega

    def g(w):
        field = SpaceDrive.from_vector(w[n + 1:], K, ch.B0, ch.omega)
        r, (disp, E, *_) = _map(w[:n + 1], ch, field, y0, twist, axial_drag, rtol,
                                  max_steps)
        out = jnp.concatenate([disp / T, (E / T)[None]])
        return jnp.concatenate([r, out]), out

    w = jnp.concatenate([jnp.zeros(n), jnp.reshape(spin, (1,)), x])
    D, out = jax.jacfwd(g, has_aux=True)(w)
    m = n + 1
    Rs, Rx = D[:m, :m], D[:m, m:]
    Os, Ox = D[m:, :m], D[m:, m:]
    return out, Ox - Os @ jnp.linalg.solve(Rs, Rx)


# --------------------------------------------------------------------------- the design


SPACE_DRIVE_OBJECTIVES = ("V", "eta")
#: value of the scaled objective where the orbit fails (SLSQP backs off from it)
_FAILED = 1e3


@dataclasses.dataclass(frozen=True)
class SpaceDriveResult:
    """The transverse drive in space that swims fastest under the coil limit
    (:func:`optimize_drive_in_space`). Units are the chain's (the filament preset's: speed
    ``L omega``, power ``zeta_n L^3 omega^2``).

    **Fields:**

    - ``objective``: ``"V"`` (the speed ``|V|``) or ``"eta"`` (``|V|^2 / P``); ``value``:
      its value for the returned drive; ``epsilon``: the bound on the transverse field.
    - ``harmonics``: ``K``; ``drive``: the optimal :class:`SpaceDrive` (``c = (1, 0, 0)``,
      transverse harmonics); ``peak``: its ``max_tau |b|`` (at most ``sqrt(1 +
      epsilon^2)``).
    - ``V``, ``velocity`` (3,), ``P``, ``eta``, ``multipliers``: the orbit under it.
    - ``planar``: the same for the best planar drive (every ``z`` coefficient zero), a
      dict ``{value, V, velocity, P, eta, drive, peak, status}``; ``sinusoid``: for the
      planar coil sinusoid ``b = (1, epsilon sin tau, 0)`` (the same peak).
    - ``gain_planar``, ``gain_sinusoid``: ``value`` over theirs.
    - ``converged``, ``status``, ``reason``: of the drive in space (a
      :class:`~jaxswim.RESULTS` name and message); ``message``: SLSQP's.
    - ``iterations``, ``evaluations``: of the best start; ``starts``: ``{value, kind,
      status}`` of every start in space; ``seconds``: the wall time of the whole solve.
    """

    objective: str
    value: float
    epsilon: float
    harmonics: int
    drive: SpaceDrive
    peak: float
    V: float
    velocity: np.ndarray
    P: float
    eta: float
    multipliers: np.ndarray
    planar: dict
    sinusoid: dict
    gain_planar: float
    gain_sinusoid: float
    converged: bool
    status: str
    reason: str
    message: str
    iterations: int
    evaluations: int
    starts: dict
    seconds: float

    def to_dict(self) -> dict:
        """A JSON-ready dict (lists and floats)."""

        def drive_dict(d):
            return dict(c=np.asarray(d.c).tolist(), a=np.asarray(d.a).tolist(),
                        b=np.asarray(d.b).tolist())

        def ref(r):
            return {k: (drive_dict(v) if k == "drive" else
                        np.asarray(v).tolist() if isinstance(v, np.ndarray) else v)
                    for k, v in r.items()}

        return dict(objective=self.objective, value=self.value, epsilon=self.epsilon,
                    harmonics=self.harmonics, drive=drive_dict(self.drive), peak=self.peak,
                    V=self.V, velocity=np.asarray(self.velocity).tolist(), P=self.P,
                    eta=self.eta, multipliers_abs=np.abs(self.multipliers).tolist(),
                    planar=ref(self.planar), sinusoid=ref(self.sinusoid),
                    gain_planar=self.gain_planar, gain_sinusoid=self.gain_sinusoid,
                    converged=self.converged, status=self.status, reason=self.reason,
                    message=self.message, iterations=self.iterations,
                    evaluations=self.evaluations,
                    starts={k: np.asarray(v).tolist() for k, v in self.starts.items()},
                    seconds=self.seconds)


def _as_matrix(x, K):
    """``(2K + 1, 3)`` rows ``c, a_1..a_K, b_1..b_K`` of the vector ``x = (c, a, b)``."""
    return np.concatenate([x[:3][None], x[3:3 + 3 * K].reshape(K, 3),
                           x[3 + 3 * K:].reshape(K, 3)], axis=0)


def _lock(K, kind):
    """Which coefficients of ``x`` are held (at their start's values): the bias ``c`` and
    every ``x`` harmonic always; for ``"planar"`` every ``z`` coefficient too."""
    lock = np.zeros((2 * K + 1, 3), bool)
    lock[0] = True
    lock[:, 0] = True
    if kind == "planar":
        lock[:, 2] = True
    return lock.ravel()


def _transverse_peak(x, K):
    """``max_tau |b(tau) - c|``: the peak of the transverse field."""
    C = _as_matrix(x, K)
    return shape_peak(np.zeros(3), C[1:K + 1], C[K + 1:])


def _drive_x(K, epsilon, sin_y=(), cos_y=(), sin_z=(), cos_z=()):
    """``x`` of ``b = (1, epsilon w_y, epsilon w_z)`` with the listed harmonics
    ``(k, coefficient)`` of ``w``."""
    C = np.zeros((2 * K + 1, 3))
    C[0, 0] = 1.0
    for rows, col, off in ((sin_y, 1, 0), (cos_y, 1, K), (sin_z, 2, 0), (cos_z, 2, K)):
        for k, v in rows:
            C[off + k, col] = epsilon * v
    return C.ravel()


def _starts(K, kind, epsilon, best, n_starts, seed):
    """``(x, label)`` starts: ``"planar"``: the sinusoid and the square wave's truncation;
    ``"space"``: the planar optimum ``best``, the circular drive ``(sin k tau, cos k tau)`` at
    ``k = 1`` and ``k = K`` (a field turning about the bias: a conical field), then random
    shapes, every one scaled onto the bound."""
    if kind == "planar":
        out = [(_drive_x(K, epsilon, sin_y=[(1, 1.0)]), "sinusoid")]
        if K > 1:
            sq = [(k, 4 / (math.pi * k)) for k in range(1, K + 1, 2)]
            out.append((_drive_x(K, epsilon, sin_y=sq), "square"))
    else:
        out = [(best.copy(), "planar optimum")]
        for k in sorted({1, K}):
            out.append((_drive_x(K, epsilon, sin_y=[(k, 1.0)], cos_z=[(k, 1.0)]),
                        f"circular k={k}"))
    rng = np.random.default_rng(seed)
    lock = _lock(K, kind)
    base = _drive_x(K, epsilon)
    while len(out) < n_starts:
        C = rng.normal(size=(2 * K + 1, 3)) / np.sqrt(np.r_[1.0, np.arange(1, K + 1),
                                                            np.arange(1, K + 1)])[:, None]
        out.append((np.where(lock, base, epsilon * C.ravel()), "random"))
    return [(_onto(x, K, epsilon), label) for x, label in out[:max(n_starts, 1)]]


def _onto(x, K, epsilon):
    """``x`` with its transverse part scaled onto the bound ``epsilon``."""
    base = _drive_x(K, 1.0)
    return base + (x - base) * epsilon / _transverse_peak(x, K)


def _feasible(x, K, epsilon):
    """``x`` with its transverse part divided by ``max(1, peak / epsilon)``."""
    base = _drive_x(K, 1.0)
    return base + (x - base) / max(1.0, _transverse_peak(x, K) / epsilon)


def optimize_drive_in_space(model, harmonics: int = 3, *, epsilon: float = 1.0,
                            objective="V", n_starts: int = 4, seed: int = 0,
                            max_iterations: int = 100, ftol: float = 1e-12,
                            twist=TWIST_RATIO, axial_drag=1.0, rtol=1e-9, settle=SETTLE,
                            progress=None) -> SpaceDriveResult:
    """The transverse drive in space of ``K`` harmonics that maximises the chain's speed (or
    ``eta``) under the coil limit (``docs/theory/helix.md``, "Drives in space").

    The drive is ``B = B0 (1, epsilon w_y, epsilon w_z)``: a fixed bias along ``x`` and two
    transverse coils, each ``w`` of ``K`` harmonics (``4 K`` coefficients), under
    ``max_tau |w(tau)| <= 1``, i.e. ``max_t |B(t)| <= B0 sqrt(1 + epsilon^2)``. The
    planar restriction (``w_z = 0``) is the planar coil waveform problem
    (``optimize(..., waveform=K, actuation="coils", model="full")``); the reference
    ``sinusoid`` is ``w = (sin tau, 0)`` of the same peak.

    **Arguments:**

    - ``model``: a :class:`~jaxswim.Chain` (RFT, a cargo, no wall), e.g.
      ``Chain.filament(4, 3, 2, 10)``: its ``B0`` and ``omega`` are the field's unit and
      fundamental; its own drive is not used.
    - ``harmonics``: ``K >= 1`` (default 3).
    - ``epsilon``: the bound on the transverse field, in units of the bias (> 0; default 1).
    - ``objective``: ``"V"`` (default: the speed ``|V|``) or ``"eta"``.
    - ``n_starts``: SLSQP starts in space (default 4: the planar optimum, the circular
      drives at ``k = 1`` and ``k = K``, random shapes); the planar problem starts from the
      sinusoid and the square wave.
    - ``seed``: of the random starts. ``max_iterations``: SLSQP's per start (default 100).
      ``ftol``: SLSQP's (default ``1e-12``, as the planar waveform optimiser's, on the
      objective scaled by the sinusoid's).
    - ``twist``, ``axial_drag``: as in :func:`periodic_orbit_in_space`.
    - ``rtol``: the integration's relative tolerance (default ``1e-9``); ``settle``: periods
      from rest before a shooting from rest (default 10; the others shoot from the orbit
      of the evaluation before).
    - ``progress``: print a line per start to stderr (default: when stderr is a terminal).

    **Returns:** a :class:`SpaceDriveResult`. ``Ctrl-C`` during a start in space returns the
    best of the starts finished.
    """
    from ._solver import slsqp

    _config.ensure_x64()
    fn = "optimize_drive_in_space"
    ch = _check_chain(model, fn)
    _check_positive("harmonics", harmonics, integer=True)
    _check_positive("epsilon", epsilon)
    _check_positive("n_starts", n_starts, integer=True)
    _check_positive("max_iterations", max_iterations, integer=True)
    _check_positive("ftol", ftol)
    _check_positive("rtol", rtol)
    _check_positive("settle", settle, integer=True, allow_zero=True)
    if objective not in SPACE_DRIVE_OBJECTIVES:
        raise ValueError(f"objective must be one of {', '.join(SPACE_DRIVE_OBJECTIVES)}; got "
                         f"objective={objective!r}")
    K, eps = int(harmonics), float(epsilon)
    if progress is None:
        progress = sys.stderr.isatty()
    t_start = time.perf_counter()
    twist, axial_drag, rtol = float(twist), float(axial_drag), float(rtol)
    max_steps = 100_000
    state = {"y": None}
    G = max(256, 64 * K)
    E = _basis(K, 2 * math.pi * np.arange(G) / G)[:, 1:]  # (G, 2K): the harmonics
    n = 3 * (2 * K + 1)

    def orbit_at(x, fresh):
        field = SpaceDrive.from_vector(x, K, ch.B0, ch.omega)
        y_ref = (_settled(ch, field, None, int(settle), twist, axial_drag, rtol, max_steps)
                 if fresh or state["y"] is None else state["y"])
        orb = _orbit(ch, field, y_ref, twist, axial_drag, rtol, TOL, max_steps)
        if int(orb.status) != RESULTS.successful and not fresh:
            return orbit_at(x, True)  # the orbit before was not a good start: from rest
        if int(orb.status) == RESULTS.successful:
            state["y"] = orb.state
        return orb

    def value_of(vel, P):
        V = float(np.linalg.norm(vel))
        return V if objective == "V" else V**2 / P

    def value_and_grad(x, scale):
        orb = orbit_at(np.asarray(x, float), False)
        if int(orb.status) != RESULTS.successful:
            return _FAILED, np.zeros_like(x)
        out, D = _orbit_gradient(ch, jnp.asarray(x), K, orb.state, orb.spin, twist,
                                 axial_drag, rtol, max_steps)
        out, D = np.asarray(out), np.asarray(D)
        vel, P = out[:3], out[3]
        V = float(np.linalg.norm(vel))
        dV = vel @ D[:3] / V
        g = dV if objective == "V" else 2 * V * dV / P - V**2 / P**2 * D[3]
        return -value_of(vel, P) / scale, -g / scale

    def transverse(x):
        return E @ _as_matrix(x, K)[1:, 1:]  # (G, 2): w_y, w_z times epsilon

    cons = [{"type": "ineq", "fun": lambda x: eps**2 - np.sum(transverse(x) ** 2, axis=1),
             "jac": lambda x: np.concatenate(
                 [np.zeros((G, 2 * K + 1, 1)), -2 * np.einsum("gj,gr->grj", transverse(x),
                                                               np.concatenate(
                     [np.zeros((G, 1)), E], axis=1))], axis=2).reshape(G, n)}]

    def record(x, orb, code, message, nit, evals, label):
        vel = np.asarray(orb.velocity)
        ok = int(orb.status) == RESULTS.successful
        if not ok:
            code = int(orb.status)
        return dict(x=x, value=value_of(vel, float(orb.P)) if ok else math.nan,
                    V=float(orb.V), velocity=vel, P=float(orb.P), eta=float(orb.eta),
                    multipliers=np.asarray(orb.multipliers), code=code, message=message,
                    nit=nit, evals=evals, kind=label)

    def report(kind, i, count, r):
        if progress:
            print(f"{fn}: {kind} start {i + 1}/{count} ({r['kind']}): {objective} = "
                  f"{r['value']:.6g}, {RESULTS.name(r['code'])}, "
                  f"{time.perf_counter() - t_start:.0f} s", file=sys.stderr)

    x_sin = _drive_x(K, eps, sin_y=[(1, 1.0)])
    sin_run = record(x_sin, orbit_at(x_sin, True), RESULTS.successful, "", 0, 1, "sinusoid")
    if not math.isfinite(sin_run["value"]) or sin_run["value"] == 0:
        raise RuntimeError(f"{fn}: the planar sinusoid has no stable orbit with a speed "
                           f"(status {RESULTS.name(sin_run['code'])}); nothing to scale by")
    scale = sin_run["value"]

    def solve(kind, best, n_starts_):
        lock = _lock(K, kind)
        runs = []
        starts = _starts(K, kind, eps, best, n_starts_, seed)
        for i, (x0, label) in enumerate(starts):
            bounds = [(float(v), float(v)) if lk else (-2.0 * eps, 2.0 * eps)
                      for lk, v in zip(lock, x0)]
            try:
                orbit_at(x0, True)  # each start from rest
                x, code, message, nit, evals = slsqp(
                    lambda v: value_and_grad(v, scale), x0, bounds=bounds, constraints=cons,
                    max_iterations=max_iterations, ftol=ftol, failed=_FAILED)
            except KeyboardInterrupt:
                if not runs or kind != "space":
                    raise
                print(f"{fn} ({kind}): interrupted; returning the best of the {len(runs)} "
                      f"finished start(s)", file=sys.stderr)
                break
            xf = _feasible(x, K, eps)
            runs.append(record(xf, orbit_at(xf, False), code, message, nit, evals, label))
            report(kind, i, len(starts), runs[-1])
        pool = [r for r in runs if math.isfinite(r["value"])]
        if not pool:
            raise RuntimeError(f"{fn}: every {kind} start failed: statuses "
                               f"{[RESULTS.name(r['code']) for r in runs]}")
        # the best value found (every returned drive is feasible and its orbit stable);
        # whether SLSQP's stopping rule held there is its status
        return max(pool, key=lambda r: r["value"]), runs

    def as_ref(r):
        d = SpaceDrive.from_vector(r["x"], K, ch.B0, ch.omega)
        return dict(value=r["value"], V=r["V"], velocity=r["velocity"], P=r["P"],
                    eta=r["eta"], drive=d, peak=d.peak(), status=RESULTS.name(r["code"]))

    planar_best, _ = solve("planar", None, 2)
    best, runs = solve("space", planar_best["x"], int(n_starts))
    drive = SpaceDrive.from_vector(best["x"], K, ch.B0, ch.omega)
    code = best["code"]
    return SpaceDriveResult(
        objective=objective, value=best["value"], epsilon=eps, harmonics=K, drive=drive,
        peak=drive.peak(), V=best["V"], velocity=best["velocity"], P=best["P"],
        eta=best["eta"], multipliers=best["multipliers"], planar=as_ref(planar_best),
        sinusoid=as_ref(sin_run), gain_planar=best["value"] / planar_best["value"],
        gain_sinusoid=best["value"] / sin_run["value"], converged=code == RESULTS.successful,
        status=RESULTS.name(code), reason=RESULTS.message(code), message=best["message"],
        iterations=best["nit"], evaluations=best["evals"],
        starts=dict(value=np.array([r["value"] for r in runs]),
                    kind=[r["kind"] for r in runs],
                    status=[RESULTS.name(r["code"]) for r in runs]),
        seconds=time.perf_counter() - t_start)
