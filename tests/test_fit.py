"""js.fit and `jaxswim fit`: fitting the paper's swimmer (case i, SI units) to speeds.

Oracles: the data are made by another route than the fit's (the package's Table I
conversion, `Swimmer.to_nondimensional`, then `steady_state` one design at a time), so the
fit's SI conversion is tested, not assumed; the exact Jacobian against central differences;
the Fisher standard errors against the profile likelihood (a nearly linear problem: they
must agree); a fit with estimated noise against the same fit given that noise; a
one-frequency data set, which cannot determine two parameters.
"""

import json
import math

import numpy as np
import pytest

import jaxswim as js
from jaxswim import _fit
from jaxswim._cli import main

# case i in SI: r = 2 um, l = 4 um (delta 2), water, B0 = 5 mT; h makes t_m = 0.05 s and
# k makes alpha = 10 (Table I): a Fig. 2(a)-like swimmer, driven at epsilon = 0.8
R, LEN, MU, B0, EPS = 2e-6, 4e-6, 1e-3, 5e-3, 0.8
T_M = 0.05
H = 8 * math.pi * MU * R**3 / (3 * B0 * T_M)
K = 10 * math.pi * MU * R**3 / (6 * T_M)
FIXED = dict(r=R, l=LEN, B0=B0, epsilon=EPS)
FREQ = np.geomspace(0.5, 12.0, 8)  # Hz: omega t_m from 0.16 to 3.8


def _truth(f, k=K, h=H):
    """V [m/s] of the SI swimmer by the Table I route, one design at a time."""
    out = []
    for w in 2 * np.pi * np.atleast_1d(f):
        si = js.Swimmer(r=R, l=LEN, gamma=3.0, mu=MU, k=k, h_tail=h, h_head=0.0, B0=B0,
                        omega=w, epsilon=EPS)
        nd = si.to_nondimensional("i")
        sw = js.Swimmer.nondimensional("i", float(nd.omega), float(nd.alpha),
                                       float(nd.delta), 3.0, EPS)
        out.append(float(js.steady_state(sw).V) * float(si.scales("i").speed))
    return np.array(out)


@pytest.fixture(scope="module")
def truth():
    return _truth(FREQ)


@pytest.fixture(scope="module")
def noisy(truth):
    err = 0.02 * np.max(np.abs(truth))
    rng = np.random.default_rng(7)
    return dict(f=FREQ, V=truth + err * rng.standard_normal(truth.size),
                V_err=np.full(truth.size, err))


@pytest.fixture(scope="module")
def noisy_fit(noisy):
    return js.fit(noisy, "paper-i", ["k", "h"], FIXED, starts=2)


def test_noise_free_data_give_back_the_swimmer(truth):
    # exact data, any weights: the minimum is the truth, to the collocation's accuracy
    res = js.fit(dict(f=FREQ, V=truth, V_err=np.full(truth.size, 1e-3 * np.max(truth))),
                 "paper-i", ["k", "h"], FIXED, starts=2, intervals=False)
    assert res.status == "converged", res.reason
    assert res.estimate["k"] == pytest.approx(K, rel=1e-6)
    assert res.estimate["h"] == pytest.approx(H, rel=1e-6)
    assert res.chi2 < 1e-8
    assert res.identifiable["all"]


def test_jacobian_is_exact(noisy_fit):
    # the fit's Jacobian (forward mode through the collocation) against central differences
    prog = noisy_fit._program
    x = prog.log_of(noisy_fit.estimate)
    w = 2 * np.pi * FREQ
    cols = (w, np.full(w.size, B0), np.full(w.size, EPS))
    _, J, st = prog.evaluate_rows(x, *cols)
    assert np.all(st == 0)
    for i in range(2):
        e = np.zeros(2)
        e[i] = 1e-5
        fd = (prog.evaluate_rows(x + e, *cols)[0] - prog.evaluate_rows(x - e, *cols)[0]) / 2e-5
        np.testing.assert_allclose(J[:, i], fd, rtol=1e-6, atol=1e-9 * np.max(np.abs(fd)))


def test_profile_and_fisher_intervals_agree(noisy_fit, noisy):
    res = noisy_fit
    assert res.status == "converged", res.reason
    assert res.dof == FREQ.size - 2 and res.noise == "given"
    for name, true in (("k", K), ("h", H)):
        lo, hi = res.interval_95[name]
        wlo, whi = res.interval_wald[name]
        assert lo < res.estimate[name] < hi
        # nearly linear in log parameters at 2% noise: the two intervals agree to 10% of
        # their width (a strongly curved profile would not)
        assert abs(lo - wlo) < 0.1 * (whi - wlo) and abs(hi - whi) < 0.1 * (whi - wlo)
        assert res.stderr[name] == pytest.approx(
            res.estimate[name] * math.sqrt(res.covariance_log[res.free.index(name)]
                                           [res.free.index(name)]))
    # a profile endpoint is where the re-minimised chi2 has risen by chi2_1(95%) = 3.841
    prog = res._program
    w = np.full(FREQ.size, 1.0) * noisy["V_err"]
    problem = _fit._Problem(prog, res.data, w, np.full(FREQ.size, B0), np.full(FREQ.size, EPS))
    x = np.log([res.interval_95["k"][1], res.estimate["h"]])
    _, chi2, *_ = _fit._lm(problem, x, np.array([False, True]))
    assert chi2 - res.chi2 == pytest.approx(3.841, abs=2e-3)
    assert abs(res.correlation[0][1]) < 1 and res.correlation[0][0] == pytest.approx(1.0)


def test_estimated_noise_is_the_given_noise_rescaled(noisy, noisy_fit):
    est = js.fit(dict(f=noisy["f"], V=noisy["V"]), "paper-i", ["k", "h"], FIXED, starts=2,
                 intervals=False)
    assert est.noise == "estimated" and est.chi2 == pytest.approx(est.dof)
    # the same minimum; the standard errors scale with the estimated sigma
    scale = est.sigma / noisy["V_err"][0]
    assert scale == pytest.approx(math.sqrt(noisy_fit.chi2 / noisy_fit.dof), rel=1e-8)
    for name in ("k", "h"):
        assert est.estimate[name] == pytest.approx(noisy_fit.estimate[name], rel=1e-7)
        assert est.stderr[name] == pytest.approx(noisy_fit.stderr[name] * scale, rel=1e-6)


def test_one_frequency_cannot_determine_two_parameters(truth):
    res = js.fit(dict(f=FREQ[3:4], V=truth[3:4], V_err=[0.02 * truth[3]]), "paper-i",
                 ["k", "h"], FIXED, starts=1)
    ident = res.identifiable
    assert not ident["all"] and len(ident["undetermined"]) == 1
    assert "k" in ident["undetermined"][0] and "h" in ident["undetermined"][0]
    assert "do not determine" in res.reason
    # no finite error bars where there is no information, and unbounded profiles
    assert not all(math.isfinite(v) for v in res.stderr.values())
    assert any(None in res.interval_95[n] for n in ("k", "h"))


def test_cli_json_and_plot(tmp_path, noisy, noisy_fit, capsys):
    path = tmp_path / "speeds.csv"
    with open(path, "w") as fh:
        fh.write("# synthetic\nf,V,V_err\n")
        for f, v, e in zip(noisy["f"], noisy["V"], noisy["V_err"]):
            fh.write(f"{float(f)!r},{float(v)!r},{float(e)!r}\n")
    fig = tmp_path / "fit.png"
    rc = main(["--no-cache", "fit", str(path), "--model", "paper-i", "--free", "k,h",
               "--fix", f"r={R},l={LEN}", "--fix", f"B0={B0},epsilon={EPS}", "--starts", "2",
               "--json", "--plot", str(fig)])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("model", "free", "estimate", "stderr", "interval_95", "correlation", "chi2",
                "dof", "residuals", "status", "reason", "identifiable"):
        assert key in out
    assert out["free"] == ["k", "h"] and out["status"] == "converged"
    assert out["estimate"]["k"] == pytest.approx(noisy_fit.estimate["k"], rel=1e-7)
    assert out["units"]["k"] == "N m/rad" and fig.stat().st_size > 1000


@pytest.mark.parametrize("text, message", [
    ("", "empty data file"),
    ("f,V\n", "no data rows"),
    ("f,speed\n1,2\n", "unknown column 'speed'"),
    ("f,V_err\n1,2\n", "missing column V"),
    ("f,V\n1,abc\n", "column V must hold numbers"),
    ("f,V\n-1,1e-6\n", "column f must be positive"),
    ("f,omega,V\n1,2,3\n", "exactly one"),
    ("f,V,V_err\n1,1e-6,0\n", "column V_err must be positive"),
    ("f,V\n1,nan\n", "column V must be finite"),
    ("f,V\n1\n", "line 2 has 1 fields"),
])
def test_bad_data_files(tmp_path, text, message):
    path = tmp_path / "d.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        js.load_fit_data(path)


@pytest.mark.parametrize("kw, message", [
    (dict(free=["stiffness"]), "unknown parameter 'stiffness'"),
    (dict(free=["k", "r"]), "both free and fixed"),
    (dict(free=["B0"]), "cannot be fitted"),
    (dict(fixed=dict(r=R, l=LEN, epsilon=EPS)), "B0 is needed"),
    (dict(fixed=dict(r=R, l=LEN, B0=-1.0, epsilon=EPS)), "B0 must be positive"),
    (dict(fixed=dict(r=R, B0=B0, epsilon=EPS)), "l \\[m\\] .* must be fixed or free"),
    (dict(model="paper-iv"), "model must be one of"),
    (dict(order="second"), "order must be"),
    (dict(starts=0), "starts must be an integer >= 1"),
    (dict(guess={"k": -1.0}), "guess k must be a positive number"),
    (dict(guess={"r": 1.0}), "not free"),
])
def test_bad_fit_arguments(kw, message):
    args = dict(model="paper-i", free=["k", "h"], fixed=FIXED)
    args.update(kw)
    data = dict(f=[1.0, 2.0, 3.0], V=[1e-6, 2e-6, 1e-6])
    with pytest.raises(ValueError, match=message):
        js.fit(data, args.pop("model"), args.pop("free"), args.pop("fixed"), **args)


@pytest.mark.parametrize("argv, message", [
    (["--model", "paper-iv", "--free", "k"], "--model must be one of"),
    (["--model", "paper-i", "--free", "k", "--fix", "r"], "--fix must be NAME=VALUE"),
    (["--model", "paper-i", "--free", "k", "--fix", "r=x"], "--fix r must be a number"),
    (["--model", "paper-i", "--free", "k", "--links", "4"], "--links applies to --model "
     "filament only"),
])
def test_cli_bad_input_exits_2_with_one_line(tmp_path, capsys, argv, message):
    path = tmp_path / "d.csv"
    path.write_text("f,V\n1,1e-6\n2,2e-6\n")
    assert main(["--no-cache", "fit", str(path), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err


# ------------------------------------------------------------------------ slow tier
def _filament_truth(f, A=1e-20, m=1.6e-9, L=50e-6, r=5e-6, b=5e-3, eps=1.0, mu=1e-3):
    """The 8-link filament's speed [m/s] by hand: Sp, Mn, delta of the preset
    (docs/theory/chain.md), the speed unit L omega."""
    zeta = 4 * math.pi * mu / 3.0
    out = []
    for w in 2 * np.pi * np.atleast_1d(f):
        ch = js.Chain.filament(8, L * (zeta * w / A) ** 0.25, m * b * L**2 / A, L / r,
                               epsilon=eps)
        out.append(float(js.steady_state(ch).V) * L * w)
    return np.array(out)


@pytest.mark.slow
def test_filament_fit_from_the_command_line(tmp_path):
    import subprocess
    import sys

    f = np.geomspace(1.0, 30.0, 12)
    V = _filament_truth(f)
    path = tmp_path / "filament.csv"
    path.write_text("f,V,V_err\n" + "".join(
        f"{a!r},{v!r},{0.01 * float(max(V))!r}\n" for a, v in zip(f.tolist(), V.tolist())))
    cmd = [sys.executable, "-m", "jaxswim", "fit", str(path), "--model", "filament",
           "--free", "bending_stiffness,magnetisation",
           "--fix", "length=5e-5,cargo_radius=5e-6,B0=5e-3,epsilon=1", "--json"]
    out = json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True,
                                    timeout=300).stdout)
    assert out["status"] == "converged" and out["identifiable"]["all"]
    assert out["estimate"]["bending_stiffness"] == pytest.approx(1e-20, rel=1e-6)
    assert out["estimate"]["magnetisation"] == pytest.approx(1.6e-9, rel=1e-6)
    for n in ("bending_stiffness", "magnetisation"):
        lo, hi = out["interval_95"][n]
        assert lo < out["estimate"][n] < hi


@pytest.mark.slow
def test_filament_length_and_stiffness_from_one_frequency():
    V = _filament_truth([5.0])
    res = js.fit(dict(f=[5.0], V=V, V_err=0.03 * V), "filament",
                 ["length", "bending_stiffness"],
                 dict(magnetisation=1.6e-9, cargo_radius=5e-6, B0=5e-3, epsilon=1.0),
                 guess=dict(length=50e-6), starts=1)
    assert not res.identifiable["all"]
    assert "length" in res.reason and "bending_stiffness" in res.reason
    assert not all(math.isfinite(v) for v in res.stderr.values())


@pytest.mark.slow
@pytest.mark.full_optimisation  # mostly running (tests/conftest.py)
def test_calibration_of_the_error_bars():
    # 200 synthetic data sets of the case (i) swimmer, 2% noise: the estimates are unbiased
    # within their standard error, the standardised errors are N(0, 1), and the 95% profile
    # intervals cover the truth as often as a binomial(200, 0.95) count allows (p > 0.01)
    from jaxswim._experiments.fit import calibrate, summary

    truth = {"k": K, "h": H}
    rows = calibrate(js, sets=200, order="full", model="paper-i", truth=truth, fixed=FIXED,
                     freq=FREQ, noise=0.02)
    s = summary(rows, truth)
    print(json.dumps(s, indent=1))
    assert s["converged"] == 200
    for n in truth:
        p = s["parameters"][n]
        assert abs(p["z_mean"]) < 3 * p["z_mean_stderr"]
        assert 0.85 < p["z_sd"] < 1.15
        assert p["profile_p_value"] > 0.01 and p["wald_p_value"] > 0.01
