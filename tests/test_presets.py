"""The five Table II presets, user swimmer files, and the predictions (leading order)."""

from __future__ import annotations

import json
import math

import pytest

import jaxswim as js
from jaxswim import _predict, _presets  # noqa: F401

NAMES = ["walker", "tottori", "dreyfus", "gao", "khalil"]


def test_presets_load_with_source_case_and_inputs():
    assert list(js.PRESETS) == NAMES
    cases = {"walker": "i", "tottori": "i", "dreyfus": "ii", "gao": "iii", "khalil": "iii"}
    for name, p in js.PRESETS.items():
        assert p.case == cases[name] and p.source and p.title
        assert p.measured_V > 0 and p.measured_X == pytest.approx(p.measured_V / p.swimmer.f)
        assert p.swimmer.mu == 1e-3 and p.swimmer.gamma == 3.0
    w = js.preset("Walker")
    assert (w.swimmer.B0, w.swimmer.r, w.swimmer.delta, w.swimmer.h, w.swimmer.f) == \
        (4e-3, 0.24e-6, 5.5, 1.4e-16, 80.0)
    assert js.preset("dreyfus").swimmer.m == 4e-6
    assert js.preset("khalil").swimmer.epsilon == pytest.approx(math.pi / 4)
    assert js.preset("gao").swimmer.B0 == 1e-3 and js.preset("khalil").swimmer.B0 == 5e-3
    for name in ("walker", "dreyfus", "gao", "khalil"):
        assert js.preset(name).missing == ()
    with pytest.raises(ValueError, match="unknown swimmer"):
        js.preset("nobody")


def test_tottori_reports_missing_inputs():
    p = js.preset("tottori")
    assert p.missing == ("B0", "r", "a")
    pred = js.predict("tottori")
    out = pred.as_json()
    assert set(out) == set(_presets.KEYS)
    for k in ("V_alpha", "X_alpha", "delta_opt", "V_alpha_delta", "X_alpha_delta"):
        assert out[k] is None
    assert out["missing"] == ["B0", "r", "a"]
    assert out["measured_V"] == pytest.approx(25.0) and out["measured_X"] == pytest.approx(2.5)
    assert "unavailable" in pred.unavailable and "B0" in pred.unavailable
    assert "unavailable" in _predict.format_prediction(pred)


@pytest.mark.slow
def test_walker_prediction_leading_order():
    pred = js.predict("walker")
    out = pred.as_json()
    sw = pred.swimmer
    # V_alpha is the maximum over alpha of eps^2 V(omega, alpha, delta) L / t_m
    cf = js.closed_form
    unit = float(sw.scales().speed) * sw.epsilon**2 / 1e-6
    assert out["V_alpha"] == pytest.approx(float(cf.speed(sw.omega, pred.alpha_opt, 5.5)) * unit,
                                           rel=1e-10)
    for da in (0.9, 1.1):  # and it is a maximum
        assert out["V_alpha"] > float(cf.speed(sw.omega, da * pred.alpha_opt, 5.5)) * unit
    assert out["X_alpha"] == pytest.approx(out["V_alpha"] / 80.0, rel=1e-12)
    assert out["V_alpha_delta"] >= out["V_alpha"]
    assert out["X_alpha_delta"] == pytest.approx(out["V_alpha_delta"] / 80.0, rel=1e-12)
    assert 0.05 < out["delta_opt"] < 1e3 and not pred.flags
    assert pred.k_opt == pytest.approx(sw.stiffness(pred.alpha_opt))
    assert all(ok is True for _, ok in pred.claims)


def test_load_swimmer_file_toml_and_json(tmp_path):
    toml = tmp_path / "mine.toml"
    toml.write_text('name = "mine"\ncase = "i"\nB0 = 4e-3\nepsilon = 1.0\nr = 0.24e-6\n'
                    'l = 1.32e-6\na = 0.11e-6\nh = 1.4e-16\nmu = 1e-3\nf = 80.0\n'
                    'measured_V = 10.6e-6\n')
    p = js.load_swimmer_file(toml)
    assert p.key == "mine" and p.swimmer.delta == pytest.approx(5.5)
    assert p.measured_X == pytest.approx(10.6e-6 / 80)
    js_path = tmp_path / "mine.json"
    js_path.write_text(json.dumps({"swimmer": {"case": "ii", "B0": 8.9e-3, "epsilon": 1.16,
                                               "r": 3.1e-6, "delta": 7.7, "m": 4e-6,
                                               "f": 10}}))
    q = js.load_swimmer_file(js_path)
    assert q.case == "ii" and q.swimmer.omega == pytest.approx(js.preset("dreyfus").swimmer.omega)
    assert q.swimmer.missing == ("a",)  # absent but not needed (gamma = 3)
    bad = tmp_path / "bad.toml"
    bad.write_text('case = "i"\nB0 = -1\n')
    with pytest.raises(ValueError, match="B0"):
        js.load_swimmer_file(bad)
    bad.write_text('case = "i"\nvolume = 1\n')
    with pytest.raises(ValueError, match="volume"):
        js.load_swimmer_file(bad)
