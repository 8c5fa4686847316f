"""The chain model (a cargo and N links): the N = 1 reduction to the paper's swimmer,
symmetries, power balance, the small-amplitude and many-link limits, collocation against
time-domain shooting, gradients in every per-link quantity, and input validation.

Compilation dominates the cost of these tests, so they share a few shapes: N in {1, 3, 4, 5,
16} (and 8, 32, 64 for the convergence in N) and ``Collocation(n=10)`` wherever the amplitude
allows (``epsilon <= 0.3``, where the default table uses ``n = 10`` too).
"""

import math
import time

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxswim as js

COL = js.Collocation(n=10)  # resolves epsilon <= 0.3 (the default table's first row)
FIL = (3.0, 2.0, 10.0)  # (sp, mn, delta): a moderate, non-stiff filament with a small cargo


def rel(a, b):
    return abs(float(a) / float(b) - 1.0)


def random_chain(n, rng, *, epsilon=0.3):
    """A non-uniform chain: every link its own length, spring and moment (springs stiff
    enough for the links' swing to stay moderate, so that ``Collocation(n=10)`` resolves
    ``epsilon = 0.3``)."""
    return js.Chain(
        r=rng.uniform(0.3, 0.6), l=rng.uniform(0.2, 0.4, n), k=rng.uniform(1.0, 3.0, n),
        h=rng.uniform(0.5, 1.5, n), h_head=rng.uniform(-0.5, 0.5), gamma=rng.uniform(2.5, 3.5),
        mu=rng.uniform(0.8, 1.25), B0=rng.uniform(0.8, 1.25), omega=1.0, epsilon=epsilon)


# jitted once per shape: the eager autodiff assembly is slow op by op (~7 s of CPU for N = 1)
assemble = jax.jit(js.assemble)
rates = jax.jit(js.rates)
dissipation = jax.jit(js.dissipation)


@jax.jit
def powers(ch, q, p):
    qd = js.rates(ch, q, p)
    return (qd, js.magnetic_power(ch, q, qd, p), js.dissipation(ch, q, qd),
            js.elastic_power(ch, q, qd))


def random_state(n, rng):
    return rng.uniform(-1.5, 1.5, n + 3), rng.uniform(-1.0, 1.0)


# ------------------------------------------------------------------ 1. N = 1 is the Swimmer
@pytest.mark.parametrize("case", js.CASES)
def test_one_link_chain_is_the_swimmer(case):
    sw = js.Swimmer.nondimensional(case, 0.5, 10.0, 2.0, 3.0, 0.4)
    ch = sw.chain()
    # the same fields typed in by hand
    hand = js.Chain(r=float(sw.r), l=[float(sw.l)], k=[float(sw.k)], h=[float(sw.h_tail)],
                    h_head=float(sw.h_head), gamma=float(sw.gamma), mu=float(sw.mu),
                    B0=float(sw.B0), omega=float(sw.omega), epsilon=float(sw.epsilon))
    assert ch.links == hand.links == 1
    ref = js.steady_state(sw)
    assert ref.status_name() == "converged"
    for other in (js.steady_state(ch), js.steady_state(hand)):
        assert other.status_name() == "converged"
        for key in ("V", "X", "P", "P_dissipation", "eta", "eta_lighthill"):
            assert rel(getattr(other, key), getattr(ref, key)) < 1e-12, key
    lo = js.leading_order(sw)
    for other in (js.leading_order(ch), js.leading_order(hand)):
        for key in ("V", "P", "eta", "eta_lighthill"):
            assert rel(getattr(other, key), getattr(lo, key)) < 1e-12, key
        np.testing.assert_allclose(other.a_hat, lo.a_hat, rtol=1e-12)
    # the swimmer's 4x4 system is the chain's
    q, p = random_state(1, np.random.default_rng(1))
    A_sw, b_sw = assemble(sw, q, p)
    for other in (ch, hand):
        A, b = assemble(other, q, p)
        assert A.shape == (4, 4)
        np.testing.assert_allclose(A, A_sw, rtol=1e-12, atol=1e-12 * np.abs(A_sw).max())
        np.testing.assert_allclose(b, b_sw, rtol=1e-12, atol=1e-12 * np.abs(b_sw).max())


# ------------------------------------------------------------------ 2. fore-aft symmetry
@pytest.mark.parametrize("n", [4, 16])
def test_uniform_filament_without_cargo_does_not_swim(n):
    free = js.Chain.filament(n, *FIL[:2], float("inf"), epsilon=0.3)
    towing = js.Chain.filament(n, *FIL, epsilon=0.3)
    assert float(free.r) == 0.0
    lo_free, lo_tow = js.leading_order(free), js.leading_order(towing)
    assert abs(float(lo_tow.V)) > 1e-6  # the comparison is meaningful
    assert abs(float(lo_free.V)) < 1e-9 * abs(float(lo_tow.V))
    ss_free, ss_tow = js.steady_state(free, COL, throw=False), js.steady_state(towing, COL)
    assert ss_tow.status_name() == "converged"
    assert abs(float(ss_tow.V)) > 1e-7
    # the free filament's V is zero to within its error estimate, and says so
    assert ss_free.status_name() == "imprecise"
    assert abs(float(ss_free.V)) <= float(ss_free.V_error) < 1e-9 * abs(float(ss_tow.V))
    # the free filament is still driven: it takes power, it just gets nowhere
    assert float(ss_free.P) > 0 and float(lo_free.P) > 0


# ------------------------------------------------------------------ 3. power balance
# n = 16: 21 s of a clean-cache default run, the slow tier's (n = 4 holds it in the default)
@pytest.mark.parametrize("n", [4, pytest.param(16, marks=pytest.mark.slow)])
def test_steady_power_of_field_equals_dissipation(n):
    ss = js.steady_state(js.Chain.filament(n, *FIL, epsilon=0.3), COL)
    assert ss.status_name() == "converged"
    assert float(ss.P) > 0
    assert rel(ss.P, ss.P_dissipation) < 1e-10
    lo = js.leading_order(js.Chain.filament(n, *FIL))
    assert rel(lo.P, lo.P_dissipation) < 1e-10


def test_instantaneous_power_balance():
    # field power = viscous dissipation + rate of change of the springs' energy, anywhere
    rng = np.random.default_rng(5)
    for _ in range(4):
        ch = random_chain(5, rng)
        q, p = random_state(5, rng)
        qd, lhs, diss, el = map(np.asarray, powers(ch, q, p))
        assert el == pytest.approx(np.sum(np.asarray(ch.k) * q[3:] * qd[3:]), rel=1e-13)
        scale = abs(lhs) + abs(diss) + abs(el)
        assert abs(lhs - (diss + el)) < 1e-10 * scale, (lhs, diss, el)
        assert diss > 0
        # dissipation is a positive definite quadratic form in the rates
        assert float(dissipation(ch, q, rng.normal(size=8))) > 0


# ------------------------------------------------------------------ 4. symmetries
def test_V_even_in_epsilon():
    ch = js.Chain.filament(4, *FIL, epsilon=0.3)
    a, b = js.steady_state(ch, COL), js.steady_state(ch.replace(epsilon=-0.3), COL)
    assert a.status_name() == "converged" and b.status_name() == "converged"
    assert abs(float(a.V)) > 1e-7
    assert rel(a.V, b.V) < 1e-10 and rel(a.P, b.P) < 1e-10


def test_rates_rotation_invariant():
    # rotating the whole chain (theta) and the field (psi) by beta, and translating it:
    # the angle rates are unchanged and the velocity of joint 0 rotates by beta
    rng = np.random.default_rng(11)
    for _ in range(3):
        ch = random_chain(3, rng)
        q, p = random_state(3, rng)
        beta = rng.uniform(-math.pi, math.pi)
        qd = np.asarray(rates(ch, q, p))
        shift = np.zeros(6)
        shift[:3] = rng.uniform(-5, 5), rng.uniform(-5, 5), beta
        qd2 = np.asarray(rates(ch, q + shift, p + beta))
        R = np.array([[np.cos(beta), -np.sin(beta)], [np.sin(beta), np.cos(beta)]])
        scale = np.abs(qd).max()
        np.testing.assert_allclose(qd2[:2], R @ qd[:2], rtol=1e-12, atol=1e-12 * scale)
        np.testing.assert_allclose(qd2[2:], qd[2:], rtol=1e-12, atol=1e-12 * scale)


def test_rates_reflection_symmetric():
    # the reflection y -> -y: (q, psi) -> (-q, -psi) gives (x', y', a') -> (x', -y', -a')
    rng = np.random.default_rng(13)
    for _ in range(3):
        ch = random_chain(3, rng)
        q, p = random_state(3, rng)
        qd = np.asarray(rates(ch, q, p))
        qm = np.asarray(rates(ch, -q, -p))
        scale = np.abs(qd).max()
        np.testing.assert_allclose(qm[0], qd[0], rtol=1e-12, atol=1e-12 * scale)
        np.testing.assert_allclose(qm[1:], -qd[1:], rtol=1e-12, atol=1e-12 * scale)


# ------------------------------------------------------------------ 5. small amplitude
# n = 16: 22 s of a clean-cache default run, the slow tier's (n = 4 holds it in the default)
@pytest.mark.parametrize("n", [4, pytest.param(16, marks=pytest.mark.slow)])
def test_full_model_tends_to_leading_order_like_eps_squared(n):
    eps = np.array([0.05, 0.1, 0.2])
    lo = js.leading_order(js.Chain.filament(n, *FIL))
    for key in ("V", "eta"):
        gaps = []
        for e in eps:
            ss = js.steady_state(js.Chain.filament(n, *FIL, epsilon=e), COL)
            assert ss.status_name() == "converged"
            # |V/eps^2 - V_lo| / |V_lo|
            gaps.append(rel(getattr(ss, key), e**2 * getattr(lo, key)))
        slope = np.polyfit(np.log(eps), np.log(gaps), 1)[0]
        print(f"N={n} {key}: eps^2 correction slope {slope:.4f}, gaps {gaps}")
        assert abs(slope - 2) < 0.2, (key, slope, gaps)


# ------------------------------------------------------------------ 6. collocation vs shooting
def _check_against_shooting(ch, config=None, **shooting):
    col = js.steady_state(ch, config)
    sh = js.shooting_steady_state(ch, **shooting)
    assert col.status_name() == "converged" and sh.status_name() == "converged"
    for key in ("V", "P", "eta"):
        assert rel(getattr(col, key), getattr(sh, key)) < 1e-8, (key, getattr(col, key),
                                                                 getattr(sh, key))


@pytest.mark.slow  # collocation vs shooting runs in CI in tests/test_steady_state.py
@pytest.mark.parametrize("eps", [0.3, 0.8])
def test_collocation_matches_shooting(eps):
    # The design is not stiff, so an explicit solver serves: Dopri5 runs this in ~2 s of CPU
    # against ~10 s for Kvaerno5 (the default solver, Dopri8 for this design, is the slow
    # test below; at 12 links it is Kvaerno5); the compilation (~18 s of CPU) is the same
    # for either. eps = 0.8 is slow only for the collocation at n = 18 that it compiles.
    _check_against_shooting(
        js.Chain.filament(4, *FIL, epsilon=eps), solver=diffrax.Dopri5(),
        stepsize_controller=diffrax.PIDController(rtol=1e-12, atol=1e-14),
        max_steps=16384, newton_iterations=5)


@pytest.mark.slow
# 12 links: mostly running, so fully optimised (tests/conftest.py); 4 links: compiling
@pytest.mark.parametrize("n", [4, pytest.param(12, marks=pytest.mark.full_optimisation)])
@pytest.mark.parametrize("eps", [0.3, 0.8])
def test_collocation_matches_shooting_default_solver(n, eps):
    ch = js.Chain.filament(n, *FIL, epsilon=eps)
    start = "leading-order"
    if (n, eps) == (12, 0.8):
        # From the leading order, Newton takes three period sensitivities here (residuals
        # 0.034, 5.7e-6, 1e-13), each 134 s on 2 cores; from the collocation's a(0) one, which
        # must still find the orbit periodic to 1e-11 by its own integration. The other three
        # cases start from the leading order.
        start = js.periodic_orbit(ch, js.default_nodes(eps))[1][0]  # steady_state's nodes
    _check_against_shooting(ch, start=start)


@pytest.mark.slow
def test_collocation_matches_shooting_nonuniform_chain():
    # (a non-uniform chain's links swing far more than the swimmer's: the default node
    # table, tuned on N = 1, flags it as under-resolved, so resolve it explicitly)
    _check_against_shooting(random_chain(4, np.random.default_rng(3), epsilon=0.6),
                            js.Collocation(n=40))


# ------------------------------------------------------------------ 7. convergence in N
NS = np.array([4, 8, 16, 32, 64])
DESIGNS = (FIL, (3.0, 2.0, 1.0), (2.0, 5.0, 2.0))  # (sp, mn, delta): small and large cargoes


def _order(N, d):
    """Fitted order p of |d| ~ N^-p."""
    return -np.polyfit(np.log(N), np.log(np.abs(d)), 1)[0]


@pytest.mark.slow
def test_leading_order_converges_in_N():
    t = time.perf_counter()
    js.leading_order(js.Chain.filament(64, *FIL)).V.block_until_ready()
    first = time.perf_counter() - t
    t = time.perf_counter()
    js.leading_order(js.Chain.filament(64, *FIL, kappa0=1.0)).V.block_until_ready()
    again = time.perf_counter() - t
    print(f"\nleading order, N=64: {first:.2f} s with compilation, {again:.4f} s after")
    assert again < 2.0 and first < 60.0
    for design in DESIGNS:
        V = {kappa0: np.array([float(js.leading_order(js.Chain.filament(
            int(n), *design, kappa0=kappa0)).V) for n in NS]) for kappa0 in (2.0, 1.0)}
        d2, d1 = -np.diff(V[2.0]), -np.diff(V[1.0])  # V_N - V_2N
        p2, p1 = _order(NS[:-1], d2), _order(NS[:-1], d1)
        # kappa0 = 2 is second order, so V_N(kappa0=1) - V_N(kappa0=2) is kappa0 = 1's error
        # to leading order
        gap = V[1.0] - V[2.0]
        p_gap = _order(NS, gap)
        print(f"(sp, mn, delta)={design}: V_N={V[2.0]}\n  kappa0=2: V_N - V_2N={d2}, order "
              f"{p2:.3f}\n  kappa0=1: V_N - V_2N={d1}, order {p1:.3f}; "
              f"V_N(1) - V_N(2)={gap}, order {p_gap:.3f}")
        # second order with the consistent base spring (the first link's angle is the
        # tangent half a link from the cargo: k_0 = 2 A / l), already asymptotic
        assert 1.7 < p2 < 2.5, (design, p2, d2)
        assert np.all(np.sign(d2) == np.sign(d2[0])), d2
        # kappa0 = 1 doubles the base joint's compliance: an O(1/N) error at the clamp
        assert 0.7 < p_gap < 1.3, (design, p_gap, gap)
        if design[2] <= 2.0:
            # a large cargo loads the base, and the first-order error shows in V_N - V_2N
            assert 0.6 < p1 < 1.4 and p1 < p2 - 0.5, (design, p1, d1)
        # (a small cargo, delta = 10, barely loads the base: its O(1/N) error is small, and
        # V_N - V_2N up to N = 64 is still dominated by O(1/N^2) terms and changes sign)


# ------------------------------------------------------------------ 8. gradients
def _steady_V(ch):
    return js.steady_state(ch, COL).V


@pytest.mark.parametrize("n", [4, pytest.param(3, marks=pytest.mark.slow)])
def test_gradients_in_every_link_quantity(n):
    # N = 4 shares its compilations with the filament tests (N = 3 costs ~30 s more)
    ch = random_chain(n, np.random.default_rng(1), epsilon=0.3)
    assert js.steady_state(ch, COL).status_name() == "converged"
    g = jax.grad(_steady_V)(ch)
    assert isinstance(g, js.Chain)
    step = 1e-5
    for name in ("k", "h", "l"):
        x = np.asarray(getattr(ch, name))
        fd = np.empty(n)
        for j in range(n):
            dx = step * abs(x[j])
            up, dn = x.copy(), x.copy()
            up[j] += dx
            dn[j] -= dx
            fd[j] = (float(_steady_V(ch.replace(**{name: up}))) -
                     float(_steady_V(ch.replace(**{name: dn})))) / (2 * dx)
        ad = np.asarray(getattr(g, name))
        print(f"dV/d{name}: autodiff {ad}, central differences {fd}")
        assert np.all(np.abs(ad) > 1e-8), (name, ad)
        np.testing.assert_allclose(ad, fd, rtol=1e-6, atol=1e-6 * np.abs(ad).max(),
                                   err_msg=name)
    # and the scalar fields
    for name in ("r", "h_head", "gamma", "omega"):
        x = float(getattr(ch, name))
        dx = step * abs(x)
        fd = (float(_steady_V(ch.replace(**{name: x + dx}))) -
              float(_steady_V(ch.replace(**{name: x - dx})))) / (2 * dx)
        np.testing.assert_allclose(float(getattr(g, name)), fd, rtol=1e-6, err_msg=name)


FIL_P = np.array(FIL)  # (sp, mn, delta)


def _filament_V(p):
    return js.steady_state(js.Chain.filament(4, p[0], p[1], p[2], epsilon=0.3), COL).V


def _central_differences(f, x, rel_step=1e-5):
    fd = np.empty(len(x))
    for j in range(len(x)):
        dx = np.zeros(len(x))
        dx[j] = rel_step * abs(x[j])
        fd[j] = (float(f(x + dx)) - float(f(x - dx))) / (2 * dx[j])
    return fd


def test_gradients_in_filament_parameters_by_chain_rule():
    # dV/d(sp, mn, delta) as the chain's gradient pulled back through Chain.filament: the
    # same compilation as the per-link test (the direct jax.grad, which compiles anew, is
    # the slow test below)
    ch, pull = jax.vjp(lambda p: js.Chain.filament(4, p[0], p[1], p[2], epsilon=0.3),
                       jnp.asarray(FIL_P))
    (ad,) = pull(jax.grad(_steady_V)(ch))
    ad = np.asarray(ad)
    fd = _central_differences(_filament_V, FIL_P)
    print(f"dV/d(sp, mn, delta): autodiff {ad}, central differences {fd}")
    assert np.all(ad != 0.0)
    np.testing.assert_allclose(ad, fd, rtol=1e-6, atol=1e-6 * np.abs(ad).max())


@pytest.mark.slow
def test_gradients_in_filament_parameters():
    ad = np.asarray(jax.grad(_filament_V)(jnp.asarray(FIL_P)))  # all three: one compilation
    fd = _central_differences(_filament_V, FIL_P)
    print(f"dV/d(sp, mn, delta): autodiff {ad}, central differences {fd}")
    assert np.all(ad != 0.0)
    np.testing.assert_allclose(ad, fd, rtol=1e-6, atol=1e-6 * np.abs(ad).max())
    # and one at a time, as a user would write it
    ad_sp = jax.grad(lambda sp: js.steady_state(js.Chain.filament(4, sp, 2.0, 10.0,
                                                                  epsilon=0.3), COL).V)(3.0)
    np.testing.assert_allclose(float(ad_sp), fd[0], rtol=1e-6)


# ------------------------------------------------------------------ 9. validation
@pytest.mark.parametrize("kwargs,name", [
    (dict(links=0), "links"),
    (dict(links=2.5), "links"),
    (dict(links="a"), "links"),
    (dict(links=-3), "links"),
    (dict(sp=-1.0), "sp"),
    (dict(sp=float("nan")), "sp"),
    (dict(sp=0.0), "sp"),
    (dict(kappa0=-1.0), "kappa0"),
    (dict(delta=float("inf"), mh=1.0), "mh"),
    (dict(delta=-2.0), "delta"),
    (dict(mn=float("nan")), "mn"),
])
def test_filament_rejects_bad_input(kwargs, name):
    args = {"links": 4, "sp": 3.0, "mn": 2.0, "delta": 10.0, **kwargs}
    with pytest.raises(ValueError, match=rf"\b{name}( must|=)"):
        js.Chain.filament(**args)


def _chain_fields(**changes):
    fields = dict(r=0.5, l=[0.3, 0.4, 0.5], k=[1.0, 1.0, 1.0], h=[1.0, 1.0, 1.0],
                  h_head=0.0, gamma=3.0, mu=1.0, B0=1.0, omega=1.0, epsilon=0.3)
    fields.update(changes)
    return fields


@pytest.mark.parametrize("changes,name", [
    (dict(k=[1.0, 1.0]), "k"),
    (dict(h=[1.0, 1.0, 1.0, 1.0]), "h"),
    (dict(l=[0.3, 0.0, 0.5]), "l"),
    (dict(l=[0.3, -0.4, 0.5]), "l"),
    (dict(k=[1.0, -1.0, 1.0]), "k"),
    (dict(r=0.0, h_head=1.0), "h_head"),
])
def test_chain_rejects_bad_input(changes, name):
    with pytest.raises(ValueError, match=rf"\b{name}( must|=)"):
        js.Chain(**_chain_fields(**changes))


def test_steady_state_rejects_non_models_and_batches():
    with pytest.raises(ValueError, match="Swimmer or Chain"):
        js.steady_state(None)
    batch = js.Chain(r=[0.5, 0.6], l=[[0.3, 0.4], [0.5, 0.6]], k=[[1.0, 1.0], [2.0, 2.0]],
                     h=[[1.0, 1.0], [1.0, 1.0]], h_head=[0.0, 0.0], gamma=[3.0, 3.0],
                     mu=[1.0, 1.0], B0=[1.0, 1.0], omega=[1.0, 1.0], epsilon=[0.3, 0.3])
    with pytest.raises(ValueError, match="vmap|steady_state_batch"):
        js.steady_state(batch)
    with pytest.raises(ValueError, match="vmap|steady_state_batch"):
        js.leading_order(batch)


# ------------------------------------------------------------------ Newton's linear solvers
SOLVERS = (js.DenseSolve(), js.FourierSolve())


@pytest.mark.parametrize("n,eps", [(4, 0.3), (4, 0.8), (16, 0.3)])
def test_fourier_and_dense_newton_solvers_agree(n, eps):
    # the same orbit and metrics to round-off, from a non-uniform chain (the preconditioner's
    # frozen coefficients differ most from the true ones there) and a filament
    for ch in (random_chain(n, np.random.default_rng(n), epsilon=eps),
               js.Chain.filament(n, sp=3.0, mn=2.0, delta=10.0, epsilon=eps)):
        m = js.default_nodes(eps)
        out = [js.periodic_orbit(ch, m, solver=s) for s in SOLVERS]
        ss = [js.steady_state(ch, js.Collocation(solver=s)) for s in SOLVERS]
        for o in out:
            assert float(o[2]) <= 1e-10 and int(o[3]) < 30
        scale = float(jnp.max(jnp.abs(out[0][1])))
        assert float(jnp.max(jnp.abs(out[0][1] - out[1][1]))) <= 1e-12 * scale
        for name in ("V", "P", "eta"):
            assert rel(getattr(ss[1], name), getattr(ss[0], name)) <= 1e-10, name
        assert ss[0].status_name() == ss[1].status_name() == "converged"


@pytest.mark.slow
def test_fourier_solver_gradients_equal_dense_in_both_modes():
    ch = random_chain(4, np.random.default_rng(7), epsilon=0.4)

    def V(c, solver):
        return js.steady_state(c, js.Collocation(n=12, solver=solver)).V

    g = [jax.grad(V)(ch, s) for s in SOLVERS]
    for name in ("k", "h", "l"):
        a, b = np.asarray(getattr(g[0], name)), np.asarray(getattr(g[1], name))
        np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-12 * np.abs(a).max(), err_msg=name)
    # forward mode goes through the same implicit solve's tangent
    f = [jax.jacfwd(lambda w, s=s: V(ch.replace(omega=w), s))(1.0) for s in SOLVERS]
    assert rel(f[1], f[0]) <= 1e-9 and rel(f[0], g[0].omega) <= 1e-9


def test_fourier_solver_solves_and_transposes_the_collocation_system():
    from jaxswim._collocation import _dense_jacobian, _linearise, differentiation_matrix
    ch = random_chain(3, np.random.default_rng(3), epsilon=0.6)
    m = 14
    tau, A, *_ = js.periodic_orbit(ch, m)
    D = differentiation_matrix(m)
    _, Jf = _linearise(ch, A, D, ch.epsilon * jnp.sin(tau))
    J = np.asarray(_dense_jacobian(ch.omega, D, Jf))
    rhs = jnp.asarray(np.random.default_rng(0).normal(size=A.shape))
    s = js.FourierSolve()
    state = s.factor(ch.omega, D, Jf)
    for transpose, M in ((False, J), (True, J.T)):
        x = np.asarray(s.solve(state, rhs, transpose=transpose)).reshape(-1)
        r = M @ x - np.asarray(rhs).reshape(-1)
        assert np.max(np.abs(r)) <= 1e-12 * np.max(np.abs(np.asarray(rhs))) * np.linalg.cond(J)
        np.testing.assert_allclose(x, np.linalg.solve(M, np.asarray(rhs).reshape(-1)),
                                   rtol=1e-9, atol=1e-12 * np.abs(x).max())


def test_default_solver_and_bad_solver():
    c = js.Collocation()
    for links in (1, 16, 64):
        assert isinstance(c.solver_for(links), js.DenseSolve)
    assert isinstance(js.Collocation(solver=js.FourierSolve()).solver_for(1), js.FourierSolve)
    with pytest.raises(ValueError, match="solver"):
        js.Collocation(solver="dense")
    with pytest.raises(ValueError, match="solver"):
        js.periodic_orbit(js.Chain.filament(2, sp=3.0, mn=2.0, delta=10.0, epsilon=0.3), 10,
                          solver="lu")


def test_the_stage_solve_is_never_asked_for_more_than_round_off_allows():
    """At shooting's rtol 1e-12 / atol 1e-14 diffrax's default chord solve (the controller's
    tolerances, to 1e-2 of them) meets round-off, and every failed solve rejects a step: one
    period of a 2-link filament at epsilon 0.8 took 3501 steps, 1546 of them rejected (at 12
    links 200000 steps did not finish the period). The default solver floors the chord's
    absolute tolerance at 1e-13 (1914 steps, 673 rejected); at or above the floor it is
    diffrax's default. (That the floor keeps shooting's accuracy: the slow shooting
    comparisons, e.g. tests/test_steady_state.py at Table I's stiff corner, 1e-9.)"""
    from jaxswim._simulate import ROOT_ATOL_FLOOR, default_controller, default_solver

    tight = diffrax.PIDController(rtol=1e-12, atol=1e-14)
    rf = default_solver(tight).root_finder
    assert (rf.rtol, rf.atol) == (1e-12, ROOT_ATOL_FLOOR) == (1e-12, 1e-13)
    assert default_solver(default_controller()) == diffrax.Kvaerno5()
    # (this filament is not stiff: the default for it is Dopri8, so ask for Kvaerno5)
    tr = js.simulate(js.Chain.filament(2, *FIL, epsilon=0.8), 2 * math.pi,
                     solver=default_solver(tight), stepsize_controller=tight)
    accepted, rejected = int(tr.stats["num_accepted_steps"]), int(tr.stats["num_rejected_steps"])
    assert rejected < 0.6 * accepted, (accepted, rejected)  # 1546 / 1955 without the floor


@pytest.mark.parametrize("kwargs,name", [({"sweeps": 0}, "sweeps"), ({"sweeps": 2.5}, "sweeps"),
                                         ({"rtol": -1.0}, "rtol"), ({"rtol": math.nan}, "rtol")])
def test_fourier_solver_rejects_bad_settings(kwargs, name):
    with pytest.raises(ValueError, match=name):
        js.FourierSolve(**kwargs)


def test_orbit_rates_mean_speed_is_the_steady_state_speed():
    ch = js.Chain.filament(4, sp=3.0, mn=2.0, delta=10.0, epsilon=0.3)
    tau, A, res, tail, qd = jax.jit(js.orbit_rates, static_argnums=1)(ch, 10)
    assert qd.shape == (10, 7) and float(res) <= 1e-10 and float(tail) <= 1e-7
    assert rel(jnp.mean(qd[:, 0]), js.steady_state(ch, COL).V) <= 1e-12
