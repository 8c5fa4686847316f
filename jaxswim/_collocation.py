"""The periodic steady state by Fourier collocation (harmonic balance) and Newton's method.

The angles ``a(tau) = (theta, phi_1, .., phi_N)`` of the chain's periodic orbit, ``tau = omega t``, are sampled at
``m`` equispaced nodes of the half period ``[0, pi)`` (``m`` even). The model is symmetric
under the reflection ``(a, psi) -> (-a, -psi)`` and the drive has ``psi(tau + pi) = -psi(tau)``,
so the orbit is half-wave antisymmetric, ``a(tau + pi) = -a(tau)``: it holds only odd
harmonics, and half the period determines it. The collocation equations are

    omega * (D a)_j = f(a_j, psi_j),    psi_j = epsilon sin(tau_j),   j = 0..m-1,

with ``D`` the Fourier spectral differentiation matrix of odd-harmonic functions (harmonics
1, 3, ..., m-1) folded onto the half period: ``(N+1) m`` unknowns, an eighth of the work of a
full-period collocation at the same resolution (``docs/theory/steady-state.md``, "Steady state"). The
symmetry holds for every ``N``: each moment lies along its body, so the reflection
``y -> -y`` maps the chain and its drive onto themselves. Newton's method from the leading-order
orbit solves them; the cost is the same for every design (stiffness does not matter: periods
of 1e5 time units cost what periods of 10 do), which ``vmap`` rewards. Means of the joint's
x-velocity and of the field's power over the nodes are spectrally accurate.

A drive with even harmonics (a :class:`~jaxswim.Waveform`, ``docs/theory/waveforms.md``, "Field
waveforms") breaks the half-wave symmetry: then the full period is solved, on ``2m`` nodes
``tau_j = 2 pi j / 2m`` with the differentiation matrix of all harmonics
(:func:`half_wave`, :func:`full_differentiation_matrix`), and ``method`` says so.

Derivatives use the implicit-function theorem, exactly to every order: the orbit is a
``custom_jvp`` function of the design whose tangent ``-J^-1 dR/dp`` is itself differentiable
(:func:`_implicit_orbit`), so ``jax.grad``, ``jax.jacfwd``, ``jax.hessian`` and ``vmap`` all
work, and a gradient costs one extra linear solve.

Resolution: ``n`` grows with the amplitude (:func:`default_nodes`); a tail test checks that
the highest retained harmonic is below ``tail_tol`` of the largest one, and a design that
fails it is flagged ``RESULTS.tail_under_resolved``; one whose Newton residual stays above
``tol``, ``RESULTS.newton_not_converged``; a NaN or inf, ``RESULTS.nonfinite``.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.scipy.linalg  # noqa: F401
import numpy as np

from . import _config
from ._drive import Waveform
from ._chain import Chain, as_chain, outside_table, single_design, tabulate
from ._dynamics import (_state, angle_rates_and_jacobian, dissipation, drive, magnetic_power,
                        rates, rates_given_angle_rates)
from ._leading_order import first_order_orbit
from ._linalg import inverse
from ._model import EPSILON_MAX, EPSILON_RULE
from ._metrics import SteadyState, make_steady_state, raise_if_failed, status_code
from ._programs import stored

# (max |epsilon|, half-period nodes m): chosen so that the highest retained harmonic (m - 1)
# is below 1e-7 of the largest over the benchmark box and the stiff corner, which keeps V and
# eta within ~1e-12 of a highly resolved solution (tests/test_collocation.py).
_NODE_TABLE = ((0.3, 10), (0.45, 12), (0.6, 14), (1.0, 18), (1.6, 26))


def default_nodes(epsilon_max: float) -> int:
    """Half-period collocation nodes ``m`` that resolve amplitudes up to ``epsilon_max``.

    A table up to ``|epsilon| = 1.6`` (10 nodes at 0.3, 12 at 0.45, 14 at 0.6, 18 at 1, 26
    at 1.6), then ``2 ceil(8 |epsilon| + 6)``: at most 172, at the largest amplitude
    accepted, ``|epsilon| = 10`` rad.

    **Arguments:**

    - ``epsilon_max``: the largest field amplitude [rad] to resolve (its sign is ignored);
      ``ValueError`` above 10.

    **Returns:** the node count ``m`` on the half period (an even Python int).
    """
    eps = abs(float(epsilon_max))
    if not eps <= EPSILON_MAX:
        raise ValueError(f"epsilon must be {EPSILON_RULE}; got epsilon={epsilon_max!r}")
    for bound, m in _NODE_TABLE:
        if eps <= bound:
            return m
    return 2 * int(np.ceil(8 * eps + 6))  # beyond the table: grow with the amplitude


def _waveform_extra(harmonics: int) -> int:
    return 2 * math.ceil(3 * (harmonics - 1) / 2)


def waveform_nodes(peak: float, harmonics: int, actuation: str = "direction") -> int:
    """Half-period nodes for a ``K``-harmonic drive of peak ``peak`` (rad, or ``B0`` for
    coils): :func:`default_nodes` of the peak (times 1.25 for coils, whose orbits carry more
    harmonics: at peak 0.53, 18 nodes against 16 for a tail of 2e-8) plus ``3 (K - 1)``
    rounded up to even. Square-wave truncations, the richest drives the optimiser meets,
    need it: at K = 7 and peak 0.6 the tail ratio was 3e-5, 9e-8 and 4e-9 with 20, 26 and
    32 nodes; at K = 15 and peak 0.3, 1e-8 with 48."""
    scale = 1.25 if actuation == "coils" else 1.0
    return default_nodes(min(abs(peak) * scale, EPSILON_MAX)) + _waveform_extra(harmonics)


class Collocation(eqx.Module):
    """Configuration of the collocation engine.

    **Fields:** (all static)

    - ``n``: number of nodes on the half period (even, ``>= 2``; harmonics up to ``n - 1``),
      or ``None`` (default) to choose from the amplitude (:func:`default_nodes`; for traced
      ``epsilon``, the value for ``epsilon <= 1.6``).
    - ``tol``: Newton stops when its estimate of the orbit's error, relative to ``max|a|``,
      is below ``tol`` (the last step, or that times ``theta / (1 - theta)`` once the steps
      contract by ``theta``: ``docs/theory/steady-state.md``, "Stopping Newton's method");
      default 1e-10.
    - ``max_iterations``: Newton iterations at most (default 30).
    - ``tail_tol``: largest allowed ratio of the highest retained harmonic to the largest
      (default 1e-7); above it the status is ``RESULTS.tail_under_resolved``.
    - ``precision_tol``: largest allowed ratio of ``V``'s error estimate to ``|V|`` (default
      1e-3); above it the status is ``RESULTS.imprecise`` (``docs/theory/stability.md``,
      "Precision of the mean speed").
    - ``solver``: how Newton's linear systems are solved, a :class:`DenseSolve` or
      :class:`FourierSolve`; ``None`` (default): :func:`auto_solver` (dense LU).
    """

    n: int | None = eqx.field(static=True, default=None)
    tol: float = eqx.field(static=True, default=1e-10)
    max_iterations: int = eqx.field(static=True, default=30)
    tail_tol: float = eqx.field(static=True, default=1e-7)
    precision_tol: float = eqx.field(static=True, default=1e-3)
    solver: "LinearSolver | None" = eqx.field(static=True, default=None)

    def __check_init__(self):
        if self.n is not None and (isinstance(self.n, bool) or not isinstance(
                self.n, (int, np.integer)) or self.n < 2 or self.n % 2):
            raise ValueError(f"n must be an even integer >= 2 or None; got n={self.n!r}")
        for name in ("tol", "tail_tol", "precision_tol"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number; got {name}={v!r}")
        m = self.max_iterations
        if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or m < 1:
            raise ValueError(f"max_iterations must be a positive integer; got "
                             f"max_iterations={m!r}")
        if self.solver is not None and not isinstance(self.solver, LinearSolver):
            raise ValueError(f"solver must be a LinearSolver (DenseSolve(), FourierSolve()) or "
                             f"None; got solver={self.solver!r}")

    def solver_for(self, links: int) -> "LinearSolver":
        return auto_solver(links) if self.solver is None else self.solver

    def nodes_for(self, epsilon, waveform=None) -> int:
        """Half-period nodes for amplitude ``epsilon`` and drive ``waveform`` (``None``: the
        sinusoid; else :func:`waveform_nodes` of the drive's peak ``|epsilon| max|w|``)."""
        if self.n is not None:
            if self.n < 2 or self.n % 2:
                raise ValueError(f"n must be an even integer >= 2; got n={self.n}")
            return self.n
        extra = 0 if waveform is None else _waveform_extra(waveform.harmonics)
        traced = isinstance(epsilon, jax.core.Tracer) or (waveform is not None and any(
            isinstance(x, jax.core.Tracer) for x in (waveform.a, waveform.b)))
        if traced:
            # amplitude unknown at trace time: resolve up to epsilon = 1.6 (the tail test
            # still flags anything larger); pass n explicitly for speed under jit
            return _NODE_TABLE[-1][1] + extra
        eps = np.max(np.abs(np.asarray(epsilon)))
        if waveform is None:
            return default_nodes(eps)
        return waveform_nodes(eps * waveform.peak(), waveform.harmonics, waveform.actuation)


def differentiation_matrix(m: int) -> np.ndarray:
    """d/dtau on the ``m`` (even) half-period nodes ``tau_j = pi j / m`` of an odd-harmonic
    function (``a(tau + pi) = -a(tau)``), shape (m, m).

    Built from the full-period spectral matrix on ``2m`` nodes (the Nyquist harmonic ``m`` is
    even, so absent) by folding the second half onto the first with a minus sign.
    """
    n = 2 * m
    k = np.fft.fftfreq(n, 1.0 / n)
    k[n // 2] = 0.0
    full = np.real(np.fft.ifft(1j * k[:, None] * np.fft.fft(np.eye(n), axis=0), axis=0))
    return full[:m, :m] - full[:m, m:]


def full_differentiation_matrix(M: int) -> np.ndarray:
    """d/dtau on ``M`` (even) equispaced nodes ``tau_j = 2 pi j / M`` of the full period,
    harmonics ``0 .. M/2 - 1`` (the Nyquist harmonic's derivative set to zero), (M, M)."""
    k = np.fft.fftfreq(M, 1.0 / M)
    k[M // 2] = 0.0
    return np.real(np.fft.ifft(1j * k[:, None] * np.fft.fft(np.eye(M), axis=0), axis=0))


def half_wave(sw: Chain) -> bool:
    """Whether the drive is half-wave antisymmetric (the sinusoid, or a waveform of odd
    harmonics: :attr:`Waveform.half_wave`), so that the orbit is too and half the period
    determines it; otherwise the collocation solves the full period (static)."""
    return sw.waveform is None or sw.waveform.half_wave


def full_period(sw: Chain) -> Chain:
    """The same model with its drive solved on the full period: the orbit's half-wave
    symmetry is not imposed (the sinusoid as a one-harmonic :class:`~jaxswim.Waveform`
    with ``half_wave=False``: the same drive)."""
    w = sw.waveform
    w = (Waveform(jnp.ones(1), jnp.zeros(1), half_wave=False) if w is None
         else dataclasses.replace(w, half_wave=False))
    return sw.replace(waveform=w)


def node_count(sw: Chain, n: int) -> int:
    """Collocation nodes for ``n`` half-period nodes: ``n`` on the half period, or ``2 n`` on
    the full period (the same resolution) when the drive is not half-wave symmetric."""
    return n if half_wave(sw) else 2 * n


def _nodes(sw: Chain, M: int):
    """``(tau, D)``: the ``M`` collocation phases (numpy) and the differentiation matrix of
    the model's period (half or full, :func:`half_wave`)."""
    if half_wave(sw):
        return math.pi * np.arange(M) / M, differentiation_matrix(M)
    return 2 * math.pi * np.arange(M) / M, full_differentiation_matrix(M)


def _basis(sw: Chain, M: int):
    """``(E, Einv, kc, ks)``: node values ``E`` (M, M) of the trigonometric basis of the
    model's period, columns ``cos(kc tau)`` then ``sin(ks tau)``, and its inverse. Half
    period: the odd harmonics 1, 3, .., M-1 (both); full period (``M = 2 n``): ``kc = 0..n``,
    ``ks = 1..n-1``. Numpy, compile-time constants."""
    tau, _ = _nodes(sw, M)
    if half_wave(sw):
        kc = ks = np.arange(1, M, 2)
    else:
        kc, ks = np.arange(0, M // 2 + 1), np.arange(1, M // 2)
    E = np.concatenate([np.cos(np.outer(tau, kc)), np.sin(np.outer(tau, ks))], axis=1)
    return E, np.linalg.inv(E), kc, ks


def _tail_ratio(sw: Chain, A):
    """The largest amplitude among the highest retained harmonics (the top odd one on the
    half period; the top two and the Nyquist one on the full period) over the largest."""
    E, Einv, kc, ks = _basis(sw, A.shape[0])
    coef = jax.lax.stop_gradient(Einv @ A)
    c, s_ = coef[: kc.size], coef[kc.size:]
    if half_wave(sw):
        amp = jnp.hypot(c, s_)
        top = amp[-1]
    else:
        s_full = jnp.concatenate([jnp.zeros_like(c[:1]), s_, jnp.zeros_like(c[:1])])
        amp = jnp.hypot(c, s_full)
        top = jnp.max(amp[-3:], axis=0)
    return jnp.max(top) / jnp.maximum(jnp.max(amp), jnp.finfo(jnp.float64).tiny)


def _node_rates(sw: Chain, a, psi_j):
    """Full ``qdot`` (N+3,) at node angles ``a`` (N+1,)."""
    return rates(sw, _state(a), psi_j)


def _residual(sw: Chain, A, D, psis):
    """Collocation residual, shape (n, N+1)."""
    f = jax.vmap(lambda a, p: _node_rates(sw, a, p)[2:])(A, psis)
    return sw.omega * (D @ A) - f


def _blocks(sw: Chain, A, psis):
    """``f`` (n, d) and its per-node Jacobians ``F_j = df/da`` (n, d, d) at the nodes."""
    return jax.vmap(lambda a, p: angle_rates_and_jacobian(sw, a, p))(A, psis)


def _linearise(sw: Chain, A, D, psis):
    """Residual (n, d) and the node Jacobians ``F_j = df/da`` (n, d, d) in one pass over the
    nodes (d = N+1); the collocation Jacobian is ``omega D (x) I - blockdiag(F_j)``."""
    f, Jf = _blocks(sw, A, psis)  # (n, d), (n, d, d)
    return sw.omega * (D @ A) - f, Jf


def _dense_jacobian(omega, D, Jf):
    """The collocation Jacobian (d n, d n) from the node Jacobians ``Jf`` (n, d, d)."""
    n, d = Jf.shape[0], Jf.shape[1]
    # J[(j, c), (k, e)] = omega D[j, k] delta_ce - delta_jk Jf[j, c, e], built by broadcasting
    # against constant masks (elementwise, one fusion; no batched small matrix products)
    DI = jnp.asarray(D[:, None, :, None] * np.eye(d)[None, :, None, :])
    blocks = Jf[:, :, None, :] * jnp.asarray(np.eye(n)[:, None, :, None])
    return (omega * DI - blocks).reshape(d * n, d * n)


class LinearSolver(eqx.Module):
    """How Newton's linear systems ``J x = r`` are solved; ``J = omega D (x) I - blockdiag(F_j)``
    is the collocation Jacobian at the current nodes. Subclasses: :class:`DenseSolve`,
    :class:`FourierSolve`."""

    def factor(self, omega, D, Jf):  # pragma: no cover - abstract
        """Everything ``solve`` needs (a pytree), from ``omega``, ``D`` (numpy) and ``Jf``."""
        raise NotImplementedError

    def solve(self, state, rhs, transpose: bool = False):  # pragma: no cover - abstract
        """``J^-1 rhs`` (or ``J^-T rhs``), ``rhs`` of shape (n, N+1)."""
        raise NotImplementedError


def _apply_jacobian(omega, Jf, x):
    """``J x`` for ``x`` (n, d), matrix-free."""
    D = differentiation_matrix(x.shape[0])
    return omega * (D @ x) - jnp.einsum("jcd,jd->jc", Jf, x)


class DenseSolve(LinearSolver):
    """A dense LU of the ``(N+1) n`` square collocation Jacobian: exact, ``O(n^3 (N+1)^3)`` per
    Newton step; the fastest for short chains."""

    def factor(self, omega, D, Jf):
        return jax.scipy.linalg.lu_factor(_dense_jacobian(omega, D, Jf))

    def solve(self, state, rhs, transpose=False):
        x = jax.scipy.linalg.lu_solve(state, rhs.reshape(-1), trans=1 if transpose else 0)
        return x.reshape(rhs.shape)


def _harmonic_basis(n: int):
    """Node values (n, n) of the odd harmonics ``cos k tau, sin k tau`` (columns, k = 1, 3, ..
    n-1) on the half-period nodes, and its inverse (numpy, compile-time constants)."""
    tau = math.pi * np.arange(n) / n
    k = np.arange(1, n, 2)
    E = np.concatenate([np.cos(np.outer(tau, k)), np.sin(np.outer(tau, k))], axis=1)
    return E, np.linalg.inv(E)


class FourierSolve(LinearSolver):
    """A preconditioned iteration with the frozen-coefficient operator
    ``P = omega D (x) I - I (x) mean_j F_j`` (docs/theory/steady-state.md, "Solving the collocation
    equations"). ``P`` is block diagonal in the odd harmonics: ``P^-1`` costs ``n/2`` complex
    ``(N+1)``-square blocks, inverted once per Newton step, ``O(n (N+1)^3)`` instead of the dense
    LU's ``O(n^3 (N+1)^3)``; the fastest for long chains.

    **Fields:** (static)

    - ``sweeps``: at most this many Richardson sweeps ``x <- x + P^-1 (r - J x)`` per solve
      (a positive int; default 40).
    - ``rtol``: a solve stops when its last correction is below ``rtol`` of ``max |x|``
      (relative; default 1e-14).

    A solve that has not converged in ``sweeps`` leaves Newton's step inexact, which Newton's
    own test (and so the status) reports.
    """

    sweeps: int = eqx.field(static=True, default=40)
    rtol: float = eqx.field(static=True, default=1e-14)

    def __check_init__(self):
        if isinstance(self.sweeps, bool) or not isinstance(self.sweeps, (int, np.integer)) or \
                self.sweeps < 1:
            raise ValueError(f"sweeps must be a positive integer; got sweeps={self.sweeps!r}")
        if isinstance(self.rtol, bool) or not isinstance(self.rtol, (int, float)) or not (
                math.isfinite(self.rtol) and self.rtol > 0):
            raise ValueError(f"rtol must be a positive number; got rtol={self.rtol!r}")

    def factor(self, omega, D, Jf):
        n, d = Jf.shape[0], Jf.shape[1]
        k = jnp.asarray(np.arange(1, n, 2), Jf.dtype)
        Fbar = jnp.mean(Jf, axis=0)
        # on u = c + i s (cosine and sine coefficients of harmonic k): P u = -(i k omega + Fbar) u
        M = -(Fbar[None] + 1j * omega * k[:, None, None] * jnp.eye(d)[None])
        return omega, Jf, jax.vmap(inverse)(M)

    @staticmethod
    def _precondition(Minv, r):
        n = r.shape[0]
        E, Einv = _harmonic_basis(n)
        coef = Einv @ r  # (n, d): cosine rows, then sine rows
        x = jnp.einsum("kij,kj->ki", Minv, coef[: n // 2] + 1j * coef[n // 2:])
        return E @ jnp.concatenate([x.real, x.imag], axis=0)

    def solve(self, state, rhs, transpose=False):
        omega, Jf, Minv = state
        prec = lambda r: self._precondition(Minv, r)  # noqa: E731
        op = lambda x: _apply_jacobian(omega, Jf, x)  # noqa: E731
        if transpose:  # J^T and P^-T by transposing the linear maps
            prec_t, op_t = jax.linear_transpose(prec, rhs), jax.linear_transpose(op, rhs)
            prec, op = (lambda r: prec_t(r)[0]), (lambda x: op_t(x)[0])
        tiny = jnp.finfo(rhs.dtype).tiny

        def cond(c):
            return (c[1] > self.rtol) & (c[2] < self.sweeps)

        def body(c):
            x, _, it = c
            dx = prec(rhs - op(x))
            change = jnp.max(jnp.abs(dx)) / jnp.maximum(jnp.max(jnp.abs(x)), tiny)
            return x + dx, jnp.where(jnp.isfinite(change), change, jnp.inf), it + 1

        init = (prec(rhs), jnp.asarray(jnp.inf, rhs.dtype), jnp.asarray(0))
        return jax.lax.while_loop(cond, body, init)[0]


@functools.partial(jax.custom_jvp, nondiff_argnums=(0,))
def _implicit_orbit(solver: LinearSolver, A_c, sw: Chain):
    """The converged orbit ``A_c`` as a function of the design ``sw``, differentiable to every
    order by the implicit-function theorem (``docs/theory/steady-state.md``, "Derivatives").

    The value is ``A_c``. The tangent solves ``J x = -dR/dp . p_dot`` with ``J = dR/dA`` at
    ``(A, sw)`` given to ``lax.custom_linear_solve`` as a matrix-free, differentiable operator
    (a ``jvp`` of the residual); ``solver``, factored at the converged orbit (only when a
    derivative is asked for: Newton's own last factors are one step behind), only supplies
    its inverse. Differentiating the tangent again differentiates ``J``, ``dR/dp`` and the
    orbit inside them (through this same rule), so Hessians and higher derivatives are
    exact, in forward and reverse mode.
    """
    return A_c


@_implicit_orbit.defjvp
def _implicit_orbit_jvp(solver, primals, tangents):
    A_c, sw = primals
    sw_dot = tangents[1]
    A = _implicit_orbit(solver, A_c, sw)  # carries higher-order tangents
    tau, D = _nodes(sw, A.shape[0])
    tau = jnp.asarray(tau)
    sw0, A0 = jax.lax.stop_gradient((sw, A))
    _, Jf = _blocks(sw0, A0, drive(sw0, tau))
    state = solver.factor(sw0.omega, D, Jf)

    def residual(a, s):
        return _residual(s, a, D, drive(s, tau))

    # one linearisation of R in (A, sw) serves both dR/dp . p_dot and the operator J
    _, lin = jax.linearize(residual, A, sw)
    zero_sw = jax.tree_util.tree_map(jnp.zeros_like, sw_dot)
    R_dot = lin(jnp.zeros_like(A), sw_dot)
    A_dot = -jax.lax.custom_linear_solve(
        lambda x: lin(x, zero_sw), R_dot,
        solve=lambda _, b: solver.solve(state, b),
        transpose_solve=lambda _, b: solver.solve(state, b, transpose=True))
    return A, A_dot


def _newton(sw: Chain, A0, D, psis, tol, max_iterations, solver: LinearSolver):
    """Newton on the collocation equations, stopped on an estimate of the error of the
    updated orbit (``docs/theory/steady-state.md``, "Stopping Newton's method"): the step ``s_k`` (relative
    to ``max |A|``) itself, or, once two steps give the contraction ``theta = s_k / s_{k-1}
    < 1``, ``theta / (1 - theta) * s_k`` (Hairer and Wanner's test for Newton iterations, a
    bound on the remaining steps for any iteration that contracts by ``theta``; for Newton's
    quadratic convergence it is conservative). Stops when the estimate is below ``tol``.

    Returns the orbit, the last error estimate and the iteration count.
    """
    tiny = jnp.finfo(jnp.float64).tiny

    def cond(c):
        return (c[1] > tol) & (c[2] < max_iterations)

    def body(c):
        A, _, it, prev = c
        R, Jf = _linearise(sw, A, D, psis)
        dA = solver.solve(solver.factor(sw.omega, D, Jf), R)
        step = jnp.max(jnp.abs(dA)) / jnp.maximum(jnp.max(jnp.abs(A)), tiny)
        step = jnp.where(jnp.isfinite(step), step, jnp.inf)
        theta = step / prev
        contracting = (it > 0) & (theta < 1)
        err = jnp.where(contracting, theta / jnp.where(contracting, 1 - theta, 1) * step, step)
        return A - dA, err, it + 1, step

    inf = jnp.asarray(jnp.inf, A0.dtype)
    return jax.lax.while_loop(cond, body, (A0, inf, jnp.asarray(0), inf))[:3]


def auto_solver(links: int) -> LinearSolver:
    """The default linear solver for a chain of ``links`` links: :class:`DenseSolve` for every
    length. ``benchmarks/chain.py`` times both solvers on the same designs; on 2 CPU cores,
    N = 2 .. 64, two runs, :class:`FourierSolve` ran at 0.82x .. 1.13x the dense LU's rate
    (the node Jacobians, not the LU, dominate there), so it stays an option."""
    del links
    return DenseSolve()


def periodic_orbit(model, n: int, *, tol=1e-10, max_iterations=30,
                   solver: LinearSolver | None = None):
    """Node values of the periodic orbit, differentiable by the implicit-function theorem.

    **Arguments:**

    - ``model``: a :class:`~jaxswim.Chain` or :class:`~jaxswim.Swimmer` (one design).
    - ``n``: the number of nodes on the half period (even).
    - ``tol``: Newton stops when its estimate of the orbit's error, relative to ``max |A|``,
      is below it (:func:`_newton`; default 1e-10).
    - ``max_iterations``: at most this many Newton steps (default 30).
    - ``solver``: a :class:`LinearSolver` for Newton's systems (default :func:`auto_solver`).

    **Returns:** ``(tau, A, residual, iterations, tail)``: half-period nodes ``tau`` (n,),
    angles ``A`` (n, N+1) there (``a(tau + pi) = -a(tau)`` gives the rest), Newton's estimate of their relative
    error (:func:`_newton`), Newton iterations and the tail ratio of the highest odd harmonic.
    A drive that is not half-wave symmetric (a :class:`~jaxswim.Waveform` with even
    harmonics: :func:`half_wave`) is solved on the full period: ``2 n`` nodes
    ``tau_j = 2 pi j / (2 n)``, the tail ratio of the highest harmonics.
    """
    _config.ensure_x64()
    sw = single_design(model, "periodic_orbit")
    if solver is not None and not isinstance(solver, LinearSolver):
        raise ValueError(f"solver must be a LinearSolver (DenseSolve(), FourierSolve()); got "
                         f"solver={solver!r}")
    solver = auto_solver(sw.links) if solver is None else solver
    return _periodic_orbit(sw, n, tol=tol, max_iterations=max_iterations, solver=solver)


@stored("periodic-orbit")
def _periodic_orbit(sw: Chain, n: int, *, tol, max_iterations, solver, start=None):
    """:func:`periodic_orbit`, with Newton started from ``start`` (the node values, shape
    ``(node_count(sw, n), N+1)``) instead of the leading-order orbit where it is given."""
    sw = tabulate(sw)  # the drag's table, once per design (Hydrodynamics(table=...))
    if not half_wave(sw) and isinstance(solver, FourierSolve):
        raise ValueError("FourierSolve supports half-wave symmetric drives only (odd "
                         "harmonics); this waveform has even harmonics: use DenseSolve()")
    tau, D = _nodes(sw, node_count(sw, n))  # numpy: compile-time constants
    tau = jnp.asarray(tau)
    psis = drive(sw, tau)
    if start is None:
        A0 = first_order_orbit(sw, tau)
    else:
        A0 = jnp.asarray(start, dtype=jnp.float64)
        if A0.shape != (tau.shape[0], sw.links + 1):
            raise ValueError(f"start must be the orbit's angles at the {tau.shape[0]} nodes, "
                             f"shape ({tau.shape[0]}, {sw.links + 1}); got {A0.shape}")
    sw_c = jax.lax.stop_gradient(sw)
    A_c, res, it = _newton(sw_c, jax.lax.stop_gradient(A0), D, jax.lax.stop_gradient(psis),
                           tol, max_iterations, solver)
    # the orbit as a function of the design: derivatives of every order by the implicit-
    # function theorem
    A = _implicit_orbit(solver, A_c, sw)
    return tau, A, res, it, _tail_ratio(sw, A)


#: Magnus steps over the half period for the Floquet multipliers of a collocation orbit
FLOQUET_STEPS = 256


def orbit_floquet(sw: Chain, A, steps: int = FLOQUET_STEPS):
    """Floquet multipliers of a collocation orbit, without a time integrator.

    The orbit is the half-wave-antisymmetric one with half-period node values ``A``
    (n, N+1), or the orbit on the full period, ``A`` (2n, N+1), for a drive that is not
    half-wave symmetric: then the variational equation is integrated over the whole period
    with ``2 steps`` steps and ``Phi`` is the monodromy.

    The variational equation ``d(da)/dtau = J(a(tau), psi(tau)) da / omega`` along the
    orbit's trigonometric interpolant is integrated over the half period by the fourth-order
    Magnus method (two Gauss points per step, ``expm`` of each step's generator: exact for a
    constant ``J``, so stiff designs are safe), giving ``Phi``; the one-period monodromy is
    ``(-Phi)^2`` (``docs/theory/stability.md``, "Orbit stability"). Pure jnp: it jits, vmaps
    and is cached by the persistent compilation cache.

    **Arguments:**

    - ``sw``: a :class:`~jaxswim.Chain` or :class:`~jaxswim.Swimmer` (one design), its
      drive included.
    - ``A``: the orbit's angles ``(theta, phi_1..phi_N)`` [rad] at the collocation nodes,
      shape (n, N+1) on the half period (or (2n, N+1) on the full period), e.g.
      :func:`periodic_orbit`'s ``A``.
    - ``steps``: Magnus steps over the half period (default ``FLOQUET_STEPS`` = 256).

    **Returns:** the multipliers ``mu``, complex, shape (N+1,): the eigenvalues of the
    one-period monodromy matrix (the orbit is stable when ``max |mu| < 1``).
    """
    half = half_wave(sw)
    _, Einv, kc, ks = _basis(sw, A.shape[0])
    coef = Einv @ A  # cosine rows, then sine rows
    steps = steps if half else 2 * steps
    h = (math.pi if half else 2 * math.pi) / steps
    g = np.array([0.5 - math.sqrt(3) / 6, 0.5 + math.sqrt(3) / 6])
    taus = (np.arange(steps)[:, None] + g[None, :]) * h  # (steps, 2) Gauss points

    def generator(tau):
        basis = jnp.concatenate([jnp.cos(kc * tau), jnp.sin(ks * tau)])
        a = basis @ coef
        _, J = angle_rates_and_jacobian(sw, a, drive(sw, tau))
        return J / sw.omega

    G = jax.vmap(jax.vmap(generator))(jnp.asarray(taus))  # (steps, 2, d, d)
    A1, A2 = G[:, 0], G[:, 1]
    omega = 0.5 * h * (A1 + A2) + (math.sqrt(3) / 12) * h**2 * (A2 @ A1 - A1 @ A2)
    steps_ = jax.vmap(jax.scipy.linalg.expm)(omega)

    def compose(Phi, E):
        return E @ Phi, None

    Phi, _ = jax.lax.scan(compose, jnp.eye(A.shape[1]), steps_)
    return jnp.linalg.eigvals(-Phi) ** 2 if half else jnp.linalg.eigvals(Phi)


def _orbit_rates(sw: Chain, tau, A, with_solved: bool = False):
    """``qdot`` (n, N+3) at the orbit's nodes, the angle rates from the spectral derivative
    (equal to ``f(a, psi)`` at convergence, but free of the cancellation in ``f`` at low
    frequency, where ``f`` is O(omega) out of O(1) torques)."""
    Adot = sw.omega * (_nodes(sw, A.shape[0])[1] @ A)
    psis = drive(sw, tau)
    return jax.vmap(lambda a, ad, p: rates_given_angle_rates(sw, a, ad, p,
                                                             with_solved=with_solved))(
        A, Adot, psis)


def orbit_rates(model, n: int):
    """The periodic orbit with the full rates at its nodes, for drawing strokes and paths.

    **Arguments:**

    - ``model``: a :class:`~jaxswim.Chain` or :class:`~jaxswim.Swimmer` (one design).
    - ``n``: collocation nodes on the half period (even).

    **Returns:** ``(tau, A, residual, tail, qdot)``: :func:`periodic_orbit`'s nodes, angles,
    Newton error estimate and tail ratio, and ``qdot`` (n, N+3) at the nodes (half period; the
    other half follows from the reflection symmetry). Pure; jit it for speed.
    """
    tau, A, res, _, tail = periodic_orbit(model, n)
    return tau, A, res, tail, _orbit_rates(as_chain(model), tau, A)


def _speed_error(qd, solved, res):
    """An estimate of the absolute error of the mean speed ``V = mean_j x'_j`` (docs/theory/stability.md,
    "Precision of the mean speed"): the difference between two evaluations of the mean that
    round differently (``x'`` from the force rows with the spectral angle rates, as reported,
    and from the full solve of the rates at the nodes), plus the orbit's error ``res``
    (relative) and a few units of round-off times the size ``S = max_j |x'_j|`` of the terms
    averaged. ``qd`` (n, N+3): the rates from the force rows; ``solved`` (n,): ``x'`` from the
    full solve, with the same ``A, b`` at each node. Not differentiated."""
    qd, direct, res = jax.lax.stop_gradient((qd, solved, res))
    S = jnp.max(jnp.abs(qd[:, 0]))
    eps = jnp.finfo(jnp.float64).eps
    return jnp.abs(jnp.mean(direct) - jnp.mean(qd[:, 0])) + S * (res + 8 * eps)


def collocation_steady_state(model, config: Collocation | None = None, *,
                             throw: bool = True, stability: bool = False, field=None):
    """Periodic steady state of one design by Fourier collocation; see the module docstring.

    **Arguments:**

    - ``model``: a :class:`~jaxswim.Chain` or :class:`~jaxswim.Swimmer` (one design: a
      batched model raises ``ValueError``; vmap this function or use
      ``steady_state_batch``), or a :class:`~jaxswim.Helix` (with ``field``).
    - ``config``: a :class:`Collocation` (default ``None``: ``Collocation()``, its node count
      chosen from ``epsilon``).
    - ``throw``: raise on failure (the default, ``True``, as in diffrax and optimistix: a
      runtime error carrying the :class:`~jaxswim.RESULTS` message, also under
      ``jit``/``vmap``, where any failed member raises), or, with ``throw=False``, return
      the failure in ``status``.
    - ``stability``: also compute the orbit's Floquet multipliers (:func:`orbit_floquet`:
      the variational equation along the orbit by a fourth-order Magnus method) into
      ``floquet`` and ``stable``; an unstable orbit then has status ``RESULTS.unstable``
      (default ``False``; the CLI's ``simulate`` always checks).
    - ``field``: a :class:`~jaxswim.RotatingField`, for a :class:`~jaxswim.Helix` only
      (default ``None``; a chain carries its own drive, and passing one raises
      ``ValueError``).

    **Returns:** a :class:`SteadyState` (``residual`` is Newton's estimate of the orbit's
    relative error; ``status`` a :class:`~jaxswim.RESULTS` code). Pure and differentiable;
    ``jax.vmap`` it over a batched model for many designs at once.

    A :class:`~jaxswim.Helix` with ``field=`` a :class:`~jaxswim.RotatingField` is solved by
    :func:`~jaxswim.helix_steady_state` (a :class:`~jaxswim.HelixState`; its stability is
    always checked, ``config`` does not apply).
    """
    _config.ensure_x64()
    from ._helix import Helix, helix_steady_state

    if isinstance(model, Helix):
        if config is not None:
            raise ValueError(f"config (Collocation) does not apply to a Helix; got "
                             f"config={config!r}")
        if field is None:
            raise ValueError("a Helix needs its field: steady_state(helix, field=RotatingField"
                             "(B0, omega))")
        return helix_steady_state(model, field, throw=throw)
    if field is not None:
        raise ValueError(f"field applies to a Helix only (a Chain carries its own drive); got "
                         f"field={field!r}")
    if config is not None and not isinstance(config, Collocation):
        raise ValueError(f"config must be a Collocation; got config={config!r}")
    config = Collocation() if config is None else config
    sw = single_design(model, "steady_state")
    n = config.nodes_for(sw.epsilon, sw.waveform)
    for k, v in (("throw", throw), ("stability", stability)):
        if not isinstance(v, bool):
            raise ValueError(f"{k} must be True or False; got {k}={v!r}")
    # the check is made outside the compiled program, which the persistent cache can then
    # store (raise_if_failed)
    return raise_if_failed(_collocation_jit(sw, config, n, stability), throw)


@stored("steady-state")
def _collocation_jit(sw: Chain, config: Collocation, n: int, stability: bool = False,
                     start=None) -> SteadyState:
    design, sw = sw, tabulate(sw)
    tau, A, res, _, tail = _periodic_orbit(sw, n, tol=config.tol,
                                           max_iterations=config.max_iterations,
                                           solver=config.solver_for(sw.links), start=start)
    psis = drive(sw, tau)
    qd, solved = _orbit_rates(sw, tau, A, with_solved=True)

    def node(a, qd, p):
        q = _state(a)
        return jnp.stack([qd[0], magnetic_power(sw, q, qd, p), dissipation(sw, q, qd)])

    # x' and the powers are even under a -> -a, psi -> -psi: the half period gives the mean
    # (the full period's nodes for a drive that is not half-wave symmetric)
    means = jnp.mean(jax.vmap(node)(A, qd, psis), axis=0)
    V_error = _speed_error(qd, solved, res)
    floquet, unstable = None, False
    if stability:
        floquet = orbit_floquet(jax.lax.stop_gradient(sw), jax.lax.stop_gradient(A))
        unstable = ~(jnp.max(jnp.abs(floquet)) < 1)
    status = status_code(nonfinite=~(jnp.all(jnp.isfinite(means)) & jnp.isfinite(res)
                                     & jnp.isfinite(tail)),
                         not_converged=~(res <= config.tol),
                         under_resolved=~(tail <= config.tail_tol),
                         imprecise=~(V_error <= config.precision_tol * jnp.abs(means[0])),
                         unstable=unstable,
                         outside_table=outside_table(sw, A),
                         invalid=design.invalid())
    ss = make_steady_state(design, V=means[0], P=means[1], P_dissipation=means[2],
                           residual=res, status=status,
                           method=f"collocation(n={n})" if half_wave(sw) else
                           f"collocation(n={n}, full period)",
                           floquet=floquet, V_error=V_error)
    return ss
