"""The mean motion of a chain in space, synchronous or stepped out (``js.mean_in_space``;
docs/theory/helix.md, "The mean of any motion in space").

What it holds, against which oracle:
- where the swimmer is synchronous, the mean is the relative equilibrium's speed
  (``steady_state_in_space``, an independent solve: 1e-7);
- where it has stepped out (``steady_state_in_space`` finds no equilibrium and gives no
  number), the mean settles: two doubling windows agree to ``tol``; from the settled state
  the Hann-windowed mean over windows of 2.7 to 43.2 turns converges at a fitted order of
  at least 1.5 (measured 1.87 when written) on a 640-turn window's; halving the step
  tolerance by two decades moves it by less than 1e-7;
- the budget: with too few windows, ``max_iterations`` and the numbers so far;
- bad input: one clear error naming the argument.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import jaxswim as js
from jaxswim._cli import _dumps, main


def _rel(a, b):
    return abs(float(a) - float(b)) / abs(float(b))


@pytest.mark.parametrize("kw, match", [
    (dict(periods=0.0), "periods must be positive"),
    (dict(periods=True), "periods must be a number"),
    (dict(tol=-1.0), "tol must be positive"),
    (dict(max_windows=0), "max_windows must be an integer from 1 to 30"),
    (dict(max_windows=31), "max_windows must be an integer from 1 to 30"),
    (dict(max_steps=2.5), "max_steps must be a positive integer"),
    (dict(start=np.zeros(3)), r"start must be 15 finite numbers"),
    (dict(rtol=float("nan")), "rtol must be positive and finite"),
])
def test_bad_input_is_refused(kw, match):
    tail = js.Chain.filament(2, 3.0, 0.0, 5.0, mh=1.0)
    with pytest.raises(ValueError, match=match):
        js.mean_in_space(tail, js.RotatingField(1.0, 30.0, cone=0.8), **kw)


def test_one_design_a_field_and_rft_only():
    tail = js.Chain.filament(2, 3.0, 0.0, 5.0, mh=1.0)
    with pytest.raises(ValueError, match="field must be a jaxswim.RotatingField"):
        js.mean_in_space(tail, 30.0)
    with pytest.raises(ValueError, match="RFT drag only"):
        js.mean_in_space(tail.replace(hydrodynamics="beads"), js.RotatingField(1.0, 30.0))
    with pytest.raises(ValueError, match="one design"):
        js.mean_in_space(tail, js.RotatingField(1.0, np.array([30.0, 40.0])))


@pytest.mark.slow
@pytest.mark.full_optimisation
def test_a_synchronous_mean_is_the_relative_equilibrium():
    tail = js.Chain.filament(4, 3.0, 0.0, 5.0, mh=4.0)
    field = js.RotatingField(1.0, 10.0, cone=0.8)
    ss = js.steady_state_in_space(tail, field)
    m = js.mean_in_space(tail, field)
    assert ss.status_name() == "converged" and m.status_name() == "converged"
    assert _rel(m.V, ss.V) < 1e-7 and _rel(m.P, ss.P) < 1e-7
    assert float(m.V_error) <= 1e-8 * abs(float(m.V))
    assert np.max(np.abs(np.asarray(m.velocity[:2]))) < 1e-7 * abs(float(m.V))


@pytest.mark.slow
@pytest.mark.full_optimisation
def test_a_stepped_out_mean_settles_and_converges():
    tail = js.Chain.filament(2, 3.0, 0.0, 5.0, mh=1.0)
    field = js.RotatingField(1.0, 30.0, cone=0.8)
    assert js.steady_state_in_space(tail, field).status_name() != "converged"
    m = js.mean_in_space(tail, field, tol=1e-9)
    assert m.status_name() == "converged" and int(m.windows) >= 2
    assert np.isfinite(float(m.V)) and float(m.V) != 0
    # settled: to 1e-9 of V, or of a thousandth of the mean speed where that is larger
    assert float(m.V_error) <= 1e-9 * max(abs(float(m.V)), 1e-3 * float(m.speed))
    assert float(m.V_error) < 1e-8 * abs(float(m.V)) < float(m.speed)
    # from the settled state: the windowed mean against a long window's
    ref = js.mean_in_space(tail, field, start=m.state, periods=640.0, max_windows=1)
    P = np.array([2.7, 5.4, 10.8, 21.6, 43.2])
    err = [abs(float(js.mean_in_space(tail, field, start=m.state, periods=p,
                                      max_windows=1).V) - float(ref.V)) for p in P]
    order = -np.polyfit(np.log(P), np.log(err), 1)[0]
    assert order >= 1.5, (order, err)
    assert _rel(ref.V, m.V) < 1e-8
    # the integration's own error: two decades tighter moves V by little
    fine = js.mean_in_space(tail, field, start=m.state, periods=20.0, max_windows=1,
                            rtol=1e-12, atol=1e-15)
    assert _rel(fine.V, m.V) < 1e-7
    # the budget: one window cannot settle, and says so with the numbers it has
    short = js.mean_in_space(tail, field, max_windows=1)
    assert short.status_name() == "max_iterations" and np.isfinite(float(short.V))


@pytest.mark.slow
@pytest.mark.full_optimisation
def test_cli_conical_mean_of_a_stepped_out_tail(capsys):
    """The command line: no synchronous number (null in strict JSON, nested ones too), and
    the mean motion, settled, with the library's numbers (1e-12)."""
    tail = js.Chain.filament(2, 3.0, 0.0, 5.0, mh=1.0)
    field = js.RotatingField(1.0, 30.0, cone=0.8)
    assert main(["conical", "--links", "2", "--sp", "3", "--mn", "0", "--delta", "5",
                 "--mh", "1", "--cone", "0.8", "--omega", "30", "--mean", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] != "converged" and out["V"] is None and out["velocity"][2] is None
    mo, m = out["mean"], js.mean_in_space(tail, field)
    assert mo["status"] == "converged" and mo["windows"] == int(m.windows) >= 2
    assert _rel(mo["V"], m.V) < 1e-12 and _rel(mo["P"], m.P) < 1e-12


def test_strict_json_nulls_nested_non_finite_values():
    out = json.loads(_dumps({"V": float("nan"), "velocity": [0.0, float("inf")],
                             "mean": {"V": float("nan"), "ok": 1.5}}))
    assert out == {"V": None, "velocity": [0.0, None], "mean": {"V": None, "ok": 1.5}}
