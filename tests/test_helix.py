"""The rigid helix under rotating and conical fields (docs/theory/helix.md).

What it holds, against which oracle:
- the 6x6 resistance (Van Loan's block exponential) against an independent composite
  Gauss-Legendre quadrature of RFT along the centreline (1e-13), symmetric positive definite;
- the textbook limit: the synchronous speed and the step-out frequency against the reduced
  axisymmetric model ``U = -(b/a) omega``, ``omega_so = m B0 / C_eff``, the departure (the
  finite helix's wobble) falling as a fitted power ``n^-2`` of the turns;
- above step-out, the mean spin of the slip orbit against ``omega - sqrt(omega^2 - omega_so^2)``;
- time integration from rest (diffrax in the lab frame) against the relative equilibrium (1e-8)
  and against the slip orbit's mean (1e-4); drift off SO(3);
- the step-out frequency: synchronous just below it, not just above; its gradient against a
  central difference; exact first and second derivatives of the synchronous speed;
- stability: an equilibrium with eigenvalues in the right half-plane is never converged;
  the forward- and reversed-axis branches are both stable and differ;
- batches equal single designs (the eager split and the traced path); traced invalid input
  gives ``invalid``; bad input a ``ValueError`` naming the parameter; the CLI.
"""

from __future__ import annotations

import json
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from numpy.polynomial.legendre import leggauss

import jaxswim as js
from jaxswim import _helix as H
from jaxswim._so3 import expso3


def _quadrature_resistance(radius, pitch, turns, gamma, mu=1.0, panels=64, nodes=32):
    """RFT resistance of the helix by composite Gauss-Legendre quadrature (numpy)."""
    hp = pitch / (2 * math.pi)
    ct = 2 * math.pi * mu / gamma
    cn = 2 * ct
    x, w = leggauss(nodes)
    top = 2 * math.pi * turns
    out = np.zeros((6, 6))
    for p in range(panels):
        a, b = top * p / panels, top * (p + 1) / panels
        for th, wt in zip((a + b) / 2 + (b - a) / 2 * x, w * (b - a) / 2):
            X = np.array([radius * math.cos(th), radius * math.sin(th), hp * th])
            dX = np.array([-radius * math.sin(th), radius * math.cos(th), hp])
            ell = np.linalg.norm(dX)
            t = dX / ell
            K = cn * np.eye(3) - (cn - ct) * np.outer(t, t)
            Xh = np.array([[0, -X[2], X[1]], [X[2], 0, -X[0]], [-X[1], X[0], 0]])
            J = np.concatenate([np.eye(3), -Xh], axis=1)
            out += wt * ell * J.T @ K @ J
    return out


@pytest.mark.parametrize("radius,pitch,turns,gamma", [(1.0, 3.0, 3.0, 3.0),
                                                      (0.4, -2.0, 1.37, 5.0),
                                                      (2.0, 0.5, 6.5, 2.0)])
def test_resistance_matches_quadrature(radius, pitch, turns, gamma):
    R = np.asarray(js.helix_resistance(js.Helix(radius, pitch, turns, gamma)))
    Rq = _quadrature_resistance(radius, pitch, turns, gamma)
    assert np.max(np.abs(R - Rq)) <= 1e-13 * np.max(np.abs(Rq))
    assert np.allclose(R, R.T, rtol=0, atol=1e-15 * np.max(np.abs(R)))
    assert np.min(np.linalg.eigvalsh(R)) > 0


@pytest.fixture(scope="module")
def textbook():
    """Synchronous speeds of transversely magnetised helices of n turns, with the reduced
    model's (batched: one program)."""
    turns = np.array([4.0, 8.0, 16.0])
    helices = js.Helix(1.0, 3.0, jnp.asarray(turns), 3.0, moment=(1.0, 0.0, 0.0))
    unit = js.helix_reduced(helices, js.RotatingField(1.0, 1.0))
    # the reduced model by hand, from the 6x6 resistance: U = -(b/a) omega, m B0 / C_eff
    R = [np.asarray(H.resistance(js.Helix(1.0, 3.0, n, 3.0))) for n in turns]
    ceff = np.array([r[5, 5] - r[2, 5] ** 2 / r[2, 2] for r in R])
    np.testing.assert_allclose(unit.step_out_omega, 1.0 / ceff, rtol=1e-14)
    so_red = np.asarray(unit.step_out_omega)
    field = js.RotatingField(1.0, jnp.asarray(0.3 * so_red))
    ss = js.helix_steady_state(helices, field)
    U_red = np.asarray(js.helix_reduced(helices, field).V)
    np.testing.assert_allclose(U_red, [-(r[2, 5] / r[2, 2]) * 0.3 * s for r, s in zip(R, so_red)],
                               rtol=1e-14)
    return turns, ss, helices, field, U_red, so_red


def _order(turns, d):
    """Fitted order p of |d| ~ n^-p."""
    return -np.polyfit(np.log(turns), np.log(np.abs(d)), 1)[0]


def test_textbook_limit(textbook):
    # the wobble of a finite helix: the departure falls as n^-2 (fitted order 2 +- 0.15)
    turns, ss, _, _, U_red, _ = textbook
    assert all(s == "synchronous" for s in ss.regime_name())
    dV = np.asarray(ss.V) / U_red - 1
    assert 1.85 < _order(turns, dV) < 2.15, dV
    assert abs(dV[-1]) < 1e-3


@pytest.mark.slow
def test_textbook_step_out(textbook):
    turns, _, helices, field, _, so_red = textbook
    so = js.helix_step_out(helices, field)
    assert all(s == "converged" for s in so.status_name())
    dso = np.asarray(so.omega) / so_red - 1
    assert 1.85 < _order(turns, dso) < 2.15, dso
    assert abs(dso[-1]) < 1e-3


def test_synchronous_is_an_equilibrium_and_power_is_dissipated(textbook):
    _, ss, _, _, _, so_red = textbook
    assert np.all(np.asarray(ss.residual) <= 1e-12)
    np.testing.assert_allclose(ss.spin, 0.3 * so_red, rtol=1e-12)  # turns with the field
    np.testing.assert_allclose(ss.P, ss.P_dissipation, rtol=1e-12)
    assert np.all(np.real(np.asarray(ss.eigenvalues)) < 0)


@pytest.fixture(scope="module")
def oblique():
    """A helix with a cargo and an oblique moment, its step-out frequency."""
    h = js.Helix(1.0, 3.0, 2.5, 3.0, cargo=0.5, moment=(1.0, 0.3, 0.2))
    so = js.helix_step_out(h, js.RotatingField(1.0, 1e-3))
    assert so.status_name() == "converged"
    return h, float(so.omega)


@pytest.mark.slow
def test_step_out_is_the_edge_of_synchrony(oblique):
    h, so = oblique
    fields = js.RotatingField(1.0, jnp.array([0.999 * so, 1.001 * so]))
    ss = js.helix_steady_state(h, fields, asynchronous=False)
    assert list(np.asarray(ss.synchronous)) == [True, False]


@pytest.mark.slow
def test_slip_orbit_spin_follows_adler(oblique):
    # a transversely magnetised helix without cargo: the slip orbit's mean spin is Adler's
    # omega - sqrt(omega^2 - omega_so^2) with the fold's omega_so, to the integrator's
    # tolerance; with a cargo and an oblique moment it departs (2.5e-4 measured at 1.2)
    plain = js.Helix(1.0, 3.0, 4.0, 3.0, moment=(1.0, 0.0, 0.0))
    so_plain = float(js.helix_step_out(plain, js.RotatingField(1.0, 1e-3)).omega)
    h, so = oblique
    helices = js.Helix(*[jnp.stack([getattr(plain, k)] * 2 + [getattr(h, k)] * 2)
                         for k in ("radius", "pitch", "turns", "gamma", "cargo", "moment",
                                   "mu")])
    so_all = np.array([so_plain, so_plain, so, so])
    omega = np.array([1.2, 2.0, 1.2, 2.0]) * so_all
    ss = js.helix_steady_state(helices, js.RotatingField(1.0, jnp.asarray(omega)))
    assert ss.regime_name() == ["asynchronous"] * 4
    assert ss.status_name() == ["converged"] * 4
    pred = omega - np.sqrt(omega**2 - so_all**2)
    dep = np.abs(np.asarray(ss.spin) / pred - 1)
    assert np.all(dep[:2] < 1e-8) and np.all(dep[2:] < 1e-2), dep
    np.testing.assert_allclose(ss.P, ss.P_dissipation, rtol=1e-12)
    assert np.all(np.asarray(ss.V_error) < 1e-8 * np.abs(np.asarray(ss.V)))
    mu = np.sort(np.abs(np.asarray(ss.multipliers)), axis=1)
    assert np.all(mu[:, :2] < 1) and np.allclose(mu[:, 2], 1, atol=1e-6)


@pytest.mark.parametrize("cone", [math.pi / 2, 1.0])
def test_simulation_from_rest_settles_on_the_equilibrium(cone):
    # a rotating and a conical field; omega 0.0145 is 0.6 of this design's step-out frequency
    # in the rotating field (0.02416: test_step_out_is_the_edge_of_synchrony)
    h = js.Helix(1.0, 3.0, 2.5, 3.0, cargo=0.5, moment=(1.0, 0.3, 0.2))
    f = js.RotatingField(1.0, 0.0145, cone=cone)
    ss = js.helix_steady_state(h, f)
    assert ss.regime_name() == "synchronous"
    T = 2 * math.pi / float(f.omega)
    K = 400
    t, x, Q, drift = js.helix_simulate(h, f, K * T, n_save=K + 1)
    V_sim = (x[-1, 2] - x[-51, 2]) / (50 * T)
    assert abs(float(V_sim) / float(ss.V) - 1) < 1e-8
    # at whole periods the turning frame is the lab frame: the orientation is the equilibrium
    assert np.max(np.abs(np.asarray(Q[-1]) - np.asarray(ss.orientation))) < 1e-8
    assert float(drift) < 1e-9
    orth = np.max(np.abs(np.einsum("nji,njk->nik", Q, Q) - np.eye(3)))
    assert orth < 1e-12


@pytest.mark.slow
def test_simulation_from_rest_has_the_slip_orbit_mean(oblique):
    h, so = oblique
    f = js.RotatingField(1.0, 1.5 * so)
    ss = js.helix_steady_state(h, f)
    T = 2 * math.pi / float(f.omega)
    K, per = 1500, 16
    t, x, _, _ = js.helix_simulate(h, f, K * T, n_save=K * per + 1, max_steps=4_000_000)
    t, z = np.asarray(t), np.asarray(x[:, 2])
    sl = slice(500 * per, None)
    u = (t[sl] - t[sl][0]) / (t[-1] - t[sl][0])
    inside = (u > 0) & (u < 1)
    uu = np.where(inside, u, 0.5)
    w = np.where(inside, np.exp(-1 / (uu * (1 - uu))), 0.0)
    dw = np.where(inside, w * (1 - 2 * uu) / (uu * (1 - uu)) ** 2, 0.0) / (t[-1] - t[sl][0])
    V_sim = -np.trapezoid(dw * z[sl], t[sl]) / np.trapezoid(w, t[sl])  # smooth-window mean
    assert abs(V_sim / float(ss.V) - 1) < 1e-4


@pytest.mark.slow
def test_step_out_gradient_matches_central_difference(oblique):
    h, _ = oblique
    f = js.RotatingField(1.0, 1e-3)
    g = jax.grad(lambda hh: js.helix_step_out(hh, f).omega)(h)
    for name in ("radius", "pitch", "turns", "cargo"):
        e = 1e-5 * float(getattr(h, name))
        hp = eqx.tree_at(lambda x: getattr(x, name), h, getattr(h, name) + e)
        hm = eqx.tree_at(lambda x: getattr(x, name), h, getattr(h, name) - e)
        fd = (float(js.helix_step_out(hp, f).omega) - float(js.helix_step_out(hm, f).omega)) / (2 * e)
        assert abs(float(getattr(g, name)) - fd) <= 1e-6 * abs(fd) + 1e-14, name


@pytest.mark.slow
def test_synchronous_derivatives_are_exact(oblique):
    h, so = oblique
    f = js.RotatingField(1.0, 0.5 * so)

    def V(p):
        hh = eqx.tree_at(lambda x: (x.pitch, x.turns), h, (p[0], p[1]))
        return js.helix_steady_state(hh, f, asynchronous=False).V

    p0 = jnp.array([3.0, 2.5])
    g = np.asarray(jax.grad(V)(p0))
    Hs = np.asarray(jax.hessian(V)(p0))
    steps = np.array([1e-2, 5e-3, 2.5e-3])
    dV = jax.grad(V)
    for i in range(2):
        # central differences of V and of its exact gradient: their errors against the
        # exact gradient and Hessian fall as e^2 (fitted order 2 +- 0.2)
        eg, eh = [], []
        for e in steps:
            d = jnp.zeros(2).at[i].set(e)
            eg.append(abs(float((V(p0 + d) - V(p0 - d)) / (2 * e)) - g[i]))
            fd2 = (np.asarray(dV(p0 + d)) - np.asarray(dV(p0 - d))) / (2 * e)
            eh.append(np.max(np.abs(fd2 - Hs[i])))
        for err, ref in ((eg, abs(g[i])), (eh, np.max(np.abs(Hs[i])))):
            order = np.polyfit(np.log(steps), np.log(err), 1)[0]
            assert 1.8 < order < 2.2 and err[-1] < 1e-3 * ref, (err, order)
    np.testing.assert_allclose(Hs, Hs.T, rtol=1e-10)


def test_two_stable_branches_and_an_unstable_equilibrium():
    h = js.Helix(1.0, 3.0, 2.0, 3.0, cargo=1.0, moment=(1.0, 0.0, 0.0))
    f = js.RotatingField(1.0, 0.0087)
    fwd = js.helix_steady_state(h, f)
    flip = np.asarray(expso3(jnp.array([math.pi, 0.0, 0.0])))
    rev = js.helix_steady_state(h, f, start=flip @ np.asarray(H.rot_z(math.pi / 2)))
    bad = js.helix_steady_state(h, f, start=flip @ np.asarray(H.rot_z(math.pi)),
                                asynchronous=False)
    assert fwd.regime_name() == rev.regime_name() == "synchronous"
    assert float(fwd.orientation[2, 2]) > 0.99 and float(rev.orientation[2, 2]) < -0.99
    assert abs(float(fwd.V) / float(rev.V) - 1) > 1e-5  # the cargo leads or trails
    assert float(bad.residual) < 1e-12 and not bool(bad.stable)
    assert bad.status_name() == "unstable" and not bool(bad.synchronous)
    with pytest.raises(RuntimeError, match=r"helix steady state: 1 of 1 designs failed; the "
                       r"first, design 0: unstable: .*pass throw=False"):
        js.helix_steady_state(h, f, start=flip @ np.asarray(H.rot_z(math.pi)),
                              asynchronous=False, throw=True)


@pytest.mark.slow
def test_batch_equals_single_and_traced_path(oblique):
    h, so = oblique
    omega = jnp.array([0.5 * so, 1.3 * so])
    batch = js.helix_steady_state(h, js.RotatingField(1.0, omega))
    traced = jax.jit(lambda om: js.helix_steady_state(h, js.RotatingField(1.0, om)).V)(omega)
    for i in range(2):
        one = js.helix_steady_state(h, js.RotatingField(1.0, omega[i]))
        assert one.regime_name() == batch.regime_name()[i]
        np.testing.assert_allclose(batch.V[i], one.V, rtol=1e-12)
        np.testing.assert_allclose(traced[i], one.V, rtol=1e-12)


def test_steady_state_dispatches_a_helix():
    h = js.Helix(1.0, 3.0, 2.5, 3.0, cargo=0.5, moment=(1.0, 0.3, 0.2))
    f = js.RotatingField(1.0, 0.0145)
    ss = js.steady_state(h, field=f)
    assert isinstance(ss, js.HelixState)
    assert float(ss.V) == float(js.helix_steady_state(h, f).V)
    with pytest.raises(ValueError, match="field"):
        js.steady_state(h)
    with pytest.raises(ValueError, match="field"):
        js.steady_state(js.Swimmer.nondimensional("i", 0.5, 10.0, 2.0, 3.0, 0.4), field=f)


def test_traced_invalid_input_is_invalid():
    radius = jnp.array([1.0, -1.0])
    fn = jax.jit(jax.vmap(lambda r: js.helix_steady_state(
        js.Helix(r, 3.0, 2.0, 3.0), js.RotatingField(1.0, 0.01), asynchronous=False).status))
    assert [js.RESULTS.name(s) for s in fn(radius)] == ["converged", "invalid"]


@pytest.mark.parametrize("build,name", [
    (lambda: js.Helix(1.0, 3.0, 2.0, 3.0, moment=(0.0, 0.0, 0.0)), "moment"),
    (lambda: js.Helix(1.0, 3.0, 2.0, 3.0, moment=(1.0, float("nan"), 0.0)), "moment"),
    (lambda: js.Helix(1.0, 3.0, 2.0, 3.0, moment=(1.0, 0.0)), "moment"),
    (lambda: js.Helix(1.0, 3.0, -2.0, 3.0), "turns"),
    (lambda: js.Helix(-1.0, 3.0, 2.0, 3.0), "radius"),
    (lambda: js.Helix(1.0, 0.0, 2.0, 3.0), "pitch"),
    (lambda: js.Helix(1.0, 3.0, 2.0, 3.0, cargo=-0.1), "cargo"),
    (lambda: js.RotatingField(1.0, 0.01, cone=3.5), "cone"),
    (lambda: js.RotatingField(1.0, 0.0), "omega"),
    (lambda: js.RotatingField(0.0, 0.1), "B0"),
    (lambda: js.helix_steady_state(js.Helix(1.0, 3.0, jnp.ones(3), 3.0),
                                   js.RotatingField(1.0, jnp.ones(2))), "broadcast"),
    (lambda: js.helix_steady_state(js.Helix(1.0, 3.0, 2.0, 3.0), js.RotatingField(1.0, 0.1),
                                   start="sideways"), "start"),
])
def test_bad_input_names_the_parameter(build, name):
    with pytest.raises(ValueError, match=name):
        build()


@pytest.mark.slow
def test_cli_helix_json(capsys):
    from jaxswim._cli import main

    rc = main(["--no-cache", "helix", "--radius", "1", "--pitch", "3", "--turns", "2.5",
               "--gamma", "3", "--cargo", "0.5", "--moment", "1,0.3,0.2", "--B0", "1",
               "--omega", "0.012", "--step-out", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    for k in ("radius", "pitch", "turns", "gamma", "cargo", "moment", "B0", "omega", "cone",
              "mu", "V", "velocity", "P", "eta", "regime", "status", "step_out_omega"):
        assert k in out, k
    assert out["regime"] == "synchronous" and out["status"] == "converged"
    assert 0.012 < out["step_out_omega"] < 0.05
    h = js.Helix(1.0, 3.0, 2.5, 3.0, cargo=0.5, moment=(1.0, 0.3, 0.2))
    assert out["V"] == pytest.approx(float(js.helix_steady_state(
        h, js.RotatingField(1.0, 0.012)).V), rel=1e-12)


@pytest.mark.parametrize("argv", [["--moment", "0,0,0"], ["--moment", "1,2"],
                                  ["--turns", "-1"], ["--cone", "4"], ["--omega", "0"]])
def test_cli_helix_bad_input_exits_2(argv, capsys):
    from jaxswim._cli import main

    base = {"--radius": "1", "--pitch": "3", "--turns": "2", "--gamma": "3",
            "--moment": "1,0,0", "--B0": "1", "--omega": "0.01"}
    base.update(dict(zip(argv[::2], argv[1::2])))
    rc = main(["--no-cache", "helix", *[s for kv in base.items() for s in kv]])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("jaxswim: error:")


@pytest.mark.slow
def test_design_by_gradients_is_a_maximum():
    # the cargo-towing helix fastest at step-out (cargo radius = helix radius): the optimum
    # is a maximum of a direct evaluation of the step-out speed in each free parameter
    from jaxswim._helix_design import optimize_helix

    h = js.Helix(1.0, 2 * math.pi, 2.0, 3.0, cargo=1.0, moment=(1.0, 0.0, 0.0))
    f = js.RotatingField(1.0, 1e-3)
    res = optimize_helix(h, f, free=("pitch", "turns"))
    assert res.converged and res.at_bound == []
    best = float(js.helix_step_out(res.helix, f).V)
    assert best == pytest.approx(res.value, rel=1e-12)
    for name in ("pitch", "turns"):
        for s in (0.98, 1.02):
            other = eqx.tree_at(lambda x: getattr(x, name), res.helix,
                                getattr(res.helix, name) * s)
            assert float(js.helix_step_out(other, f).V) < best
    # about one turn (Walker et al. 2015), a helix angle near 45 degrees
    assert 0.8 < res.design["turns"] < 1.6
    angle = math.degrees(math.atan(res.design["pitch"] / (2 * math.pi)))
    assert 35 < angle < 55


@pytest.mark.slow
def test_cli_optimize_helix(capsys):
    from jaxswim._cli import main

    rc = main(["--no-cache", "optimize", "--helix", "--free", "turns", "--fix", "pitch=6",
               "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["status"] == "converged" and out["design"]["pitch"] == 6.0
    assert out["free"] == ["turns"] and out["omega"] > 0 and out["V"] > 0


@pytest.mark.slow
def test_the_reversed_branch_has_its_own_fold():
    # the forward- and reversed-axis branches of a helix with a cargo: each fold is found
    # from its own branch. (Measured: the two folds' frequencies and speeds agree to round-off
    # for this design, while the branches' speeds below the fold differ: docs/theory/helix.md.)
    h = js.Helix(1.0, 3.0, 2.0, 3.0, cargo=1.0, moment=(1.0, 0.0, 0.0))
    f = js.RotatingField(1.0, 0.0087)
    flip = np.asarray(expso3(jnp.array([math.pi, 0.0, 0.0]))) @ np.asarray(H.rot_z(math.pi / 2))
    fwd = js.helix_step_out(h, f)
    rev = js.helix_step_out(h, f, start=flip)
    assert fwd.status_name() == rev.status_name() == "converged"
    assert float(fwd.orientation[2, 2]) > 0.99 and float(rev.orientation[2, 2]) < -0.99
    for s, sync in ((0.999, True), (1.001, False)):
        ss = js.helix_steady_state(h, js.RotatingField(1.0, s * float(fwd.omega)),
                                   asynchronous=False)
        assert bool(ss.synchronous) is sync
