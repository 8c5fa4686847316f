"""SI interface (jaxswim._units): conversions, Table I scalings, round trips, validation."""

from __future__ import annotations

import math

import pytest

import jaxswim as js
from jaxswim._predict import leading_order_si
from jaxswim._units import MT, UM, PhysicalSwimmer, physical_swimmer

WALKER = dict(B0=4 * MT, epsilon=1.0, r=0.24 * UM, delta=5.5, a=0.11 * UM, h=1.4e-16,
              mu=1e-3, f=80.0)
DREYFUS = dict(B0=8.9 * MT, epsilon=1.16, r=3.1 * UM, delta=7.7, a=0.5 * UM, m=4e-6,
               mu=1e-3, f=10.0)
GAO = dict(B0=1 * MT, epsilon=0.811, r=0.625 * UM, delta=9.28, a=0.2 * UM, h=9e-14, mu=1e-3,
           f=10.0)


def test_walker_frequency_by_hand():
    # Table I, case (i): t_m = 8 pi mu r^3 / (3 B0 h), omega = 2 pi f t_m
    t_m = 8 * math.pi * 1e-3 * (0.24e-6) ** 3 / (3 * 4e-3 * 1.4e-16)
    assert t_m == pytest.approx(2.0681e-4, rel=1e-4)
    sw = physical_swimmer("i", **WALKER)
    assert float(sw.scales().time) == pytest.approx(t_m, rel=1e-12)
    assert sw.omega == pytest.approx(2 * math.pi * 80 * t_m, rel=1e-12)
    assert sw.omega == pytest.approx(0.10395, rel=1e-4)


def test_dreyfus_frequency_by_hand():
    # Table I, case (ii): t'_m = 8 pi mu r^2 / (3 B0 m), independent of l (docs/theory/corrections.md, Corrections, item 11: with pi)
    t_m = 8 * math.pi * 1e-3 * (3.1e-6) ** 2 / (3 * 8.9e-3 * 4e-6)
    assert t_m == pytest.approx(2.2614e-6, rel=1e-4)
    sw = physical_swimmer("ii", **DREYFUS)
    assert sw.omega == pytest.approx(2 * math.pi * 10 * t_m, rel=1e-12)
    assert sw.omega == pytest.approx(1.42093e-4, rel=1e-4)
    assert sw.h == pytest.approx(4e-6 * 7.7 * 3.1e-6, rel=1e-12)  # h = m l


@pytest.mark.parametrize("case,inputs", [("i", WALKER), ("ii", DREYFUS), ("iii", GAO)])
def test_table1_scalings(case, inputs):
    sw = physical_swimmer(case, k=3e-18, **inputs)
    s = sw.scales()
    L = sw.l if case == "iii" else sw.r
    assert float(s.length) == pytest.approx(L, rel=1e-14)
    if case == "ii":
        t_m = 8 * math.pi * sw.mu * sw.r**2 / (3 * sw.B0 * sw.m)
        # t'_m = delta t_m with t_m the case-(i) time of the moment h = m l
        t_i = 8 * math.pi * sw.mu * sw.r**3 / (3 * sw.B0 * sw.h)
        assert t_m == pytest.approx(sw.delta * t_i, rel=1e-12)
    else:
        t_m = 8 * math.pi * sw.mu * L**3 / (3 * sw.B0 * sw.h)
    t_k = math.pi * sw.mu * L**3 / (6 * sw.k)
    assert float(s.time) == pytest.approx(t_m, rel=1e-12)
    assert float(s.t_k) == pytest.approx(t_k, rel=1e-12)
    nd = sw.nondimensional()
    assert nd.alpha == pytest.approx(t_m / t_k, rel=1e-12)
    assert nd.delta == pytest.approx(inputs["delta"], rel=1e-12)
    assert nd.omega == pytest.approx(2 * math.pi * sw.f * t_m, rel=1e-12)
    assert sw.alpha(sw.k) == pytest.approx(nd.alpha, rel=1e-12)
    assert sw.stiffness(nd.alpha) == pytest.approx(sw.k, rel=1e-12)
    # the same physical values at another size ratio: omega unchanged, the unit length kept
    other = sw.with_delta(2.5)
    assert other.omega == pytest.approx(sw.omega, rel=1e-12)
    assert other.length_unit == pytest.approx(sw.length_unit, rel=1e-14)
    assert other.delta == 2.5 and other.l / other.r == pytest.approx(2.5, rel=1e-14)
    if case == "ii":
        assert other.m == sw.m and other.h == pytest.approx(sw.m * other.l, rel=1e-14)
    else:
        assert other.h == sw.h


@pytest.mark.parametrize("case,inputs", [("i", WALKER), ("ii", DREYFUS), ("iii", GAO)])
def test_round_trip_si_nondimensional_si(case, inputs):
    sw = physical_swimmer(case, k=2.5e-18, **inputs)
    nd = sw.nondimensional()
    moment = sw.m if case == "ii" else sw.h
    back = PhysicalSwimmer.from_nondimensional(nd, length=sw.length_unit, B0=sw.B0,
                                               moment=moment, mu=sw.mu, a=sw.a)
    for name in ("r", "l", "delta", "h", "k", "f", "epsilon", "gamma", "B0", "mu"):
        assert getattr(back, name) == pytest.approx(getattr(sw, name), rel=1e-12), name
    # the model swimmer built from nd equals Swimmer.nondimensional of the SI swimmer
    si = sw.swimmer()
    nd2 = si.to_nondimensional(case)
    assert float(nd2.omega) == pytest.approx(nd.omega, rel=1e-12)
    assert float(nd2.alpha) == pytest.approx(nd.alpha, rel=1e-12)


def test_results_back_in_si_match_the_si_swimmer():
    """eps^2 x normalised coefficient x L/t_m = the leading order of the SI swimmer itself."""
    sw = physical_swimmer("i", k=1.4e-19, **WALKER)
    res = leading_order_si(sw)
    lo_si = js.leading_order(sw.swimmer())  # coefficients in SI (m/s per rad^2)
    assert res.V == pytest.approx(sw.epsilon**2 * float(lo_si.V), rel=1e-8)
    assert res.X == pytest.approx(sw.epsilon**2 * float(lo_si.X), rel=1e-8)
    assert res.P == pytest.approx(sw.epsilon**2 * float(lo_si.P), rel=1e-8)
    assert res.V_um_s == pytest.approx(res.V / 1e-6, rel=1e-14)
    assert res.X == pytest.approx(res.V / sw.f, rel=1e-10)


def test_gamma_from_geometry():
    sw = physical_swimmer("i", gamma="geometry", **WALKER)
    assert sw.gamma == pytest.approx(math.log(5.5 * 0.24 / 0.11), rel=1e-12)
    assert sw.gamma_rule == "geometry"
    assert sw.with_delta(2.0).gamma == sw.gamma  # evaluated once, at the own l
    no_a = physical_swimmer("i", gamma="geometry", **{**WALKER, "a": None})
    assert "a" in no_a.required_missing


@pytest.mark.parametrize("bad,name", [
    (dict(B0=-1.0), "B0"), (dict(r=0.0), "r"), (dict(f=math.nan), "f"),
    (dict(mu="water"), "mu"), (dict(k=-1.0), "k"), (dict(epsilon=0.0), "epsilon"),
    (dict(l=1e-6), "delta"), (dict(gamma="long"), "gamma"), (dict(m=1e-6), "m"),
])
def test_bad_input_names_the_parameter(bad, name):
    with pytest.raises(ValueError, match=name):
        physical_swimmer("i", **{**WALKER, **bad})


def test_missing_inputs_named():
    sw = physical_swimmer("i", delta=19.0, h=2.2e-11, f=10.0, epsilon=1.0)
    assert sw.missing == ("B0", "r", "a")
    assert sw.required_missing == ("B0", "r")
    with pytest.raises(ValueError, match="B0, r"):
        _ = sw.omega
