"""Automatic small-amplitude expansion of any swimmer, by autodiff at the rest state.

With ``z = (a, psi)``, ``a = (theta, phi_1..phi_N)`` the chain's angles, and the closed angle dynamics ``a' = f(a, psi)``:

- first order: ``a_1 = Re(a_hat e^{i omega t})`` with ``(i omega - J) a_hat = -i g``,
  ``J = df/da`` and ``g = df/dpsi`` at rest (``psi_1 = sin omega t = Re(-i e^{i omega t})``);
- second-order means by harmonic balance: for any instantaneous quantity ``u`` that
  vanishes at rest (the joint's x-velocity, the field's power, the dissipation), written
  as a function of ``zeta = (a, psi, a')`` with ``zeta_hat = (a_hat, -i, i omega a_hat)``,
  ``<u_2> = grad_a u . <a_2> + 1/4 Re(zeta_hat^H H_u zeta_hat)``. The model is symmetric under
  the reflection ``y -> -y`` (``z -> -z``), so ``f`` is odd (its Hessian at rest vanishes,
  hence ``<a_2> = 0``) and ``x'`` and the powers are even: only the quadratic term remains.
  This holds for every magnetisation, and a test checks both facts; it also keeps ``alpha = 0``
  (where ``J`` is singular) well defined.

A :class:`~jaxswim.Waveform` drive ``w = Re sum_k s_hat_k e^{i k tau}`` adds one such term
per harmonic (products of different harmonics average to zero), so that
``V_2 = sum_k (a_k^2 + b_k^2) V_1(k omega)`` (``docs/theory/waveforms.md``, "Field waveforms").

No hand algebra: ``J, g`` and the Hessians are jax derivatives of the same force balance that
the time-domain and collocation engines use. The results are the coefficients of
``epsilon**2`` in the swimmer's own units.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp

from . import _config
from ._chain import Chain, single_design
from ._dynamics import (_state, angle_rates, dissipation, drive_value, magnetic_power,
                        rates_given_angle_rates)
from ._metrics import RESULTS, straight_drag
from ._programs import stored


class LeadingOrder(eqx.Module):
    """Leading-order results; ``V, X, P, eta`` are coefficients of ``epsilon**2``.

    In the swimmer's own units; scalars for one design (a leading batch axis under
    ``vmap``). The value at amplitude ``epsilon`` is ``epsilon**2`` times the coefficient.

    **Fields:**

    - ``V``: mean speed along x [length / time].
    - ``X``: displacement per cycle, ``2 pi V / omega`` [length].
    - ``P``: mean power of the field [energy / time]; ``P_dissipation``: mean viscous
      dissipation [energy / time] (equal).
    - ``eta``: ``V^2 / P`` (the paper's normalisation) [1 / (viscosity length)].
    - ``eta_lighthill``: ``C V^2 / P`` (dimensionless) with
      ``C = 6 pi mu r + 2 pi mu L / gamma`` the drag of the straight swimmer along x.
    - ``a_hat`` (N+1,): complex first-order amplitudes of ``(theta, phi_1..phi_N)`` per unit
      epsilon, ``a_1(t) = Re(a_hat e^{i omega t})``.
    - ``theta_hat``, ``phi_hat``: ``a_hat[0]`` and ``a_hat[1]``, those of ``theta`` and
      ``phi_1`` (the paper's ``theta_1 = C sin + D cos`` has ``C = -Im``, ``D = Re``).
    - ``J`` (N+1, N+1) [1 / time], ``g`` (N+1,): the linearised angle dynamics
      ``a' = J a + g psi`` at rest (``g`` per unit drive value: the field direction [rad],
      or the coil field [``B0``]).
    - ``harmonics`` (K, N+1): the first-order response to the model's drive per unit
      epsilon, ``a_1(tau) = Re sum_k harmonics[k-1] e^{i k tau}`` (``a_hat[None]`` for the
      sinusoid).
    - ``V_error``: the rounding error of ``V`` [length / time], estimated as the difference
      between two evaluations that are equal in exact arithmetic (the first-order
      amplitudes with their phase turned by one radian: a shift of time, which leaves every
      mean unchanged).
    - ``status``: :data:`RESULTS.imprecise <jaxswim.RESULTS>` where ``|V| <= 10 V_error``
      (the speed is round-off, e.g. ``V = 7.8e-18`` for the free uniform filament, whose
      exact leading-order speed vanishes), else ``converged`` (0); int32.

    ``V_error`` and ``status`` default to ``None``; :func:`~jaxswim.leading_order` always
    sets them.
    """

    V: jax.Array
    X: jax.Array
    P: jax.Array
    P_dissipation: jax.Array
    eta: jax.Array
    eta_lighthill: jax.Array
    theta_hat: jax.Array
    phi_hat: jax.Array
    a_hat: jax.Array
    J: jax.Array
    g: jax.Array
    harmonics: jax.Array
    V_error: jax.Array = None
    status: jax.Array = None


def _instantaneous(sw: Chain, zeta):
    """(x', P_field, P_viscous) at ``zeta = (a, psi, a')`` (2N + 3,).

    The angle rates are independent variables here: x' and the powers are then bilinear
    forms in angles and rates, whose means carry the factor omega explicitly. Substituting
    the rates from the torque balance instead would make each mean a difference of O(1)
    terms cancelling to O(omega^2), losing accuracy like 1/omega^2 at low frequency.
    """
    d = (zeta.shape[0] - 1) // 2
    a, p, adot = zeta[:d], drive_value(sw, zeta[d]), zeta[d + 1:]
    q = _state(a)
    qdot = rates_given_angle_rates(sw, a, adot, p)
    return jnp.stack([qdot[0], magnetic_power(sw, q, qdot, p), dissipation(sw, q, qdot)])


def linear_response(sw: Chain):
    """First order: ``(J, g, a_hat)`` with ``a' = J a + g psi`` and the complex amplitude
    ``a_hat`` (N+1,) of ``a_1 = Re(a_hat e^{i omega t})`` per unit ``epsilon``.

    Solved as the complex (N+1)-square system ``(i omega - J) a_hat = -i g`` (condition number about
    ``|lambda_fast / lambda_slow|`` of ``J`` at low frequency; forming ``J^2 + omega^2`` for a
    real solve would square it).
    """
    J, g = _linearisation(sw)
    return J, g, jnp.linalg.solve(1j * sw.omega * jnp.eye(sw.links + 1) - J, -1j * g)


def _linearisation(sw: Chain):
    """``J = df/da`` and ``g = df/ds`` at rest, ``s`` the drive's shape value
    (:func:`~jaxswim._dynamics.drive_value`: the field direction, or the coil field)."""
    d = sw.links + 1
    fun = lambda z: angle_rates(sw, z[:d], drive_value(sw, z[d]))  # noqa: E731
    jac = jax.jacfwd(fun)(jnp.zeros(d + 1, dtype=jnp.float64))
    return jac[:, :d], jac[:, d]


def drive_harmonics(sw: Chain):
    """``(k (K,), s_hat (K,))``: the drive's harmonics per unit epsilon,
    ``w(tau) = Re sum_k s_hat_k e^{i k tau}`` (``s_hat = b - i a``; the sinusoid: ``k = 1``,
    ``s_hat = -i``)."""
    w = sw.waveform
    if w is None:
        return jnp.ones(1), jnp.array([-1j])
    return jnp.arange(1, w.harmonics + 1, dtype=jnp.float64), w.b - 1j * w.a


def first_order(sw: Chain):
    """``(J, g, k, s_hat, a_hats)``: the linearisation, the drive's harmonics
    (:func:`drive_harmonics`) and the response to each, ``a_hats`` (K, N+1) with
    ``(i k omega - J) a_hat_k = g s_hat_k``: ``a_1(tau) = Re sum_k a_hat_k e^{i k tau}``."""
    J, g = _linearisation(sw)
    k, s_hat = drive_harmonics(sw)
    eye = jnp.eye(sw.links + 1)
    a_hats = jax.vmap(lambda kk, sh: jnp.linalg.solve(1j * kk * sw.omega * eye - J, g * sh))(
        k, s_hat)
    return J, g, k, s_hat, a_hats


def first_order_orbit(sw: Chain, tau):
    """The first-order orbit ``epsilon a_1(tau)`` at phases ``tau`` (n,), shape (n, N+1)."""
    _, _, k, _, a_hats = first_order(sw)
    phase = jnp.exp(1j * jnp.asarray(tau)[:, None] * k[None, :])  # (n, K)
    return sw.epsilon * jnp.real(phase @ a_hats)


def leading_order(model) -> LeadingOrder:
    """Leading-order (``epsilon**2``) mean speed, displacement, power and efficiency.

    **Arguments:**

    - ``model``: a :class:`~jaxswim.Chain` or :class:`~jaxswim.Swimmer` (one design; its
      ``epsilon`` is ignored; vmap for many).

    **Returns:** a :class:`LeadingOrder`. Pure: jit, vmap and grad apply.
    """
    _config.ensure_x64()
    return _leading_order_jit(single_design(model, "leading_order"))


@stored("leading-order")
def _leading_order_jit(sw: Chain) -> LeadingOrder:
    z0 = jnp.zeros(2 * sw.links + 3, dtype=jnp.float64)
    J, g, k, s_hat, a_hats = first_order(sw)
    a_hat = jnp.linalg.solve(1j * sw.omega * jnp.eye(sw.links + 1) - J, -1j * g)
    omega = sw.omega
    # <u_2> = 1/4 Re(z^H H z) = 1/4 (re^T H re + im^T H im) for z = re + i im: two second
    # directional derivatives (forward over forward) of (x', P_field, P_viscous) at rest,
    # along z_hat = (a_hat, s_hat, adot_hat = i k omega a_hat), summed over the drive's
    # harmonics k (products of different harmonics average to zero: docs/theory/waveforms.md, "Field
    # waveforms"); the sinusoid has the one harmonic k = 1, s_hat = -i.
    z_hat = jnp.concatenate([a_hats, s_hat[:, None], 1j * (k * omega)[:, None] * a_hats],
                            axis=1)  # (K, 2N + 3)
    fun = lambda z: _instantaneous(sw, z)  # noqa: E731

    def second(u):
        d1 = lambda s: jax.jvp(fun, (z0 + s * u,), (u,))[1]  # noqa: E731
        return jax.jvp(d1, (0.0,), (1.0,))[1]

    both = jnp.stack([z_hat, z_hat * jnp.exp(1j)])  # the phase turned: the same means
    # every direction's real and imaginary part through one vmapped ``second`` (traced once:
    # the program's size, hence its tracing and compiling, is that of one second derivative)
    parts = jnp.stack([jnp.real(both), jnp.imag(both)])  # (2, 2, K, 2N + 3)
    each = jax.vmap(second)(parts.reshape(-1, parts.shape[-1]))  # one vmap: less to trace
    terms = jnp.sum(each.reshape(parts.shape[:-1] + (3,)), axis=(0, 2))  # (2, 3)
    V, P, P_diss = 0.25 * terms[0]
    V_error = 0.25 * jnp.abs(terms[1, 0] - terms[0, 0])
    status = jnp.where(jnp.abs(V) <= 10 * V_error, RESULTS.imprecise,
                       RESULTS.successful).astype(jnp.int32)
    # (<a_2> = 0 by the reflection symmetry, so no first-derivative term)
    drag = straight_drag(sw)
    return LeadingOrder(
        V=V, X=2 * math.pi * V / omega, P=P, P_dissipation=P_diss, eta=V**2 / P,
        eta_lighthill=drag * V**2 / P, theta_hat=a_hat[0], phi_hat=a_hat[1], a_hat=a_hat,
        J=J, g=g, harmonics=a_hats, V_error=V_error, status=status,
    )
