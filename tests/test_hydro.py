"""The bead model of the hydrodynamics (jaxswim/_hydro.py; docs/theory/hydrodynamics.md, "Hydrodynamic
interaction"): Stokes' law, reciprocity and dissipation, the bead row's convergence, the
far-cargo limit, invariances, the power balance and the small-amplitude limit."""

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxswim as js
from jaxswim import _hydro as H
from jaxswim._dynamics import _Bodies

FIG2A = (0.5, 10.0, 2.0, 3.0)
INTERACTING = js.Hydrodynamics("interacting", 8)
BEADS = js.Hydrodynamics("beads", 8)


def rel(a, b):
    return abs(float(a) - float(b)) / abs(float(b))


@jax.jit
def _resistance(ch, q):
    d = q.shape[0]

    def form(u, w):
        F, K = _Bodies(ch, q, u), _Bodies(ch, q, w)
        return -(jnp.sum(F.f * K.v) + jnp.sum(F.M * K.betad) + jnp.dot(F.f_c, K.v_c)
                 + F.M_c * K.thd)

    eye = jnp.eye(d)
    return jax.vmap(lambda u: jax.vmap(lambda w: form(u, w))(eye))(eye)


def resistance(model, q):
    """Generalised resistance ``R`` (N+3, N+3) from the drag's power bilinear form
    ``-sum_bodies f(u) . v(w)``: symmetric by Lorentz reciprocity, positive definite by
    dissipation (not so by construction: the forces come from a linear solve). Jitted:
    one compilation per model structure, not one per operation and shape."""
    return np.asarray(_resistance(model if isinstance(model, js.Chain) else model.chain(), q))


def row(m, aspect):
    """Drag per length of a straight row of ``m`` spheres spanning length 1 with radius
    ``1 / aspect``: (parallel, perpendicular, rotation / L^3)."""
    a = 1.0 / aspect
    s = np.asarray(H.bead_arclength(1.0, a, m)) - 0.5
    x = np.stack([s, 0 * s], 1)
    M = np.asarray(H.grand_mobility(jnp.asarray(x), jnp.full(m, a), np.zeros(m, int), True,
                                    1.0))
    K = np.zeros((3 * m, 3))
    K[0::3, 0] = 1
    K[1::3, 1] = 1
    K[1::3, 2] = s
    K[2::3, 2] = 1
    R = K.T @ np.linalg.solve(M, K)
    return R[0, 0], R[1, 1], R[2, 2]


# ------------------------------------------------------------------ 1. one sphere, pairs
def test_single_sphere_has_stokes_drag_exactly():
    for a, mu in ((0.7, 2.0), (3.0, 0.1)):
        M = H.grand_mobility(jnp.zeros((1, 2)), jnp.array([a]), np.array([0]), True, mu)
        np.testing.assert_allclose(np.linalg.inv(np.asarray(M)),
                                   np.diag([6 * math.pi * mu * a] * 2
                                           + [8 * math.pi * mu * a**3]), rtol=1e-14)


def test_pair_mobility_is_continuous_across_its_branches():
    ai, aj = 0.7, 0.3
    for R0 in (ai + aj, ai - aj):  # touching; the small sphere just inside the big one
        lo = np.array(H.pair_coefficients(jnp.array(R0 * (1 - 1e-9)), ai, aj))
        hi = np.array(H.pair_coefficients(jnp.array(R0 * (1 + 1e-9)), ai, aj))
        np.testing.assert_allclose(lo, hi, rtol=1e-7, atol=1e-8)
    # equal radii, overlapping: the classical RPY values (Rotne & Prager 1969)
    a, R = 1.0, 1.2
    tI, tR, _, _ = map(float, H.pair_coefficients(jnp.array(R), a, a))
    assert tI == pytest.approx((1 - 9 * R / (32 * a)) / (6 * math.pi * a), rel=1e-14)
    assert tR == pytest.approx((3 * R / (32 * a)) / (6 * math.pi * a), rel=1e-14)


def _zuk_exact(R, ai, aj):
    """Zuk et al.'s (2014) pair coefficients as printed (docs/theory/hydrodynamics.md), in
    exact rational arithmetic, over ``pi``, with each one's condition scale: the sum of the
    absolute values of its terms (a rounding bound is a few ulps of it)."""
    from fractions import Fraction as Q
    R, a, b = Q(R), Q(ai), Q(aj)
    s2, d = a * a + b * b, a - b
    if R >= a + b:
        vals = [(1 + s2 / (3 * R**2)) / (8 * R), (1 - s2 / R**2) / (8 * R),
                -1 / (16 * R**3), 1 / (8 * R**2)]
        terms = [(1 + s2 / (3 * R**2)) / (8 * R), (1 + s2 / R**2) / (8 * R),
                 1 / (16 * R**3), 1 / (8 * R**2)]
    elif R <= abs(d):
        big = max(a, b)
        vals = [1 / (6 * big), Q(0), 1 / (8 * big**3), Q(0)]
        terms = [abs(v) for v in vals]
    else:
        ct, cr = 1 / (6 * a * b * 32 * R**3), 1 / (8 * a**3 * b**3 * 64 * R**3)
        cA = [5 * R**6, -27 * R**4 * s2, 32 * R**3 * (a**3 + b**3),
              -9 * R**2 * (a * a - b * b) ** 2, -d**4 * (a * a + 4 * a * b + b * b)]
        cc = 1 / (16 * b**3 * a * 8 * R**2)
        vals = [ct * (16 * R**3 * (a + b) - (d * d + 3 * R**2) ** 2),
                ct * 3 * (d * d - R**2) ** 2, cr * sum(cA),
                cc * (b - a + R) ** 2 * (a * a + 2 * a * (b + R) - 3 * (b - R) ** 2)]
        terms = [ct * (16 * R**3 * (a + b) + (d * d + 3 * R**2) ** 2),
                 ct * 3 * (d * d + R**2) ** 2, cr * sum(abs(t) for t in cA),
                 cc * (b - a + R) ** 2 * (a * a + 2 * a * (b + R) + 3 * (b - R) ** 2)]
    return [float(v) / math.pi for v in vals], [float(t) / math.pi for t in terms]


def test_pair_mobility_is_zuks_formulas_to_rounding():
    """Against the printed formulas in exact arithmetic (an independent evaluation: the
    code forms the powers once and nests the polynomial), in all three branches: within a
    small multiple of the rounding of the formula's own terms (the overlapping rotation
    coefficient cancels to 1e-11 of its value near the nested boundary, in either form)."""
    rng = np.random.default_rng(3)
    ai, aj = rng.uniform(0.01, 2, 600), rng.uniform(0.01, 2, 600)
    R = rng.uniform(0.001, 4.5, 600)
    got = np.asarray(jax.jit(H.pair_coefficients)(jnp.asarray(R), jnp.asarray(ai),
                                                  jnp.asarray(aj)))
    branches = set()
    for k in range(R.size):
        vals, terms = _zuk_exact(R[k], ai[k], aj[k])
        branches.add((R[k] >= ai[k] + aj[k], R[k] <= abs(ai[k] - aj[k])))
        for c in range(4):
            assert abs(got[c, k] - vals[c]) <= 64 * 2.0**-52 * terms[c], (k, c)
    assert len(branches) == 3


def test_grand_mobility_is_symmetric_positive_definite_for_any_configuration():
    rng = np.random.default_rng(0)
    # jitted: one compilation per number of spheres, not one per operation and shape
    mobility = jax.jit(lambda x, a: H.grand_mobility(x, a, None, True, 1.3))
    for trial in range(20):
        n = rng.integers(2, 9)
        a = rng.uniform(0.05, 1.0, n)
        x = rng.normal(size=(n, 2)) * rng.choice([0.2, 1.0, 5.0])  # apart, overlapping,
        M = np.asarray(mobility(jnp.asarray(x), jnp.asarray(a)))  # nested
        assert np.abs(M - M.T).max() < 1e-13 * np.abs(M).max()
        assert np.linalg.eigvalsh(M).min() > 0, trial


def test_spd_solve_derivatives_are_those_of_the_solve():
    """The implicitly differentiated Cholesky solve: value, first and second derivatives in
    the matrix and the right-hand side equal those of ``jnp.linalg.solve`` (LU,
    differentiated through its factorisation), and the tangent is one more solve."""
    rng = np.random.default_rng(1)
    A = rng.normal(size=(6, 6))
    M0 = jnp.asarray(A @ A.T + 6 * np.eye(6))
    dM = jnp.asarray(rng.normal(size=(6, 6)))
    dM = dM + dM.T
    b = jnp.asarray(rng.normal(size=(6, 2)))
    f = lambda s, fn: fn(M0 + s * dM, b * (1 + s))  # noqa: E731
    d1 = lambda s, fn: jax.jvp(lambda t: f(t, fn), (s,), (1.0,))[1]  # noqa: E731
    d2 = lambda s, fn: jax.jvp(lambda t: d1(t, fn), (s,), (1.0,))[1]  # noqa: E731
    for order in (f, d1, d2):
        ours, ref = order(0.1, H.spd_solve), order(0.1, jnp.linalg.solve)
        assert np.abs(ours - ref).max() < 1e-12 * np.abs(ref).max()
    g = jax.grad(lambda m: jnp.sum(H.spd_solve(m, b) ** 2))(M0)
    g_ref = jax.grad(lambda m: jnp.sum(jnp.linalg.solve(m, b) ** 2))(M0)
    assert np.abs(g - g_ref).max() < 1e-12 * np.abs(g_ref).max()


# ------------------------------------------------------------------ 2. reciprocity
@pytest.mark.parametrize("hyd", ["interacting", "beads"])
def test_generalised_resistance_is_symmetric_positive_definite(hyd):
    rng = np.random.default_rng(3)
    sw = js.Swimmer.nondimensional("i", *FIG2A).replace(hydrodynamics=js.Hydrodynamics(hyd, 8))
    ch = js.Chain.filament(3, 3.0, 2.0, 1.5).replace(hydrodynamics=js.Hydrodynamics(hyd, 4))
    for model, d in ((sw, 4), (ch, 6)):
        for phi in (0.0, 1.0, 2.5, 3.1):  # 3.1: the tail folded back onto the cargo
            q = np.concatenate([rng.normal(size=3), rng.uniform(-phi, phi, d - 3)])
            q[3] = phi
            R = resistance(model, jnp.asarray(q))
            assert np.abs(R - R.T).max() < 1e-12 * np.abs(R).max(), (phi, R)
            assert np.linalg.eigvalsh(R).min() > 0, (phi, np.linalg.eigvalsh(R))


# ------------------------------------------------------------------ 3. the bead row
def test_bead_row_converges_in_the_resolution_at_second_order():
    ms = np.array([9, 17, 33, 65])
    ref = np.array(row(257, 20.0))
    errs = np.array([np.abs(np.array(row(m, 20.0)) - ref) / ref for m in ms])
    h = 1.0 / (ms - 1)
    for k, name in enumerate(("parallel", "perpendicular", "rotation")):
        order = np.polyfit(np.log(h[1:]), np.log(errs[1:, k]), 1)[0]
        print(f"{name}: errors {errs[:, k]}, fitted order {order:.2f}")
        assert 1.7 < order < 2.6, (name, order, errs[:, k])


def test_bead_row_anisotropy_tends_to_two_as_the_row_gets_long():
    # drag per length c = 2 pi mu / gamma_eff (parallel): gamma_eff - log(L/a) stays bounded
    # while log(L/a) grows, and the ratio perpendicular / parallel climbs towards 2
    ratios, offsets = [], []
    aspects = (10.0, 30.0, 100.0, 300.0)
    for aspect in aspects:
        m = int(2 * aspect) + 1  # spacing a/2
        par, perp, _ = row(m, aspect)
        ratios.append(perp / par)
        offsets.append(2 * math.pi / par - math.log(aspect))
    print("ratios", ratios, "gamma_eff - log(L/a)", offsets)
    assert np.all(np.diff(ratios) > 0) and 1.6 < ratios[-1] < 2
    assert np.ptp(offsets) < 0.5  # gamma_eff = log(L/a) + O(1)
    # slender-body theory: 2 - ratio ~ 1 / log(L/a)
    logs = np.log(aspects)
    slope = np.polyfit(np.log(logs), np.log(2 - np.array(ratios)), 1)[0]
    assert -1.6 < slope < -0.7, slope


# ------------------------------------------------------------------ 4. far cargo, symmetries
def test_interaction_vanishes_with_the_cargo_at_the_rate_of_its_stokeslet():
    # a small cargo (r -> 0, tail fixed) disturbs the tail's flow by its Stokeslet,
    # ~ 6 pi mu r U / distance: the tail's rows of A differ from the non-interacting
    # variant's by O(r)
    q = jnp.array([0.0, 0.0, 0.3, 0.8])
    base = js.Swimmer(r=1.0, l=3.0, gamma=3.0, mu=1.0, k=1.0, h_tail=1.0, h_head=0.0,
                      B0=1.0, omega=1.0, epsilon=0.0)
    rs = np.array([0.04, 0.02, 0.01, 0.005])
    gaps = []
    for r in rs:
        Ri = resistance(base.replace(r=r, hydrodynamics=INTERACTING), q)
        Rb = resistance(base.replace(r=r, hydrodynamics=BEADS), q)
        gaps.append(np.abs(Ri - Rb).max() / np.abs(Rb).max())
    rate = np.polyfit(np.log(rs), np.log(gaps), 1)[0]
    print("gaps", gaps, "rate", rate)
    assert abs(rate - 1) < 0.1, (rate, gaps)


def test_rates_are_translation_rotation_and_reflection_invariant():
    rng = np.random.default_rng(11)
    ch = js.Chain.filament(3, 3.0, 2.0, 1.5, mh=0.5).replace(hydrodynamics=INTERACTING)
    for _ in range(3):
        q = rng.normal(size=6)
        p = rng.uniform(-1, 1)
        beta = rng.uniform(-math.pi, math.pi)
        qd = np.asarray(js.rates(ch, q, p))
        shift = np.array([rng.uniform(-5, 5), rng.uniform(-5, 5), beta, 0, 0, 0])
        qd2 = np.asarray(js.rates(ch, q + shift, p + beta))
        R = np.array([[np.cos(beta), -np.sin(beta)], [np.sin(beta), np.cos(beta)]])
        scale = np.abs(qd).max()
        np.testing.assert_allclose(qd2[:2], R @ qd[:2], atol=1e-12 * scale)
        np.testing.assert_allclose(qd2[2:], qd[2:], atol=1e-12 * scale)
        qm = np.asarray(js.rates(ch, -q, -p))  # y -> -y
        np.testing.assert_allclose(qm[0], qd[0], atol=1e-12 * scale)
        np.testing.assert_allclose(qm[1:], -qd[1:], atol=1e-12 * scale)


# ------------------------------------------------------------------ 5. the orbit
def test_steady_state_power_balance_and_the_small_amplitude_limit():
    sw = js.Swimmer.nondimensional("i", *FIG2A).replace(hydrodynamics=INTERACTING)
    config = js.Collocation(n=16)  # one compilation for every amplitude
    lo = js.leading_order(sw)
    assert rel(lo.P, lo.P_dissipation) < 1e-10
    eps = np.array([0.05, 0.1, 0.2])
    gaps = []
    for e in eps:
        ss = js.steady_state(sw.replace(epsilon=e), config)
        assert ss.status_name() == "converged"
        assert rel(ss.P, ss.P_dissipation) < 1e-10
        gaps.append(rel(ss.V, e**2 * lo.V))
    slope = np.polyfit(np.log(eps), np.log(gaps), 1)[0]
    print("V/eps^2 - V_lo gaps", gaps, "slope", slope)
    assert abs(slope - 2) < 0.2, (slope, gaps)
    # the interaction is not small for a cargo as large as the tail (delta = 2)
    base = js.steady_state(sw.replace(epsilon=0.2, hydrodynamics=BEADS), config)
    assert rel(ss.V, base.V) > 0.05


def test_orbit_is_half_wave_antisymmetric_under_time_integration():
    """The collocation orbit assumes a(t + T/2) = -a(t) (the reflection symmetry of the
    model). Integrated in time by diffrax (the drag evaluated directly, no collocation),
    the bead model started on the orbit reaches minus its start half a period later, and
    its start again after a full period."""
    sw = js.Swimmer.nondimensional("i", *FIG2A, 0.3).replace(
        hydrodynamics=js.Hydrodynamics("interacting", 4))
    tau, A, res, _, _ = js.periodic_orbit(sw, 16)
    assert tau[0] == 0 and float(res) < 1e-9
    T = 2 * math.pi / FIG2A[0]
    q0 = jnp.concatenate([jnp.zeros(2), A[0]])
    tr = js.simulate(sw, T, q0=q0, ts=jnp.array([0.5 * T, T]))
    half, full = np.asarray(tr.q[0, 2:]), np.asarray(tr.q[1, 2:])
    scale = np.abs(np.asarray(A)).max()
    print("half-wave gaps", np.abs(half + A[0]).max() / scale,
          np.abs(full - A[0]).max() / scale)
    assert np.abs(half + np.asarray(A[0])).max() < 1e-7 * scale
    assert np.abs(full - np.asarray(A[0])).max() < 1e-7 * scale


# ------------------------------------------------------------------ 6. bad input
@pytest.mark.parametrize("value,needle", [
    ("stokesian", "hydrodynamics"), (3, "hydrodynamics"),
    (js.Hydrodynamics("interacting", 0), "beads"),
    (js.Hydrodynamics("interacting", 2.5), "beads"),
    (js.Hydrodynamics("interacting", True), "beads"),
    (js.Hydrodynamics("interacting", 4, -1), "table"),
    (js.Hydrodynamics("interacting", 4, 2.0), "table"),
    (js.Hydrodynamics("rft", 12, 16), "table"),
    (js.Hydrodynamics("rft", 4, 0, True), "extrapolate"),
    (js.Hydrodynamics("interacting", 4, 8, "yes"), "extrapolate"),
    (js.Hydrodynamics("interacting", 300, 8, True), "extrapolate"),
])
def test_bad_hydrodynamics_is_refused(value, needle):
    with pytest.raises(ValueError, match=needle):
        js.Swimmer.nondimensional("i", *FIG2A).replace(hydrodynamics=value)
    with pytest.raises(ValueError, match=needle):
        js.Chain.filament(2, 3.0, 2.0, 1.5).replace(hydrodynamics=value)


def test_default_is_rft_and_names_are_accepted():
    sw = js.Swimmer.nondimensional("i", *FIG2A)
    assert sw.hydrodynamics == js.Hydrodynamics("rft")
    assert sw.replace(hydrodynamics="interacting").chain().hydrodynamics.kind == "interacting"
    assert js.HYDRODYNAMICS == ("rft", "beads", "interacting")


def test_cli_simulate_with_interaction_and_bad_flags(capsys):
    from jaxswim._cli import main

    rc = main(["simulate", "--hydrodynamics", "interacting", "--beads", "8", "--epsilon",
               "0.2", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["hydrodynamics"] == {"kind": "interacting", "beads": 8}
    sw = js.Swimmer.nondimensional("i", *FIG2A, 0.2).replace(hydrodynamics=INTERACTING)
    assert out["V"] == pytest.approx(float(js.steady_state(sw).V), rel=1e-10)
    for bad, needle in ((["--hydrodynamics", "stokes"], "--hydrodynamics"),
                        (["--beads", "4"], "--beads"),
                        (["--hydrodynamics", "beads", "--beads", "0"], "--beads"),
                        (["--table", "16"], "--table"),
                        (["--hydrodynamics", "beads", "--table", "0"], "--table")):
        assert main(["simulate", *bad]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and needle in err[0], err


# ------------------------------------------------------------------ 7. the tabulated drag
def test_table_interpolates_the_resistance_and_equals_the_direct_forces():
    """The cargo-frame resistance of the two-body swimmer against its Chebyshev table over
    |phi| <= pi/2. With 4 spheres per link the resistance is smooth there and the error
    falls spectrally with the node count n, to round-off at 32 (with more spheres, those
    that start to overlap the cargo inside the range are C^1 kinks and the rate is algebraic:
    docs/theory/hydrodynamics.md, "Tabulated drag"). The table's forces are the direct model's
    (K^T M^-1 K against bead_drag)."""
    from jaxswim._chain import as_chain, tabulate

    base = as_chain(js.Swimmer.nondimensional("i", *FIG2A))
    phis = np.linspace(-H.TABLE_RANGE, H.TABLE_RANGE, 61)
    ch = base.replace(hydrodynamics=js.Hydrodynamics("interacting", 4, 8))
    ref = np.asarray(jax.vmap(lambda p: H.frame_resistance(ch, p))(jnp.asarray(phis)))
    scale = np.abs(ref).max()
    errs = []
    for n in (8, 16, 32, 64):
        C = tabulate(ch.replace(hydrodynamics=js.Hydrodynamics("interacting", 4, n))).drag_table
        app = np.asarray(jax.vmap(lambda p: jnp.tensordot(H._chebyshev(p / H.TABLE_RANGE, n),
                                                          C, 1))(jnp.asarray(phis)))
        errs.append(np.abs(app - ref).max() / scale)
    print("table interpolation errors at n = 8, 16, 32, 64:", errs)
    assert errs[1] < 1e-3 * errs[0] and errs[2] < 1e-3 * errs[1] and max(errs[2:]) < 1e-12
    # the table's forces are the direct model's: same generalised balance at a bent state
    q = jnp.array([0.1, -0.2, 0.3, 0.6])
    qd = jnp.array([0.3, -0.1, 0.5, -0.8])
    tab = tabulate(ch.replace(hydrodynamics=js.Hydrodynamics("interacting", 4, 64)))
    for name in ("f", "M", "f_c", "M_c"):
        a, b = getattr(_Bodies(tab, q, qd), name), getattr(_Bodies(ch, q, qd), name)
        assert np.allclose(a, b, rtol=0, atol=1e-5 * np.abs(b).max()), name


def test_tabulated_steady_state_and_gradient_equal_the_direct_ones():
    """V, P and dV/dalpha of the collocation steady state with the table (32 nodes) against
    the drag evaluated at every node (4 spheres per link, Fig. 2(a)'s design, eps 0.4),
    where the table is exact to round-off (the interpolation test): equal to 1e-9 (seen:
    1e-13)."""
    def run(hyd):
        def V(alpha):
            sw = js.Swimmer.nondimensional("i", 0.5, alpha, 2.0, 3.0, 0.4)
            ss = js.steady_state(sw.replace(hydrodynamics=hyd))
            return ss.V, (ss.P, ss.status)
        (v, (p, st)), g = jax.value_and_grad(V, has_aux=True)(10.0)
        return float(v), float(p), int(st), float(g)

    direct = run(js.Hydrodynamics("interacting", 4))
    table = run(js.Hydrodynamics("interacting", 4, 32))
    print("direct", direct, "table", table)
    assert direct[2] == table[2] == 0
    for i in (0, 1, 3):
        assert rel(table[i], direct[i]) < 1e-9, i


def test_an_orbit_past_the_table_range_is_reported(monkeypatch):
    """A bend beyond the table's range gets status 'outside_table' (never a silent result):
    shown by shrinking the range below the orbit's amplitude at eps = 0.4."""
    monkeypatch.setattr(H, "TABLE_RANGE", 0.05)
    sw = js.Swimmer.nondimensional("i", *FIG2A, 0.4).replace(
        hydrodynamics=js.Hydrodynamics("beads", 3, 7))  # shape not used elsewhere: new trace
    ss = js.steady_state(sw, throw=False)
    assert ss.status_name() == "outside_table"
    with pytest.raises(Exception, match="tabulated drag"):
        js.steady_state(sw)


def test_table_needs_the_two_body_swimmer():
    with pytest.raises(ValueError, match="two-body"):
        js.Chain.filament(2, 3.0, 2.0, 1.5).replace(
            hydrodynamics=js.Hydrodynamics("interacting", 4, 16))


def test_block_resistances_equal_the_full_solve():
    """frame_resistances (the tail's mobility factored once, a 3x3 Schur complement per
    bend) gives frame_resistance's matrices (the whole mobility solved at each bend), with
    and without the interaction, for short, long and no cargo, to round-off."""
    phis = jnp.linspace(-1.5, 1.5, 7)
    for kind in ("interacting", "beads"):
        for delta in (0.3, 2.0, 30.0):
            ch = js.Swimmer.nondimensional("i", 0.5, 10.0, delta, 3.0).chain().replace(
                hydrodynamics=js.Hydrodynamics(kind, 6))
            for c in (ch, ch.replace(r=jnp.asarray(0.0))):
                fast = np.asarray(H.frame_resistances(c, phis))
                full = np.asarray(jax.vmap(lambda p: H.frame_resistance(c, p))(phis))
                assert np.abs(fast - full).max() < 1e-13 * np.abs(full).max(), (kind, delta)


def test_extrapolated_resistance_converges_at_a_higher_order():
    """The bead model converges at second order in the spheres per link m (fitted order of
    the resistance's changes between doublings, 6 to 48, within 1.6..2.6; seen 2.19); its
    Richardson extrapolation (4 R_2m - R_m) / 3, what extrapolate=True tabulates, moves
    between m = 12 and 24 by less than half the plain model's change between 24 and 48 and
    by under 1e-3 of the largest entry (seen: 0.37 of it, 7e-4: the spheres' contacts with
    the cargo leave an irregular part that Richardson does not remove; V's extrapolation
    converges better, benchmarks/steady_state.py --limit), and the table holds it."""
    from jaxswim._chain import tabulate

    ch = js.Swimmer.nondimensional("i", *FIG2A).chain()
    phis = jnp.asarray([0.0, 0.7, 1.4])
    R = {m: np.asarray(H.frame_resistances(ch.replace(
        hydrodynamics=js.Hydrodynamics("interacting", m)), phis)) for m in (6, 12, 24, 48)}
    d = [np.abs(R[2 * m] - R[m]).max() for m in (6, 12, 24)]
    order = np.polyfit(np.log([6, 12, 24]), np.log(d), 1)[0]
    print("changes between doublings:", d, "fitted order", -order)
    assert 1.6 < -order < 2.6
    E = {m: (4 * R[2 * m] - R[m]) / 3 for m in (6, 12, 24)}
    moved = np.abs(E[24] - E[12]).max()
    print("extrapolated change 12 -> 24:", moved, "of the entries' scale", np.abs(R[48]).max())
    assert moved < 0.5 * d[2] and moved < 1e-3 * np.abs(R[48]).max()
    hyd = js.Hydrodynamics("interacting", 12, 5, extrapolate=True)
    assert H.hydro_label(hyd) == {"hydrodynamics": "interacting:12:table5:extrapolated"}
    C = tabulate(ch.replace(hydrodynamics=hyd)).drag_table
    x0 = np.asarray(H._chebyshev(jnp.asarray(0.0), 5))  # phi = 0 is a node of 5
    assert np.abs(np.tensordot(x0, np.asarray(C), 1) - E[12][0]).max() < 1e-12 * np.abs(
        E[12][0]).max()
    # the direct evaluation (leading order, shooting) is the same extrapolated model
    q, qd = jnp.array([0.1, -0.2, 0.3, 0.6]), jnp.array([0.3, -0.1, 0.5, -0.8])
    ext = ch.replace(hydrodynamics=js.Hydrodynamics("interacting", 4, 64, extrapolate=True))
    tab = tabulate(ext)
    for name in ("f", "M", "f_c", "M_c"):
        a, b = getattr(_Bodies(tab, q, qd), name), getattr(_Bodies(ext, q, qd), name)
        assert np.allclose(a, b, rtol=0, atol=1e-5 * np.abs(b).max()), name


def test_cli_extrapolate_needs_a_bead_model(capsys):
    from jaxswim._cli import main

    assert main(["simulate", "--epsilon", "0.3", "--extrapolate"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--extrapolate" in err and len(err.splitlines()) == 1


def test_sweep_names_its_drag_model_and_resume_refuses_another(tmp_path, capsys):
    """A sweep with --hydrodynamics writes the model in a column (and its manifest), equals
    the steady state design by design, and --resume with another drag model is refused."""
    from jaxswim._cli import main

    out = str(tmp_path / "s.csv")
    args = ["sweep", "--omega", "0.3:0.6:2", "--alpha", "10:10:1", "--delta", "2:2:1",
            "--epsilon", "0.4", "--out", out]
    assert main(args + ["--hydrodynamics", "interacting", "--beads", "4"]) == 0
    rows = list(__import__("csv").DictReader(open(out)))
    assert [r["hydrodynamics"] for r in rows] == ["interacting:4"] * 2
    for r in rows:
        sw = js.Swimmer.nondimensional("i", float(r["omega"]), 10.0, 2.0, 3.0, 0.4)
        ss = js.steady_state(sw.replace(hydrodynamics=js.Hydrodynamics("interacting", 4)))
        assert float(r["V"]) == pytest.approx(float(ss.V), rel=1e-9)
    capsys.readouterr()
    assert main(args + ["--resume", "--hydrodynamics", "beads", "--beads", "4"]) == 2
    assert "--resume refused" in capsys.readouterr().err


def test_optimiser_direction_is_the_case_s_whatever_the_drag():
    """'V' maximises speed in the case's swimming direction (RFT at the reference design):
    with 4 spheres per link the interacting reference design swims backwards, and the
    direction must still be case (i)'s forward one, as for RFT."""
    from jaxswim import _optimize
    from jaxswim._batch import design_leading_order

    fam = js.PaperCase("i", js.Hydrodynamics("interacting", 4))
    consts, cvec = _optimize.family_constants(fam, None, 3.0, None)
    q = dict(fam.reference, **consts)
    assert float(design_leading_order(fam, q)[0]) < 0  # this drag swims backwards here
    assert _optimize._sign(fam, cvec) == _optimize._sign(js.PaperCase("i"), cvec) == 1.0
