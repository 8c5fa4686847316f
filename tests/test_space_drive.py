"""Drives in space: the chain's periodic orbit under a periodic field with three components
(``js.periodic_orbit_in_space``) and the transverse drive that swims fastest under the
coil limit (``js.optimize_drive_in_space``); docs/theory/helix.md, "Drives in space".

What it holds, against which oracle:
- the planar restriction: under the chain's own planar drive, and under a planar coil drive
  written as a ``SpaceDrive``, the orbit in space is the planar collocation engine's
  steady state (V and P to 1e-8 relative), with no velocity out of the plane;
- a constant field does not swim; power = dissipation over the period (1e-9);
- time integration from rest settles on the reported orbit (the last period's
  displacement, 1e-6);
- rotating the transverse field about the bias rotates the velocity and keeps the speed
  (1e-8);
- the leading order: the circular transverse drive ``(sin tau, cos tau)`` swims twice as
  fast as the planar sinusoid of the same peak, with an error of order epsilon^2 (fitted
  order between 1.8 and 2.2);
- the gradient in the drive's coefficients against central differences (1e-6);
- the optimiser: the planar problem is at least the sinusoid, the drive in space at least
  the planar optimum, and the returned drive keeps its bound on 1001 phases;
- bad input: one clear error naming the argument.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import jaxswim as js
from jaxswim._cli import main
from jaxswim._space_drive import _orbit_gradient


def _rel(a, b):
    return abs(float(a) - float(b)) / abs(float(b))


def _transverse(eps, sin=(), cos=(), K=1):
    a, b = np.zeros((K, 3)), np.zeros((K, 3))
    for k, comp, v in sin:
        a[k - 1, comp] = eps * v
    for k, comp, v in cos:
        b[k - 1, comp] = eps * v
    return js.SpaceDrive([1.0, 0.0, 0.0], a, b)


TAIL = dict(links=3, sp=3.0, mn=2.0, delta=10.0)


def _tail(**kw):
    return js.Chain.filament(TAIL["links"], TAIL["sp"], TAIL["mn"], TAIL["delta"], **kw)


# ------------------------------------------------------------------ bad input (fast)


@pytest.mark.parametrize("args, match", [
    (([1.0, 0.0], np.zeros((1, 3))), r"c must have shape \(\.\.\., 3\)"),
    (([1.0, 0.0, 0.0], np.zeros((0, 3))), r"a must have shape \(K, 3\) with K >= 1"),
    (([1.0, 0.0, 0.0], np.zeros((2, 3)), np.zeros((1, 3))), "b must have the shape of a"),
    (([1.0, float("nan"), 0.0], np.zeros((1, 3))), "c must be finite"),
])
def test_a_bad_drive_is_refused(args, match):
    with pytest.raises(ValueError, match=match):
        js.SpaceDrive(*args)
    with pytest.raises(ValueError, match="omega must be a positive finite number"):
        js.SpaceDrive([1.0, 0.0, 0.0], np.zeros((1, 3)), omega=-1.0)


@pytest.mark.parametrize("kw, match", [
    (dict(settle=-1), "settle must be a non-negative integer"),
    (dict(rtol=0.0), "rtol must be a positive finite number"),
    (dict(tol=float("nan")), "tol must be a positive finite number"),
    (dict(start=np.zeros(3)), r"start must be a finite state of shape \(19,\)"),
    (dict(field=js.RotatingField(1.0, 1.0)), "field must be None"),
])
def test_bad_orbit_arguments_are_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        js.periodic_orbit_in_space(_tail(), **kw)


def test_the_orbit_needs_rft_a_cargo_and_the_optimiser_no_wall():
    with pytest.raises(ValueError, match="RFT drag only"):
        js.periodic_orbit_in_space(_tail().replace(hydrodynamics="beads"))
    with pytest.raises(ValueError, match=r"needs a cargo \(r > 0\)"):
        js.periodic_orbit_in_space(js.Chain.filament(3, 3.0, 2.0, math.inf))
    with pytest.raises(ValueError, match="has no wall yet"):
        js.optimize_drive_in_space(_tail(wall=0.5), 1)
    with pytest.raises(ValueError, match="takes one design at a time"):
        js.periodic_orbit_in_space(js.Chain.filament(3, np.array([3.0, 4.0]), 2.0, 10.0))


@pytest.mark.parametrize("kw, match", [
    (dict(harmonics=0), "harmonics must be a positive integer"),
    (dict(epsilon=-1.0), "epsilon must be a positive finite number"),
    (dict(objective="X"), "objective must be one of V, eta"),
    (dict(n_starts=0), "n_starts must be a positive integer"),
])
def test_bad_design_arguments_are_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        js.optimize_drive_in_space(_tail(), **kw)


def test_cli_space_needs_a_waveform_and_links(capsys):
    assert main(["optimize", "--space", "--links", "3"]) == 2
    assert "--space needs --waveform K" in capsys.readouterr().err
    assert main(["optimize", "--space", "--waveform", "2"]) == 2
    assert "--space needs --links N" in capsys.readouterr().err


# ------------------------------------------------------------------ the orbit (slow)


@pytest.mark.slow
@pytest.mark.full_optimisation
def test_the_planar_restriction_is_the_planar_engine():
    eps = 1.0
    planar = _tail(epsilon=eps)
    own = js.periodic_orbit_in_space(planar)
    ref = js.steady_state(planar)
    assert _rel(own.velocity[0], ref.V) < 1e-8
    assert _rel(own.P, ref.P) < 1e-8
    assert abs(float(own.velocity[2])) < 1e-12 * abs(float(own.V))
    assert _rel(own.P_dissipation, own.P) < 1e-9
    # the planar coil drive B = B0 (1, eps sin tau, 0), written as a drive in space
    coils = planar.replace(waveform=js.Waveform([1.0], actuation="coils"))
    ref_c = js.steady_state(coils)
    orb = js.periodic_orbit_in_space(_tail(), _transverse(eps, sin=[(1, 1, 1.0)]))
    assert _rel(orb.velocity[0], ref_c.V) < 1e-8
    assert _rel(orb.P, ref_c.P) < 1e-8
    assert np.all(np.abs(orb.multipliers) < 1)


@pytest.mark.slow
@pytest.mark.full_optimisation
def test_a_constant_field_does_not_swim():
    orb = js.periodic_orbit_in_space(_tail(), _transverse(0.0))
    assert float(orb.V) < 1e-12
    assert float(orb.P) < 1e-12


@pytest.mark.slow
@pytest.mark.full_optimisation
def test_time_integration_settles_on_the_orbit_and_rotation_rotates_it():
    eps = 0.8
    drive = _transverse(eps, sin=[(1, 1, 1.0), (2, 2, 0.4)], cos=[(1, 2, 0.6)], K=2)
    tail = _tail()
    orb = js.periodic_orbit_in_space(tail, drive)
    assert _rel(orb.P_dissipation, orb.P) < 1e-9
    T = 2 * math.pi
    ts, ys = js.simulate_in_space(tail, 40 * T, field=drive, ts=np.array([39 * T, 40 * T]),
                                  rtol=1e-11, atol=1e-13)
    vel = (np.asarray(ys[1, :3]) - np.asarray(ys[0, :3])) / T
    assert np.max(np.abs(vel - np.asarray(orb.velocity))) < 1e-6 * float(orb.V)
    # the transverse field turned about the bias by alpha: the velocity turns with it
    alpha = 0.7
    R = np.array([[1, 0, 0], [0, math.cos(alpha), -math.sin(alpha)],
                  [0, math.sin(alpha), math.cos(alpha)]])
    turned = js.SpaceDrive(drive.c, np.asarray(drive.a) @ R.T, np.asarray(drive.b) @ R.T)
    orb_r = js.periodic_orbit_in_space(tail, turned)
    assert _rel(orb_r.V, orb.V) < 1e-8
    assert np.max(np.abs(np.asarray(orb_r.velocity) - R @ np.asarray(orb.velocity))) < (
        1e-8 * float(orb.V))


@pytest.mark.slow
@pytest.mark.full_optimisation
def test_circular_drive_doubles_the_sinusoid_at_leading_order():
    """At leading order the two transverse components swim independently and add (docs:
    "Drives in space"): the circular drive, two sinusoids a quarter period apart, swims
    twice as fast as one."""
    tail = _tail()
    eps = np.array([0.2, 0.1, 0.05])
    err = []
    for e in eps:
        circ = js.periodic_orbit_in_space(tail, _transverse(e, sin=[(1, 1, 1.0)],
                                                            cos=[(1, 2, 1.0)]))
        sin = js.periodic_orbit_in_space(tail, _transverse(e, sin=[(1, 1, 1.0)]))
        err.append(abs(float(circ.V) / float(sin.V) - 2.0))
    order = np.polyfit(np.log(eps), np.log(err), 1)[0]
    assert 1.8 < order < 2.2, (err, order)
    assert err[-1] < 1e-2


@pytest.mark.slow
@pytest.mark.full_optimisation
def test_gradient_matches_central_differences():
    tail = _tail()
    K = 2
    drive = _transverse(0.8, sin=[(1, 1, 1.0), (2, 2, 0.3)], cos=[(1, 2, 0.5)], K=K)
    orb = js.periodic_orbit_in_space(tail, drive)
    x = np.asarray(drive.vector())
    out, D = _orbit_gradient(tail, x, K, orb.state, orb.spin, 2 / 3, 1.0, 1e-11, 100_000)
    h = 1e-5
    for j in (4, 3 + 3 * K + 2):  # a_1y, b_1z
        vals = []
        for s in (1, -1):
            xs = x.copy()
            xs[j] += s * h
            o = js.periodic_orbit_in_space(tail, js.SpaceDrive.from_vector(xs, K),
                                           start=orb.state, settle=0, rtol=1e-11)
            vals.append(np.concatenate([np.asarray(o.velocity), [float(o.P)]]))
        fd = (vals[0] - vals[1]) / (2 * h)
        scale = np.max(np.abs(fd))
        assert np.max(np.abs(np.asarray(D)[:, j] - fd)) < 1e-6 * scale, (D[:, j], fd)


@pytest.mark.slow
@pytest.mark.full_optimisation
def test_the_optimiser_beats_its_references_within_the_bound():
    tail = js.Chain.filament(2, 3.0, 2.0, 10.0)
    eps = 0.8
    res = js.optimize_drive_in_space(tail, 2, epsilon=eps, n_starts=2, max_iterations=30)
    assert res.planar["value"] >= res.sinusoid["value"] * (1 - 1e-9)
    assert res.value >= res.planar["value"] * (1 - 1e-9)
    assert res.gain_planar > 1.2  # the circular start alone gives about 2 / (planar gain)
    tau = np.linspace(0, 2 * math.pi, 100001)
    b = np.array([np.asarray(res.drive.shape(t)) for t in tau[::100]])
    assert np.max(np.linalg.norm(b[:, 1:], axis=1)) <= eps * (1 + 1e-12)
    assert abs(res.peak - math.sqrt(1 + eps**2)) < 1e-6
    json.dumps(res.to_dict())
