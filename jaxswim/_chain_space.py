"""The chain in space under a rotating or conical field: its synchronous relative
equilibrium (``docs/theory/helix.md``, "The chain under a conical field").

In the frame turning with the field ``B(t) = B0 (sin c cos wt, sin c sin wt, cos c)`` the
field is constant, ``B0 (sin c, 0, cos c)``, and a chain that keeps up with it is at rest:
every body turns with ``omega e_z`` in the lab. The unknowns are the bodies' orientations in
the turning frame (cargo and ``N`` links, ``3 (N + 1)`` rotation-vector updates) and the
twists ``u = (U_0, W_c, W_1..W_N)`` (``3 N + 6``); the equations are the spatial balance
(:func:`jaxswim._chain3d.balance3d`) and ``W_i = omega e_z`` for every body. The chain then
turns rigidly about an axis parallel to ``e_z`` and advances along it at ``V = U_0 . e_z``.

The solve is a pseudo-transient continuation from rest: linearly implicit Euler steps of
the turning-frame dynamics ``dz/dt = W(z) - omega e_z`` (with the balance as an algebraic
constraint), ``(M / h - J) dx = R``, whose step ``h`` grows as the residual falls until the
steps are Newton's. The early steps follow the motion from rest, so the equilibrium found
is the one the swimmer reaches from rest, as a time integration confirms
(``tests/test_chain_space.py``); the stiff bending modes of a fine chain do not limit the
step. Derivatives of every order come from the implicit-function theorem on the same
equations (:func:`jaxswim._so3.implicit_root`); stability from the eigenvalues of the
turning-frame dynamics linearised at the equilibrium.
"""

from __future__ import annotations


import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import _config
from ._chain import Chain, as_chain
from ._chain3d import TWIST_RATIO, _no_wall, balance3d, power3d
from ._helix import RotatingField
from ._metrics import RESULTS, StatusNames, raise_failures, redo_subset
from ._so3 import expso3, implicit_root

#: Defaults of the solve: the tolerance on ``max |W_i - omega e_z| / omega``, the step
#: limit, the first pseudo-time step (in units of ``1 / omega``) and its growth per step.
#: A residual below ``STALL_TOL`` that Newton's steps no longer halve is round-off (the
#: balance's condition grows like ``N^4``): converged too.
TOL = 1e-12
STALL_TOL = 1e-9
MAX_STEPS = 80
FIRST_STEP = 0.3
GROWTH = 2.0


class ChainSpaceState(StatusNames, eqx.Module):
    """The chain's synchronous motion under a rotating or conical field.

    **Fields:**

    - ``V``: mean speed along the field's axis ``e_z`` [length / time]; ``velocity`` (3,):
      the mean velocity ``(0, 0, V)``.
    - ``P``: mean power of the field on the moments [power]; ``P_dissipation``: the power
      the fluid dissipates (equal to ``P`` at a relative equilibrium: the springs' energy is
      constant) [power]; ``eta``: ``V^2 / P``.
    - ``orientations`` (N + 1, 3, 3): every body's orientation (body to turning frame),
      cargo first; ``joints`` (N + 1, 3): the joints' positions in the turning frame with
      the rotation axis through the origin, joint 0 (cargo - link 1) first and the tail's
      tip last: the shape of the turning tail.
    - ``radius``: the largest distance of a joint from the rotation axis [length].
    - ``spin``: the rate at which every body turns about its own axis while the shape
      stands still in the turning frame (the bodies and springs are symmetric about the
      axes, so this turn changes nothing) [rad / time].
    - ``eigenvalues`` (3 N + 2,), complex [1 / time]: of the turning-frame dynamics
      linearised at the equilibrium, on the shapes (the common turn about the axes taken
      out; without a cargo, three are ``-omega``: the cargo point turns with link 1);
      ``stable``: all have negative real parts.
    - ``synchronous``: a stable equilibrium was found (the swimmer keeps up with the field).
    - ``followed``: the equilibrium reached from the start was unstable, and this one was
      reached by leaving it along its unstable mode (``follow_unstable``).
    - ``residual``: the last ``max |W_i - omega e_z| / omega`` [-]; ``steps``: the steps
      taken.
    - ``status``: a :class:`~jaxswim.RESULTS` code: ``successful`` for a stable
      equilibrium, ``unstable``, ``not_converged`` (no equilibrium within ``max_steps``:
      perhaps the swimmer has stepped out), ``nonfinite`` or ``invalid``.

    Where the status is not ``converged``, ``V``, ``velocity``, ``P``, ``P_dissipation`` and
    ``eta`` are NaN, and the shape fields hold the solve's last iterate (to see where it
    stopped). A batch adds its leading dimensions to every array.
    """

    V: jax.Array
    velocity: jax.Array
    P: jax.Array
    P_dissipation: jax.Array
    eta: jax.Array
    orientations: jax.Array
    joints: jax.Array
    radius: jax.Array
    spin: jax.Array
    eigenvalues: jax.Array
    stable: jax.Array
    synchronous: jax.Array
    followed: jax.Array
    residual: jax.Array
    steps: jax.Array
    status: jax.Array

    def regime_name(self):
        """``"synchronous"`` or ``"not synchronous"`` (a list for a batch)."""
        s = np.asarray(self.synchronous)
        names = np.where(s, "synchronous", "not synchronous")
        return str(names) if s.ndim == 0 else [str(n) for n in names.ravel()]



def _orientations(ch: Chain, z, Q_ref):
    """``exp([z_i]x) Q_ref_i`` (N + 1, 3, 3); without a cargo the cargo point turns with
    link 1 (its update is link 1's)."""
    N = ch.l.shape[0]
    z = z.reshape(N + 1, 3)
    z = z.at[0].set(jnp.where(ch.r > 0, z[0], z[1]))
    return jnp.einsum("nij,njk->nik", jax.vmap(expso3)(z), Q_ref)


def _axes(Qs):
    """Every body's axis (N + 1, 3): the links' and the cargo's moment axis, body ``x``."""
    return Qs[:, :, 0]


def _residual(x, p):
    """The equations at ``x = (z, lam, u)``: the balance (3N + 6), the gauge ``z_1 . t_1 = 0``
    (1) and ``F_i = W_i - omega e_z - lam t_i`` (3 (N + 1)); ``p = (chain, field, Q_ref,
    twist, axial_drag)``.

    Every body is symmetric about its own axis ``t_i`` and so is every spring: turning all
    bodies about their own axes by one angle changes nothing. A relative equilibrium is
    therefore at rest up to that turn, which may go on at a rate ``lam`` (the bodies spin
    about their axes while the shape stands still); the gauge fixes the angle on link 1.
    Without a cargo the cargo's rows are ``-omega (z_c - z_1)`` (the point turns with
    link 1)."""
    ch, field, Q_ref, twist, axial_drag = p
    N = ch.l.shape[0]
    n = 3 * (N + 1)
    z, lam, u = x[:n], x[n], x[n + 1:]
    Qs = _orientations(ch, z, Q_ref)
    bal = balance3d(ch, Qs, u, field.rotating_frame(), twist=twist, axial_drag=axial_drag)
    W = u[3:].reshape(N + 1, 3)
    F = W - field.omega * jnp.array([0.0, 0.0, 1.0]) - lam * _axes(Qs)
    zz = z.reshape(N + 1, 3)
    F = F.at[0].set(jnp.where(ch.r > 0, F[0], -field.omega * (zz[0] - zz[1])))
    gauge = zz[1] @ Q_ref[1, :, 0]
    return jnp.concatenate([bal, gauge[None], F.ravel()])


def _rest(N):
    """Rest: every body's frame is the lab's (the turning frame's at ``t = 0``)."""
    return jnp.broadcast_to(jnp.eye(3), (N + 1, 3, 3))


def _solve(ch, field, Q0, twist, axial_drag, tol, max_steps):
    """Pseudo-transient continuation (linearly implicit Euler, growing step) to the
    relative equilibrium from ``Q0``. Returns ``(Q, a, residual, steps, converged)`` with
    ``a = (lam, u)``."""
    N = ch.l.shape[0]
    n = 3 * (N + 1)
    m = 3 * N + 6
    # M dx/dt = R: rows (balance, gauge, dz/dt = F), columns x = (z, lam, u); the balance
    # and the gauge are algebraic
    mass = jnp.zeros((m + 1 + n, n + 1 + m)).at[m + 1 + jnp.arange(n), jnp.arange(n)].set(1.0)

    def equations(x, Q):
        return _residual(x, (ch, field, Q, twist, axial_drag))

    def at(Q, a):
        return equations(jnp.concatenate([jnp.zeros(n), a]), Q)

    def evaluate(Q, a):
        """At orientations ``Q``: the exact twists (the balance is linear in them: one
        solve) and the spin rate ``lam`` that keeps link 1's gauge, the Jacobian there,
        the residual and its error."""
        Ja = jax.jacfwd(lambda v: at(Q, v))(a)
        u = a[1:] - jnp.linalg.solve(Ja[:m, 1:], at(Q, a)[:m])
        W1 = u[6:9]
        lam = (W1 - field.omega * jnp.array([0.0, 0.0, 1.0])) @ Q[1, :, 0]
        a = jnp.concatenate([lam[None], u])
        Jz = jax.jacfwd(lambda z: equations(jnp.concatenate([z, a]), Q))(jnp.zeros(n))
        R = at(Q, a)
        err = jnp.max(jnp.abs(R[m + 1:])) / field.omega
        return a, jnp.concatenate([Jz, Ja], axis=1), R, jnp.where(jnp.isfinite(err), err,
                                                                  jnp.inf)

    def cond(c):
        return (c[4] > tol) & (c[6] < max_steps) & ~c[7]

    def step(c):
        Q, a, J, R, err, h, k, _ = c
        dx = jnp.linalg.solve(mass / h - J, R)  # (M / h - J) dx = R
        ok = jnp.all(jnp.isfinite(dx))
        dx = jnp.where(ok, dx, 0.0)
        Qn = _orientations(ch, dx[:n], Q)
        an, Jn, Rn, errn = evaluate(Qn, a + dx[n:])
        errn = jnp.where(ok, errn, jnp.inf)
        # the step grows while the residual falls (switched evolution relaxation); a step
        # that turns a body by more than a radian or multiplies the residual by more than
        # four is taken again, four times shorter
        ratio = jnp.clip(err / jnp.maximum(errn, 1e-300), 0.25, 4.0)
        better = (errn < 4 * err) & (jnp.max(jnp.abs(dx[:n])) < 1.0)
        hn = jnp.where(better, h * GROWTH * ratio, 0.25 * h)
        stalled = (h * field.omega > 1e8) & (errn <= STALL_TOL) & (errn > 0.5 * err)
        keep = lambda new, old: jnp.where(better, new, old)  # noqa: E731
        return (keep(Qn, Q), keep(an, a), keep(Jn, J), keep(Rn, R), keep(errn, err), hn,
                k + 1, stalled)

    a0, J0, R0, err0 = evaluate(Q0, jnp.zeros(m + 1))
    h0 = FIRST_STEP / field.omega
    init = (Q0, a0, J0, R0, err0, h0, jnp.asarray(0), jnp.asarray(False))
    Q, a, _, _, err, _, k, stalled = jax.lax.while_loop(cond, step, init)
    return Q, a, err, k, (err <= tol) | stalled


def _reduced(J, n, m):
    """The turning-frame dynamics linearised at the equilibrium, on the shapes the gauge
    leaves (``docs/theory/helix.md``): ``(basis, L)`` with ``basis`` (n, n - 1) orthonormal
    on ``g . z = 0`` and ``L`` (n - 1, n - 1); the twists eliminated by the balance, the
    spin rate ``lam`` by the gauge."""
    Bz, A = J[:m, :n], J[:m, n + 1:]
    g = J[m, :n]
    Fz, tau, Fu = J[m + 1:, :n], J[m + 1:, n], J[m + 1:, n + 1:]
    L = Fz - Fu @ jnp.linalg.solve(A, Bz)
    P = jnp.eye(n) - jnp.outer(tau, g) / (g @ tau)
    _, _, Vt = jnp.linalg.svd(g[None, :])
    basis = Vt[1:].T  # orthonormal, g . basis = 0
    return basis, basis.T @ P @ L @ basis


#: The turn [rad] of the largest body update along the unstable mode from which the solve
#: starts again when the equilibrium reached from ``start`` is unstable.
KICK = 1e-2


def _along_unstable_mode(ch, basis, L, Q):
    """``Q`` turned by ``KICK`` along the eigenvector of ``L``'s eigenvalue of largest real
    part (its phase fixed so that its largest entry is real and positive: one sign, the
    same on every call)."""
    w, V = jnp.linalg.eig(L)
    v = V[:, jnp.argmax(jnp.real(w))]
    j = jnp.argmax(jnp.abs(v))
    v = jnp.real(v * jnp.conj(v[j]) / jnp.abs(v[j]))
    z = basis @ v
    return _orientations(ch, KICK * z / jnp.max(jnp.abs(z)), Q)


def _equilibrium(ch, field, Q0, twist, axial_drag, tol, max_steps):
    """The solve from ``Q0`` and its linearisation: ``(Q, a, residual, steps, converged,
    J, basis, L, eigenvalues)``, all without derivatives."""
    N = ch.l.shape[0]
    n, m = 3 * (N + 1), 3 * N + 6
    Q, a, err, steps, converged = _solve(ch, field, Q0, twist, axial_drag, tol, max_steps)
    J = jax.jacfwd(_residual)(jnp.concatenate([jnp.zeros(n), a]),
                              (ch, field, Q, twist, axial_drag))
    basis, L = _reduced(J, n, m)
    return Q, a, err, steps, converged, basis, L, jnp.linalg.eigvals(L)


def _state(ch: Chain, field: RotatingField, start, twist, axial_drag, tol, max_steps,
           follow):
    """One design's :class:`ChainSpaceState` (traceable; exact derivatives in the design).
    With ``follow``, an unstable equilibrium reached from ``start`` is left along its
    unstable mode and the solve goes on from there, once."""
    N = ch.l.shape[0]
    n = 3 * (N + 1)
    ch_c, field_c = jax.lax.stop_gradient((ch, field))
    Q0 = _rest(N) if start is None else jnp.asarray(start)
    first = _equilibrium(ch_c, field_c, Q0, twist, axial_drag, tol, max_steps)
    unstable = first[4] & ~jnp.all(jnp.real(first[7]) < 0)
    followed = jnp.asarray(False)
    if follow:
        def again(c):
            Q1 = _along_unstable_mode(ch_c, c[5], c[6], c[0])
            out = _equilibrium(ch_c, field_c, Q1, twist, axial_drag, tol, max_steps)
            return out[:3] + (out[3] + c[3],) + out[4:]

        first = jax.lax.cond(unstable, again, lambda c: c, first)
        followed = unstable
    Qc, ac, err, steps, converged, _, _, eig = jax.lax.stop_gradient(first)
    xc = jnp.concatenate([jnp.zeros(n), ac])
    stable = jnp.all(jnp.real(eig) < 0)
    # the equilibrium as a function of the design: exact derivatives of every order
    x = implicit_root(_residual, xc, (ch, field, Qc, twist, axial_drag))
    Qs = _orientations(ch, x[:n], Qc)
    spin, u = x[n], x[n + 1:]
    B = field.rotating_frame()
    P, P_diss = power3d(ch, Qs, u, B, axial_drag=axial_drag)
    V = u[2]
    ez = jnp.array([0.0, 0.0, 1.0])
    # the chain turns about an axis parallel to e_z: joint 0 sits at d from it, with
    # U_0 = V e_z + omega e_z x d
    d = -jnp.cross(ez, u[:3]) / field.omega
    seg = ch.l[:, None] * Qs[1:, :, 0]
    joints = d + jnp.concatenate([jnp.zeros((1, 3)), jnp.cumsum(seg, axis=0)])
    radius = jnp.max(jnp.linalg.norm(joints[:, :2], axis=-1))
    sync = converged & stable
    finite = jnp.isfinite(V) & jnp.isfinite(P)
    status = jnp.where(sync, RESULTS.successful,
                       jnp.where(converged, RESULTS.unstable, RESULTS.newton_not_converged))
    status = jnp.where(finite | ~sync, status, RESULTS.nonfinite)
    invalid = ch.invalid() | ~field.valid()
    status = jnp.where(invalid, RESULTS.invalid_input, status).astype(jnp.int32)
    nan = jnp.where(sync & finite & ~invalid, 1.0, jnp.nan)  # no number where none holds
    V = V * nan
    P, P_diss = P * nan, P_diss * nan
    eta = jnp.where(P > 0, V**2 / jnp.where(P > 0, P, 1.0), 0.0) * nan
    return ChainSpaceState(V=V, velocity=jnp.stack([0.0 * V, 0.0 * V, V]), P=P,
                           P_dissipation=P_diss, eta=eta, orientations=Qs, joints=joints,
                           radius=radius, spin=spin, eigenvalues=eig, stable=stable,
                           synchronous=sync, followed=followed, residual=err, steps=steps,
                           status=status)


def _check_model(model, field, fn):
    ch = as_chain(model)
    if not isinstance(field, RotatingField):
        raise ValueError(f"{fn}: field must be a jaxswim.RotatingField; got field={field!r:.60}")
    if ch.hydrodynamics.kind != "rft":
        raise ValueError(f"{fn}: the chain in space has RFT drag only; got hydrodynamics="
                         f"{ch.hydrodynamics.kind!r}")
    _no_wall(ch)
    return ch


def _check_start(start, N):
    if start is None or (isinstance(start, str) and start == "rest"):
        return None
    if isinstance(start, str):
        raise ValueError(f"start must be 'rest' or orientations (N + 1, 3, 3); got "
                         f"start={start!r}")
    arr = np.asarray(start, dtype=float)
    if arr.shape != (N + 1, 3, 3) or not np.all(np.isfinite(arr)):
        raise ValueError(f"start must be 'rest' or finite orientations of shape "
                         f"({N + 1}, 3, 3); got an array of shape {arr.shape}")
    err = np.max(np.abs(np.einsum("nji,njk->nik", arr, arr) - np.eye(3)))
    if err > 1e-8 or np.any(np.linalg.det(arr) < 0):
        raise ValueError("start must hold rotation matrices (orthogonal, determinant +1, "
                         "to 1e-8)")
    return arr


def _batch_shape(ch: Chain, field: RotatingField):
    per_design = [ch.r, ch.h_head, ch.gamma, ch.mu, ch.B0, ch.omega, ch.epsilon, field.B0,
                  field.omega, field.cone]
    shapes = [jnp.shape(x) for x in per_design]
    shapes += [jnp.shape(x)[:-1] for x in (ch.l, ch.k, ch.h)]
    try:
        return np.broadcast_shapes(*shapes)
    except ValueError:
        raise ValueError("the chain's and the field's arrays must broadcast to one batch "
                         f"shape; got shapes {shapes}") from None


def _flatten(ch, field, shape):
    n = int(np.prod(shape))
    N = ch.l.shape[-1]

    def leaf(x, tail=()):
        return jnp.broadcast_to(x, shape + tail).reshape((n,) + tail)

    # the chain's own drive (B0, omega, epsilon, waveform) is not used here
    ch = eqx.tree_at(lambda c: (c.r, c.l, c.k, c.h, c.h_head, c.gamma, c.mu, c.B0, c.omega,
                                c.epsilon), ch.replace(waveform=None),
                     (leaf(ch.r), leaf(ch.l, (N,)), leaf(ch.k, (N,)), leaf(ch.h, (N,)),
                      leaf(ch.h_head), leaf(ch.gamma), leaf(ch.mu), leaf(ch.B0),
                      leaf(ch.omega), leaf(ch.epsilon)))
    field = RotatingField(leaf(field.B0), leaf(field.omega), leaf(field.cone))
    return ch, field


@eqx.filter_jit
def _single(ch, field, start, twist, axial_drag, tol, max_steps, follow):
    return _state(ch, field, start, twist, axial_drag, tol, max_steps, follow)


@eqx.filter_jit
def _batch(ch, field, start, twist, axial_drag, tol, max_steps, follow):
    return jax.vmap(lambda c, f: _state(c, f, start, twist, axial_drag, tol, max_steps,
                                        follow))(ch, field)


def steady_state_in_space(model, field: RotatingField, *, start="rest",
                          twist: float = TWIST_RATIO, axial_drag: float = 1.0,
                          tol: float = TOL, max_steps: int = MAX_STEPS,
                          follow_unstable: bool = True,
                          throw: bool = False) -> ChainSpaceState:
    """The synchronous motion of a chain (cargo, links, joints) under a rotating or conical
    field: the relative equilibrium in the frame turning with the field.

    The chain is read in space as :func:`jaxswim.simulate_in_space` reads it: link ``j`` a
    slender rod along its body ``x`` axis magnetised along it (``h_j``), the cargo's moment
    ``h_head`` along the cargo's ``x`` axis, bending springs ``k_j`` and twist springs
    ``twist * k_j``. The field replaces the chain's own drive (its ``B0``, ``omega``,
    ``epsilon`` and waveform are not used). The solve starts from rest (every body along
    ``x``, the field at ``B0 (sin c, 0, cos c)``: the turning frame is the lab at
    ``t = 0``) and follows the turning-frame dynamics by growing implicit steps into the
    equilibrium (``docs/theory/helix.md``, "The chain under a conical field"); an
    equilibrium that is not stable is never ``converged``. Where the solve finds none the
    swimmer may have stepped out; no number is given there (``V`` is NaN, the status says
    why).

    Derivatives (``jax.grad``, ``jax.jacfwd``, ``jax.hessian``) in the chain's and the
    field's parameters are exact to every order (the implicit-function theorem); the
    function is traceable (``jit``, ``vmap``).

    **Arguments:**

    - ``model``: a :class:`~jaxswim.Chain` (or :class:`~jaxswim.Swimmer`) with RFT drag and
      no wall; its per-design fields may carry leading batch dimensions.
    - ``field``: a :class:`~jaxswim.RotatingField` (``B0`` [T], ``omega`` [rad / time],
      ``cone`` [rad]); its fields may be batched. The batch is the broadcast of both.
    - ``start``: ``"rest"`` (default) or orientations (N + 1, 3, 3), body to turning frame,
      cargo first, to follow another branch.
    - ``twist``: twist stiffness over bending stiffness [-]; default ``TWIST_RATIO = 2/3``
      (an isotropic circular rod, Poisson's ratio 0.5).
    - ``axial_drag``: a link's drag for spin about its own axis in units of its bending
      drag (RFT gives none) [-]; default 1.
    - ``tol``: the tolerance on ``max |W_i - omega e_z| / omega`` [-]; default ``1e-12``
      (a residual below ``STALL_TOL = 1e-9`` that Newton's steps no longer halve is
      round-off, and converged too).
    - ``max_steps``: the step limit; default 80.
    - ``follow_unstable``: where the equilibrium reached from ``start`` is unstable, leave
      it along its unstable mode (a turn of ``KICK = 0.01`` rad) and solve again, once: the
      state a swimmer reaches when a small disturbance breaks the unstable one (default
      True; ``followed`` says where). Where the problem is mirror-symmetric (a field
      rotating in the plane, ``cone = pi/2``), the mirror image of the state found, with
      ``-V``, is as good: the sign of the kick is a convention. Called eagerly on a batch,
      only the designs that need it are solved again.
    - ``throw``: raise ``RuntimeError`` where a design's status is not ``converged`` (not
      under ``jit``/``vmap``); default False.

    **Returns:** a :class:`ChainSpaceState`.
    """
    _config.ensure_x64()
    ch = _check_model(model, field, "steady_state_in_space")
    N = ch.l.shape[-1]
    start = _check_start(start, N)
    for name, v in (("twist", twist), ("axial_drag", axial_drag), ("tol", tol)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be positive and finite; got {name}={v!r}")
    if not (isinstance(max_steps, (int, np.integer)) and max_steps >= 1):
        raise ValueError(f"max_steps must be a positive integer; got max_steps={max_steps!r}")
    shape = _batch_shape(ch, field)
    args = (start, float(twist), float(axial_drag), float(tol), int(max_steps))
    traced = any(isinstance(x, jax.core.Tracer)
                 for x in jax.tree_util.tree_leaves((ch, field)))
    if shape == ():
        out = _single(ch, field, *args, bool(follow_unstable))
    else:
        ch, field = _flatten(ch, field, shape)
        out = _batch(ch, field, *args, bool(follow_unstable) and traced)
        redo = (np.flatnonzero(np.asarray(out.status) == RESULTS.unstable)
                if follow_unstable and not traced else np.zeros(0, int))
        if redo.size:  # only the designs whose equilibrium is unstable, solved again
            out = redo_subset(out, redo, lambda c, f: _batch(c, f, *args, True), ch, field)
        out = jax.tree_util.tree_map(lambda x: x.reshape(shape + x.shape[1:]), out)
    if throw and not traced:
        raise_failures(out.status, "steady_state_in_space")
    return out


# ------------------------------------------------------------------ the mean of any motion
#: Defaults of :func:`mean_in_space`: the first window's length in field turns, the
#: relative agreement of two successive windows' means, and the number of windows.
MEAN_PERIODS = 10.0
MEAN_TOL = 1e-8
MEAN_WINDOWS = 12


class SpaceMean(StatusNames, eqx.Module):
    """The mean motion of a chain in space, synchronous or not
    (:func:`jaxswim.mean_in_space`): the means over the last of the doubling windows.

    **Fields:**

    - ``V``: the Hann-windowed mean speed along the field's axis ``e_z`` [length / time];
      ``velocity`` (3,): the Hann-windowed mean velocity of joint 0.
    - ``P``: the Hann-windowed mean power of the field on the moments [power]; ``eta``:
      ``V^2 / P``.
    - ``V_error``: ``|V - V_previous|``, the change from the previous window's mean (half
      as long, and earlier): an estimate of ``V``'s error that errs high (``|V|`` itself
      after a single window, which has nothing to compare with).
    - ``V_plain``: the plain mean over the last window, for comparison (it converges only
      as ``1 / T``, the windowed one far faster).
    - ``speed``: the Hann-windowed mean of joint 0's speed ``|U_0|``, oscillation
      included [length / time]: the scale of the settling test where ``V`` is small.
    - ``periods``: the last window's length in field turns; ``windows``: the windows
      integrated; ``turns``: the field turns integrated in all; ``steps``: the integrator's
      steps.
    - ``state`` (3 + 4 (N + 1),): the state at the end (joint 0's position, the bodies'
      quaternions): the ``start`` of a call that goes on from there.
    - ``status``: a :class:`~jaxswim.RESULTS` code: ``successful`` (two successive means
      agree to ``tol``), ``max_iterations`` (the windows were spent first: the numbers are
      the last window's, ``V_error`` says how far from settled), ``integrator_failed``
      (the step limit was reached; the means are NaN) or ``nonfinite`` (NaN too).

    A batch adds its leading dimensions to every array.
    """

    V: jax.Array
    velocity: jax.Array
    P: jax.Array
    eta: jax.Array
    V_error: jax.Array
    V_plain: jax.Array
    speed: jax.Array
    periods: jax.Array
    windows: jax.Array
    turns: jax.Array
    steps: jax.Array
    state: jax.Array
    status: jax.Array


def _hann(s):
    """The Hann window on ``[0, 1]`` (zero outside), ``sin^2(pi s)``: mean 1/2, and its
    value and slope vanish at both ends."""
    return jnp.where((s > 0) & (s < 1), jnp.sin(jnp.pi * jnp.clip(s, 0.0, 1.0)) ** 2, 0.0)


@eqx.filter_jit
def _mean(ch, field, y0, periods, tol, twist, axial_drag, rtol, atol, max_steps,
          max_windows):
    import diffrax

    from ._chain3d import rates3d

    args = (ch, field, twist, axial_drag)
    turn = 2 * jnp.pi / field.omega
    ctrl = diffrax.PIDController(rtol=rtol, atol=atol)

    def windowed(t, z, a):
        t0, T = a[4], a[5]
        dy, (Qs, u, B) = rates3d(t, z[:-6], a[:4])
        P = power3d(ch, Qs, u, B, axial_drag=axial_drag)[0]
        w = _hann((t - t0) / T)
        speed = jnp.sqrt(jnp.sum(u[:3] ** 2))
        return jnp.concatenate([dy, w * u[:3], jnp.stack([w * P, u[2], w * speed])])

    def window(y, t0, T):
        sol = diffrax.diffeqsolve(diffrax.ODETerm(windowed), diffrax.Tsit5(), t0, t0 + T,
                                  None, jnp.concatenate([y, jnp.zeros(6)]),
                                  args=args + (t0, T), stepsize_controller=ctrl,
                                  max_steps=max_steps, throw=False)
        z = sol.ys[-1]
        acc = z[-6:]
        means = jnp.concatenate([acc[:3] / (T / 2), acc[3:4] / (T / 2), acc[4:5] / T,
                                 acc[5:6] / (T / 2)])  # velocity, P, plain V_z, speed
        ok = (sol.result == diffrax.RESULTS.successful) & jnp.all(jnp.isfinite(z))
        return z[:-6], means, ok, sol.stats["num_steps"]

    def cond(c):
        k, done, ok = c[2], c[6], c[7]
        return (k < max_windows) & ~done & ok

    def body(c):
        y, t, k, T, prev, _, _, _, steps = c
        y, means, ok, n = window(y, t, T)
        dV = jnp.abs(means[2] - prev[2])
        # settled where two successive windows agree: relative to |V|, or to a thousandth
        # of the mean speed where the swimmer hardly advances
        done = (k >= 1) & (dV <= tol * jnp.maximum(jnp.abs(means[2]), 1e-3 * means[5]))
        return (y, t + T, k + 1, 2 * T, means, prev, done, ok, steps + n)

    zero = jnp.zeros(6)
    init = (y0, jnp.zeros(()), jnp.zeros((), jnp.int32), periods * turn, zero, zero,
            jnp.zeros((), bool), jnp.ones((), bool), jnp.zeros((), jnp.int32))
    y, t, k, T, means, prev, done, ok, steps = jax.lax.while_loop(cond, body, init)
    status = jnp.where(~ok, RESULTS.integrator_failed,
                       jnp.where(done, RESULTS.successful, RESULTS.max_iterations))
    nan = jnp.where(ok, 0.0, jnp.nan)  # no number from a failed integration
    velocity, P = means[:3] + nan, means[3] + nan
    V = velocity[2]
    return SpaceMean(V=V, velocity=velocity, P=P, eta=V**2 / P,
                     V_error=jnp.abs(V - prev[2]), V_plain=means[4] + nan,
                     speed=means[5] + nan,
                     periods=T / 2 / turn, windows=k, turns=t / turn, steps=steps,
                     state=y, status=status.astype(jnp.int32))


def mean_in_space(model, field: RotatingField, *, periods: float = MEAN_PERIODS,
                  tol: float = MEAN_TOL, max_windows: int = MEAN_WINDOWS, start=None,
                  twist: float = TWIST_RATIO, axial_drag: float = 1.0, rtol: float = 1e-10,
                  atol: float = 1e-13, max_steps: int = 4_000_000,
                  throw: bool = False) -> SpaceMean:
    """The mean motion of a chain under a rotating or conical field, whatever it is: the
    synchronous motion, or the slipping motion of a swimmer that has stepped out (where
    :func:`jaxswim.steady_state_in_space` finds no equilibrium and gives no number).

    The chain is integrated in the lab frame (Tsit5, as :func:`jaxswim.simulate_in_space`)
    from ``start`` through windows of doubling length, the first ``periods`` turns of the
    field long, back to back. Over each window its velocity and the field's power are
    averaged with the Hann weight ``sin^2(pi s)`` (``s`` from 0 to 1 across the window),
    integrated with the motion (``docs/theory/helix.md``, "The mean of any motion in
    space"). The mean of a periodic or quasi-periodic motion converges far faster with the
    window's weight, whose value and slope vanish at both ends, than plainly
    (``V_plain``). The mean is settled where two successive windows' means of ``V`` agree
    to ``tol``; as each window is twice as long as the one before and starts where it
    ended, a transient that has not decayed makes them differ. Where the swimmer is
    synchronous, the mean is the relative equilibrium's speed.

    Traceable (``jit``, ``vmap`` over the chain's and the field's arrays: a batch runs
    until its slowest design has settled); a derivative through it is that of the
    integration, not of the limit.

    **Arguments:**

    - ``model``: a :class:`~jaxswim.Chain` (or :class:`~jaxswim.Swimmer`) with RFT drag and
      no wall, unbatched.
    - ``field``: the :class:`~jaxswim.RotatingField` (``B0`` [T], ``omega`` [rad / time],
      ``cone`` [rad]), unbatched.
    - ``periods``: the first window's length in turns of the field, ``> 0``; default 10.
    - ``tol``: the relative agreement of two successive windows' ``V`` (or a thousandth of
      the mean speed, where that is larger) that ends the integration, ``> 0``; default
      1e-8.
    - ``max_windows``: the windows at most (``1 <= max_windows <= 30``), default 12: at most
      ``periods (2^max_windows - 1)`` turns.
    - ``start``: the initial state, shape ``(3 + 4 (N + 1),)`` (joint 0's position and the
      bodies' unit quaternions, body to lab), or ``None`` (default: rest, every body along
      ``+x``).
    - ``twist``: twist over bending stiffness (default ``TWIST_RATIO = 2/3``);
      ``axial_drag``: a link's spin drag in units of its bending drag (default 1), as in
      :func:`jaxswim.steady_state_in_space`.
    - ``rtol``, ``atol``: the integration's tolerances (defaults 1e-10, 1e-13);
      ``max_steps``: the step limit of each window (default 4 000 000).
    - ``throw``: raise ``RuntimeError`` where the status is not ``converged`` (default
      False; not under ``jit``/``vmap``).

    **Returns:** a :class:`SpaceMean`.
    """
    from ._chain3d import planar_state

    _config.ensure_x64()
    ch = _check_model(model, field, "mean_in_space")
    if _batch_shape(ch, field) != ():
        raise ValueError("mean_in_space takes one design: give an unbatched chain and field "
                         "(jax.vmap it for a batch)")
    N = ch.l.shape[-1]
    for name, v in (("periods", periods), ("tol", tol), ("twist", twist),
                    ("axial_drag", axial_drag), ("rtol", rtol), ("atol", atol)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
            raise ValueError(f"{name} must be a number; got {name}={v!r}")
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be positive and finite; got {name}={v!r}")
    for name, v, top in (("max_steps", max_steps, None), ("max_windows", max_windows, 30)):
        if not (isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= 1
                and (top is None or v <= top)):
            rule = "a positive integer" if top is None else f"an integer from 1 to {top}"
            raise ValueError(f"{name} must be {rule}; got {name}={v!r}")
    if start is None:
        y0 = planar_state(ch, jnp.zeros(N + 3))
    else:
        y0 = jnp.asarray(start, jnp.float64)
        if y0.shape != (3 + 4 * (N + 1),) or not bool(jnp.all(jnp.isfinite(y0))):
            raise ValueError(f"start must be {3 + 4 * (N + 1)} finite numbers (joint 0's "
                             f"position and {N + 1} quaternions); got start.shape={y0.shape}")
    out = _mean(ch, field, y0, jnp.float64(periods), jnp.float64(tol), jnp.float64(twist),
                jnp.float64(axial_drag), float(rtol), float(atol), int(max_steps),
                int(max_windows))
    traced = any(isinstance(x, jax.core.Tracer)
                 for x in jax.tree_util.tree_leaves((ch, field, out.status)))
    if throw and not traced:
        raise_failures(out.status, "mean_in_space")
    return out
