"""Design of the flexible tail in space (jaxswim/_space_design.py; docs/theory/helix.md,
"Designing the tail in space").

What it holds, against which oracle:
- the optimum of one parameter is the peak of the objective's own values: the vertex of a
  quadratic fitted to ``log |V|`` on five points around it moves towards it as ``h^2``
  (fitted order within [1.7, 2.3]) and its Richardson extrapolation is within 1e-6 in
  ``log sp`` (measured 8.6e-8 at h = 0.01, 0.005, and 5e-9 at 0.005, 0.0025: the
  remainder falls as h^4, the optimum itself is exact to below 1e-8);
- the optimum of two parameters is a maximum: central differences of ``log |V|`` (not the
  implicit gradient the optimiser used) fall as h^2 there (fitted order within [1.8, 2.2]),
  their Richardson extrapolation vanishes to 1e-6 (measured 4e-10) and their Hessian is
  negative definite;
- ``hold_moments`` moves ``mn`` and ``mh`` with ``sp^4`` exactly (1e-12), and the optimum
  is not worse than the start;
- the command line gives the same optimum as the library (1e-10);
- bad input: one clear error naming the parameter.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import jaxswim as js
from jaxswim._cli import main

N = 4
#: a Gao-like swimmer (a magnetic head, a passive tail): its head moment follows the
#: stiffness (mh = M sp^4 with the moment and field held)
SP0, M, DELTA, CONE = 2.5, 2.5, 9.28, 1.2
START = dict(sp=SP0, mn=0.0, mh=M * SP0**4, delta=DELTA)
FAMILY = js.Filament(N)


def optimum(free, **kw):
    return js.optimize_in_space(FAMILY, js.RotatingField(1.0, 1.0, CONE), START, free=free,
                                hold_moments=True, **kw)


def log_speed(sp, cone):
    """``log |V|`` of the design ``(sp, cone)`` with its head moment at ``M sp^4``: the
    objective's own value at the start of a one-iteration run (the same equations, no
    optimiser step)."""
    res = js.optimize_in_space(FAMILY, js.RotatingField(1.0, 1.0, cone),
                               dict(START, sp=sp, mh=M * sp**4), free="sp,cone",
                               hold_moments=True, max_iterations=1, throw=False)
    return math.log(res.start_value)


@pytest.fixture(scope="module")
def one():
    return optimum("sp")


@pytest.fixture(scope="module")
def two(one):  # after `one`: the same compiled program
    return optimum("sp,cone")


def test_one_parameter_optimum_is_the_peak(one):
    assert one.converged and one.status == "converged" and not one.at_bound
    x0 = math.log(one.design["sp"])
    shifts = []
    for h in (0.01, 0.005):
        x = x0 + h * np.arange(-2, 3)
        f = np.array([log_speed(math.exp(v), CONE) for v in x])
        assert np.all(f <= f[2] + 1e-12)  # the optimum is the best of the five
        c = np.polyfit(x - x0, f, 2)
        shifts.append(-c[1] / (2 * c[0]))
    order = math.log2(shifts[0] / shifts[1])
    assert 1.7 < order < 2.3, (shifts, order)
    assert abs((4 * shifts[1] - shifts[0]) / 3) < 1e-6, shifts


def test_hold_moments_and_gain(one):
    d = one.design
    assert d["mh"] == pytest.approx(M * SP0**4 * (d["sp"] / SP0) ** 4, rel=1e-12)
    assert d["mn"] == 0.0 and d["cone"] == CONE and d["delta"] == DELTA
    assert one.value >= one.start_value
    assert one.value == pytest.approx(abs(one.V), rel=1e-14)
    assert one.direction == int(np.sign(one.V)) != 0
    assert one.X == pytest.approx(2 * math.pi * one.V, rel=1e-14)


def test_two_parameter_optimum_is_a_maximum(two, one):
    assert two.converged and not two.at_bound
    assert two.value >= one.value  # one more free parameter cannot do worse
    x = np.log([two.design["sp"], two.design["cone"]])
    h = 1e-3

    def f(dx):
        y = np.exp(x + dx)
        return log_speed(*y)

    def grad(h):
        e = np.eye(2) * h
        return np.array([(f(e[i]) - f(-e[i])) / (2 * h) for i in range(2)])

    g1, g2 = grad(h), grad(h / 2)
    order = np.log2(np.abs(g1 / g2))
    assert np.all((1.8 < order) & (order < 2.2)), (g1, g2)  # truncation error only
    g = (4 * g2 - g1) / 3  # Richardson: the h^2 term removed
    e = np.eye(2) * h
    f0 = f(np.zeros(2))
    H = np.empty((2, 2))
    for i in range(2):
        H[i, i] = (f(e[i]) - 2 * f0 + f(-e[i])) / h**2
    H[0, 1] = H[1, 0] = (f(e[0] + e[1]) - f(e[0] - e[1]) - f(e[1] - e[0])
                         + f(-e[0] - e[1])) / (4 * h**2)
    assert np.max(np.abs(g)) < 1e-6, g
    assert np.all(np.linalg.eigvalsh(H) < 0), H
    assert two.field.cone == pytest.approx(two.design["cone"], rel=0)


def test_cli_equals_library(two, capsys):
    argv = ["--no-cache", "optimize", "--conical", "--links", str(N), "--sp", str(SP0),
            "--mn", "0", "--mh", repr(M * SP0**4), "--delta", str(DELTA), "--cone",
            str(CONE), "--free", "sp,cone", "--hold-moments", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "converged" and out["links"] == N
    for k in ("sp", "mh", "cone"):
        assert out["design"][k] == pytest.approx(two.design[k], rel=1e-10)
    assert out["V"] == pytest.approx(two.V, rel=1e-10)
    assert out["gain"] == pytest.approx(two.value / two.start_value, rel=1e-12)


@pytest.mark.parametrize("kw, match", [
    (dict(free="sp,pitch"), "free must name"),
    (dict(free="mh", hold_moments=True), "hold_moments ties"),
    (dict(objective="X"), "objective must be"),
    (dict(bounds={"cone": (0.5, 4.0)}, free="cone"), r"bounds\['cone'\]"),
    (dict(bounds={"sp": (1.0, 2.0)}), r"bounds\['sp'\]"),
    (dict(bounds={"mh": (1.0, 200.0)}), "bounds apply to free"),
    (dict(start=dict(START, sp=-1.0)), "sp"),
    (dict(free="mn", start=dict(START, mh=1.0)), "a free mn must start positive"),
    (dict(twist=0.0), "twist must be"),
    (dict(family=js.Filament(N, hydrodynamics="beads")), "RFT drag only"),
    (dict(field=js.RotatingField(1.0, np.array([1.0, 2.0]), CONE)), "unbatched"),
])
def test_bad_input(kw, match):
    args = dict(family=FAMILY, field=js.RotatingField(1.0, 1.0, CONE), start=START,
                free="sp")
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        js.optimize_in_space(args.pop("family"), args.pop("field"), args.pop("start"),
                             **args)


@pytest.mark.parametrize("argv, match", [
    (["--helix"], "two different swimmers"),
    (["--fix", "sp=3"], "--fix"),
    (["--objective", "X"], "--objective"),
    (["--cone", "4"], "--cone must be"),
])
def test_cli_bad_input(argv, match, capsys):
    assert main(["optimize", "--conical", "--links", "2", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and match in err[0], err
