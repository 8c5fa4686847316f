"""The bead models over a wall: jaxswim/_hydro.py (wall_grand_mobility_planar, the table over
the wall) and jaxswim/_wall_image.py (the image part in closed form).

Oracles: the closed form against the automatic Faxen derivatives of Blake's tensor (slow);
the rotation coefficient's branches continuous and Wajnryb's for equal radii; one sphere is
Swan & Brady's sphere held parallel to the wall; an infinite wall is the bulk bead model;
far from the wall the resistance is the first reflection's, at a fitted order; the matrix
symmetric and positive definite for the swimmers' configurations down to contact; the
table's block inverse equals the direct solve; V(h) tends to the bulk at the fitted rate 3
(slow), the table's orbit against direct shooting (slow), the exact derivative in h (slow).
"""

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxswim as js
from jaxswim import _hydro as H
from jaxswim._cli import main
from jaxswim._wall import sphere_wall_factors


def _paper(kind="interacting", **kw):
    sw = js.Swimmer.nondimensional("i", 0.5713, 10.88, 1.7017, epsilon=0.4, gamma=3.0)
    return sw.chain().replace(hydrodynamics=js.Hydrodynamics(kind, **kw))


@jax.jit
def _full(x, a, h):
    """The 6n x 6n mobility in space of spheres at height ``h`` (before the wall holds them)."""
    n = x.shape[0]
    M = H._space_blocks(x[:, None] - x[None], np.eye(n, dtype=bool), a[:, None], a[None], h)
    return jnp.transpose(M, (0, 2, 1, 3)).reshape(6 * n, 6 * n)


def test_rotation_coefficient_branches():
    for ai, aj in ((1.0, 1.0), (1.0, 0.3), (0.2, 0.7)):
        for R0 in (ai + aj, abs(ai - aj)):
            if R0 == 0:
                continue
            lo, hi = (float(H.pair_rotation_rr(jnp.array(R0 * f), ai, aj))
                      for f in (1 - 1e-10, 1 + 1e-10))
            assert lo == pytest.approx(hi, rel=1e-8, abs=1e-12)
    a, R = 0.8, np.linspace(0.1, 1.5, 7)  # Wajnryb et al. 2013, equal overlapping spheres
    want = (9 * R / (32 * a) - 3 * R**3 / (64 * a**3)) / (8 * math.pi * a**3)
    np.testing.assert_allclose(np.asarray(H.pair_rotation_rr(jnp.asarray(R), a, a)), want,
                               rtol=1e-13)


@pytest.mark.parametrize("x", [1.0001, 1.05, 2.0, 10.0])
def test_one_sphere_is_swan_and_bradys_sphere_held_parallel(x):
    M = np.asarray(H.wall_grand_mobility_planar(jnp.zeros((1, 2)), jnp.array([0.7]),
                                                jnp.ones((1, 1)), 1.3, 0.7 * x))
    k_t, k_r = (float(v) for v in sphere_wall_factors(0.7 * x, 0.7))
    want = np.diag([1 / (6 * math.pi * 1.3 * 0.7 * k_t)] * 2
                   + [1 / (8 * math.pi * 1.3 * 0.7**3 * k_r)])
    np.testing.assert_allclose(M, want, rtol=1e-13, atol=0)


def test_infinite_wall_is_the_bulk_bead_model_and_far_tends_to_it():
    rng = np.random.default_rng(0)
    x = jnp.asarray(np.cumsum(rng.normal(size=(9, 2)) * 0.3, axis=0))  # overlaps included
    a = jnp.asarray(np.r_[0.5, np.full(8, 0.2)])
    bulk = np.asarray(H.grand_mobility(x, a, np.zeros(9, int), True, 1.0))
    inf = np.asarray(H.wall_grand_mobility_planar(x, a, jnp.ones((9, 9)), 1.0, np.inf))
    assert np.max(np.abs(inf - bulk)) <= 1e-14 * np.max(np.abs(bulk))
    far = np.asarray(H.wall_grand_mobility_planar(x, a, jnp.ones((9, 9)), 1.0, 1e4))
    assert np.max(np.abs(far - bulk)) <= 1e-4 * np.max(np.abs(bulk))


def test_far_wall_is_the_first_reflection_at_a_fitted_order():
    # a force F on the swimmer at height h >> its size sees the image flow -3 F / (32 pi mu h)
    # (Swan & Brady's 9/16 a/h of one sphere), uniform over it: R_wall = (R^-1 - c E E^T)^-1
    ch = _paper()
    R0 = np.asarray(H.frame_resistance(ch, 0.3))
    E = np.zeros((6, 2))
    E[0, 0] = E[1, 1] = E[3, 0] = E[4, 1] = 1.0
    f = jax.jit(lambda h: H.frame_resistance(ch.replace(wall=h), 0.3))
    hs = np.array([20.0, 40.0, 80.0, 160.0])
    shift, miss = [], []
    for h in hs:
        R = np.asarray(f(h))
        pred = np.linalg.inv(np.linalg.inv(R0) - 3 / (32 * math.pi * h) * E @ E.T)
        shift.append(np.max(np.abs(R - R0)))
        miss.append(np.max(np.abs(R - pred)))
    assert np.polyfit(np.log(hs), np.log(shift), 1)[0] == pytest.approx(-1.0, abs=0.03)
    assert np.polyfit(np.log(hs), np.log(miss), 1)[0] == pytest.approx(-3.0, abs=0.1)
    assert miss[-1] < 1e-4 * shift[-1]


def _swimmer_configurations(rng, n):
    """The paper's swimmer's spheres (cargo r = 1, one link of 12 or 24, any bend up to pi/2)
    and slender filaments' (gamma >= 2.5, bends up to 1.2 per joint, with or without a
    cargo), each at a height from 1e-9 to 10 above contact."""
    for k in range(n):
        if k % 2 == 0:
            m, delta, gamma = (12, 24)[k % 4 // 2], rng.uniform(0.05, 5), rng.uniform(1, 8)
            a = delta * math.exp(-gamma)
            s = np.asarray(H.bead_arclength(delta, a, m))
            phi = rng.uniform(-math.pi / 2, math.pi / 2)
            x = np.r_[[[-1.0, 0.0]], np.c_[s * math.cos(phi), s * math.sin(phi)]]
            radii = np.r_[1.0, np.full(m, a)]
        else:
            N, m = (4, 12) if k % 4 == 1 else (8, 6)
            a, ln = math.exp(-rng.uniform(2.5, 8)), 1.0 / N
            s = np.asarray(H.bead_arclength(ln, a, m))
            beta = np.cumsum(rng.uniform(-1.2, 1.2, N))
            t = np.c_[np.cos(beta), np.sin(beta)]
            start = np.r_[[[0.0, 0.0]], np.cumsum(ln * t, 0)[:-1]]
            x = (start[:, None] + s[None, :, None] * t[:, None]).reshape(-1, 2)
            radii = np.full(len(x), a)
            r = rng.uniform(0.02, 0.3)
            x, radii = np.r_[[[-r, 0.0]], x], np.r_[r, radii]
        yield x, radii, radii.max() * (1 + 10 ** rng.uniform(-9, 1))


def test_mobility_symmetric_positive_definite_down_to_contact():
    rng = np.random.default_rng(20261225)
    for x, radii, h in _swimmer_configurations(rng, 120):
        M = np.asarray(_full(jnp.asarray(x), jnp.asarray(radii), h))
        assert np.max(np.abs(M - M.T)) <= 1e-15 * np.max(np.abs(M))
        ev = np.linalg.eigvalsh(M)
        assert ev[0] > 1e-12 * ev[-1], (h / radii.max() - 1, ev[0] / ev[-1])


@pytest.mark.parametrize("kind, r", [("interacting", 1.0), ("interacting", 0.0),
                                     ("beads", 1.0)])
def test_table_block_inverse_is_the_direct_solve(kind, r):
    ch = _paper(kind).replace(r=r, wall=1.3)
    phis = jnp.array([0.0, 0.4, -1.2, 1.5])
    fast = np.asarray(H.frame_resistances(ch, phis))
    direct = np.stack([np.asarray(H.frame_resistance(ch, p)) for p in phis])
    assert np.max(np.abs(fast - direct)) <= 1e-13 * np.max(np.abs(direct))


def test_beads_cargo_alone_is_swan_and_brady():
    # without the interaction the cargo sphere feels only its own motion and the wall
    ch = _paper("beads").replace(wall=1.5)
    R = np.asarray(H.frame_resistance(ch, 0.7))
    k_t, k_r = (float(v) for v in sphere_wall_factors(1.5, 1.0))
    mu = float(ch.mu)
    np.testing.assert_allclose(np.diag(R)[:3], [6 * math.pi * mu * k_t] * 2
                               + [8 * math.pi * mu * k_r], rtol=1e-12)
    assert np.max(np.abs(R[:3, 3:])) <= 1e-15 * np.max(np.abs(R))


def test_bead_model_over_the_wall_built_and_checked():
    ch = _paper().replace(wall=2.0)
    assert float(ch.wall) == 2.0
    with pytest.raises(ValueError, match="wall must be above r"):
        _paper().replace(wall=0.9)
    fam = js.PaperCase("i", hydrodynamics=js.Hydrodynamics("interacting", table=16), wall=2)
    assert fam.wall == 2.0


# ------------------------------------------------------------------------------ slow tier
@pytest.mark.slow
def test_closed_form_image_is_blakes_tensor_with_faxen():
    from jaxswim._wall import blake_image, rpb_blocks
    from jaxswim._wall_image import image_entries

    rng = np.random.default_rng(1)
    X, h = rng.uniform(0.0, 3.0, 6), rng.uniform(0.3, 2.0, 6)
    ai, aj = rng.uniform(0.05, 0.3, 6), rng.uniform(0.05, 0.3, 6)
    ref = jax.jit(jax.vmap(lambda X, h, ai, aj: rpb_blocks(
        blake_image, jnp.stack([X, 0.0, h]), jnp.stack([0.0, 0.0, h]), ai, aj)))(X, h, ai, aj)
    got = np.stack([np.stack([np.broadcast_to(float(v) if np.ndim(v) == 0 else v, ())
                              for v in image_entries(*map(float, p))]).reshape(6, 6)
                    for p in zip(X, h, ai, aj)])
    assert np.max(np.abs(got - np.asarray(ref))) <= 1e-13 * np.max(np.abs(np.asarray(ref)))


@pytest.fixture(scope="module")
def over_heights():
    ch = _paper(table=16)
    hs = np.array([1.05, 1.5, 2.0, 5.0, 20.0, 40.0, 80.0, 160.0, np.inf])
    out = [js.steady_state(ch.replace(wall=h)) for h in hs]
    return hs, np.array([float(o.V) for o in out]), [int(o.status) for o in out]


@pytest.mark.slow
def test_bead_V_tends_to_the_bulk_as_h_to_the_minus_three(over_heights):
    hs, V, status = over_heights
    assert all(js.RESULTS.name(s) == "converged" for s in status)
    bulk = float(js.steady_state(_paper(table=16)).V)
    assert V[-1] == pytest.approx(bulk, rel=1e-12)  # an infinite wall is no wall
    far = slice(4, 8)
    rate = np.polyfit(np.log(hs[far]), np.log(np.abs(V[far] / bulk - 1)), 1)[0]
    assert rate == pytest.approx(-3.0, abs=0.15)
    # near the wall the wall screens the cargo-tail interaction: V rises (docs/theory/wall.md)
    assert V[0] > 1.5 * bulk


@pytest.mark.slow
def test_table_over_the_wall_against_direct_shooting():
    ch = _paper(table=16).replace(wall=1.5)
    tab = js.steady_state(ch)
    shot = js.shooting_steady_state(_paper().replace(wall=1.5))
    assert float(tab.V) == pytest.approx(float(shot.V), rel=2e-4)  # 4.3e-5 seen


@pytest.mark.slow
def test_exact_derivative_in_the_height():
    ch = _paper(table=16)
    V = jax.jit(lambda h: js.steady_state(ch.replace(wall=h)).V)
    g = float(jax.grad(lambda h: js.steady_state(ch.replace(wall=h)).V)(2.0))
    e = 1e-4
    fd = (float(V(2.0 + e)) - float(V(2.0 - e))) / (2 * e)
    assert g == pytest.approx(fd, rel=1e-6)


@pytest.mark.slow
def test_cli_bead_model_over_the_wall(capsys):
    args = ["--no-cache", "simulate", "--case", "i", "--omega", "0.5713", "--alpha", "10.88",
            "--delta", "1.7017", "--epsilon", "0.4", "--gamma", "3", "--hydrodynamics",
            "interacting", "--table", "16", "--wall", "2", "--json"]
    assert main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["wall"] == 2.0 and out["hydrodynamics"]["kind"] == "interacting"
    assert out["V"] == pytest.approx(float(js.steady_state(
        _paper(table=16).replace(wall=2.0)).V), rel=1e-9)


@pytest.mark.slow
def test_bead_leading_order_over_the_wall_is_the_small_amplitude_limit():
    ch = _paper().replace(wall=1.5)  # the leading order evaluates the mobility directly
    lo = float(js.leading_order(ch).V)
    eps = 0.02
    full = float(js.steady_state(_paper(table=16).replace(wall=1.5, epsilon=eps)).V) / eps**2
    assert full == pytest.approx(lo, rel=2e-3)


@pytest.mark.slow
def test_interacting_swimmer_has_a_best_height():
    # Fig. 2(a)'s design: V(h) of the interacting model peaks near the wall (the wall screens
    # the cargo-tail interaction); the exact dV/dh changes sign and its zero is a maximum
    ch = js.Swimmer.nondimensional("i", 0.5, 10.0, 2.0, 3.0, 0.4).chain().replace(
        hydrodynamics=js.Hydrodynamics("interacting", table=16))
    V = jax.jit(lambda h: js.steady_state(ch.replace(wall=h)).V)
    dV = jax.jit(jax.grad(lambda h: js.steady_state(ch.replace(wall=h)).V))
    a, b = 1.05, 1.3
    ga, gb = float(dV(a)), float(dV(b))
    assert ga > 0 > gb
    for _ in range(30):  # Illinois on dV/dh
        c = b - gb * (b - a) / (gb - ga)
        gc = float(dV(c))
        if gc * gb < 0:
            a, ga = b, gb
        else:
            ga *= 0.5
        b, gb = c, gc
        if abs(gb) < 1e-12:
            break
    assert abs(gb) < 1e-12 and 1.05 < b < 1.3
    best = float(V(b))
    assert best > float(V(0.99 * b)) and best > float(V(1.01 * b))
    assert best > 1.2 * float(js.steady_state(ch).V)


# ------------------------------------------------------------ the force that holds the stroke
def test_wall_reaction_refuses_what_has_none():
    with pytest.raises(ValueError, match="needs a bead model"):
        js.wall_reaction(_paper("rft").replace(wall=2.0))
    with pytest.raises(ValueError, match="needs a swimmer over a wall"):
        js.wall_reaction(_paper())
    with pytest.raises(ValueError, match="n must be an even integer"):
        js.wall_reaction(_paper().replace(wall=2.0), n=7)
    assert main(["--no-cache", "simulate", "--wall-reaction"]) == 2


def test_full_solve_in_plane_is_the_schur_planar_drag():
    # the reaction's 6n solve and the planar drag's Schur complement are one resistance
    rng = np.random.default_rng(2)
    x = jnp.asarray(np.r_[[[-1.0, 0.0]], np.c_[np.linspace(0.05, 1.6, 12), np.zeros(12)]])
    a = jnp.asarray(np.r_[1.0, np.full(12, 0.085)])
    h = 1.2
    U = jnp.asarray(rng.normal(size=(13, 3)))
    planar = -H.spd_solve(H.wall_grand_mobility_planar(x, a, jnp.ones((13, 13)), 1.0, h),
                          U.reshape(-1)).reshape(13, 3)
    U6 = jnp.zeros((13, 6)).at[:, H._IN_PLANE].set(U)
    full = -np.linalg.solve(np.asarray(_full(x, a, h)), np.asarray(U6).reshape(-1))
    np.testing.assert_allclose(full.reshape(13, 6)[:, H._IN_PLANE], np.asarray(planar),
                               rtol=1e-10, atol=1e-12 * np.max(np.abs(planar)))


@pytest.fixture(scope="module")
def reactions():
    ch = _paper(table=16)
    hs = (1.5, 10.0, 20.0, 40.0)
    return hs, [js.wall_reaction(ch.replace(wall=h)) for h in hs]


@pytest.mark.slow
def test_wall_reaction_lifts_and_falls_as_h_to_the_minus_two(reactions):
    hs, rs = reactions
    assert all(r.status_name() == "converged" for r in rs)
    F = np.array([float(r.mean_normal_force) for r in rs])
    assert np.all(F > 0)  # the stroke pushes the swimmer away from the wall
    rate = np.polyfit(np.log(hs[1:]), np.log(F[1:]), 1)[0]
    assert rate == pytest.approx(-2.0, abs=0.1)
    # T_x changes sign on the mirrored half period, so its mean is zero
    assert float(rs[0].mean_torque[0]) == 0.0 and float(rs[0].mean_torque[1]) != 0.0


@pytest.mark.slow
def test_wall_reaction_mirror_symmetry():
    # y -> -y maps the orbit's node tau to tau + pi: F_z and T_y repeat, T_x changes sign
    from jaxswim._wall_reaction import _reaction_at

    # (a property of the reaction at any planar state, so no orbit is needed)
    ch = _paper().replace(wall=1.5)
    rng = np.random.default_rng(3)
    for _ in range(2):
        a, qd = rng.uniform(-0.6, 0.6, 2), rng.normal(size=4)
        mirror = np.r_[1.0, -1.0, -np.ones(2)]
        f = np.asarray(_reaction_at(ch, jnp.asarray(a), jnp.asarray(qd)))
        g = np.asarray(_reaction_at(ch, jnp.asarray(-a), jnp.asarray(qd * mirror)))
        np.testing.assert_allclose(g, f * np.array([1.0, -1.0, 1.0]), rtol=1e-12,
                                   atol=1e-14 * np.max(np.abs(f)))


@pytest.mark.slow
def test_cli_wall_reaction(capsys, reactions):
    hs, rs = reactions
    assert main(["--no-cache", "simulate", "--case", "i", "--omega", "0.5713", "--alpha",
                 "10.88", "--delta", "1.7017", "--epsilon", "0.4", "--gamma", "3",
                 "--hydrodynamics", "interacting", "--table", "16", "--wall", "1.5",
                 "--wall-reaction", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["wall_normal_force"] == pytest.approx(float(rs[0].mean_normal_force), rel=1e-9)
    assert out["wall_reaction_status"] == "converged"
