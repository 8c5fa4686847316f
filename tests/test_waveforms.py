"""Field waveforms: the general periodic drive and its optimisation (docs/theory/waveforms.md,
"Field waveforms" and "Waveform optimisation").

Oracles: the sinusoid reproduces today's numbers; the full-period collocation agrees with
the half-period one (odd drives) and with shooting (any drive); power equals dissipation;
a time shift changes nothing; at leading order the mean speed and power are sums over
harmonics of single-harmonic responses, which the automatic expansion and the engine's
small-amplitude limit both reproduce; under an RMS bound no waveform beats the best
sinusoid, and under a peak bound the optimiser beats the square-wave truncation.
"""

import json
import math
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxswim as js
from jaxswim._drive import peak

# case (i) at its Table I speed optimum
TABLE1 = dict(omega=0.571261193460283, alpha=10.878908122644802, delta=1.7016782241168131)
SW = js.Swimmer.nondimensional("i", TABLE1["omega"], TABLE1["alpha"], TABLE1["delta"],
                               epsilon=0.4)
EVEN = js.Waveform([1.0, 0.3, 0.2], [0.0, 0.1, -0.2])  # harmonics 1..3, even one present
ODD = js.Waveform([1.0, 0.0, 0.3], [0.0, 0.0, 0.2])


def rel(a, b):
    return abs(a - b) / max(abs(b), 1e-300)


def shifted(w, s):
    """Coefficients of ``w(tau + s)``."""
    k = np.arange(1, w.harmonics + 1)
    a, b = np.asarray(w.a), np.asarray(w.b)
    c, sn = np.cos(k * s), np.sin(k * s)
    return js.Waveform(a * c - b * sn, a * sn + b * c, actuation=w.actuation)


# ------------------------------------------------------------------------------- the model
def test_sinusoid_waveform_reproduces_the_sinusoid():
    ref = js.steady_state(SW)
    new = js.steady_state(SW.replace(waveform=js.Waveform.sinusoid()))
    assert new.method == ref.method
    for k in ("V", "P", "eta"):
        assert rel(float(getattr(new, k)), float(getattr(ref, k))) < 1e-12
    for model in (SW, js.Chain.filament(4, sp=3.0, mn=2.0, delta=10.0, epsilon=0.4)):
        lo0, lo1 = js.leading_order(model), js.leading_order(
            model.replace(waveform=js.Waveform.sinusoid()))
        assert rel(float(lo1.V), float(lo0.V)) < 1e-12
        assert rel(float(lo1.P), float(lo0.P)) < 1e-12


def test_half_wave_decided_from_the_coefficients():
    assert ODD.half_wave and not EVEN.half_wave
    assert js.Waveform.sinusoid().half_wave and js.Waveform.square(7).half_wave
    n = js.Collocation().nodes_for(0.4, ODD)
    assert js.steady_state(SW.replace(waveform=ODD)).method == f"collocation(n={n})"
    assert js.steady_state(SW.replace(waveform=EVEN)).method.endswith("full period)")


def test_full_period_equals_half_period_for_an_odd_drive():
    half = js.steady_state(SW.replace(waveform=ODD), stability=True)
    full = js.steady_state(SW.replace(waveform=js.Waveform(ODD.a, ODD.b, half_wave=False)),
                           stability=True)
    assert full.method.endswith("full period)") and not half.method.endswith("period)")
    for k in ("V", "P", "eta"):
        assert rel(float(getattr(full, k)), float(getattr(half, k))) < 1e-11
    mu_h = np.sort(np.abs(np.asarray(half.floquet)))
    mu_f = np.sort(np.abs(np.asarray(full.floquet)))
    np.testing.assert_allclose(mu_f, mu_h, rtol=1e-8, atol=1e-12)
    assert bool(half.stable) and bool(full.stable)


@pytest.mark.parametrize("actuation", ["direction", pytest.param("coils",
                                                                  marks=pytest.mark.slow)])
def test_full_period_collocation_matches_shooting(actuation):
    w = js.Waveform(EVEN.a, EVEN.b, actuation=actuation)
    col = js.steady_state(SW.replace(waveform=w))
    sh = js.shooting_steady_state(SW.replace(waveform=w))
    assert rel(float(sh.V), float(col.V)) < 1e-9
    assert rel(float(sh.P), float(col.P)) < 1e-9


def test_power_equals_dissipation_for_every_drive():
    rng = np.random.default_rng(3)
    for actuation in ("direction", "coils"):
        for _ in range(3):
            a, b = rng.normal(size=3) / np.arange(1, 4), rng.normal(size=3) / np.arange(1, 4)
            w = js.Waveform(a, b, actuation=actuation)
            ss = js.steady_state(SW.replace(waveform=w, epsilon=0.4 / w.peak()))
            assert rel(float(ss.P_dissipation), float(ss.P)) < 1e-10


def test_a_time_shift_changes_nothing():
    for w in (EVEN, js.Waveform(EVEN.a, EVEN.b, actuation="coils")):
        ref = js.steady_state(SW.replace(waveform=w))
        ref_lo = js.leading_order(SW.replace(waveform=w))
        for s in (0.7, 2.0):
            ss = js.steady_state(SW.replace(waveform=shifted(w, s)))
            assert rel(float(ss.V), float(ref.V)) < 1e-10
            assert rel(float(ss.P), float(ref.P)) < 1e-10
            lo = js.leading_order(SW.replace(waveform=shifted(w, s)))
            assert rel(float(lo.V), float(ref_lo.V)) < 1e-12


@pytest.mark.parametrize("model", [
    js.Swimmer.nondimensional("i", 0.5, 10.0, 2.0),
    # case iii: 27 s of a clean-cache default run, the slow tier's (case i holds it)
    pytest.param(js.Swimmer.nondimensional("iii", 0.05, 0.7, 1.5), marks=pytest.mark.slow),
    pytest.param(js.Chain.filament(3, sp=3.0, mn=2.0, delta=10.0), marks=pytest.mark.slow)],
    ids=["i", "iii", "filament3"])
def test_leading_order_is_a_sum_over_harmonics(model):
    """V_2 = sum_k (a_k^2 + b_k^2) V_1(k omega), the same for P (issue 12's identity)."""
    w = js.Waveform([0.7, -0.4, 0.3, 0.2], [0.1, 0.5, 0.0, -0.3])
    ch = model.chain() if isinstance(model, js.Swimmer) else model
    for actuation in ("direction", "coils"):
        lo = js.leading_order(ch.replace(waveform=js.Waveform(w.a, w.b, actuation=actuation)))
        single = [js.leading_order(ch.replace(omega=k * ch.omega)) for k in range(1, 5)]
        weight = np.asarray(w.a) ** 2 + np.asarray(w.b) ** 2
        V = sum(wk * float(s.V) for wk, s in zip(weight, single))
        P = sum(wk * float(s.P) for wk, s in zip(weight, single))
        assert rel(float(lo.V), V) < 1e-10
        assert rel(float(lo.P), P) < 1e-10


def test_engine_small_amplitude_limit_reproduces_the_harmonic_sum():
    """V(eps)/eps^2 tends to the sum at rate eps^2; its Richardson limit from eps = 1e-3,
    2e-3 reproduces the sum to 1e-10."""
    ch = SW.chain()
    single = [float(js.leading_order(ch.replace(omega=k * ch.omega)).V) for k in (1, 2, 3)]
    weight = np.asarray(EVEN.a) ** 2 + np.asarray(EVEN.b) ** 2
    V2 = float(np.dot(weight, single))
    cfg = js.Collocation(n=16)

    def coef(eps):
        ss = js.steady_state(ch.replace(waveform=EVEN, epsilon=eps), cfg)
        return float(ss.V) / eps**2

    eps = np.array([0.02, 0.04, 0.08])
    err = np.array([abs(coef(e) - V2) for e in eps])
    rate = np.polyfit(np.log(eps), np.log(err), 1)[0]
    assert abs(rate - 2.0) < 0.05
    c1, c2 = coef(1e-3), coef(2e-3)
    assert rel((4 * c1 - c2) / 3, V2) < 1e-10


def test_coils_and_direction_agree_at_leading_order_only():
    wc = js.Waveform(EVEN.a, EVEN.b, actuation="coils")
    lo_d, lo_c = js.leading_order(SW.replace(waveform=EVEN)), js.leading_order(
        SW.replace(waveform=wc))
    assert rel(float(lo_c.V), float(lo_d.V)) < 1e-12
    full_d = js.steady_state(SW.replace(waveform=EVEN, epsilon=0.6))
    full_c = js.steady_state(SW.replace(waveform=wc, epsilon=0.6))
    assert rel(float(full_c.V), float(full_d.V)) > 1e-3


def test_gradient_through_the_full_period_engine():
    def V(c):
        w = js.Waveform(c[:3], c[3:], half_wave=False)
        return js.steady_state(SW.replace(waveform=w), js.Collocation(n=16)).V

    c0 = jnp.concatenate([EVEN.a, EVEN.b])
    g = np.asarray(jax.grad(V)(c0))
    h = 1e-5
    for j in (1, 4):
        e = np.zeros(6)
        e[j] = h
        fd = (float(V(c0 + e)) - float(V(c0 - e))) / (2 * h)
        assert abs(g[j] - fd) < 1e-7 * max(abs(fd), 1e-6)


def test_peak_is_the_true_maximum():
    rng = np.random.default_rng(0)
    tau = np.linspace(0, 2 * math.pi, 400001)
    for K in (1, 3, 7, 15):
        a, b = rng.normal(size=K), rng.normal(size=K)
        k = np.arange(1, K + 1)
        dense = np.max(np.abs(np.sin(np.outer(tau, k)) @ a + np.cos(np.outer(tau, k)) @ b))
        p = peak(a, b)
        # the dense maximum is within h^2/8 max|w''| of the true one (h the spacing)
        h = tau[1] - tau[0]
        bound = h**2 / 8 * np.sum(k**2 * (np.abs(a) + np.abs(b)))
        assert dense - 1e-13 <= p <= dense + bound
    assert abs(js.Waveform.square(7).peak() - 1.0) < 1e-13


def test_invalid_waveforms_raise():
    with pytest.raises(ValueError, match="K >= 1"):
        js.Waveform([])
    with pytest.raises(ValueError, match="shape of a"):
        js.Waveform([1.0, 0.0], [1.0])
    with pytest.raises(ValueError, match="finite"):
        js.Waveform([1.0, float("nan")])
    with pytest.raises(ValueError, match="actuation"):
        js.Waveform([1.0], actuation="rotating")
    with pytest.raises(ValueError, match="odd harmonics only"):
        js.Waveform([1.0, 0.5], half_wave=True)
    with pytest.raises(ValueError, match="waveform must be"):
        SW.replace(waveform=[1.0, 0.0])
    with pytest.raises(ValueError, match="FourierSolve"):
        js.steady_state(SW.replace(waveform=EVEN), js.Collocation(solver=js.FourierSolve()))
    with pytest.raises(ValueError, match="harmonics K"):
        js.Waveform.square(0)


# ------------------------------------------------------------------------- optimisation
def test_rms_bound_no_waveform_beats_the_best_sinusoid():
    """Under an RMS bound with omega free the optimum is one harmonic: the best sinusoid."""
    fix = {k: TABLE1[k] for k in ("alpha", "delta")}
    # omega starts away from its optimum: the optimiser finds it (no inner sinusoid search)
    res = js.optimize("V", "i", waveform=3, constraint="rms", fix=fix, n_starts=4,
                      start={"omega": 0.3})
    assert res.converged and res.sinusoid["converged"]
    assert abs(res.gain - 1.0) < 1e-8
    energy = np.asarray(res.a) ** 2 + np.asarray(res.b) ** 2
    assert energy.max() / energy.sum() > 1 - 1e-6
    assert abs(res.rms - 1 / math.sqrt(2)) < 1e-9
    # the best sinusoid is the Table I optimum
    assert rel(res.sinusoid["V"], 0.0031045344228632994) < 1e-8
    # the one harmonic k runs at k omega = omega_v, the sinusoid's optimal frequency
    k = int(np.argmax(energy)) + 1
    assert rel(k * res.omega, TABLE1["omega"]) < 1e-4


@pytest.mark.parametrize("K", [3, pytest.param(7, marks=pytest.mark.slow)])
def test_peak_bound_beats_the_square_wave_truncation(K):
    res = js.optimize("V", "i", waveform=K, constraint="peak", fix=TABLE1)
    assert res.converged
    sq = float(js.leading_order(SW.replace(waveform=js.Waveform.square(K))).V)
    assert res.value >= sq * (1 - 1e-12)
    assert res.gain > 1.3
    tau = np.linspace(0, 2 * math.pi, 200001)
    assert np.max(np.abs(js.Waveform(res.a, res.b)(jnp.asarray(tau)))) <= 1 + 1e-12
    # the reported value is the applied waveform's
    assert rel(float(js.leading_order(SW.replace(waveform=res.waveform)).V), res.V) < 1e-12


def test_full_model_waveform_optimum_is_the_applied_waveform():
    res = js.optimize("V", "i", waveform=3, constraint="peak", fix=TABLE1, model="full",
                      epsilon=0.3, n_starts=2)
    assert res.converged and res.gain >= 1.0
    assert res.peak <= 1 + 1e-12
    ss = js.shooting_steady_state(SW.replace(waveform=res.waveform, epsilon=0.3))
    assert rel(float(ss.V), res.V) < 1e-8
    d = res.to_dict()
    assert len(d["waveform"]["a"]) == 3 and d["waveform"]["units"] == "rad"
    assert abs(d["waveform"]["peak"] - 0.3 * res.peak) < 1e-12


def test_invalid_waveform_optimisation_raises():
    for kw, match in ((dict(waveform=0), "harmonics K"), (dict(waveform=3, constraint="max"),
                                                          "constraint"),
                      (dict(waveform=3, actuation="x"), "actuation"),
                      (dict(waveform=3, parity="even"), "parity"),
                      (dict(constraint="peak"), "waveform"),
                      (dict(waveform=3, gtol=1e-6), "gtol")):
        with pytest.raises(ValueError, match=match):
            js.optimize("V", "i", fix=TABLE1, **kw)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "jaxswim", *args], capture_output=True,
                          text=True, timeout=600)


def test_cli_waveform_errors_exit_2_with_one_line():
    for bad in (["--waveform", "0"], ["--waveform", "3", "--constraint", "max"],
                ["--waveform", "3", "--actuation", "x"], ["--constraint", "peak"]):
        r = _cli("optimize", "--case", "i", *bad)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr


@pytest.mark.slow
def test_cli_waveform_json():
    fix = [f"--fix={k}={v!r}" for k, v in TABLE1.items()]
    r = _cli("optimize", "--case", "i", "--waveform", "3", "--constraint", "rms", *fix,
             "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    for key in ("V", "X", "P", "eta", "omega", "converged", "waveform", "sinusoid", "gain"):
        assert key in out
    assert len(out["waveform"]["a"]) == len(out["waveform"]["b"]) == 3
    assert abs(out["gain"] - 1.0) < 1e-8 and "V" in out["sinusoid"]


def test_slsqp_iteration_limit_grows_with_the_variables():
    """The default limit is 200, or 10 per variable where that is more (the 16-link profiles
    with a 5-harmonic waveform need more than 200: docs/guides/profiles.md); a given limit is
    kept, and a bad one is refused by name."""
    from jaxswim._waveforms import iteration_limit
    assert iteration_limit(None, 13) == 200 and iteration_limit(None, 20) == 200
    assert iteration_limit(None, 45) == 450 and iteration_limit(50, 45) == 50
    with pytest.raises(ValueError, match="max_iterations must be a positive integer"):
        js.optimize_waveform("V", "i", harmonics=2, max_iterations=0)
