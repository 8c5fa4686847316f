"""Input validation, unit round trips, the float64 policy and the batch API's per-design status.

Bad input from Python raises ``ValueError`` naming the parameter and its value; the batch API
never raises for a bad design but flags it ``INVALID`` with a reason.
"""

from __future__ import annotations

import math
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxswim as js

cf = js.closed_form

# A valid swimmer in normalised units (case (i) at Fig. 2(a)'s design, alpha=10, delta=2).
GOOD = dict(r=1.0, l=2.0, gamma=3.0, mu=1.0, k=10 * math.pi / 6, h_tail=8 * math.pi / 3,
            h_head=0.0, B0=1.0, omega=0.5, epsilon=0.2)
EPS = 0.2  # every full-model run here uses it, so all share one compilation


def names(name, value):
    """Regex: the parameter's name (as a word) and its value, e.g. ``omega=-1.0``."""
    return rf"(?<![A-Za-z_0-9]){re.escape(name)}\b.*{re.escape(name)}={re.escape(repr(value))}"




# ---------------------------------------------------------------- Swimmer(...) validation
BAD_POSITIVE = [0.0, -1.0, math.nan, math.inf, -math.inf]


@pytest.mark.parametrize("name", ["r", "l", "gamma", "mu", "B0", "omega"])
@pytest.mark.parametrize("value", BAD_POSITIVE)
def test_swimmer_rejects_nonpositive_or_nonfinite(name, value):
    with pytest.raises(ValueError, match=names(name, value)):
        js.Swimmer(**{**GOOD, name: value})


@pytest.mark.parametrize("value", [-1.0, -1e-30, math.nan, math.inf])
def test_swimmer_rejects_bad_stiffness(value):
    with pytest.raises(ValueError, match=names("k", value)):
        js.Swimmer(**{**GOOD, "k": value})


def test_swimmer_allows_zero_stiffness():
    sw = js.Swimmer(**{**GOOD, "k": 0.0})
    assert float(sw.k) == 0.0


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_swimmer_rejects_nonfinite_epsilon(value):
    with pytest.raises(ValueError, match=names("epsilon", value)):
        js.Swimmer(**{**GOOD, "epsilon": value})


@pytest.mark.parametrize("name", ["h_tail", "h_head"])
@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_swimmer_rejects_nonfinite_moment(name, value):
    with pytest.raises(ValueError, match=names(name, value)):
        js.Swimmer(**{**GOOD, name: value})


def test_swimmer_rejects_no_magnetic_moment():
    with pytest.raises(ValueError, match=r"h_tail.*h_head"):
        js.Swimmer(**{**GOOD, "h_tail": 0.0, "h_head": 0.0})


def test_swimmer_validates_arrays_elementwise():
    with pytest.raises(ValueError, match="omega"):
        js.Swimmer(**{**GOOD, "omega": np.array([0.5, -1.0, 2.0])})


# ---------------------------------------------------- Swimmer.nondimensional(...) validation
ND = dict(omega=0.5, alpha=10.0, delta=2.0, gamma=3.0, epsilon=EPS)


@pytest.mark.parametrize("case", js.CASES)
@pytest.mark.parametrize("name", ["omega", "delta", "gamma"])
@pytest.mark.parametrize("value", BAD_POSITIVE)
def test_nondimensional_rejects_nonpositive_or_nonfinite(case, name, value):
    with pytest.raises(ValueError, match=names(name, value)):
        js.Swimmer.nondimensional(case, **{**ND, name: value})


@pytest.mark.parametrize("value", [-1.0, -1e-12, math.nan, math.inf])
def test_nondimensional_rejects_bad_alpha(value):
    with pytest.raises(ValueError, match=names("alpha", value)):
        js.Swimmer.nondimensional("i", **{**ND, "alpha": value})


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_nondimensional_rejects_nonfinite_epsilon(value):
    with pytest.raises(ValueError, match=names("epsilon", value)):
        js.Swimmer.nondimensional("i", **{**ND, "epsilon": value})


@pytest.mark.parametrize("case", ["iv", "", "0", None, "I I"])
def test_nondimensional_rejects_unknown_case(case):
    with pytest.raises(ValueError, match=r"case.*" + re.escape(repr(case))):
        js.Swimmer.nondimensional(case, **ND)


def test_case_aliases():
    for alias, case in [("1", "i"), ("2", "ii"), ("3", "iii"), ("III", "iii")]:
        assert js.Swimmer.nondimensional(alias, **ND).to_nondimensional(case).case == case


def test_to_nondimensional_rejects_wrong_magnetisation():
    head = js.Swimmer.nondimensional("iii", **ND)
    for case in ("i", "ii"):
        with pytest.raises(ValueError, match="h_head"):
            head.to_nondimensional(case)
    tail = js.Swimmer.nondimensional("i", **ND)
    with pytest.raises(ValueError, match="h_tail"):
        tail.to_nondimensional("iii")
    with pytest.raises(ValueError, match="case"):
        tail.to_nondimensional("iv")


# ------------------------------------------------------------------------------ alpha = 0
def test_alpha_zero_leading_order_does_not_swim():
    """Sec. III: alpha -> 0 gives reciprocal motion and zero net speed (one magnetic link)."""
    lo = js.leading_order(js.Swimmer.nondimensional("i", 0.5, 0.0, 2.0, 3.0))
    assert float(cf.speed(0.5, 0.0, 2.0, 3.0)) == 0.0  # eq. (12): b1 is proportional to alpha
    assert abs(float(lo.V)) < 1e-14 and abs(float(lo.X)) < 1e-13
    assert float(lo.P) == pytest.approx(float(cf.power(0.5, 0.0, 2.0, 3.0)), rel=1e-10)
    assert float(lo.P) > 0.1  # it does work on the fluid, it just doesn't go anywhere


def test_alpha_zero_full_model_does_not_swim():
    ss = js.steady_state(js.Swimmer.nondimensional("i", 0.5, 0.0, 2.0, 3.0, EPS), throw=False)
    # V = 0 exactly (a rigid swimmer): the computed V is round-off, and the status says so
    assert ss.status_name() == "imprecise"
    assert abs(float(ss.V)) <= float(ss.V_error) < 1e-12
    assert float(ss.P) > 0.1 * EPS**2


# ----------------------------------------------------------------------------- round trips
@pytest.mark.parametrize("case", js.CASES)
def test_round_trip_nondimensional(case):
    w, a, d, g, e = 0.37, 4.2, 2.7, 2.5, 0.3
    sw = js.Swimmer.nondimensional(case, w, a, d, g, e)
    nd = sw.to_nondimensional(case)
    assert nd.case == case
    for got, want in zip(nd[1:], (w, a, d, g, e)):
        assert float(got) == pytest.approx(want, rel=1e-14)
    # the normalised swimmer has t_m = 1 and length unit 1
    s = sw.scales(case)
    assert float(s.time) == pytest.approx(1.0, rel=1e-14)
    assert float(s.length) == pytest.approx(1.0, rel=1e-14)
    assert float(s.time / s.t_k) == pytest.approx(a, rel=1e-14)


@pytest.fixture(scope="module")
def si_swimmer():
    """An SI case-(i) swimmer: B0 = 5 mT, r = 2 um, l = 4 um, water, f = 10 Hz."""
    return js.Swimmer(r=2e-6, l=4e-6, gamma=3.0, mu=1e-3, k=1e-18, h_tail=1e-13, h_head=0.0,
                      B0=5e-3, omega=2 * math.pi * 10, epsilon=EPS)


def test_si_to_nondimensional_matches_paper_definitions(si_swimmer):
    nd = si_swimmer.to_nondimensional("i")
    t_m = 8 * math.pi * 1e-3 * (2e-6) ** 3 / (3 * 5e-3 * 1e-13)  # Sec. III
    t_k = math.pi * 1e-3 * (2e-6) ** 3 / (6 * 1e-18)
    assert float(nd.omega) == pytest.approx(2 * math.pi * 10 * t_m, rel=1e-13)
    assert float(nd.alpha) == pytest.approx(t_m / t_k, rel=1e-13)
    assert float(nd.delta) == pytest.approx(2.0, rel=1e-14)
    assert float(nd.gamma) == 3.0 and float(nd.epsilon) == EPS


def _rescaled(sc, V, X, P, eta):
    return (V * sc.speed, X * sc.length, P * sc.power, eta * sc.efficiency)


def test_si_round_trip_same_metrics(si_swimmer):
    sw = si_swimmer
    nd = sw.to_nondimensional("i")
    sw_nd = js.Swimmer.nondimensional("i", nd.omega, nd.alpha, nd.delta, nd.gamma, nd.epsilon)
    back = sw_nd.to_nondimensional("i")
    for x, y in zip(nd[1:], back[1:]):
        assert float(x) == pytest.approx(float(y), rel=1e-14)
    sc = sw.scales("i")
    assert float(sc.speed) == pytest.approx(float(sc.length / sc.time))
    # leading order: SI swimmer vs the normalised one, rescaled with the case's units
    lo_si, lo_nd = js.leading_order(sw), js.leading_order(sw_nd)
    got = (lo_si.V, lo_si.X, lo_si.P, lo_si.eta)
    want = _rescaled(sc, lo_nd.V, lo_nd.X, lo_nd.P, lo_nd.eta)
    for name, g, w in zip("V X P eta".split(), got, want):
        assert float(g) == pytest.approx(float(w), rel=1e-10), name
    # and the closed form, in normalised units
    assert float(lo_nd.V) == pytest.approx(float(cf.speed(nd.omega, nd.alpha, nd.delta)),
                                           rel=1e-10)
    # full model too
    ss_si, ss_nd = js.steady_state(sw), js.steady_state(sw_nd)
    assert int(ss_si.status) == js.CONVERGED and int(ss_nd.status) == js.CONVERGED
    want = _rescaled(sc, ss_nd.V, ss_nd.X, ss_nd.P, ss_nd.eta)
    for name, g, w in zip("V X P eta".split(), (ss_si.V, ss_si.X, ss_si.P, ss_si.eta), want):
        assert float(g) == pytest.approx(float(w), rel=1e-8), name


# ------------------------------------------------------------------------ float64 policy
def test_float64_is_on_after_import():
    assert jax.config.jax_enable_x64 is True
    assert jnp.zeros(3).dtype == jnp.float64
    sw = js.Swimmer.nondimensional("i", 0.5, 10.0, 2.0)
    for f in ("r", "l", "gamma", "mu", "k", "h_tail", "h_head", "B0", "omega", "epsilon"):
        assert getattr(sw, f).dtype == jnp.float64, f
    assert cf.speed(jnp.asarray(0.5), 10.0, 2.0).dtype == jnp.float64
    assert js.Swimmer.nondimensional("i", np.float32(0.5), 10, 2).omega.dtype == jnp.float64
    assert js.leading_order(sw).V.dtype == jnp.float64
    js.ensure_x64()  # does not raise


def test_ensure_x64_raises_when_switched_off():
    sw = js.Swimmer.nondimensional("i", 0.5, 10.0, 2.0, 3.0, EPS)
    jax.config.update("jax_enable_x64", False)
    try:
        with pytest.raises(RuntimeError, match="float64|x64"):
            js.ensure_x64()
        with pytest.raises(RuntimeError, match="float64|x64"):
            js.leading_order(sw)
        with pytest.raises(RuntimeError, match="float64|x64"):
            js.steady_state(sw)
        with pytest.raises(RuntimeError, match="float64|x64"):
            js.steady_state_batch("i", [0.5], [10.0], [2.0], 3.0, EPS)
    finally:
        jax.config.update("jax_enable_x64", True)
    assert jax.config.jax_enable_x64 is True
    js.ensure_x64()


# ------------------------------------------------------------------ batch with bad designs
def test_steady_state_batch_mixed_valid_and_invalid():
    #           valid  delta=0  omega<0  valid  alpha=nan  eps=inf  valid  valid(alpha=0)
    omega = np.array([0.5, 0.5, -1.0, 1.3, 0.5, 0.5, 0.08, 0.5])
    alpha = np.array([10.0, 10.0, 10.0, 3.0, math.nan, 10.0, 40.0, 0.0])
    delta = np.array([2.0, 0.0, 2.0, 1.2, 2.0, 2.0, 4.0, 2.0])
    eps = np.array([EPS, EPS, EPS, 0.1, EPS, math.inf, EPS, EPS])
    bad = {1: "delta", 2: "omega", 4: "alpha", 5: "epsilon"}
    res = js.steady_state_batch("i", omega, alpha, delta, 3.0, eps)
    assert set(res) >= {"V", "X", "P", "eta", "status", "reason"}
    for i in range(omega.size):
        if i in bad:
            assert res["status"][i] == js.INVALID == 2, i
            for k in ("V", "X", "P", "eta"):
                assert np.isnan(res[k][i]), (i, k)
            assert bad[i] in res["reason"][i], (i, res["reason"][i])
            continue
        if alpha[i] == 0:  # V = 0 exactly: round-off, flagged as such
            assert js.RESULTS.name(res["status"][i]) == "imprecise", (i, res["reason"][i])
            assert "round-off" in res["reason"][i]
        else:
            assert res["status"][i] == js.CONVERGED == 0, (i, res["reason"][i])
            assert res["reason"][i] == ""
        ss = js.steady_state(js.Swimmer.nondimensional("i", omega[i], alpha[i], delta[i], 3.0,
                                                       eps[i]), throw=False)
        for k in ("V", "X", "P", "eta"):
            v = res[k][i]
            assert np.isfinite(v), (i, k)
            # abs: the alpha = 0 row has V, X = 0 up to roundoff
            assert v == pytest.approx(float(getattr(ss, k)), rel=1e-10, abs=1e-15), (i, k)
    # independent sanity: a converged small-amplitude design is near eps^2 x eq. (12)
    assert res["V"][0] == pytest.approx(EPS**2 * float(cf.speed(0.5, 10.0, 2.0)), rel=0.02)
