"""Design optimisation (jaxswim.optimize) and its CLI: Table I case (i), closed-form optimal
frequencies, multi-start, bounds and fixed parameters, the eta supremum, the full model.

Compilations are shared: every call with the same objective, case, model and number of
starts reuses one compiled loop (bounds, fixed values and starts are traced arguments).
"""

from __future__ import annotations

import json
import math

import jax.numpy as jnp
import numpy as np
import pytest

import jaxswim as js
from jaxswim import _optimize
from jaxswim._cli import main

cf = js.closed_form
KEYS = ["case", "objective", "model", "omega", "alpha", "delta", "value", "V", "X", "P", "eta",
        "grad_norm", "iterations", "converged", "at_bound"]
ETA_SUP = 1.1457149e-4  # sup of the leading-order eta of case (i), omega, alpha -> 0


@pytest.fixture(scope="module")
def v_opt():
    return js.optimize("V", "i")


@pytest.fixture(scope="module")
def eta_opt():
    return js.optimize("eta", "i", throw=False)


# ------------------------------------------------------------------------------ Table I (i)
def test_table1_case_i_speed(v_opt):
    r = v_opt
    assert r.converged and r.grad_norm < 1e-8 and r.at_bound == [] and not r.supremum
    # text: 1.7016 (Table: 1.7); the model gives 1.701678: the paper truncated, not rounded
    assert r.delta == pytest.approx(1.7016, abs=1e-4)
    assert r.alpha == pytest.approx(10.88, abs=5e-3)
    assert r.omega == pytest.approx(0.5713, abs=5e-5)  # text; Table: 0.57
    assert r.V == pytest.approx(3.1e-3, abs=5e-5) and r.value == r.V
    # the closed forms: eq. (18), corrected eq. (22), eq. (21)
    assert r.omega == pytest.approx(float(cf.omega_v(r.alpha, r.delta)), rel=1e-7)
    assert r.alpha == pytest.approx(float(cf.alpha_v(r.delta)), rel=1e-6)
    assert r.V == pytest.approx(float(cf.speed(r.omega, r.alpha, r.delta)), rel=1e-12)
    assert r.X == pytest.approx(2 * math.pi * r.V / r.omega, rel=1e-12)
    # every start of this unimodal problem reaches the same optimum
    assert np.all(r.starts["converged"])
    np.testing.assert_allclose(r.starts["value"], r.V, rtol=1e-12)


def test_table1_case_i_displacement_at_alpha_v():
    r = js.optimize("X", "i", fix={"alpha": 10.88})
    assert r.converged and r.at_bound == []
    assert r.alpha == 10.88  # fixed parameters stay exactly fixed
    assert np.all(r.starts["alpha"] == 10.88)
    assert r.delta == pytest.approx(3.018, abs=5e-4)
    assert r.omega == pytest.approx(0.06826, abs=5e-6)
    assert r.X == pytest.approx(125.5e-3, abs=5e-5)
    assert r.omega == pytest.approx(float(cf.omega_x(10.88, r.delta)), rel=1e-7)


@pytest.mark.parametrize("alpha,delta", [(10.0, 2.0), (0.5, 0.7), (200.0, 6.0)])
def test_optimal_frequencies_eqs_18_19(alpha, delta):
    fix = {"alpha": alpha, "delta": delta}
    rv = js.optimize("V", "i", fix=fix, gtol=1e-11)  # some peaks are flat in log omega
    rx = js.optimize("X", "i", fix=fix, gtol=1e-11)
    assert rv.converged and rx.converged
    assert (rv.alpha, rv.delta, rx.alpha, rx.delta) == (alpha, delta, alpha, delta)
    assert rv.omega == pytest.approx(float(cf.omega_v(alpha, delta)), rel=1e-7)
    assert rx.omega == pytest.approx(float(cf.omega_x(alpha, delta)), rel=1e-7)
    assert rx.omega < rv.omega  # the paper's ordering omega_x < omega_v


# ------------------------------------------------------------------------------ multi-start
def two_bumps(m):
    """Two maxima in omega: a local one (1 at omega = 0.03), the global one (2 at 3)."""
    u = jnp.log(m["omega"])
    return jnp.exp(-(u - math.log(0.03)) ** 2) + 2 * jnp.exp(-(u - math.log(3.0)) ** 2)


def test_multistart_finds_global_maximum_of_user_objective():
    fix = {"alpha": 10.0, "delta": 2.0}
    single = js.optimize(two_bumps, "i", fix=fix, start={"omega": 0.01})
    assert single.converged and single.omega == pytest.approx(0.03, rel=1e-6)
    assert single.value == pytest.approx(1.0, rel=1e-6)
    multi = js.optimize(two_bumps, "i", fix=fix, n_starts=8, seed=0)
    assert multi.converged and multi.objective == "two_bumps"
    assert multi.omega == pytest.approx(3.0, rel=1e-6)
    assert multi.value == pytest.approx(2.0, rel=1e-6)
    # both maxima were found by some start, and the best was picked
    vals = multi.starts["value"][multi.starts["converged"]]
    assert np.any(np.abs(vals - 1) < 1e-6) and np.any(np.abs(vals - 2) < 1e-6)
    # metrics are still those of the design
    assert multi.V == pytest.approx(float(cf.speed(multi.omega, 10.0, 2.0)), rel=1e-12)


# ------------------------------------------------------------------------- bounds and fix
def test_tight_bound_is_reported_and_respected():
    r = js.optimize("V", "i", bounds={"delta": (2.5, 5.0)})
    assert r.converged and r.at_bound == ["delta"] and r.delta == pytest.approx(2.5, rel=1e-12)
    assert not r.supremum and "constrained optimum" in r.note
    assert r.bound_gain["delta"] > 0  # V would grow below delta = 2.5
    assert r.ascent_direction["delta"] < 0
    # at fixed delta the rest is optimal: eqs. (18), (22)
    assert r.alpha == pytest.approx(float(cf.alpha_v(2.5)), rel=1e-6)
    assert r.omega == pytest.approx(float(cf.omega_v(r.alpha, 2.5)), rel=1e-6)
    assert np.all((r.starts["delta"] >= 2.5) & (r.starts["delta"] <= 5.0))


@pytest.mark.parametrize("kwargs,match", [
    (dict(fix={"foo": 1.0}), "fix"),
    (dict(fix={"omega": -1.0}), "omega"),
    (dict(bounds={"alpha": (5.0, 1.0)}), "alpha"),
    (dict(bounds={"delta": (0.0, 1.0)}), "delta"),
    (dict(fix={"alpha": 1.0}, bounds={"alpha": (0.1, 2.0)}), "alpha"),
    (dict(model="full"), "epsilon"),
    (dict(model="leading-order", epsilon=0.1), "epsilon"),
    (dict(model="exact"), "model"),
    (dict(gamma=-3.0), "gamma"),
    (dict(n_starts=0), "n_starts"),
])
def test_bad_input_raises_value_error_naming_it(kwargs, match):
    with pytest.raises(ValueError, match=match):
        js.optimize("V", "i", **kwargs)
    with pytest.raises(ValueError, match="objective"):
        js.optimize("P", "i")


# ---------------------------------------------------------------------------- eta supremum
def test_eta_has_only_a_supremum(eta_opt):
    r = eta_opt
    assert r.supremum
    # The optimiser's objective is the automatic expansion (never the closed forms). At the
    # bound omega = 1e-6 it agrees with the closed form to ~4e-11 relative (cancellation in
    # the stiff slow mode, about eps / alpha), and that noise caps the stationarity the line
    # search can certify near 1e-6: the run is honestly flagged not converged (gtol 1e-8).
    assert r.grad_norm < 1e-5
    assert r.eta == pytest.approx(float(cf.efficiency(r.omega, r.alpha, r.delta)), rel=1e-9)
    assert r.at_bound == ["omega"] and r.omega == pytest.approx(1e-6, rel=1e-12)
    assert 0 < r.bound_gain["omega"] < 1e-4 and "no interior maximum" in r.note
    assert r.delta == pytest.approx(2.148, abs=1e-3)
    assert r.omega / r.alpha == pytest.approx(0.026257, rel=1e-3)
    paper = float(cf.efficiency(5e-5, 0.0019, 2.15))
    assert paper < r.eta < ETA_SUP and r.eta == pytest.approx(ETA_SUP, rel=1e-5)


def test_eta_ascent_direction_and_supremum(eta_opt):
    r = eta_opt
    # it climbs towards omega, alpha -> 0 at a fixed ratio, delta fixed
    d = r.ascent_direction
    assert d["omega"] == pytest.approx(-2**-0.5, abs=1e-3)
    assert d["alpha"] == pytest.approx(-2**-0.5, abs=1e-3)
    assert abs(d["delta"]) < 1e-3
    assert 0 < r.bound_gain["omega"] < 1e-4 and "no interior maximum" in r.note
    assert r.delta == pytest.approx(2.148, abs=1e-3)
    assert r.omega / r.alpha == pytest.approx(0.026257, rel=1e-3)
    # best in the box: just below the supremum, above the paper's point
    paper = float(cf.efficiency(5e-5, 0.0019, 2.15))
    assert paper == pytest.approx(1.1454e-4, abs=5e-9)
    assert paper < r.eta < ETA_SUP
    assert r.eta == pytest.approx(ETA_SUP, rel=1e-5)
    # lowering the bounds raises it further, towards the same limit
    sup, res = js.eta_supremum("i")
    # (omega fixed at each floor: the optimum over alpha and delta, interior and converged)
    assert [x.omega for x in res] == [1e-6, 1e-7] and all(x.converged for x in res)
    assert all(x.at_bound == [] for x in res) and res[1].eta > res[0].eta > paper
    assert res[0].omega / res[0].alpha == pytest.approx(r.omega / r.alpha, rel=1e-3)
    assert not res[0].supremum  # omega fixed by the caller: a constrained optimum
    assert sup == pytest.approx(ETA_SUP, rel=1e-6)


def test_case_ii_closed_form_equals_leading_order_and_signs():
    for case in ("i", "ii"):
        for w, a, d in [(0.5, 10.0, 2.0), (3.0, 0.2, 0.7), (1e-4, 1e-3, 5.0)]:
            lo = js.leading_order(js.Swimmer.nondimensional(case, w, a, d))
            # case ii is case i at omega / delta, alpha / delta (its time unit is delta t_m):
            # V' = delta V, X' = X, P' = delta^2 P, eta' = eta
            k = d if case == "ii" else 1.0
            got = (k * cf.speed(w / k, a / k, d, 3.0), cf.displacement(w / k, a / k, d, 3.0),
                   k**2 * cf.power(w / k, a / k, d, 3.0), cf.efficiency(w / k, a / k, d, 3.0))
            for x, y in zip(got, (lo.V, lo.X, lo.P, lo.eta)):
                assert float(x) == pytest.approx(float(y), rel=1e-9)
    # case (iii) swims towards its head: 'V' maximises -V there
    consts = np.array([3.0, 0.0])  # gamma, epsilon
    assert [_optimize._sign(js.PaperCase(c), consts) for c in ("i", "ii", "iii")] == [1, 1, -1]


# ------------------------------------------------------------------------------ full model
def test_full_model_optimum_tends_to_leading_order(v_opt):
    lo = np.array([v_opt.omega, v_opt.alpha, v_opt.delta])
    start = dict(omega=v_opt.omega * 1.1, alpha=v_opt.alpha * 0.9, delta=v_opt.delta)
    diffs = []
    for eps in (0.05, 0.1):
        r = js.optimize("V", "i", model="full", epsilon=eps, start=start)
        assert r.converged and r.model == "full" and r.epsilon == eps
        assert r.V / eps**2 == pytest.approx(v_opt.V, rel=1e-2)
        diffs.append(np.abs(np.array([r.omega, r.alpha, r.delta]) / lo - 1))
    assert np.all(diffs[0] < 1e-2)
    ratio = diffs[1][0] / diffs[0][0]  # omega_v: the gap shrinks like epsilon^2
    assert 3.0 < ratio < 5.0


# ------------------------------------------------------------------------------------ CLI
def run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def test_cli_default_json(capsys, v_opt):
    rc, out, err = run(capsys, "optimize", "--json")
    assert rc == 0, err
    res = json.loads(out)
    assert list(res)[:len(KEYS)] == KEYS
    assert (res["case"], res["objective"], res["model"]) == ("i", "V", "leading-order")
    assert res["omega"] == pytest.approx(v_opt.omega, rel=1e-9)
    assert res["converged"] is True and res["at_bound"] == []
    assert (res["status"], res["reason"], res["method"]) == ("converged", "", "lbfgs")


def test_cli_fix_bounds_and_readable(capsys):
    rc, out, err = run(capsys, "optimize", "--objective", "X", "--fix", "alpha=10.88",
                       "--bounds", "delta=0.5:2.5")
    assert rc == 0, err
    assert "maximum of X" in out and "(fixed)" in out and "(at bound)" in out
    assert "note:" in out and "constrained" in out
    rc, out, err = run(capsys, "optimize", "--objective", "eta", "--json")
    res = json.loads(out)
    assert rc == 0 and res["at_bound"] == ["omega"] and res["supremum"] is True


@pytest.mark.parametrize("argv", [
    ["--fix", "foo=1"], ["--bounds", "alpha=5:1"], ["--model", "full"], ["--fix", "omega=-1"],
    ["--bounds", "delta=abc"], ["--fix", "alpha"], ["--epsilon", "0.1"], ["--case", "iv"],
    ["--objective", "P"], ["--starts", "0"], ["--model", "full", "--epsilon", "nan"],
])
def test_cli_bad_input_exits_2_with_one_line(capsys, argv):
    rc, out, err = run(capsys, "optimize", *argv)
    assert rc == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and err.startswith("jaxswim")


def test_cli_reproduce_bad_out(capsys, tmp_path):
    rc, out, err = run(capsys, "reproduce", "table1", "--out", tmp_path / "missing")
    assert rc == 2 and "--out" in err


@pytest.mark.slow
def test_design_tolerance_from_the_exact_hessian_matches_direct_evaluation():
    # case (i) speed optimum, full model: each tolerance is the relative change that alone
    # costs 1% of V; a direct evaluation there loses 1% within 10% (the quadratic model's
    # error), and the Hessian of log V is symmetric and negative definite at the maximum
    eps = 0.3
    r = js.optimize("V", "i", model="full", epsilon=eps, n_starts=2, seed=0, tolerance=True)
    assert r.converged
    H = np.asarray(r.hessian)
    assert H.shape == (3, 3)
    np.testing.assert_allclose(H, H.T, rtol=1e-8, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(H) < 0)
    assert set(r.tolerance) == {"omega", "alpha", "delta"}
    for k, t in r.tolerance.items():
        assert t is not None and 0 < t < 1
        d = dict(r.design)
        d[k] *= 1 + t
        V = float(js.nondimensional_metrics("i", d["omega"], d["alpha"], d["delta"], 3.0,
                                            eps)[0])
        loss = 1 - V / r.value
        print(k, t, loss)
        assert 0.009 <= loss <= 0.011, (k, t, loss)
    steps = [p["log_step"] for p in r.principal]
    assert len(steps) == 3 and steps == sorted(steps)
    d = r.to_dict()
    assert d["hessian"] == r.hessian and d["tolerance"] == r.tolerance
    assert "hessian" not in js.optimize("V", "i", n_starts=1, seed=0).to_dict()


def test_tolerance_flag_must_be_a_bool():
    with pytest.raises(ValueError, match="tolerance"):
        js.optimize("V", "i", n_starts=1, tolerance="yes")


def test_cli_optimize_tolerance_json(capsys):
    rc = main(["optimize", "--case", "i", "--model", "full", "--epsilon", "0.3", "--starts", "2",
               "--tolerance", "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["hessian"]) == 3 and set(out["tolerance"]) == {"omega", "alpha", "delta"}
    assert all(0 < t < 1 for t in out["tolerance"].values())


# -------------------------------------------------------------- failure reasons and throw
def test_iteration_limit_is_reported_or_raised():
    with pytest.raises(RuntimeError, match="iteration limit") as info:
        js.optimize("V", "i", max_iterations=2)
    r = info.value.result  # nothing computed is lost
    assert not r.converged and r.status == "max_iterations" and r.iterations == 2
    r2 = js.optimize("V", "i", max_iterations=2, throw=False)
    assert r2.status == "max_iterations" and "iteration limit" in r2.reason
    assert r2.to_dict()["status"] == "max_iterations" and r2.grad_norm > 1e-8
    assert set(r2.starts["status"]) == {"max_iterations"}
    assert r2.omega == r.omega


def test_a_start_with_a_nonpositive_objective_is_not_converged():
    """A log objective is undefined where f <= 0 (a design swimming backwards): such a start
    is reported 'nonpositive', never 'converged' with a zero gradient at iteration 0, and it
    loses to any start that swims forwards, even one that did not converge."""
    fix = {"alpha": 10.0, "delta": 2.0}

    def lean(m):  # positive for omega > 0.1 only
        return m["V"] * (m["omega"] - 0.1)

    both = js.optimize(lean, "i", fix=fix, start={"omega": [0.01, 1.0]}, log_objective=True,
                       throw=False)
    assert list(both.starts["status"][:1]) == ["nonpositive"]
    assert not both.starts["converged"][0] and both.starts["iterations"][0] == 0
    assert both.starts["value"][0] < 0 and both.omega > 0.1 and both.value > 0
    # only backward starts: not converged, and said why
    back = js.optimize(lean, "i", fix=fix, start={"omega": [0.01, 0.05]}, log_objective=True,
                       throw=False)
    assert not back.converged and back.status == "nonpositive" and back.value < 0
    assert set(back.starts["status"]) == {"nonpositive"} and "not positive" in back.reason


@pytest.mark.parametrize("kwargs,match", [
    (dict(method="bfgs"), "method"), (dict(throw=1), "throw"), (dict(method=None), "method")])
def test_bad_method_or_throw(kwargs, match):
    with pytest.raises(ValueError, match=match):
        js.optimize("V", "i", **kwargs)


# ----------------------------------------------------------------------- Newton's method
@pytest.mark.slow
def test_newton_agrees_with_lbfgs_and_converges_faster():
    """The projected Newton method on the exact Hessian reaches the same full-model optimum
    as L-BFGS from the same starts, in fewer iterations."""
    kw = dict(model="full", epsilon=0.3, n_starts=2, seed=1)
    lb = js.optimize("V", "i", **kw)
    nt = js.optimize("V", "i", method="newton", **kw)
    assert nt.converged and nt.method == "newton" and nt.status == "converged"
    for k in ("omega", "alpha", "delta"):
        assert getattr(nt, k) == pytest.approx(getattr(lb, k), rel=1e-6), k
    assert nt.V == pytest.approx(lb.V, rel=1e-12)
    assert np.all(nt.starts["iterations"] < lb.starts["iterations"])
    assert nt.grad_norm < 1e-8


def test_cli_newton_and_throw(capsys):
    # (the same problem and number of starts as above: the compiled loop is reused)
    argv = ["optimize", "--model", "full", "--epsilon", "0.3", "--starts", "2", "--seed", "1",
            "--method", "newton", "--json"]
    rc, out, err = run(capsys, *argv)
    assert rc == 0, err
    res = json.loads(out)
    assert (res["method"], res["status"], res["reason"]) == ("newton", "converged", "")
    assert res["grad_norm"] < 1e-8
    rc, out, err = run(capsys, "optimize", "--method", "bfgs")
    assert rc == 2 and "--method" in err


def test_newton_respects_bounds_and_fixed_values():
    r = js.optimize("V", "i", model="full", epsilon=0.3, n_starts=2, seed=1, method="newton",
                    bounds={"delta": (0.5, 1.2)}, fix={"alpha": 8.0})
    assert r.converged and r.at_bound == ["delta"] and r.delta == pytest.approx(1.2, rel=1e-12)
    assert r.alpha == 8.0 and r.bound_gain["delta"] > 0


@pytest.mark.slow
@pytest.mark.parametrize("case", ["i", "ii", "iii"])
def test_newton_table1_speed_optima(case):
    # both to gtol = 1e-10 (at the default 1e-8, Newton may stop just below it: case iii
    # ends at 9.6e-9 after 6 iterations)
    lb = js.optimize("V", case, gtol=1e-10)
    nt = js.optimize("V", case, method="newton", gtol=1e-10)
    for k in ("omega", "alpha", "delta"):
        assert getattr(nt, k) == pytest.approx(getattr(lb, k), rel=1e-6), k
    assert nt.grad_norm < 1e-10 and nt.iterations < lb.iterations
