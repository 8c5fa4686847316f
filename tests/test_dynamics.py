"""The equations of motion: force balance -> A(q), b(t, q) against eq. (6) (docs/theory/corrections.md, "Corrections to the paper")."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxswim as js

RNG = np.random.default_rng(0)
#: jitted once (an eager call compiles each of its operations on first use)
assemble, rates = jax.jit(js.assemble), jax.jit(js.rates)


def eq6_A(q, r, l, g):
    """A(q) as printed in eq. (6) of the paper (docs/theory/corrections.md, "Corrections to the paper")."""
    th, ph = q[2], q[3]
    s, c = np.sin(th + ph), np.cos(th + ph)
    return np.array([
        [l * (1 + s**2) + 3 * g * r, -l * s * c, -(l**2) * s + 3 * g * r**2 * np.sin(th), -(l**2) * s],
        [-l * s * c, l * (1 + c**2) + 3 * g * r, l**2 * c - 3 * g * r**2 * np.cos(th), l**2 * c],
        [-(l**2) * s + 3 * g * r**2 * np.sin(th), l**2 * c - 3 * g * r**2 * np.cos(th),
         7 * g * r**3 + 2 / 3 * l**3, 2 / 3 * l**3],
        [-3 * g * r**2 * np.sin(th), 3 * g * r**2 * np.cos(th), -7 * g * r**3, 0.0],
    ])


def random_swimmer(h_tail, h_head):
    r, l, g, mu, k, B0 = RNG.uniform(0.3, 3.0, size=6)
    return js.Swimmer(r=r, l=l, gamma=g, mu=mu, k=k, h_tail=h_tail, h_head=h_head, B0=B0,
                      omega=1.0, epsilon=0.3)


@pytest.mark.parametrize("trial", range(8))
def test_A_from_force_balance_equals_eq6(trial):
    sw = random_swimmer(1.0, 0.0)
    q = RNG.uniform(-math.pi, math.pi, size=4)
    A, _ = assemble(sw, q, 0.3)
    np.testing.assert_allclose(A, eq6_A(q, float(sw.r), float(sw.l), float(sw.gamma)),
                               rtol=1e-13, atol=1e-13 * np.abs(A).max())


@pytest.mark.parametrize("trial", range(5))
def test_b_case_i_as_in_errata(trial):
    # b = gamma/(2 pi mu) [0, 0, h B0 sin(psi - theta - phi), -k phi]
    sw = random_swimmer(RNG.uniform(0.5, 2), 0.0)
    q, p = RNG.uniform(-2, 2, size=4), RNG.uniform(-1, 1)
    _, b = assemble(sw, q, p)
    fac = float(sw.gamma / (2 * math.pi * sw.mu))
    expect = fac * np.array([0, 0, float(sw.h_tail * sw.B0) * np.sin(p - q[2] - q[3]),
                             -float(sw.k) * q[3]])
    np.testing.assert_allclose(b, expect, rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("trial", range(5))
def test_b_case_iii_as_in_text(trial):
    # b = gamma/(2 pi mu) [0, 0, M_B, tau - M_B], M_B = h B0 sin(psi - theta), tau = -k phi;
    # A is unchanged.
    sw = random_swimmer(0.0, RNG.uniform(0.5, 2))
    q, p = RNG.uniform(-2, 2, size=4), RNG.uniform(-1, 1)
    A, b = assemble(sw, q, p)
    fac = float(sw.gamma / (2 * math.pi * sw.mu))
    MB = float(sw.h_head * sw.B0) * np.sin(p - q[2])
    np.testing.assert_allclose(b, fac * np.array([0, 0, MB, -float(sw.k) * q[3] - MB]),
                               rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(A, eq6_A(q, float(sw.r), float(sw.l), float(sw.gamma)),
                               rtol=1e-13, atol=1e-13 * np.abs(A).max())


def test_structured_solve_equals_dense_solve():
    for _ in range(10):
        sw = random_swimmer(RNG.uniform(-2, 2), RNG.uniform(-2, 2))
        q, p = RNG.uniform(-3, 3, size=4), RNG.uniform(-1, 1)
        A, b = assemble(sw, q, p)
        np.testing.assert_allclose(rates(sw, q, p), np.linalg.solve(A, b), rtol=1e-11,
                                   atol=1e-14)


def test_rotation_and_translation_invariance():
    # rotating the whole swimmer and the field by beta rotates the velocities
    sw = random_swimmer(1.3, 0.4)
    q, p, beta = RNG.uniform(-1, 1, size=4), 0.2, 0.7
    qd = np.asarray(rates(sw, q, p))
    q2 = q + np.array([5.0, -3.0, beta, 0.0])
    qd2 = np.asarray(rates(sw, q2, p + beta))
    R = np.array([[np.cos(beta), -np.sin(beta)], [np.sin(beta), np.cos(beta)]])
    np.testing.assert_allclose(qd2[:2], R @ qd[:2], atol=1e-13)
    np.testing.assert_allclose(qd2[2:], qd[2:], atol=1e-13)


def test_reflection_symmetry_behind_the_leading_order():
    # f(-a, -psi) = -f(a, psi) and x'(-a, -psi) = x'(a, psi) for any magnetisation; this is
    # why <a_2> = 0 and the orbit is half-wave antisymmetric (collocation uses both).
    sw = random_swimmer(0.8, -0.5)
    for _ in range(5):
        q, p = np.concatenate([[0, 0], RNG.uniform(-1, 1, 2)]), RNG.uniform(-1, 1)
        qd = np.asarray(rates(sw, q, p))
        qm = np.asarray(rates(sw, -q, -p))
        np.testing.assert_allclose(qm[2:], -qd[2:], atol=1e-14)
        np.testing.assert_allclose(qm[0], qd[0], atol=1e-14)
        np.testing.assert_allclose(qm[1], -qd[1], atol=1e-14)


def test_power_balance_pointwise():
    # field power = dissipation + d/dt (k phi^2 / 2) at every state
    sw = random_swimmer(1.1, 0.7)
    for _ in range(5):
        q, p = RNG.uniform(-2, 2, size=4), RNG.uniform(-1, 1)
        qd = rates(sw, q, p)
        lhs = js.magnetic_power(sw, q, qd, p)
        rhs = js.dissipation(sw, q, qd) + sw.k * q[3] * qd[3]
        np.testing.assert_allclose(lhs, rhs, rtol=1e-12, atol=1e-14)
        assert js.dissipation(sw, q, qd) >= 0


def test_vector_field_jit_vmap_grad():
    sw = js.Swimmer.nondimensional("i", 0.5, 10.0, 2.0, 3.0, 0.4)
    y = jnp.array([0.0, 0.0, 0.1, -0.2, 0.0, 0.0])
    f = jax.jit(js.vector_field)
    np.testing.assert_allclose(f(0.3, y, sw), js.vector_field(0.3, y, sw), rtol=1e-14)
    ys = jnp.stack([y, 2 * y, 3 * y])
    out = jax.vmap(js.vector_field, in_axes=(None, 0, None))(0.3, ys, sw)
    assert out.shape == (3, 6)
    phidot = jax.jit(lambda a: js.vector_field(0.3, y, js.Swimmer.nondimensional(
        "i", 0.5, a, 2.0, 3.0, 0.4))[3])
    g = jax.jit(jax.grad(phidot))(10.0)
    h = 1e-6
    fd = (phidot(10 + h) - phidot(10 - h)) / (2 * h)
    np.testing.assert_allclose(g, fd, rtol=1e-7)


def test_plane_vector_helpers_are_the_component_formulas():
    """``_cross``, ``_perp`` and ``solve2`` are written as small matrix products (fewer
    equations to trace under nested derivatives); they equal the component formulas to
    rounding, and ``solve2`` solves its system."""
    from jaxswim._dynamics import _cross, _perp
    from jaxswim._linalg import solve2
    a, b = RNG.normal(size=(7, 2)), RNG.normal(size=(7, 2))
    cross = jax.jit(_cross)(jnp.asarray(a), jnp.asarray(b))
    ref = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    assert np.abs(np.asarray(cross) - ref).max() <= 4e-16 * np.abs(a * b[:, ::-1]).sum(1).max()
    assert np.array_equal(np.asarray(jax.jit(_perp)(jnp.asarray(a))),
                          np.stack([-a[:, 1], a[:, 0]], 1))
    M, v = RNG.normal(size=(2, 2)), RNG.normal(size=(2, 3))
    x = np.asarray(jax.jit(solve2)(jnp.asarray(M), jnp.asarray(v)))
    assert np.abs(M @ x - v).max() < 1e-13 * np.abs(v).max() * np.linalg.cond(M)
