"""Figures and the swimmer CLI: PNGs written without a display; JSON keys, --list, --file,
exit code 2 on bad input. Small grids: these check the plumbing, the numbers are checked in
test_units / test_presets and the experiments' own output."""

from __future__ import annotations

import argparse
import importlib
import subprocess
import sys
import json
import os

import pytest

from jaxswim import _presets
from jaxswim._cli import main

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def experiment(name):
    return importlib.import_module(f"jaxswim._experiments.{name}")


def is_png(path):
    with open(path, "rb") as f:
        return f.read(8) == b"\x89PNG\r\n\x1a\n"


@pytest.fixture(autouse=True)
def no_display(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.setenv("MPLBACKEND", "Agg")


def run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def test_fig2a_png(tmp_path):
    pytest.importorskip("matplotlib")
    png, data, opt = experiment("fig2a").make(str(tmp_path), n_omega=5)
    assert os.path.exists(png) and is_png(png)
    assert (tmp_path / "fig2a.csv").exists()
    assert opt["omega_x"] < opt["omega_eta"] < opt["omega_v"]
    assert (data["status"] == 0).all()


@pytest.mark.slow
def test_fig2b_png_via_script_run(capsys, tmp_path):
    pytest.importorskip("matplotlib")
    rc = experiment("fig2b").run(argparse.Namespace(out=str(tmp_path)))
    out, err = capsys.readouterr()
    assert rc == 0, err
    assert is_png(tmp_path / "fig2b.png")
    assert "alpha = 10.87" in out or "alpha = 10.88" in out


def test_stroke_png(tmp_path):
    pytest.importorskip("matplotlib")
    path = experiment("stroke").draw("fig2a", str(tmp_path / "stroke.png"), n_frames=4)
    assert is_png(path)


@pytest.mark.slow
def test_swimmer_json_keys(capsys):
    rc, out, err = run(capsys, "swimmer", "walker", "--json")
    assert rc == 0, err
    res = json.loads(out)
    assert list(res) == list(_presets.KEYS)
    assert res["name"] == "walker" and res["case"] == "i" and res["missing"] == []
    assert res["measured_V"] == pytest.approx(10.6) and res["measured_X"] == pytest.approx(0.1325)
    assert 0 < res["V_alpha"] <= res["V_alpha_delta"]
    rc, out, err = run(capsys, "swimmer", "tottori", "--json")
    res = json.loads(out)
    assert rc == 0 and res["V_alpha"] is None and res["missing"] == ["B0", "r", "a"]
    rc, out, err = run(capsys, "swimmer", "tottori")
    assert rc == 0 and "unavailable" in out and "B0" in out


def test_swimmer_list(capsys):
    rc, out, err = run(capsys, "swimmer", "--list")
    assert rc == 0, err
    for name in ("walker", "tottori", "dreyfus", "gao", "khalil"):
        assert name in out
    rc, out, err = run(capsys, "swimmer", "--list", "--json")
    assert [r["name"] for r in json.loads(out)] == list(_presets.PRESETS)


def test_swimmer_file(capsys, tmp_path):
    f = tmp_path / "w.toml"
    f.write_text('case = "i"\nB0 = 4e-3\nepsilon = 1.0\nr = 0.24e-6\ndelta = 5.5\n'
                 'a = 0.11e-6\nh = 1.4e-16\nf = 80\n')
    rc, out, err = run(capsys, "swimmer", "--file", f, "--json")
    assert rc == 0, err
    res = json.loads(out)
    rc, out2, _ = run(capsys, "swimmer", "walker", "--json")
    ref = json.loads(out2)
    assert res["name"] == "w" and res["measured_V"] is None
    for k in ("V_alpha", "X_alpha", "delta_opt", "V_alpha_delta", "X_alpha_delta"):
        assert res[k] == pytest.approx(ref[k], rel=1e-9), k


@pytest.mark.parametrize("argv,word", [
    (["swimmer", "nobody"], "nobody"),
    (["swimmer"], "NAME"),
    (["swimmer", "walker", "--model", "exact"], "model"),
    (["swimmer", "--file", "/nonexistent/x.toml"], "file"),
])
def test_swimmer_bad_input_exit_2(capsys, argv, word):
    rc, out, err = run(capsys, *argv)
    assert rc == 2, (out, err)
    assert out == "" and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and word in err


def test_swimmer_file_bad_value_exit_2(capsys, tmp_path):
    f = tmp_path / "bad.json"
    f.write_text(json.dumps({"case": "ii", "B0": 8.9e-3, "r": "big"}))
    rc, out, err = run(capsys, "swimmer", "--file", f)
    assert rc == 2 and "r" in err and out == ""


def test_stroke_of_incomplete_preset_is_refused():
    with pytest.raises(ValueError, match="B0"):
        experiment("stroke").run(argparse.Namespace(out=".", swimmer="tottori"))


def test_experiments_do_not_call_the_cli():
    """Dependencies point one way: experiments call the library, not the CLI; the library
    never reads the experiments folder; the scripts there are thin."""
    lib = os.path.join(ROOT, "jaxswim", "_experiments")
    for folder in (os.path.join(ROOT, "experiments"), lib):
        for name in os.listdir(folder):
            if name.endswith(".py"):
                with open(os.path.join(folder, name)) as f:
                    text = f.read()
                assert "_cli" not in text, name
                if folder == lib:
                    assert "__file__" not in text and "sys.path" not in text, name
                elif name != "table1.py":
                    assert len(text.splitlines()) < 20, name


@pytest.mark.parametrize("argv, match", [
    (["reproduce", "nosuch"], "invalid choice"),
    (["reproduce", "fig2a", "--quick", "--out", "."], "--quick does not apply to fig2a"),
    (["reproduce", "fig2b", "--json", "--out", "."], "--json applies to table1 only"),
    (["reproduce", "fig2a", "--out", "/no/such/folder"], "--out must be an existing folder"),
])
def test_reproduce_bad_input_exit_2(capsys, argv, match):
    rc, out, err = run(capsys, *argv)
    assert rc == 2 and match in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_reproduce_fig2a_from_anywhere(tmp_path):
    """``jaxswim reproduce fig2a`` draws the figure in a folder far from the repository (as
    from an installed package: nothing is loaded from experiments/)."""
    pytest.importorskip("matplotlib")
    env = {**os.environ, "MPLBACKEND": "Agg"}
    r = subprocess.run([sys.executable, "-m", "jaxswim", "reproduce", "fig2a", "--out", "."],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    assert is_png(tmp_path / "fig2a.png") and (tmp_path / "fig2a.csv").exists()
