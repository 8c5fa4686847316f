"""Failure reasons (``js.RESULTS``) and ``throw``: every layer reports the precise reason of a
failure, and ``throw=True`` raises it, with one meaning everywhere."""

from __future__ import annotations

import json

import numpy as np
import pytest

import jaxswim as js
from jaxswim import _batch
from jaxswim import _sweep as sweep
from jaxswim._cli import main
from jaxswim._metrics import status_code

R = js.RESULTS


def test_results_table():
    codes = list(R.codes())
    names = [R.name(c) for c in codes]
    assert len(set(names)) == len(names) and codes == list(range(len(codes)))
    assert (R.successful, R.newton_not_converged, R.invalid_input) == (
        js.CONVERGED, js.NOT_CONVERGED, js.INVALID)
    assert R.message(R.successful) == "" and all(R.message(c) for c in codes[1:])
    assert all(R.from_name(n) == c for n, c in zip(names, codes))
    assert js.STATUS_NAMES == dict(zip(codes, names))
    with pytest.raises(ValueError, match="status"):
        R.from_name("exploded")


def test_status_precedence():
    t, f = True, False
    assert int(status_code(nonfinite=t, not_converged=t, under_resolved=t)) == R.nonfinite
    assert int(status_code(nonfinite=f, not_converged=t, under_resolved=t,
                           integrator_failed=t)) == R.integrator_failed
    assert int(status_code(nonfinite=f, not_converged=t, under_resolved=t)) == \
        R.newton_not_converged
    assert int(status_code(nonfinite=f, not_converged=f, under_resolved=t)) == \
        R.tail_under_resolved
    assert int(status_code(nonfinite=f, not_converged=f)) == R.successful


def test_batch_reports_each_reason_and_throws_on_request():
    # 10 nodes resolve epsilon 0.1 but not 1.5; alpha = -1 is invalid
    kw = dict(omega=[0.05, 0.05, 0.05], alpha=[1.0, 1.0, -1.0], delta=5.0,
              epsilon=[0.1, 1.5, 0.1], config=js.Collocation(n=10))
    res = js.steady_state_batch("i", **kw)
    assert list(res["status"]) == [R.successful, R.tail_under_resolved, R.invalid_input]
    assert res["reason"][0] == "" and "harmonic tail" in res["reason"][1]
    assert "alpha" in res["reason"][2]
    assert np.isfinite(res["V"][1]) and np.isnan(res["V"][2])
    with pytest.raises(RuntimeError, match=r"2 of 3 designs failed; the first, design 1: "
                       r"under_resolved"):
        js.steady_state_batch("i", **kw, throw=True)
    with pytest.raises(ValueError, match="throw"):
        js.steady_state_batch("i", **kw, throw="yes")


def test_nonfinite_value_is_flagged_not_passed_as_converged():
    out = {k: np.array([1.0, np.nan]) for k in ("V", "X", "P", "eta")}
    out["status"] = np.array([0, 0], dtype=np.int32)
    _batch.finish_status(out, np.array(["", ""], dtype=object))
    assert list(out["status"]) == [R.successful, R.nonfinite]
    assert out["reason"][1] == R.message(R.nonfinite)


def test_sweep_counts_every_reason(tmp_path):
    designs = dict(omega=np.full(3, 0.05), alpha=np.array([1.0, 1.0, -1.0]),
                   delta=np.full(3, 5.0), gamma=np.full(3, 3.0),
                   epsilon=np.array([0.1, 1.5, 0.1]))
    out = str(tmp_path / "r.csv")
    s = sweep.run_sweep("i", designs, out, chunk=2, config=js.Collocation(n=10))
    assert (s["converged"], s["under_resolved"], s["invalid"], s["failed"]) == (1, 1, 1, 2)
    assert sum(s["reasons"].values()) == 2
    assert any("harmonic tail" in r for r in s["reasons"])
    rows = [line.split(",")[-1] for line in open(out).read().splitlines()[1:]]
    assert rows == ["converged", "under_resolved", "invalid"]
    with pytest.raises(RuntimeError, match="written to"):
        sweep.run_sweep("i", designs, str(tmp_path / "t.csv"), chunk=2,
                        config=js.Collocation(n=10), throw=True)
    assert open(tmp_path / "t.csv").read() == open(out).read()  # written before raising


@pytest.mark.slow
def test_shooting_reports_an_integrator_failure():
    sw = js.Swimmer.nondimensional("i", 0.5, 10.0, 2.0, 3.0, 0.4)
    ss = js.shooting_steady_state(sw, max_steps=4, newton_iterations=1, throw=False)
    assert ss.status_name() == "integrator_failed" and "integrator" in ss.reason()
    with pytest.raises(Exception, match="time integrator failed"):
        js.shooting_steady_state(sw, max_steps=4, newton_iterations=1)


def test_cli_sweep_throw_exits_1_after_writing(tmp_path, capsys):
    out = str(tmp_path / "c.csv")
    argv = ["sweep", "--case", "i", "--epsilon", "0.3", "--omega", "0.5", "--alpha=-1:10:2",
            "--delta", "2", "--out", out]
    assert main(argv) == 0
    o, _ = capsys.readouterr()
    assert "1 converged, 1 invalid" in o and "alpha" in o
    assert main([*argv, "--throw"]) == 1
    _, e = capsys.readouterr()
    assert "1 of 2 designs failed" in e and len(e.strip().splitlines()) == 1
    assert len(open(out).read().splitlines()) == 3


def test_cli_shooting_budget(capsys):
    argv = ["simulate", "--engine", "shooting", "--max-steps", "4", "--json"]
    assert main(argv) == 0  # reported, with its reason
    o, e = capsys.readouterr()
    import json

    out = json.loads(o)
    assert out["status"] == "integrator_failed" and "integrator" in out["reason"]
    assert out["V"] is None  # no value, and strict JSON (null, not NaN)
    assert "warning" in e
    assert main([*argv, "--throw"]) == 1
    assert "integrator_failed" in capsys.readouterr().err
    assert main(["simulate", "--max-steps", "4"]) == 2
    assert "--engine shooting" in capsys.readouterr().err
    with pytest.raises(ValueError, match="max_steps"):
        js.shooting_steady_state(js.Swimmer.nondimensional("i", 0.5, 10, 2, 3, 0.4),
                                 max_steps=0)


# --- round-off honesty: a mean far below the round-off of its terms says so

STIFF = [("ii", 1e-10, 1e10, 1e5, 3.0, 1.5), ("ii", 1e-12, 1e10, 1e5, 3.0, 3.0),
         ("ii", 1e-12, 2e10, 1e5, 3.0, 3.0), ("ii", 1e-6, 1e10, 1e5, 3.0, 1.5)]


@pytest.mark.parametrize("design", STIFF)
def test_round_off_speed_is_reported_imprecise(design):
    ss = js.steady_state(js.Swimmer.nondimensional(*design), throw=False)
    assert ss.status_name() == "imprecise" and "round-off" in ss.reason()
    assert abs(float(ss.V)) < float(ss.V_error)  # V is zero within its error, and says so
    with pytest.raises(Exception, match="V is not resolved"):
        js.steady_state(js.Swimmer.nondimensional(*design))


@pytest.mark.parametrize("design", [("i", 0.5, 10.0, 2.0, 3.0, 0.4), ("iii", 1.0, 3.0, 1.0, 3.0, 0.4),
                                    ("i", 0.05, 100.0, 5.0, 3.0, 1.5), ("ii", 1e-3, 1.0, 2.0, 3.0, 0.4)])
def test_resolved_speeds_have_small_error_estimates(design):
    ss = js.steady_state(js.Swimmer.nondimensional(*design))
    assert ss.status_name() == "converged"
    assert 0 < float(ss.V_error) < 1e-8 * abs(float(ss.V))


def test_error_estimate_covers_a_change_of_resolution():
    # the estimate against an independent evaluation (4 more nodes): it bounds the change
    for design in STIFF[:2] + [("i", 0.5, 10.0, 2.0, 3.0, 0.4)]:
        sw = js.Swimmer.nondimensional(*design)
        n = js.Collocation().nodes_for(design[-1])
        a = js.steady_state(sw, js.Collocation(n=n), throw=False)
        b = js.steady_state(sw, js.Collocation(n=n + 4), throw=False)
        assert abs(float(a.V) - float(b.V)) <= float(a.V_error) + float(b.V_error)


def test_batches_and_sweeps_count_imprecise(tmp_path):
    d = dict(omega=np.array([1e-10, 0.5]), alpha=np.array([1e10, 10.0]),
             delta=np.array([1e5, 2.0]), gamma=np.full(2, 3.0), epsilon=np.array([1.5, 0.4]))
    out = js.steady_state_batch("ii", **d)
    assert [R.name(s) for s in out["status"]] == ["imprecise", "converged"]
    assert "round-off" in out["reason"][0]
    s = sweep.run_sweep("ii", d, str(tmp_path / "p.csv"))
    assert s["imprecise"] == 1 and s["converged"] == 1


@pytest.mark.slow
@pytest.mark.full_optimisation  # rounding at the limit of float64 (tests/conftest.py)
def test_stiff_corner_against_shooting():
    # 21-34 s in CI (2026-12-24): shooting in the stiff corner is also round-off, and says
    # so; the two engines' values lie within their combined error estimates. Fully optimised, as users run it:
    # at little optimisation the tight shooting solve runs out of steps (200000, its step
    # size lost in round-off; stiffness 7.5e18) and the status is integrator_failed
    sw = js.Swimmer.nondimensional(*STIFF[0])
    col, sh = js.steady_state(sw, throw=False), js.shooting_steady_state(sw, throw=False)
    assert col.status_name() == sh.status_name() == "imprecise"
    assert abs(float(col.V) - float(sh.V)) <= float(col.V_error) + float(sh.V_error)


@pytest.mark.slow
def test_shooting_error_estimate_on_a_resolved_design():
    sw = js.Swimmer.nondimensional("i", 0.5, 10.0, 2.0, 3.0, 0.4)
    sh, col = js.shooting_steady_state(sw), js.steady_state(sw)
    assert sh.status_name() == "converged" and 0 <= float(sh.V_error) < 1e-8 * abs(float(sh.V))
    assert abs(float(sh.V) - float(col.V)) <= float(sh.V_error) + float(col.V_error) + 1e-12 * abs(float(col.V))


def test_cli_reports_an_imprecise_speed(capsys):
    argv = ["simulate", "--case", "ii", "--omega", "1e-10", "--alpha", "1e10", "--delta", "1e5",
            "--epsilon", "1.5"]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert "status imprecise" in out and "V is round-off" in out and "round-off" in err
    assert main([*argv, "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["status"] == "imprecise" and abs(d["V"]) < d["V_error"]
    assert d["stable"] is None  # its multipliers overflow: unknown, not "unstable"
    assert main([*argv, "--throw"]) == 1


def test_leading_order_round_off_is_imprecise(capsys):
    """The free uniform filament's exact leading-order speed vanishes (its computed V is
    round-off, 7.8e-18 for 8 links): ``imprecise``, with V_error of the same size, in Python
    and on the command line; resolved speeds keep ``converged`` and a V_error many orders
    below V (the estimate: two evaluations equal in exact arithmetic)."""
    free = js.leading_order(js.Chain.filament(8, 3.0, 2.0, float("inf")))
    assert int(free.status) == js.RESULTS.imprecise
    assert abs(float(free.V)) <= 10 * float(free.V_error) and float(free.V_error) < 1e-15
    for model in (js.Chain.filament(8, 3.0, 2.0, 10.0),
                  js.Swimmer.nondimensional("i", 0.5713, 10.88, 1.7017),
                  js.Swimmer.nondimensional("i", 1e-6, 10.88, 1.7017)):
        lo = js.leading_order(model)
        assert int(lo.status) == 0 and float(lo.V_error) < 1e-8 * abs(float(lo.V))
    rc = main(["filament", "--links", "8", "--sp", "3", "--mn", "2", "--delta", "inf",
               "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["status"] == "imprecise" and "round-off" in out["reason"]
    rc = main(["leading-order", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["status"] == "converged" and out["V_error"] < 1e-8 * out["V"]
