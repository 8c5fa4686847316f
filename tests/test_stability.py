"""Orbit stability: Floquet multipliers of the periodic orbit, an unstable orbit never
reported as converged, and the attractor a simulation from rest converges to."""

from __future__ import annotations

import json
import math

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxswim as js
from jaxswim import _simulate as _sim
from jaxswim._cli import main

FIG2A = (0.5, 10.0, 2.0)


#: the transient's tolerances: an attracting orbit forgets the errors made on the way to it
#: (they decay with the transient itself, like |mu|^k), so only the last period, at the
#: default rtol 1e-10, sets the accuracy of the mean speed
TRANSIENT = diffrax.PIDController(rtol=1e-8, atol=1e-10)


def rest_simulation_speed(sw, periods=60):
    """Mean speed over period ``periods`` of a plain diffrax simulation from rest: the first
    ``periods - 1`` by Tsit5 at rtol 1e-8 (these one-link swimmers are not stiff: Kvaerno5
    took 402906 steps, 222638 rejected, for the 182 periods Tsit5 does in 23483), the last by
    the default Kvaerno5 at rtol 1e-10 (at the default design and epsilon 3, an earlier
    all-1e-10 version of this simulation differed from the attractor by 2.0e-4, 5.7e-6,
    1.6e-7, 2.8e-8 relative after 35, 45, 55, 60 periods: transients decay like 0.70^k)."""
    T = 2 * math.pi / float(sw.omega)
    t1 = (periods - 1) * T
    tr = js.simulate(sw, t1, solver=diffrax.Tsit5(), stepsize_controller=TRANSIENT,
                     max_steps=2_000_000)
    last = js.simulate(sw, periods * T, t0=t1, q0=tr.q[-1], max_steps=2_000_000)
    return float(last.q[-1, 0] - last.q[0, 0]) / T


def test_collocation_multipliers_equal_shooting_monodromy():
    sw = js.Swimmer.nondimensional("i", *FIG2A, 3.0, 0.4)
    col = js.steady_state(sw, stability=True)
    sh = js.shooting_steady_state(sw)
    a = np.sort(np.abs(np.asarray(col.floquet)))
    b = np.sort(np.abs(np.asarray(sh.floquet)))
    np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-9)
    assert bool(col.stable) and bool(sh.stable) and a[-1] < 1
    assert js.steady_state(sw).floquet is None  # only on request


@pytest.mark.slow
def test_unstable_orbit_is_flagged_and_the_attractor_reported(capsys):
    sw = js.Swimmer.nondimensional("i", *FIG2A, 3.0, 3.0)
    sym = js.steady_state(sw, stability=True, throw=False)
    assert sym.status_name() == "unstable" and not bool(sym.stable)
    assert np.max(np.abs(np.asarray(sym.floquet))) > 1 and "unstable" in sym.reason()
    with pytest.raises(Exception, match="unstable"):
        js.steady_state(sw, stability=True)
    att = js.attracting_steady_state(sw)
    assert att.status_name() == "converged" and bool(att.stable)
    assert att.method == "collocation(n=60, full period) from rest (30 periods)"
    assert float(sym.V) * float(att.V) < 0  # it even swims the other way
    rc = main(["simulate", "--epsilon", "3", "--json"])
    out, err = capsys.readouterr()
    assert rc == 0
    res = json.loads(out)
    assert res["V"] == pytest.approx(float(att.V), rel=1e-10) and res["stable"] is True
    assert res["unstable_orbit"]["stable"] is False and res["unstable_orbit"]["floquet_radius"] > 1
    assert "unstable" in err
    # gradients belong to the orbit reported, or are refused with the reason
    assert main(["simulate", "--epsilon", "3", "--grad", "--json"]) == 0
    out, err = capsys.readouterr()
    res = json.loads(out)
    assert res["grad"] is None and "unstable orbit" in res["grad_reason"]
    assert "--grad refused" in err


def test_the_attractor_from_rest_by_the_full_period_collocation():
    """The transient from rest and Newton on the full-period collocation (no symmetry
    imposed): where the symmetric orbit is the attractor (epsilon 0.4) it finds that orbit;
    where it is unstable (epsilon 3) it finds the stable orbit that breaks the symmetry."""
    config = js.Collocation(n=60)  # one full-period program for both amplitudes
    sw = js.Swimmer.nondimensional("i", *FIG2A, 3.0, 0.4)
    # throw=False at both amplitudes: throw is static, so both calls share one program
    sym = js.steady_state(sw, config, stability=True, throw=False)
    rest = _sim.collocation_from_rest(sw, 30, config)
    assert sym.status_name() == "converged" and bool(sym.stable)
    assert rest.status_name() == "converged" and bool(rest.stable)
    assert rest.method == "collocation(n=60, full period) from rest (30 periods)"
    for k in ("V", "P"):
        assert getattr(rest, k) == pytest.approx(float(getattr(sym, k)), rel=1e-10), k
    sw = js.Swimmer.nondimensional("i", *FIG2A, 3.0, 3.0)
    sym = js.steady_state(sw, config, stability=True, throw=False)
    rest = _sim.collocation_from_rest(sw, 30, config)
    assert sym.status_name() == "unstable" and rest.status_name() == "converged"
    assert bool(rest.stable) and float(np.max(np.abs(np.asarray(rest.floquet)))) < 0.75
    assert float(rest.V) * float(sym.V) < 0  # the symmetry is broken: it swims the other way


def test_stiffness_bounds_an_explicit_solver_and_picks_the_transient_solver():
    """``stiffness`` is ``max |eig(df/da)| T`` at rest (a central-difference Jacobian of the
    public ``angle_rates`` gives the same); on a stiff 4-link filament (Sp 1, s = 6.1e4) Tsit5
    takes about s / 3.5 steps per period whatever the tolerance (measured: 17291 and 17293
    accepted steps a period at rtol 1e-3 and 1e-6, s / 3.3 = 18421), so a quarter period is
    stability-bound; the default solver of the one-link swimmer is explicit (Kvaerno5 after
    it for a transient), of a 12-link filament implicit."""
    ch = js.Chain.filament(4, 1.0, 2.0, 10.0, epsilon=0.8)
    s = _sim.stiffness(ch)
    T = 2 * math.pi / float(ch.omega)
    a0, h = np.zeros(ch.links + 1), 1e-6
    psi0 = _sim.psi(ch, 0.0)  # the drive at t = 0
    f = jax.jit(jax.vmap(lambda a: js.angle_rates(ch, a, psi0)))
    E = h * np.eye(a0.size)
    J = (np.asarray(f(a0 + E)) - np.asarray(f(a0 - E))).T / (2 * h)
    assert s == pytest.approx(np.max(np.abs(np.linalg.eigvals(J))) * T, rel=1e-6)
    # (traced tolerances: one program for both)
    steps = [int(js.simulate(ch, T / 4, solver=diffrax.Tsit5(), max_steps=100_000,
                             stepsize_controller=diffrax.PIDController(
                                 rtol=jnp.asarray(r), atol=jnp.asarray(r * 1e-2))
                             ).stats["num_accepted_steps"]) for r in (1e-3, 1e-6)]
    assert steps[1] == pytest.approx(steps[0], rel=0.01)  # not the tolerance: stability
    assert s / 4 / 4.0 < steps[0] < s / 4 / 3.0
    fast = _sim.transient_solvers(js.Swimmer.nondimensional("i", *FIG2A, 3.0, 3.0), TRANSIENT)
    stiff = _sim.transient_solvers(js.Chain.filament(12, 3.0, 2.0, 10.0), TRANSIENT)
    assert [type(v).__name__ for v in fast] == ["Dopri8", "Kvaerno5"]
    assert [type(v).__name__ for v in stiff] == ["Kvaerno5"]


@pytest.mark.slow
def test_the_attractor_by_collocation_equals_shooting_from_rest():
    """The two engines for the attractor from rest, the full-period collocation after a loose
    transient and Newton shooting on the period map after the same transient at rtol 1e-12,
    agree on the orbit that breaks the symmetry (measured: 4e-15)."""
    sw = js.Swimmer.nondimensional("i", *FIG2A, 3.0, 3.0)
    col = _sim.collocation_from_rest(sw, 30)
    sh = _sim.shooting_from_rest(sw, 30)
    assert col.status_name() == "converged" and sh.status_name() == "converged"
    for k in ("V", "P"):
        assert getattr(col, k) == pytest.approx(float(getattr(sh, k)), rel=1e-9), k


@pytest.mark.slow
def test_attractor_is_where_a_simulation_from_rest_goes():
    sw = js.Swimmer.nondimensional("i", *FIG2A, 3.0, 3.0)
    att = js.attracting_steady_state(sw)
    assert att.V == pytest.approx(rest_simulation_speed(sw), rel=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("case,design", [("i", (0.5713, 10.879, 1.7017)),
                                         ("i", (0.06826, 10.88, 3.018)),
                                         ("iii", (13.614, 8.7735, 4.9233))])
@pytest.mark.parametrize("eps", [0.4, 1.0, 2.0, 3.0])
def test_reported_orbit_is_the_attractor_table1(case, design, eps):
    sw = js.Swimmer.nondimensional(case, *design, 3.0, eps)
    att = js.attracting_steady_state(sw)
    assert bool(att.stable)
    # simulate from rest until the slowest mode has decayed below 1e-8 (|mu| = 0.90 for case
    # i's first design at epsilon 3: 60 periods left 1.5e-3 of transient)
    mu = float(np.max(np.abs(np.asarray(att.floquet))))
    periods = max(60, math.ceil(math.log(1e-8) / math.log(mu)) + 5)
    assert att.V == pytest.approx(rest_simulation_speed(sw, periods), rel=1e-6)
    if (case, eps) == ("iii", 3.0):  # two stable orbits: the symmetric one is not reached
        assert "multistable" in att.method


def test_batches_and_sweeps_check_stability_on_request(tmp_path, capsys):
    # the same two designs (stable at epsilon 0.4, unstable at 3) in a batch and in a sweep
    d = dict(omega=np.full(2, FIG2A[0]), alpha=np.full(2, FIG2A[1]), delta=np.full(2, FIG2A[2]),
             gamma=np.full(2, 3.0), epsilon=np.array([0.4, 3.0]))
    plain = js.steady_state_batch("i", **d)
    checked = js.steady_state_batch("i", **d, stability=True)
    assert [js.RESULTS.name(s) for s in plain["status"]] == ["converged", "converged"]
    assert [js.RESULTS.name(s) for s in checked["status"]] == ["converged", "unstable"]
    assert "unstable" in checked["reason"][1]
    np.testing.assert_array_equal(plain["V"], checked["V"])
    with pytest.raises(ValueError, match="stability"):
        js.steady_state_batch("i", **d, stability="yes")
    out = str(tmp_path / "s.csv")
    args = ["sweep", "--case", "i", "--omega", str(FIG2A[0]), "--alpha", str(FIG2A[1]),
            "--delta", str(FIG2A[2]), "--epsilon", "0.4:3:2", "--out", out, "--json"]
    assert main([*args, "--stability"]) == 0
    assert json.loads(capsys.readouterr().out)["unstable"] == 1
    assert [r.split(",")[-1] for r in open(out).read().splitlines()[1:]] == ["converged",
                                                                            "unstable"]
