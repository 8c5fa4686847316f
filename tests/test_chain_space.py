"""The chain in space under a rotating or conical field (jaxswim/_chain_space.py;
docs/theory/helix.md, "The chain under a conical field").

What it holds, against which oracle:
- a straight link is a helix of zero radius: the link's 6x6 resistance equals
  ``helix_resistance`` at radius 0 to round-off (but for the spin about the axis, where RFT
  gives none and the link has its stand-in);
- the spatial balance is covariant: rotating the state and the field rotates the twists
  (round-off), so the whole problem may be turned about the field's axis;
- a constant field (cone 0) does not swim: the chain stands along the field, V = 0;
- the field's power equals the dissipation at every equilibrium (1e-10);
- a time integration from rest (diffrax, in the lab frame) settles on the reported shape
  (1e-8) and speed (1e-8);
- derivatives in the design (implicit function) equal central differences (1e-6);
- the same design in two places of a batch gives the same number; the command line's
  single design equals the batch's (1e-10);
- V converges in N with a fitted order near 2 (slow);
- bad input: one clear error.
"""

from __future__ import annotations

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxswim as js
from jaxswim import _chain3d as C
from jaxswim._cli import main
from jaxswim._so3 import expso3, quat_to_matrix, rot_z

N = 4
#: the head-driven design of the tests (a magnetic head, a passive tail: Gao's kind)
SP, MN, DELTA, MH = 3.0, 0.0, 5.0, 4.0
#: parameters (sp, mh, omega, cone) of the four designs: two frequencies, two cone angles
#: and a constant field (cone 0)
DESIGNS = np.array([[SP, MH, 0.05, 0.8], [SP, MH, 0.1, 0.8], [SP, MH, 0.1, 1.2],
                    [SP, MH, 0.1, 0.0]])
FD_STEP = 1e-5


def chain(sp=SP, mn=MN, delta=DELTA, mh=MH, links=N):
    return js.Chain.filament(links, sp, mn, delta, mh=mh)


def _states(P):
    """The states of the designs ``P`` (B, 4) of (sp, mh, omega, cone): one batched call."""
    ch = jax.vmap(lambda row: chain(sp=row[0], mh=row[1]))(P)
    return js.steady_state_in_space(ch, js.RotatingField(1.0, P[:, 2], P[:, 3]),
                                    follow_unstable=False)


@jax.jit
def _program(P, T):
    """The states of the designs ``P`` and their derivatives along the rows of ``T``
    (designs are independent: row i of the tangent is design i's): every test of the
    relative equilibrium uses this one compiled program (8 designs at a time)."""
    return jax.jvp(_states, (P,), (T,))


@pytest.fixture(scope="module")
def batch():
    """The four designs, then design 1 four times with the tangents e_0..e_3: the states
    ``(4,)`` and the derivatives of design 1 ``(4,)`` in (sp, mh, omega, cone)."""
    p = np.concatenate([DESIGNS, np.tile(DESIGNS[1], (4, 1))])
    t = np.concatenate([np.zeros((4, 4)), np.eye(4)])
    state, tangent = _program(jnp.asarray(p), jnp.asarray(t))
    first = jax.tree_util.tree_map(lambda x: x[:4], state)
    return first, np.asarray(tangent.V[4:]), state


def test_balance_is_covariant_under_rotations():
    ch = chain(mn=2.0)
    rng = np.random.default_rng(3)
    Qs = jax.vmap(expso3)(jnp.asarray(rng.normal(size=(N + 1, 3))))
    B = jnp.asarray(rng.normal(size=3))
    R = expso3(jnp.asarray(rng.normal(size=3)))
    twists = jax.jit(C.twists3d)  # one compilation, not one per operation
    u = twists(ch, Qs, B)
    v = twists(ch, jnp.einsum("ij,njk->nik", R, Qs), R @ B)
    np.testing.assert_allclose(v.reshape(-1, 3), (u.reshape(-1, 3) @ R.T), rtol=0,
                               atol=1e-13 * float(jnp.max(jnp.abs(u))))


def test_every_design_converges_and_is_stable(batch):
    batch, _, both = batch
    assert np.all(np.asarray(both.status) == 0)
    assert batch.status_name() == ["converged"] * 4
    assert np.all(np.asarray(batch.residual) <= 1e-12)
    assert np.all(np.real(np.asarray(batch.eigenvalues)) < 0)
    assert np.asarray(batch.eigenvalues).shape == (4, 3 * N + 2)


def test_a_constant_field_does_not_swim(batch):
    batch = batch[0]
    # cone 0: B along e_z at all times; the chain stands along it, at rest in the lab (its
    # bodies "spin" at -omega about their axes in the turning frame)
    assert abs(float(batch.V[3])) <= 1e-14
    axes = np.asarray(batch.orientations[3, :, :, 0])
    np.testing.assert_allclose(axes, np.tile([0.0, 0.0, 1.0], (N + 1, 1)), atol=1e-10)
    assert float(batch.spin[3]) == pytest.approx(-0.1, rel=1e-10)
    assert abs(float(batch.P[3])) <= 1e-14


def test_power_of_the_field_equals_dissipation(batch):
    batch = batch[0]
    P, Pd = np.asarray(batch.P)[:3], np.asarray(batch.P_dissipation)[:3]
    assert np.all(P > 0)
    np.testing.assert_allclose(P, Pd, rtol=1e-10)


def test_head_driven_tail_swims_head_first_faster_with_frequency(batch):
    batch = batch[0]
    V = np.asarray(batch.V)
    # the head leads (motion towards -x of the chain's own frame: the cargo end, along -z
    # here as the head axis tilts towards +z), and the speed grows with the frequency
    assert V[0] < 0 and V[1] < V[0]
    assert np.asarray(batch.radius)[1] > 0


def test_time_integration_from_rest_settles_on_the_equilibrium(batch):
    batch = batch[0]
    field = js.RotatingField(1.0, 0.1, 0.8)
    T = 2 * math.pi / 0.1
    ts = jnp.array([9 * T, 10 * T])
    _, ys = js.simulate_in_space(chain(), 10 * T, field=field, ts=ts, rtol=1e-10,
                                 atol=1e-12)
    Qs = jax.vmap(quat_to_matrix)(ys[-1, 3:].reshape(N + 1, 4))
    axes = jnp.einsum("ij,njk->nik", rot_z(-0.1 * ts[-1]), Qs)[:, :, 0]
    np.testing.assert_allclose(np.asarray(axes), np.asarray(batch.orientations[1, :, :, 0]),
                               atol=1e-8)
    V = float((ys[1, 2] - ys[0, 2]) / T)
    assert V == pytest.approx(float(batch.V[1]), rel=1e-8)


def test_derivatives_equal_central_differences(batch):
    first, exact, both = batch
    p = DESIGNS[1]
    h = FD_STEP * p
    steps = np.concatenate([p + np.diag(h), p - np.diag(h)])
    state, _ = _program(jnp.asarray(steps), jnp.zeros((8, 4)))
    assert np.all(np.asarray(state.status) == 0)
    V = np.asarray(state.V)
    fd = (V[:4] - V[4:]) / (2 * h)
    np.testing.assert_allclose(exact, fd, rtol=1e-6)
    # the same design in either half of the batch: the same number
    assert np.all(np.asarray(both.V[4:]) == float(first.V[1]))


def test_bad_input_is_refused():
    field = js.RotatingField(1.0, 0.1, 0.8)
    with pytest.raises(ValueError, match="field must be a jaxswim.RotatingField"):
        js.steady_state_in_space(chain(), 0.8)
    with pytest.raises(ValueError, match="RFT drag only"):
        js.steady_state_in_space(js.Chain.filament(N, SP, MN, DELTA, mh=MH).replace(
            hydrodynamics="beads"), field)
    with pytest.raises(ValueError, match="start must be"):
        js.steady_state_in_space(chain(), field, start=np.eye(3))
    with pytest.raises(ValueError, match="twist must be positive"):
        js.steady_state_in_space(chain(), field, twist=-1.0)
    with pytest.raises(ValueError, match="cone"):
        js.RotatingField(1.0, 0.1, 4.0)


def test_cli_conical(capsys, batch):
    args = ["--no-cache", "conical", "--links", str(N), "--sp", str(SP), "--mn", str(MN),
            "--delta", str(DELTA), "--mh", str(MH), "--cone", "0.8", "--omega", "0.1"]
    assert main(args + ["--json", "--shape"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "converged" and out["regime"] == "synchronous"
    assert out["V"] == pytest.approx(float(batch[0].V[1]), rel=1e-10)
    assert out["velocity"] == [0.0, 0.0, out["V"]]
    assert np.asarray(out["joints"]).shape == (N + 1, 3)
    assert out["P"] == pytest.approx(out["P_dissipation"], rel=1e-10)
    for bad, what in ((["--cone", "4"], "--cone must be within [0, pi]"),
                      (["--omega", "0"], "--omega must be positive"),
                      (["--mh", "1", "--delta", "inf"], "a magnetic head needs a cargo")):
        assert main(args + bad) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and what in err, err


#: Gao's swimmer with 4 links under a field rotating in the plane (cone pi/2): the planar
#: state reached from rest is unstable; the tail leaves the plane and swims
GAO_PLANAR = ["--links", "4", "--sp", "3", "--mn", "0", "--delta", "9.28", "--mh",
              str(1.7526 * 81), "--cone", str(math.pi / 2), "--omega", "1"]


def test_an_unstable_equilibrium_is_left_along_its_unstable_mode(capsys):
    assert main(["--no-cache", "conical", *GAO_PLANAR, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "converged" and out["followed"] and out["stable"]
    # the planar state has V = 0 by symmetry: a speed says the tail left the plane
    assert abs(out["V"]) > 1e-3
    assert out["P"] == pytest.approx(out["P_dissipation"], rel=1e-10)


@pytest.mark.slow
def test_the_followed_state_is_the_attractor_from_a_tilted_rest():
    # from rest tilted by 1e-3 rad out of the plane, the lab-frame motion settles on the
    # followed state or its mirror image (-V): |V| agrees
    ch = js.Chain.filament(4, 3.0, 0.0, 9.28, mh=1.7526 * 81)
    field = js.RotatingField(1.0, 1.0, math.pi / 2)
    ss = js.steady_state_in_space(ch, field)
    assert bool(ss.followed) and ss.status_name() == "converged"
    y0 = C._perturbed_start(C.planar_state(ch, jnp.zeros(7)),
                            jnp.tile(jnp.array([1e-3, 0.0, 0.0]), 5), 4)
    T = 2 * math.pi
    ts = jnp.array([59 * T, 60 * T])
    _, ys = js.simulate_in_space(ch, 60 * T, field=field, y0=y0, ts=ts, rtol=1e-10,
                                 atol=1e-12)
    V = float((ys[1, 2] - ys[0, 2]) / T)
    assert abs(V) == pytest.approx(abs(float(ss.V)), rel=1e-8)


@pytest.mark.slow
def test_speed_converges_in_the_number_of_links():
    field = js.RotatingField(1.0, 0.1, 0.8)
    ns = np.array([4, 8, 16, 32])
    V = np.array([float(js.steady_state_in_space(chain(links=int(n)), field, throw=True).V)
                  for n in ns])
    err = np.abs(V[:-1] - V[-1])
    order = -np.polyfit(np.log(ns[:-1]), np.log(err), 1)[0]
    assert 1.5 <= order <= 2.6, (V, order)


def test_a_straight_link_is_a_helix_of_zero_radius():
    import equinox as eqx

    from jaxswim._helix import helix_resistance

    pitch, turns, gamma = 1.5, 2.0, 3.0
    hx = eqx.tree_at(lambda h: h.radius, js.Helix(1.0, pitch, turns, gamma,
                                                   moment=(1.0, 0.0, 0.0)), jnp.asarray(0.0))
    R = np.asarray(helix_resistance(hx))
    # one link of length P n along the helix's axis (body x turned onto e_z), no cargo
    ch = js.Chain(r=0.0, l=[pitch * turns], k=[1.0], h=[1.0], h_head=0.0, gamma=gamma,
                  mu=1.0, B0=1.0, omega=1.0, epsilon=0.0)
    Q = jnp.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    Qs = jnp.stack([Q, Q])

    def wrench(uw):
        m = C._motion3d(ch, Qs, jnp.concatenate([uw[:3], uw[3:], uw[3:]]), jnp.zeros(3), 1.0)
        f = m["f"][0]
        return jnp.concatenate([f, m["M"][0] + jnp.cross(m["centre"][0], f)])

    L = -np.asarray(jax.jacfwd(wrench)(jnp.zeros(6)))
    keep = np.ones((6, 6), bool)
    keep[5, :] = keep[:, 5] = False  # spin about the axis: RFT gives none, the link a stand-in
    np.testing.assert_allclose(L[keep], R[keep], rtol=0, atol=1e-13 * np.abs(R).max())
    assert abs(R[5, 5]) <= 1e-13 * np.abs(R).max()
