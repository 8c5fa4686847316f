"""The chain in space over a wall (jaxswim/_chain3d.py's wall drag, jaxswim/_wall_space.py;
docs/theory/wall.md, "The chain in space over the wall").

Oracles: the planar engine over the wall is its exact restriction for a tail without cargo
(round-off); the cargo's resistance is the inverse of the Rotne-Prager-Blake self-mobility
of jaxswim/_wall.py (itself Swan & Brady's, tests/test_wall.py); an infinite wall is the bulk
exactly and a far one tends to it at the fitted rate 1; the drift-subtracted orbit against a
time integration of the model (slow); a zero of the drift is an exact periodic orbit (slow);
every rule broken with one line.
"""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxswim as js
from jaxswim import _chain3d as C
from jaxswim._chain import as_chain
from jaxswim._cli import main
from jaxswim._dynamics import drive, rates
from jaxswim._so3 import quat_of_vector, quat_to_matrix


def _random_state(N, rng, spread=0.6):
    """Orientations (N + 1, 3, 3) of bodies turned out of the plane at random."""
    d = rng.normal(size=(N + 1, 3)) * spread
    return jax.vmap(lambda v: quat_to_matrix(quat_of_vector(jnp.asarray(v))))(d)


@jax.jit
def _twists(ch, Qs, B, z0):
    return C.twists3d(ch, Qs, B, z0=z0)


def test_planar_engine_over_the_wall_is_the_exact_restriction_without_cargo():
    ch = as_chain(js.Chain.filament(8, 3.0, 2.0, float("inf"), epsilon=0.6, wall=0.3))
    N = ch.l.shape[0]
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = jnp.asarray(rng.normal(size=N + 3) * 0.7)
        t = float(rng.uniform(0, 10))
        qd = rates(ch, q, drive(ch, ch.omega * t))
        y = C.planar_state(ch, q)
        Qs = jax.vmap(quat_to_matrix)(y[3:].reshape(N + 1, 4))
        u = _twists(ch, Qs, C.field_in_space(ch, t), 0.0)
        W = u[3:].reshape(N + 1, 3)
        beta_dot = jnp.concatenate([qd[2:3], qd[2] + jnp.cumsum(qd[3:])])
        scale = float(jnp.max(jnp.abs(qd)))
        assert float(jnp.max(jnp.abs(u[:2] - qd[:2]))) <= 1e-12 * scale
        assert float(jnp.max(jnp.abs(W[:, 2] - beta_dot))) <= 1e-11 * scale
        assert float(jnp.max(jnp.abs(W[:, :2]))) == 0.0 and float(u[2]) == 0.0


def test_the_cargo_rolls_out_of_the_plane_over_a_wall():
    # with a cargo the planar state is not invariant over the wall: Swan & Brady's coupling
    # turns the cargo about an in-plane axis (the planar engines hold it; the chain in
    # space is free)
    ch = as_chain(js.Chain.filament(4, 3.0, 2.0, 10.0, epsilon=0.6, wall=0.3))
    N = ch.l.shape[0]
    y = C.planar_state(ch, jnp.asarray([0.0, 0.0, 0.3, 0.5, -0.4, 0.2, 0.1]))
    Qs = jax.vmap(quat_to_matrix)(y[3:].reshape(N + 1, 4))
    u = _twists(ch, Qs, C.field_in_space(ch, 0.7), 0.0)
    assert float(jnp.max(jnp.abs(u[3:].reshape(N + 1, 3)[:, :2]))) > 1e-4


@pytest.mark.slow  # 46 s on CI: the Blake mobility's derivatives (tests/test_wall.py's rpb)
def test_cargo_resistance_is_the_inverse_rotne_prager_blake_self_mobility():
    from jaxswim._wall import wall_grand_mobility

    ch = as_chain(js.Chain.filament(3, 3.0, 2.0, 10.0, wall=0.25))
    N = ch.l.shape[0]
    r, mu = float(ch.r), float(ch.mu)
    rng = np.random.default_rng(5)
    Qs = _random_state(N, rng)
    r_c = -r * Qs[0, :, 0]
    h_c = 0.25 + float(r_c[2])
    M = np.asarray(wall_grand_mobility(np.array([[0.0, 0.0, h_c]]), np.array([r]), mu))
    Wr = rng.normal(size=(N + 1, 3))
    v_c = rng.normal(size=3)
    fn = jax.jit(lambda c, Q, W, v: C._wall_drag(c, Q[1:, :, 0], jnp.zeros((N, 3)),
                                                 jnp.zeros((N, 3)), W, -r * Q[0, :, 0], v,
                                                 0.0)[3:])
    f_c, M_c = fn(ch, Qs, jnp.asarray(Wr), jnp.asarray(v_c))
    # the mobility maps the drag's negative back to the motion
    back = M @ -np.concatenate([np.asarray(f_c), np.asarray(M_c)])
    np.testing.assert_allclose(back, np.concatenate([v_c, Wr[0]]), rtol=0, atol=1e-12)


def test_infinite_wall_is_the_bulk_and_a_far_one_tends_to_it_at_rate_one():
    base = as_chain(js.Chain.filament(3, 3.0, 2.0, 10.0, epsilon=0.6))
    N = base.l.shape[0]
    Qs = _random_state(N, np.random.default_rng(11))
    B = C.field_in_space(base, 0.4)
    bulk = np.asarray(_twists(base, Qs, B, 0.0))
    inf = np.asarray(_twists(base.replace(wall=float("inf")), Qs, B, 0.0))
    np.testing.assert_allclose(inf, bulk, rtol=0, atol=1e-13 * np.max(np.abs(bulk)))  # round-off: quadrature
    hs = np.geomspace(1e2, 1e4, 5)
    err = [float(np.max(np.abs(np.asarray(_twists(base.replace(wall=float(h)), Qs, B, 0.0))
                               - bulk))) for h in hs]
    order = -np.polyfit(np.log(hs), np.log(err), 1)[0]
    assert order == pytest.approx(1.0, abs=0.02)
    # the same shift of the height through z0 as through the wall
    a = np.asarray(_twists(base.replace(wall=0.5), Qs, B, 0.2))
    b = np.asarray(_twists(base.replace(wall=0.7), Qs, B, 0.0))
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-13 * np.max(np.abs(b)))


@pytest.mark.parametrize("kwargs, message", [
    (dict(heights=[]), "heights must be a 1-D array of at least one height"),
    (dict(heights=[[0.5]]), "heights must be a 1-D array"),
    (dict(heights=[0.5, np.nan]), "heights must be finite"),
    (dict(heights=[0.5, 0.05]), "wall must be above r"),
    (dict(heights=[0.5], settle=-1), "settle must be a non-negative integer"),
    (dict(heights=[0.5], rtol=0.0), "rtol must be a positive finite number"),
])
def test_wall_drift_refuses_bad_input(kwargs, message):
    ch = js.Chain.filament(3, 3.0, 2.0, 10.0)
    with pytest.raises(ValueError, match=message):
        js.wall_drift_in_space(ch, **kwargs)


def test_functions_without_a_wall_refuse_one():
    ch = js.Chain.filament(3, 3.0, 2.0, 10.0, wall=0.5)
    with pytest.raises(ValueError, match="has no wall yet"):
        js.optimize_drive_in_space(ch, 1)
    with pytest.raises(ValueError, match="has no wall yet"):
        js.stability_in_space(ch)


@pytest.mark.parametrize("argv, message", [
    (["--heights", "0.5,x"], "--heights"),
    (["--heights", "0.5,0.01"], "wall must be above"),
    (["--heights", "0.5", "--drive", "square"], "--drive"),
])
def test_cli_near_wall_bad_input(capsys, argv, message):
    assert main(["near-wall", "--links", "3", "--sp", "3", "--mn", "2", "--delta", "10"]
                + argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


# ---------------------------------------------------------------- slow: orbits over a wall

CIRCULAR = dict(c=[1.0, 0.0, 0.0], a=[[0.0, 1.0, 0.0]], b=[[0.0, 0.0, -1.0]])


@pytest.mark.slow
@pytest.mark.full_optimisation
def test_drift_subtracted_orbit_against_time_integration():
    drive_ = js.SpaceDrive(**CIRCULAR)
    ch = js.Chain.filament(4, 3.0, 2.0, 10.0, epsilon=1.0, wall=0.2)
    o = js.periodic_orbit_in_space(ch, drive_)
    assert float(o.velocity[2]) < 0  # attracted
    T = 2 * np.pi
    n = 10
    _, ys = js.simulate_in_space(ch, n * T, field=drive_, y0=o.state,
                                 ts=jnp.arange(n + 1) * T)
    per = np.diff(np.asarray(ys[:, :3]), axis=0) / T
    vel = np.asarray(o.velocity)
    # parallel to the wall, in the first period: the mean velocity to 1e-4 of the speed
    # (measured 7.7e-5: the orbit sees heights up to |V_z| T higher; later periods move
    # on with the height, dV/dh ~ 3e-3)
    assert np.max(np.abs(per[0, :2] - vel[:2])) <= 1e-4 * float(o.V)
    # the drift: within 1% (the drift itself moves the heights the stroke sees, an effect
    # of relative size T |dv_z/dh| that the height-periodic orbit leaves out; measured
    # 0.89% in the first period, 0.43% in the tenth: docs/theory/wall.md)
    np.testing.assert_allclose(per[:, 2], vel[2], rtol=1e-2)


@pytest.mark.slow
@pytest.mark.full_optimisation
def test_zero_of_the_drift_is_an_exact_periodic_orbit_and_repels():
    # the circular drive with its bias tilted up by 1e-3 rad: far from the wall it swims
    # away, near it the wall's attraction wins; the height between repels
    tilted = js.SpaceDrive(c=[1.0, 0.0, 1e-3], a=CIRCULAR["a"], b=CIRCULAR["b"])
    ch = js.Chain.filament(4, 3.0, 2.0, 10.0, epsilon=1.0)
    r = js.wall_drift_in_space(ch, tilted, heights=[0.5, 0.2])
    assert r.drift[0] > 0 > r.drift[1]
    assert r.verdict == "repelled from a height" and len(r.zeros) == 1
    z = r.zeros[0]
    assert 0.2 < z["height"] < 0.5 and z["slope"] > 0 and not z["stable"]
    assert abs(z["drift"]) <= 1e-12 * z["V"]
    # an exact periodic orbit of the model: a time integration from it returns to its
    # height after one period
    T = 2 * np.pi
    _, ys = js.simulate_in_space(ch.replace(wall=z["height"]), T, field=tilted,
                                 y0=z["state"], rtol=1e-12, atol=1e-14)
    assert abs(float(ys[-1, 2])) <= 1e-9 * z["V"] * T
    json.dumps(r.to_dict())


@pytest.mark.slow
@pytest.mark.full_optimisation
def test_wall_drift_tends_to_the_bulk(capsys):
    drive_ = js.SpaceDrive(**CIRCULAR)
    ch = js.Chain.filament(3, 3.0, 2.0, 10.0, epsilon=1.0)
    bulk = js.periodic_orbit_in_space(ch, drive_)
    hs = np.array([16.0, 8.0, 4.0, 2.0])
    r = js.wall_drift_in_space(ch, drive_, heights=hs)
    assert r.verdict == "attracted" and np.all(r.status == 0)
    order = -np.polyfit(np.log(hs), np.log(np.abs(r.V - float(bulk.V))), 1)[0]
    assert order == pytest.approx(1.0, abs=0.05)
    # the drift vanishes faster than the speed's correction
    assert np.all(np.diff(np.log(np.abs(r.drift))) > np.diff(np.log(np.abs(r.V - float(
        bulk.V)))))
    # the command line: the same numbers
    main(["near-wall", "--links", "3", "--sp", "3", "--mn", "2", "--delta", "10",
          "--drive", "circular-reversed", "--heights", "16,8,4,2", "--json"])
    out = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(out["V"], r.V, rtol=1e-9)
    np.testing.assert_allclose(out["drift"], r.drift, rtol=0, atol=1e-12 * float(bulk.V))
    assert out["verdict"] == "attracted"
