"""The periodic steady state by Fourier collocation (harmonic balance) and Newton's method.

The angles ``a(tau) = (theta, phi_1, .., phi_N)`` of the chain's periodic orbit, ``tau = omega t``, are sampled at
``m`` equispaced nodes of the half period ``[0, pi)`` (``m`` even). The model is symmetric
under the reflection ``(a, psi) -> (-a, -psi)`` and the drive has ``psi(tau + pi) = -psi(tau)``,
so the orbit is half-wave antisymmetric, ``a(tau + pi) = -a(tau)``: it holds only odd
harmonics, and half the period determines it. The collocation equations are

    omega * (D a)_j = f(a_j, psi_j),    psi_j = epsilon sin(tau_j),   j = 0..m-1,

with ``D`` the Fourier spectral differentiation matrix of odd-harmonic functions (harmonics
1, 3, ..., m-1) folded onto the half period: ``(N+1) m`` unknowns, an eighth of the work of a
full-period collocation at the same resolution (``docs/model.md``, "Steady state"). The
symmetry holds for every ``N``: each moment lies along its body, so the reflection
``y -> -y`` maps the chain and its drive onto themselves. Newton's method from the leading-order
orbit solves them; the cost is the same for every design (stiffness does not matter: periods
of 1e5 time units cost what periods of 10 do), which ``vmap`` rewards. Means of the joint's
x-velocity and of the field's power over the nodes are spectrally accurate.

Gradients use the implicit-function theorem: the converged nodes are held fixed
(``stop_gradient``) and one Newton correction ``a* - J^-1 R(a*, p)`` is applied with ``J``
held fixed too. Its value is the converged orbit and its derivative in any parameter ``p`` is
exactly ``-J^-1 dR/dp``, so ``jax.grad``, ``jax.jacfwd`` and ``vmap`` all work and a gradient
costs one extra linear solve.

Resolution: ``n`` grows with the amplitude (:func:`default_nodes`); a tail test checks that
the highest retained harmonic is below ``tail_tol`` of the largest one, and a design that
fails it, or whose Newton residual stays above ``tol``, is flagged ``NOT_CONVERGED``.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.scipy.linalg  # noqa: F401
import numpy as np

from . import _config
from ._chain import Chain, as_chain, single_design
from ._dynamics import _state, angle_rates_and_jacobian, dissipation, magnetic_power, rates, rates_given_angle_rates
from ._leading_order import linear_response
from ._metrics import SteadyState, make_steady_state

# (max |epsilon|, half-period nodes m): chosen so that the highest retained harmonic (m - 1)
# is below 1e-7 of the largest over the benchmark box and the stiff corner, which keeps V and
# eta within ~1e-12 of a highly resolved solution (tests/test_collocation.py).
_NODE_TABLE = ((0.3, 10), (0.45, 12), (0.6, 14), (1.0, 18), (1.6, 26))


def default_nodes(epsilon_max: float) -> int:
    """Half-period collocation nodes ``m`` that resolve amplitudes up to ``epsilon_max``."""
    eps = abs(float(epsilon_max))
    for bound, m in _NODE_TABLE:
        if eps <= bound:
            return m
    return 2 * int(np.ceil(8 * eps + 6))  # beyond the table: grow with the amplitude


class Collocation(eqx.Module):
    """Configuration of the collocation engine.

    - ``n``: number of nodes on the half period (even; harmonics up to ``n - 1``), or
      ``None`` to choose from the amplitude (:func:`default_nodes`; for traced ``epsilon``,
      the value for ``epsilon <= 1.6``).
    - ``tol``: Newton stops when its last step, relative to ``max|a|``, is below ``tol``
      (quadratic convergence then leaves an error far below ``tol``).
    - ``max_iterations``: Newton iterations at most.
    - ``tail_tol``: largest allowed ratio of the highest retained harmonic to the largest.
    """

    n: int | None = eqx.field(static=True, default=None)
    tol: float = eqx.field(static=True, default=1e-10)
    max_iterations: int = eqx.field(static=True, default=30)
    tail_tol: float = eqx.field(static=True, default=1e-7)

    def __check_init__(self):
        if self.n is not None and (isinstance(self.n, bool) or not isinstance(
                self.n, (int, np.integer)) or self.n < 2 or self.n % 2):
            raise ValueError(f"n must be an even integer >= 2 or None; got n={self.n!r}")
        for name in ("tol", "tail_tol"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number; got {name}={v!r}")
        m = self.max_iterations
        if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or m < 1:
            raise ValueError(f"max_iterations must be a positive integer; got "
                             f"max_iterations={m!r}")

    def nodes_for(self, epsilon) -> int:
        if self.n is not None:
            if self.n < 2 or self.n % 2:
                raise ValueError(f"n must be an even integer >= 2; got n={self.n}")
            return self.n
        if isinstance(epsilon, jax.core.Tracer):
            # amplitude unknown at trace time: resolve up to epsilon = 1.6 (the tail test
            # still flags anything larger); pass n explicitly for speed under jit
            return _NODE_TABLE[-1][1]
        return default_nodes(np.max(np.abs(np.asarray(epsilon))))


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
    """Residual (n, d) and its Jacobian (d n, d n) in one pass over the nodes (d = N+1)."""
    n, d = A.shape
    f, Jf = _blocks(sw, A, psis)  # (n, d), (n, d, d)
    R = sw.omega * (D @ A) - f
    blocks = jnp.einsum("jk,jcd->jckd", jnp.eye(n), Jf)
    full = sw.omega * jnp.einsum("jk,cd->jckd", D, jnp.eye(d)) - blocks
    return R, full.reshape(d * n, d * n)


def _newton(sw: Chain, A0, D, psis, tol, max_iterations):
    """Newton on the collocation equations; stops when the step is below ``tol`` relative.

    Returns the orbit, the last relative step, the iteration count and the LU factors of the
    last Jacobian (reused by the implicit-function step).
    """
    tiny = jnp.finfo(jnp.float64).tiny
    m2 = A0.size

    def cond(state):
        _, step, it, _ = state
        return (step > tol) & (it < max_iterations)

    def body(state):
        A, _, it, _ = state
        R, J = _linearise(sw, A, D, psis)
        lu = jax.scipy.linalg.lu_factor(J)
        dA = jax.scipy.linalg.lu_solve(lu, R.reshape(-1)).reshape(A.shape)
        step = jnp.max(jnp.abs(dA)) / jnp.maximum(jnp.max(jnp.abs(A)), tiny)
        step = jnp.where(jnp.isfinite(step), step, jnp.inf)
        return A - dA, step, it + 1, lu

    lu0 = (jnp.eye(m2, dtype=A0.dtype), jnp.arange(m2, dtype=jnp.int32))
    init = (A0, jnp.asarray(jnp.inf, A0.dtype), jnp.asarray(0), lu0)
    return jax.lax.while_loop(cond, body, init)


def periodic_orbit(model, n: int, *, tol=1e-10, max_iterations=30):
    """Node values of the periodic orbit, differentiable by the implicit-function theorem.

    **Arguments:** ``model``: a :class:`~jaxswim.Chain` or :class:`~jaxswim.Swimmer` (one
    design); ``n``: half-period nodes (even); Newton's ``tol`` and ``max_iterations``.

    **Returns:** ``(tau, A, residual, iterations, tail)``: half-period nodes ``tau`` (n,),
    angles ``A`` (n, N+1) there (``a(tau + pi) = -a(tau)`` gives the rest), the last relative
    Newton step, Newton iterations and the tail ratio of the highest odd harmonic.
    """
    _config.ensure_x64()
    return _periodic_orbit(single_design(model, "periodic_orbit"), n, tol=tol,
                           max_iterations=max_iterations)


@eqx.filter_jit
def _periodic_orbit(sw: Chain, n: int, *, tol=1e-10, max_iterations=30):
    tau = math.pi * np.arange(n) / n
    D = jnp.asarray(differentiation_matrix(n))
    psis = sw.epsilon * jnp.sin(jnp.asarray(tau))
    _, _, a_hat = linear_response(sw)
    A0 = sw.epsilon * jnp.real(a_hat[None, :] * jnp.exp(1j * jnp.asarray(tau))[:, None])
    sw_c = jax.lax.stop_gradient(sw)
    A_c, res, it, lu = _newton(sw_c, jax.lax.stop_gradient(A0), D,
                               jax.lax.stop_gradient(psis), tol, max_iterations)
    # Implicit-function theorem: one Newton correction with everything but R's parameter
    # dependence held fixed. Value: the converged orbit; derivative: -J^-1 dR/dp, with J the
    # last Newton Jacobian (taken one step, of relative size <= tol, before convergence).
    lu = jax.lax.stop_gradient(lu)
    R = _residual(sw, A_c, D, psis)
    A = A_c - jax.scipy.linalg.lu_solve(lu, R.reshape(-1)).reshape(A_c.shape)
    full = jnp.concatenate([A, -A], axis=0)  # one whole period, 2n nodes
    coeffs = jnp.abs(jnp.fft.rfft(jax.lax.stop_gradient(full), axis=0))[1:n:2]  # odd harmonics
    tail = jnp.max(coeffs[-1]) / jnp.maximum(jnp.max(coeffs), jnp.finfo(jnp.float64).tiny)
    return jnp.asarray(tau), A, res, it, tail


def collocation_steady_state(model, config: Collocation | None = None) -> SteadyState:
    """Periodic steady state of one design by Fourier collocation; see the module docstring.

    **Arguments:** ``model``: a :class:`~jaxswim.Chain` or :class:`~jaxswim.Swimmer` (one
    design: a batched model raises ``ValueError``; vmap this function or use
    ``steady_state_batch``); ``config``: a :class:`Collocation`.

    **Returns:** a :class:`SteadyState` (``residual`` is the last relative Newton step). Pure and
    differentiable; ``jax.vmap`` it over a batched model for many designs at once.
    """
    _config.ensure_x64()
    if config is not None and not isinstance(config, Collocation):
        raise ValueError(f"config must be a Collocation; got config={config!r}")
    config = Collocation() if config is None else config
    sw = single_design(model, "steady_state")
    n = config.nodes_for(sw.epsilon)
    return _collocation_jit(sw, config, n)


@eqx.filter_jit
def _collocation_jit(sw: Chain, config: Collocation, n: int) -> SteadyState:
    tau, A, res, _, tail = _periodic_orbit(sw, n, tol=config.tol,
                                           max_iterations=config.max_iterations)
    psis = sw.epsilon * jnp.sin(tau)
    # angle rates from the spectral derivative (equal to f(a, psi) at convergence, but free of
    # the cancellation in f at low frequency, where f is O(omega) out of O(1) torques)
    Adot = sw.omega * (jnp.asarray(differentiation_matrix(n)) @ A)

    def node(a, adot, p):
        q = _state(a)
        qd = rates_given_angle_rates(sw, a, adot, p)
        return jnp.stack([qd[0], magnetic_power(sw, q, qd, p), dissipation(sw, q, qd)])

    # x' and the powers are even under a -> -a, psi -> -psi: the half period gives the mean
    means = jnp.mean(jax.vmap(node)(A, Adot, psis), axis=0)
    ok = (res <= config.tol) & (tail <= config.tail_tol) & jnp.all(jnp.isfinite(means))
    return make_steady_state(sw, V=means[0], P=means[1], P_dissipation=means[2],
                             residual=res, converged=ok, method=f"collocation(n={n})")
