"""The paper's closed forms (eqs. 8, 12, 15-23) against Table I, calculus and the autodiff
leading order.

Every reference value here is either a number printed in the paper (Table I and the text of
Sec. III), a property the paper states (a maximiser has zero derivative and negative
curvature; eigenvalues of eq. 8 have negative real parts), or an identity between two
independently written formulas. Optima are found here with scipy; the paper's numbers are
only used to check them.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import minimize, minimize_scalar

import jaxswim as js

cf = js.closed_form


# ----------------------------------------------------------------------------- helpers
def spread(n=24, seed=0, omega=(-4.0, 1.0)):
    """Random designs: omega log-uniform, alpha log-uniform 1e-3..100, delta 0.3..8,
    gamma 1.5..6."""
    rng = np.random.default_rng(seed)
    w = 10.0 ** rng.uniform(*omega, n)
    a = 10.0 ** rng.uniform(-3.0, 2.0, n)
    d = rng.uniform(0.3, 8.0, n)
    g = rng.uniform(1.5, 6.0, n)
    return w, a, d, g


def leading(case, w, a, d, g):
    """Autodiff leading order (V, X, P, eta, J, g) of many designs, one call per design.

    ``js.leading_order`` compiles once for a scalar Swimmer (all three cases give the same
    pytree), and that compilation is shared with the other test files."""
    out = []
    for args in zip(w, a, d, g):
        lo = js.leading_order(js.Swimmer.nondimensional(case, *map(float, args)))
        out.append((lo.V, lo.X, lo.P, lo.eta, lo.J, lo.g))
    return [np.array([np.asarray(o[k]) for o in out]) for k in range(6)]


def assert_rel(actual, expected, rtol, what="", designs=None):
    actual, expected = np.asarray(actual), np.asarray(expected)
    rel = np.abs(actual / expected - 1.0)
    i = int(np.argmax(rel))
    where = "" if designs is None else " design (omega, alpha, delta, gamma)=" + repr(
        tuple(float(np.ravel(x)[i]) for x in designs))
    assert np.all(rel <= rtol), (
        f"{what}: {int(np.sum(rel > rtol))} of {rel.size} beyond rtol={rtol:g}; max relative "
        f"difference {rel[i]:.3e} at index {i}{where} (actual {actual.ravel()[i]!r}, "
        f"expected {expected.ravel()[i]!r})")


def close_to_printed(value, printed, decimals):
    """True when ``value`` rounds to ``printed`` at ``decimals`` decimal places."""
    return abs(value - printed) <= 0.5 * 10.0 ** (-decimals) * (1 + 1e-9)


# ----------------------------------------------------------------------- Table I, case (i)
@pytest.fixture(scope="module")
def speed_optimum():
    """Global max of V(omega_v(alpha, delta), alpha, delta) over (log alpha, delta), gamma=3."""

    def neg(p):
        a, d = jnp.exp(p[0]), p[1]
        return -1e3 * cf.speed(cf.omega_v(a, d, 3.0), a, d, 3.0)

    f, g = jax.jit(neg), jax.jit(jax.grad(neg))
    res = minimize(lambda p: float(f(jnp.asarray(p))), x0=[np.log(3.0), 1.0],
                   jac=lambda p: np.asarray(g(jnp.asarray(p))), method="BFGS",
                   options=dict(gtol=1e-12))
    a, d = float(np.exp(res.x[0])), float(res.x[1])
    grad = np.asarray(g(jnp.asarray(res.x)))
    return dict(alpha=a, delta=d, omega=float(cf.omega_v(a, d, 3.0)),
                V=float(cf.speed(cf.omega_v(a, d, 3.0), a, d, 3.0)), grad=grad)


def test_table1_speed_optimum(speed_optimum):
    opt = speed_optimum
    assert np.max(np.abs(opt["grad"])) < 1e-8  # a stationary point, found by BFGS (a max)
    # Text of Sec. III: omega_v ~ 0.5713, alpha_v ~ 10.88, delta_v ~ 1.7016, V = 3.1e-3.
    assert close_to_printed(opt["omega"], 0.5713, 4), opt
    assert close_to_printed(opt["alpha"], 10.88, 2), opt
    assert close_to_printed(opt["delta"], 1.70, 2), opt  # Table I prints 1.70
    assert abs(opt["delta"] - 1.7016) < 1e-4, opt  # the text's 1.7016 (truncated, not rounded)
    assert close_to_printed(opt["V"] * 1e3, 3.1, 1), opt
    assert close_to_printed(opt["omega"], 0.57, 2), opt  # Table I


def test_table1_speed_optimum_is_a_maximum(speed_optimum):
    a, d = speed_optimum["alpha"], speed_optimum["delta"]
    v0 = speed_optimum["V"]
    for da, dd in [(1.02, 0), (0.98, 0), (1, 0.02), (1, -0.02), (1.02, 0.02), (0.98, -0.02)]:
        aa, ddd = a * da, d + dd
        assert float(cf.speed(cf.omega_v(aa, ddd), aa, ddd)) < v0
    # and omega_v is the best frequency there
    for s in (0.98, 1.02):
        assert float(cf.speed(speed_optimum["omega"] * s, a, d)) < v0


def test_table1_speed_optimum_matches_eqs_22_23(speed_optimum):
    d = speed_optimum["delta"]
    # The global optimum lies on the curve alpha = alpha_v(delta) of eq. (22) (corrected) ...
    assert float(cf.alpha_v(d, 3.0)) == pytest.approx(speed_optimum["alpha"], rel=1e-6)
    # ... and eq. (23) gives the maximal speed there.
    assert float(cf.speed_at_alpha_v(d, 3.0)) == pytest.approx(speed_optimum["V"], rel=1e-10)


def test_table1_displacement_at_alpha_v():
    """X(omega_x(alpha, delta), alpha, delta) at alpha = 10.88, maximised over delta."""
    a = 10.88
    x_of = jax.jit(lambda d: cf.displacement(cf.omega_x(a, d, 3.0), a, d, 3.0))
    res = minimize_scalar(lambda d: -float(x_of(d)), bounds=(0.5, 8.0), method="bounded",
                          options=dict(xatol=1e-10))
    d = float(res.x)
    assert 0.6 < d < 7.9  # interior
    w = float(cf.omega_x(a, d, 3.0))
    X = float(x_of(d))
    V = float(cf.speed(w, a, d, 3.0))
    assert close_to_printed(d, 3.018, 3), d
    assert close_to_printed(w, 0.06826, 5), w
    assert close_to_printed(X * 1e3, 125.5, 1), X
    assert close_to_printed(V * 1e3, 1.36, 2), V
    # X is maximal at delta_x, not just stationary
    assert float(x_of(d * 1.01)) < X and float(x_of(d * 0.99)) < X


def test_table1_efficiency_printed_point():
    w, a, d = 5e-5, 0.0019, 2.15
    eta = float(cf.efficiency(w, a, d, 3.0))
    assert close_to_printed(eta * 1e4, 1.1454, 4), eta
    # The printed omega_eta is eq. (20)'s optimal frequency at (alpha_eta, delta_eta), to the
    # one printed digit.
    assert close_to_printed(float(cf.omega_eta(a, d, 3.0)) * 1e5, 5.0, 0)


# ------------------------------------------------------------ eqs. (18)-(20): maximisers
def _check_maximiser(fun, w_opt, a, d, g, what):
    """d fun / d omega == 0 at w_opt (scaled) and d^2 fun / d omega^2 < 0, over a spread."""
    d1 = jax.vmap(jax.grad(fun, argnums=0))
    d2 = jax.vmap(jax.grad(jax.grad(fun, argnums=0), argnums=0))
    val = jax.vmap(fun)
    f0 = np.asarray(val(w_opt, a, d, g))
    slope = np.asarray(d1(w_opt, a, d, g)) * w_opt / f0  # d log f / d log omega
    curv = np.asarray(d2(w_opt, a, d, g))
    assert np.all(f0 > 0), what
    i = int(np.argmax(np.abs(slope)))
    assert np.max(np.abs(slope)) < 1e-8, (
        f"{what}: d log f / d log omega = {slope[i]:.3e} at {what}={float(w_opt[i])!r}, "
        f"(alpha, delta, gamma)={(float(a[i]), float(d[i]), float(g[i]))}")
    assert np.all(curv < 0), what
    for s in (0.9, 1.1):  # a finite step either side is lower too
        assert np.all(np.asarray(val(w_opt * s, a, d, g)) < f0), what


@pytest.fixture(scope="module")
def design_spread():
    _, a, d, g = spread(30, seed=1)
    return jnp.asarray(a), jnp.asarray(d), jnp.asarray(g)


def test_eq18_omega_v_maximises_speed(design_spread):
    a, d, g = design_spread
    _check_maximiser(cf.speed, cf.omega_v(a, d, g), a, d, g, "omega_v")


def test_eq19_omega_x_maximises_displacement(design_spread):
    a, d, g = design_spread
    _check_maximiser(cf.displacement, cf.omega_x(a, d, g), a, d, g, "omega_x")


def test_eq20_omega_eta_maximises_efficiency(design_spread):
    a, d, g = design_spread
    _check_maximiser(cf.efficiency, cf.omega_eta(a, d, g), a, d, g, "omega_eta")


def test_optimal_frequencies_ordering_at_fig2a():
    """Sec. III: omega_x < omega_eta < omega_v, as in Fig. 2(a) (alpha=10, delta=2)."""
    wx, we, wv = (float(f(10.0, 2.0, 3.0)) for f in (cf.omega_x, cf.omega_eta, cf.omega_v))
    assert wx < we < wv


# -------------------------------------------------------------------- eqs. (21)-(23)
def test_eq21_speed_at_omega_v(design_spread):
    a, d, g = design_spread
    assert_rel(cf.speed_at_omega_v(a, d, g), cf.speed(cf.omega_v(a, d, g), a, d, g), 1e-12,
               "eq. 21")


def test_eq22_alpha_v_maximises_speed_at_omega_v(design_spread):
    _, d, g = design_spread
    av = cf.alpha_v(d, g)
    f = cf.speed_at_omega_v
    d1 = jax.vmap(jax.grad(f, argnums=0))(av, d, g)
    d2 = jax.vmap(jax.grad(jax.grad(f, argnums=0), argnums=0))(av, d, g)
    slope = np.asarray(d1 * av / f(av, d, g))
    assert np.max(np.abs(slope)) < 1e-10
    assert np.all(np.asarray(d2) < 0)
    for s in (0.9, 1.1):
        assert np.all(np.asarray(f(av * s, d, g)) < np.asarray(f(av, d, g)))


def test_eq22_corrected_vs_printed():
    d, g = 1.7016, 3.0
    q4 = d**4 + 6 * g * d**3 + 18 * g * d**2 + 42 * g * d + 36 * g**2
    printed = 96 * g * (7 * g * d + 6 * g**2) / q4  # eq. (22) as extracted from the PDF
    assert printed == pytest.approx(32.6, abs=0.05)  # docs/theory/corrections.md, Corrections to the paper, item 9
    assert float(cf.alpha_v(d, g)) == pytest.approx(10.88, abs=0.005)  # the text's value


def test_eq23_speed_at_alpha_v(design_spread):
    _, d, g = design_spread
    assert_rel(cf.speed_at_alpha_v(d, g), cf.speed_at_omega_v(cf.alpha_v(d, g), d, g), 1e-12,
               "eq. 23")


# ------------------------------------------------------------ identities between formulas
def test_efficiency_is_speed_squared_over_power():
    w, a, d, g = spread(40, seed=2)
    assert_rel(cf.efficiency(w, a, d, g), cf.speed(w, a, d, g) ** 2 / cf.power(w, a, d, g),
               1e-12, "eq. 16 vs eqs. 12, 15")


def test_displacement_is_speed_times_period():
    w, a, d, g = spread(40, seed=3)
    assert_rel(cf.displacement(w, a, d, g), 2 * np.pi * cf.speed(w, a, d, g) / w, 1e-12, "X")


def test_eq8_eigenvalues_negative_real_part():
    _, a, d, g = spread(200, seed=4)
    for ai, di, gi in zip(a, d, g):
        A, _ = cf.linear_coefficients(ai, di, gi)
        ev = np.linalg.eigvals(np.asarray(A))
        assert np.all(ev.real < 0), (ai, di, gi, ev)


# -------------------------------------------------- closed forms vs autodiff leading order
@pytest.fixture(scope="module")
def case_i_spread():
    w, a, d, g = spread(24, seed=0)
    return (w, a, d, g), leading("i", w, a, d, g)


@pytest.mark.parametrize("k,name,fun", [(0, "V", cf.speed), (1, "X", cf.displacement),
                                        (2, "P", cf.power), (3, "eta", cf.efficiency)])
def test_closed_form_equals_leading_order(case_i_spread, k, name, fun):
    (w, a, d, g), lo = case_i_spread
    assert_rel(lo[k], fun(w, a, d, g), 1e-10, f"leading_order.{name} vs closed form",
               designs=(w, a, d, g))


def test_eq8_equals_leading_order_linearisation(case_i_spread):
    (w, a, d, g), lo = case_i_spread
    J, gvec = lo[4], lo[5]
    for i in range(len(w)):
        A, B = cf.linear_coefficients(a[i], d[i], g[i])
        np.testing.assert_allclose(J[i], np.asarray(A), rtol=1e-12,
                                   atol=1e-13 * np.max(np.abs(A)))
        np.testing.assert_allclose(gvec[i], np.asarray(B), rtol=1e-12,
                                   atol=1e-13 * np.max(np.abs(B)))


# ----------------------------------------------------------------------- cases (ii), (iii)
def test_case_ii_scaling_relations():
    """Case (ii): h = m l, t'_m = delta t_m, omega' = delta omega, alpha' = delta alpha.

    Lengths are in units of r in both cases, so X' = X; a speed carries one time unit,
    V' = delta V; a power two, P' = delta^2 P; hence eta' = V'^2 / P' = eta.
    The spread keeps omega = omega'/delta >= 1e-2: the precision of leading_order at small omega is the
    subject of test_closed_form_equals_leading_order, this test is about the scaling.
    """
    wi, ai, d, g = spread(24, seed=5, omega=(-2.0, 1.0))  # case-(i) omega >= 1e-2
    w, a = wi * d, ai * d  # the case-(ii) design
    V, X, P, eta, _, _ = leading("ii", w, a, d, g)
    assert_rel(V, d * cf.speed(wi, ai, d, g), 1e-10, "V'")
    assert_rel(X, cf.displacement(wi, ai, d, g), 1e-10, "X'")
    assert_rel(P, d**2 * cf.power(wi, ai, d, g), 1e-10, "P'")
    assert_rel(eta, cf.efficiency(wi, ai, d, g), 1e-10, "eta'")


def test_case_iii_swims_towards_the_head():
    w, a, d, g = spread(24, seed=6)
    V, X, P, eta, _, _ = leading("iii", w, a, d, g)
    assert np.all(V < 0) and np.all(X < 0)
    assert np.all(P > 0) and np.all(eta > 0)
    np.testing.assert_allclose(X, 2 * np.pi * V / w, rtol=1e-12)
