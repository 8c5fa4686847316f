"""A plane wall under the stroke (resistive-force theory): jaxswim/_wall.py, Chain.wall
(the bead models over it: tests/test_wall_beads.py).

Oracles: Swan & Brady's self-mobility against exact fractions at h/a = 2, against Faxén's
exact parallel series (they differ by its -45/256 (a/h)^4 term only) and Lorentz's leading
terms at fitted rates, the 6x6 mobility symmetric positive definite down to contact; the
swimmer's V(h) tends to the bulk V at a fitted rate 1; the exact derivative in the height
against central differences; the leading order against the full model at small amplitude;
every rule broken eagerly and under vmap.
"""

import json
from fractions import Fraction

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxswim as js
from jaxswim._cli import main


def _mobility6(x):
    """The 6x6 normalised self-mobility (a = 1, 6 pi mu = 1) of Swan & Brady at h/a = x:
    translation (par, par, perp), rotation (rpar, rpar, rperp), coupling eps_{z l m} c."""
    par, perp, rpar, rperp, c = (float(v) for v in js.wall_self_mobility(x))
    M = np.diag([par, par, perp, rpar, rpar, rperp])
    eps = np.zeros((3, 3))
    eps[0, 1], eps[1, 0] = 1.0, -1.0  # eps_{z x y} = 1, eps_{z y x} = -1
    M[3:, :3] = c * eps
    M[:3, 3:] = (c * eps).T
    return M


def test_self_mobility_at_two_radii_is_swan_and_brady():
    x = Fraction(2)
    exact = (1 - Fraction(9, 16) / x + Fraction(2, 16) / x**3 - Fraction(1, 16) / x**5,
             1 - Fraction(9, 8) / x + Fraction(4, 8) / x**3 - Fraction(1, 8) / x**5,
             Fraction(3, 4) - Fraction(15, 64) / x**3,
             Fraction(3, 4) - Fraction(3, 32) / x**3,
             Fraction(3, 32) / x**4)
    got = js.wall_self_mobility(2.0)
    for g, e in zip(got, exact):
        assert float(g) == pytest.approx(float(e), rel=1e-15)


def test_self_mobility_limits_and_rates():
    # the bulk far away: to 1e-4 at h/a = 1e4, except the normal translation, whose
    # Lorentz correction 9/8 (a/h) is 1.1e-4 there
    far = [float(v) for v in js.wall_self_mobility(1e4)]
    np.testing.assert_allclose(far[:1] + far[2:], [1, 0.75, 0.75, 0], atol=1e-4)
    assert far[1] == pytest.approx(1 - 9 / 8e4, abs=1e-12)
    x = np.geomspace(10.0, 1000.0, 9)
    par, perp, rpar, rperp, c = (np.asarray(v) for v in js.wall_self_mobility(x))
    # Faxén's exact series of the parallel mobility to (a/h)^5: Swan & Brady lack only its
    # -45/256 (a/h)^4 term
    faxen = 1 - 9 / (16 * x) + 1 / (8 * x**3) - 45 / (256 * x**4) - 1 / (16 * x**5)
    np.testing.assert_allclose(par - faxen, 45 / (256 * x**4), rtol=1e-9, atol=4e-16)
    # the approach to the bulk: fitted orders 1 (translation), 3 (rotation), 4 (coupling),
    # and Lorentz's leading coefficients 9/16 and 9/8
    for values, bulk, order in ((par, 1, 1), (perp, 1, 1), (rpar, 0.75, 3), (rperp, 0.75, 3),
                                (c, 0, 4)):
        slope = np.polyfit(np.log(x), np.log(np.abs(values - bulk)), 1)[0]
        assert slope == pytest.approx(-order, abs=0.02)
    assert (1 - par[-1]) * x[-1] == pytest.approx(9 / 16, rel=1e-3)
    assert (1 - perp[-1]) * x[-1] == pytest.approx(9 / 8, rel=1e-3)


def test_self_mobility_is_symmetric_positive_definite_down_to_contact():
    for x in np.geomspace(1.0, 100.0, 40):
        M = _mobility6(x)
        np.testing.assert_array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0, x


@pytest.mark.parametrize("bad", [0.5, 0.999, np.nan, np.inf, -2.0, "2", True])
def test_self_mobility_refuses_a_sphere_in_the_wall(bad):
    with pytest.raises(ValueError, match="h_over_a must be finite and >= 1"):
        js.wall_self_mobility(bad)


@pytest.fixture(scope="module")
def swimmer():
    # Fig. 2(a)'s design: r = 1, a tail of length 2 and radius 2 e^-3 = 0.0996
    return js.Swimmer.nondimensional("i", 0.5, 10.0, 2.0, 3.0, 0.4).chain()


D = 1e-4  # central differences about h = 3
HEIGHTS = np.array([np.inf, 1.5, 3.0, 20.0, 40.0, 80.0, 160.0, 320.0, 0.5, 3.0 + D, 3.0 - D])


@pytest.fixture(scope="module")
def over_heights(swimmer):
    """V, dV/dh and the status at HEIGHTS, by one vmapped program (row 8, h = 0.5, is inside
    the cargo: the traced rule must give ``invalid``; rows 9, 10 difference row 2)."""
    def one(h):  # value, derivative and status in one pass
        f = lambda h: js.steady_state(swimmer.replace(wall=h), throw=False)  # noqa: E731
        ss, dss = jax.jvp(f, (h,), (jnp.ones_like(h),))
        return ss.V, dss.V, ss.status
    V, dV, st = jax.jit(jax.vmap(one))(jnp.asarray(HEIGHTS))
    return np.asarray(V), np.asarray(dV), np.asarray(st)


def test_speed_tends_to_the_bulk_at_rate_one(swimmer, over_heights):
    heights = HEIGHTS[:8]
    V = over_heights[0][:8]
    bulk = V[0]
    assert float(js.steady_state(swimmer).V) == pytest.approx(bulk, rel=1e-12)  # inf: no wall
    assert V[1] < V[2] < V[3] < bulk  # the wall slows the swimmer
    slope = np.polyfit(np.log(heights[3:]), np.log(bulk - V[3:]), 1)[0]
    assert slope == pytest.approx(-1.0, abs=0.05)


def test_exact_derivative_in_the_height(over_heights):
    # forward mode through the collocation's implicit function, against central differences
    # of the same program's values (rows 9 and 10: h = 3 +- 1e-4)
    V, dV, _ = over_heights
    exact = dV[2]
    assert HEIGHTS[2] == 3.0 and exact > 0
    assert exact == pytest.approx((V[9] - V[10]) / (2 * D), rel=1e-6)
    assert np.all(dV[1:8] > 0) and dV[0] == 0  # slower nearer the wall; nothing at inf


def test_leading_order_near_a_wall_is_the_small_amplitude_limit(swimmer):
    ch = swimmer.replace(wall=2.0)
    lo = float(js.leading_order(ch).V)
    eps = 0.02
    full = float(js.steady_state(ch.replace(epsilon=eps)).V) / eps**2
    assert full == pytest.approx(lo, rel=1e-3)


@pytest.mark.parametrize("wall, message", [
    (1.0, "wall must be above r"),
    (0.5, "wall must be above r"),
    (np.nan, "wall must be a real number"),
    (-np.inf, "wall must be a real number"),
    (0.0, "wall must be positive"),
])
def test_chain_refuses_a_wall_through_a_body(swimmer, wall, message):
    with pytest.raises(ValueError, match=message):
        swimmer.replace(wall=wall)


def test_wall_under_the_tail_refused_with_every_drag_model():
    ch = js.Chain.filament(4, 3.0, 2.0, np.inf, epsilon=0.5)  # no cargo; tail radius e^-3
    for kind in js.HYDRODYNAMICS:
        with pytest.raises(ValueError, match="tail's radius"):
            ch.replace(wall=0.04, hydrodynamics=kind)
    assert float(ch.replace(wall=2.0, hydrodynamics="beads").wall) == 2.0
    with pytest.raises(ValueError, match="wall must be above r"):
        js.Chain.filament(4, 3.0, 2.0, 10.0, wall=0.05)


def test_traced_wall_through_a_body_is_invalid(over_heights):
    st = over_heights[2]
    assert js.RESULTS.name(int(st[8])) == "invalid"  # h = 0.5 < r = 1
    assert all(js.RESULTS.name(int(s)) == "converged" for i, s in enumerate(st) if i != 8)


def test_cli_wall(capsys, swimmer):
    assert main(["--no-cache", "simulate", "--wall", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["wall"] == 3.0
    assert out["V"] == pytest.approx(float(js.steady_state(swimmer.replace(wall=3.0)).V),
                                     rel=1e-9)
    assert main(["--no-cache", "simulate", "--wall", "0.5", "--json"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "wall must be above r" in err


# ------------------------------------------------------------------ the wall of a family
def test_family_wall_is_the_chains_wall():
    p = dict(omega=0.5, alpha=10.0, delta=2.0, gamma=3.0, epsilon=0.4)
    fam = js.PaperCase("i", wall=3)
    assert fam.wall == 3.0 and fam.label == {"case": "i", "wall": 3.0}
    assert float(fam.chain(p).wall) == 3.0
    assert js.PaperCase("i").chain(p).wall is None and js.PaperCase("i").label == {"case": "i"}
    assert js.Filament(4, wall=np.inf) == js.Filament(4)  # inf is no wall
    assert float(js.Filament(4, wall=0.5).chain(js.Filament.safe).wall) == 0.5


@pytest.mark.parametrize("wall, message", [
    (0.0, "wall must be a positive height"), (-1.0, "wall must be a positive height"),
    (np.nan, "wall must be a positive height"), ("2", "wall must be a real number"),
])
def test_family_refuses_a_bad_wall(wall, message):
    with pytest.raises(ValueError, match=message):
        js.PaperCase("i", wall=wall)
    with pytest.raises(ValueError, match=message):
        js.Filament(4, "beads", wall=wall)


def test_family_wall_rule_per_design():
    # the chain's rule, per design: above the cargo (r = 1/delta) and the tail's radius e^-3
    fam = js.Filament(4, wall=0.04)
    rows = {k: np.full(3, v) for k, v in js.Filament.safe.items()}
    rows["delta"] = np.array([10.0, 100.0, np.inf])
    reason = fam.invalid_reason(rows)
    assert reason[0].startswith("wall must be above r ") and "r=0.1" in reason[0]
    assert all(r.startswith("wall must be above the tail's radius") for r in reason[1:])
    assert list(js.Filament(4, wall=0.2).invalid_reason(rows)) == ["", "", ""]
    with pytest.raises(ValueError, match="wall must be above r "):
        js.PaperCase("i", wall=1.0).check(dict(omega=0.5, alpha=10.0, delta=2.0))


@pytest.mark.slow  # 36 s: the optimiser's program over a wall (each height is its own)
def test_optimum_over_a_wall(capsys):
    """``optimize --wall 2``: the leading-order optimum of case (i) over a wall at twice the
    cargo radius is the family's own model at the reported design (1e-10), a maximum of it
    (each parameter moved by 1% either way lowers V), and slower than no wall there."""
    assert main(["optimize", "--wall", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["wall"] == 2.0 and out["status"] == "converged" and out["at_bound"] == []
    fam = js.PaperCase("i", wall=2.0)
    q = dict(omega=out["omega"], alpha=out["alpha"], delta=out["delta"], gamma=3.0,
             epsilon=0.0)
    V = lambda q: float(js.leading_order(fam.chain(q)).V)  # noqa: E731
    assert V(q) == pytest.approx(out["V"], rel=1e-10)
    for name in ("omega", "alpha", "delta"):
        for f in (0.99, 1.01):
            assert V({**q, name: q[name] * f}) < out["V"]
    assert out["V"] < float(js.leading_order(js.PaperCase("i").chain(q)).V)


def test_filament_cli_wall(capsys):
    argv = ["filament", "--links", "4", "--sp", "3", "--mn", "2", "--delta", "10", "--json"]
    assert main([*argv, "--wall", "0.5"]) == 0
    out = json.loads(capsys.readouterr().out)
    ch = js.Chain.filament(4, 3.0, 2.0, 10.0, wall=0.5)
    assert out["wall"] == 0.5 and out["V"] == pytest.approx(float(js.leading_order(ch).V),
                                                            rel=1e-10)
    assert main([*argv, "--wall", "0.01"]) == 2  # under the cargo, r = 0.1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "wall must be above r" in err
    assert main([*argv, "--wall", "0"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--wall" in err
    # the bead models carry the wall too: the CLI's number is the library's
    assert main([*argv, "--wall", "1", "--hydrodynamics", "beads"]) == 0
    out = json.loads(capsys.readouterr().out)
    ch = js.Chain.filament(4, 3.0, 2.0, 10.0, wall=1.0).replace(hydrodynamics="beads")
    assert out["V"] == pytest.approx(float(js.leading_order(ch).V), rel=1e-10)


def test_sweep_cli_wall(capsys, tmp_path, swimmer):
    out = tmp_path / "w.csv"
    # delta = 70: the tail's radius 70 e^-3 = 3.49 is above the wall, so that row is invalid
    assert main(["sweep", "--case", "i", "--epsilon", "0.4", "--omega", "0.5", "--alpha", "10",
                 "--delta", "2:70:2", "--wall", "3", "--out", str(out)]) == 0
    head, row, bad = out.read_text().splitlines()
    cols = dict(zip(head.split(","), row.split(",")))
    assert float(cols["wall"]) == 3.0 and cols["status"] == "converged"
    assert float(cols["V"]) == pytest.approx(
        float(js.steady_state(swimmer.replace(wall=3.0)).V), rel=1e-10)
    assert bad.endswith(",invalid") and "tail's radius" in capsys.readouterr().out
    assert main(["sweep", "--helix", "--wall", "2", "--out", str(out)]) == 2
    assert "--wall applies to planar swimmers only" in capsys.readouterr().err


# ------------------------------------------- spheres in space: the Rotne-Prager-Blake mobility
def _rpy_free(xi, xj, ai, aj):
    """The free-space RPY pair block (6, 6) of two spheres apart, written out (mu = 1)."""
    r = xi - xj
    d = np.linalg.norm(r)
    rh = r / d
    s2 = ai**2 + aj**2
    tt = ((1 + s2 / (3 * d * d)) * np.eye(3) + (1 - s2 / (d * d)) * np.outer(rh, rh)) / (
        8 * np.pi * d)
    rr = -(np.eye(3) - 3 * np.outer(rh, rh)) / (16 * np.pi * d**3)
    cross = np.array([[0, -rh[2], rh[1]], [rh[2], 0, -rh[0]], [-rh[1], rh[0], 0]])
    rt = -cross / (8 * np.pi * d * d)  # omega_i from F_j: (F_j x r) / (8 pi |r|^3)
    return np.block([[tt, rt], [rt, rr]])  # tr_ij = rt_ji^T = rt_ij (antisymmetric in r)


def _configurations(seed=0, count=6, n=5):
    """``count`` random clusters of ``n`` spheres (radii 0.3-1), none overlapping another or
    the wall, each centre within half a radius of the wall; then one cluster lifted to the
    heights 1e2, 1e3, 1e4 (the approach to free space)."""
    rng = np.random.default_rng(seed)
    xs, As = [], []
    for _ in range(count):
        a = rng.uniform(0.3, 1.0, n)
        x = np.zeros((n, 3))
        k = 0
        while k < n:
            p = np.array([rng.uniform(-2.5, 2.5), rng.uniform(-2.5, 2.5),
                          a[k] * (1 + rng.uniform(0, 0.5))])
            if all(np.linalg.norm(p - x[j]) >= a[k] + a[j] for j in range(k)):
                x[k] = p
                k += 1
        xs.append(x)
        As.append(a)
    for h in (1e2, 1e3, 1e4):
        xs.append(xs[0] + np.array([0.0, 0.0, h]))
        As.append(As[0])
    return np.array(xs), np.array(As)


@pytest.fixture(scope="module")
def rpb():
    """Swan & Brady's self-mobility by the Rotne-Prager-Blake construction (one sphere at
    four heights), and the grand mobility of the clusters of :func:`_configurations`: two
    vmapped programs."""
    from jaxswim._wall import wall_grand_mobility
    heights = np.array([1.0, 1.5, 2.0, 5.0])
    one = jax.jit(jax.vmap(lambda h: wall_grand_mobility(jnp.array([[0.3, -0.2, 0.0]])
                                                         + jnp.array([0.0, 0.0, 1.0]) * h,
                                                         jnp.array([1.0]))))(heights)
    xs, As = _configurations()
    many = jax.jit(jax.vmap(wall_grand_mobility))(xs, As)
    return heights, np.asarray(one), xs, As, np.asarray(many)


def test_blake_tensor_has_no_slip_and_is_reciprocal():
    from jaxswim._wall import _oseen, blake_image
    G = jax.jit(lambda x, y: _oseen(x - y) + blake_image(x, y))
    y = jnp.array([0.3, -0.2, 1.7])
    for x in ([1.0, 2.0, 0.0], [-3.0, 0.5, 0.0], [0.3, -0.2, 0.0]):
        assert np.abs(np.asarray(G(jnp.array(x), y))).max() < 1e-15  # zero on the wall
    x = jnp.array([1.0, 0.4, 2.3])
    assert np.abs(np.asarray(G(x, y) - G(y, x).T)).max() < 1e-15  # G_ij(x, y) = G_ji(y, x)


@pytest.mark.slow  # the fixture's two programs: 40 s
def test_rotne_prager_blake_self_terms_are_swan_and_brady(rpb):
    # the Faxen-corrected image of Blake's tensor at the sphere itself is Swan & Brady's
    # closed form, every term of it (to round-off), from contact up
    heights, one = rpb[0], rpb[1]
    for h, M in zip(heights, one):
        par, perp, rot_par, rot_perp, c = map(float, js.wall_self_mobility(h))
        M = M * 6 * np.pi  # units 1/(6 pi mu a^k), a = 1
        np.testing.assert_allclose(np.diag(M), [par, par, perp, rot_par, rot_par, rot_perp],
                                   rtol=0, atol=1e-14)
        # u_x from T_y and omega_y from F_x: the coupling, signed as a rolling sphere's
        assert M[0, 4] == pytest.approx(c, abs=1e-15) and M[4, 0] == pytest.approx(c, abs=1e-15)
        assert M[1, 3] == pytest.approx(-c, abs=1e-15)
        off = M - np.diag(np.diag(M))
        off[0, 4] = off[4, 0] = off[1, 3] = off[3, 1] = 0.0
        assert np.abs(off).max() < 1e-15


@pytest.mark.slow
def test_rotne_prager_blake_is_symmetric_positive_definite_and_tends_to_rpy(rpb):
    _, _, xs, As, many = rpb
    for M in many:
        assert np.abs(M - M.T).max() < 1e-13 * np.abs(M).max()
        assert np.linalg.eigvalsh(M).min() > 0  # every cluster at the wall, within a/2 of it
    # far from the wall: the free-space RPY tensor (written out, independently), the wall's
    # part falling as 1/h (the image Stokeslet's)
    n = xs.shape[1]
    free = np.zeros((6 * n, 6 * n))
    x, a = xs[-1], As[-1]
    for i in range(n):
        free[6 * i:6 * i + 3, 6 * i:6 * i + 3] = np.eye(3) / (6 * np.pi * a[i])
        free[6 * i + 3:6 * i + 6, 6 * i + 3:6 * i + 6] = np.eye(3) / (8 * np.pi * a[i]**3)
        for j in range(n):
            if i != j:
                free[6 * i:6 * i + 6, 6 * j:6 * j + 6] = _rpy_free(x[i], x[j], a[i], a[j])
    gaps = [np.abs(M - free).max() / np.abs(free).max() for M in many[-3:]]
    assert gaps[-1] < 1e-4
    rate = np.polyfit(np.log([1e2, 1e3, 1e4]), np.log(gaps), 1)[0]
    assert rate == pytest.approx(-1.0, abs=0.02)


def test_rotne_prager_blake_refuses_overlaps():
    from jaxswim._wall import wall_grand_mobility
    with pytest.raises(ValueError, match="above the wall"):
        wall_grand_mobility(np.array([[0.0, 0.0, 0.5]]), np.array([1.0]))
    with pytest.raises(ValueError, match="must not overlap"):
        wall_grand_mobility(np.array([[0.0, 0.0, 2.0], [1.5, 0.0, 2.0]]), np.array([1.0, 1.0]))


@pytest.mark.slow  # 25 s: a profile optimiser's program over a wall
def test_profiles_over_a_wall():
    """The tail's profiles designed over a wall: the optimum is evaluated over it (its chain
    keeps the wall, and its V is the leading order of that chain, 1e-10), beats the uniform
    tail over the same wall, and the JSON names the wall."""
    res = js.optimize("V", js.Filament(4, wall=0.5), free="stiffness")
    ch = res.chain()
    assert res.converged and float(ch.wall) == 0.5 and res.to_dict()["wall"] == 0.5
    assert res.V == pytest.approx(float(js.leading_order(ch).V), rel=1e-10)
    uniform = js.Chain.filament(4, res.sp, res.mn, res.delta, wall=0.5)
    assert res.uniform["V"] == pytest.approx(float(js.leading_order(uniform).V), rel=1e-10)
    assert res.gain > 1
