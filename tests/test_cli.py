"""The command line: ``jaxswim leading-order | simulate | sweep``.

Most tests call ``jaxswim._cli.main(argv)`` in-process (capturing stdout/stderr with capsys);
one runs ``python -m jaxswim`` in a subprocess to prove the module entry point works.
"""

from __future__ import annotations

import csv
import json
import math
import re
import subprocess
import sys

import numpy as np
import pytest

import jaxswim as js
from jaxswim._cli import main

cf = js.closed_form
EPS = 0.2  # small enough for one shared collocation compilation (and close to eq. 12)
DESIGN = dict(omega=0.5, alpha=10.0, delta=2.0, gamma=3.0)
KEYS_LO = {"case", "omega", "alpha", "delta", "gamma", "hydrodynamics", "V", "X", "P",
           "eta", "V_error", "status", "reason"}
KEYS_SIM = KEYS_LO | {"epsilon", "engine", "stable", "floquet_radius"}


def run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def design_args(**over):
    d = {**DESIGN, **over}
    return [f"--{k}={v}" for k, v in d.items()]


def steady(omega=0.5, alpha=10.0, delta=2.0, gamma=3.0, epsilon=EPS, case="i"):
    return js.steady_state(js.Swimmer.nondimensional(case, omega, alpha, delta, gamma, epsilon))


# -------------------------------------------------------------------------- leading-order
@pytest.mark.parametrize("w,a,d,g", [(0.5, 10.0, 2.0, 3.0), (0.06826, 10.88, 3.018, 3.0),
                                     (3.0, 0.2, 0.7, 5.0)])
def test_leading_order_json_equals_closed_form(capsys, w, a, d, g):
    rc, out, err = run(capsys, "leading-order", "--case", "i", "--omega", w, "--alpha", a,
                       "--delta", d, "--gamma", g, "--json")
    assert rc == 0, err
    res = json.loads(out)
    assert set(res) == KEYS_LO
    assert res["case"] == "i" and res["hydrodynamics"] == {"kind": "rft", "beads": None}
    assert (res["omega"], res["alpha"], res["delta"], res["gamma"]) == (w, a, d, g)
    for k, f in (("V", cf.speed), ("X", cf.displacement), ("P", cf.power),
                 ("eta", cf.efficiency)):
        assert res[k] == pytest.approx(float(f(w, a, d, g)), rel=1e-10), k


def test_leading_order_readable(capsys):
    rc, out, err = run(capsys, "leading-order", *design_args())
    assert rc == 0, err
    w, a, d, g = DESIGN.values()
    found = {}
    for line in out.splitlines():
        m = re.match(r"^\s*(V|X|P|eta)\s+(\S+)\s*$", line)
        if m:
            found[m.group(1)] = float(m.group(2))
    assert set(found) == {"V", "X", "P", "eta"}, out
    for k, f in (("V", cf.speed), ("X", cf.displacement), ("P", cf.power),
                 ("eta", cf.efficiency)):
        assert found[k] == pytest.approx(float(f(w, a, d, g)), rel=1e-6), k  # 7 digits printed
    with pytest.raises(json.JSONDecodeError):
        json.loads(out)


# ------------------------------------------------------------------------------- simulate
def test_simulate_json(capsys):
    rc, out, err = run(capsys, "simulate", *design_args(), "--epsilon", EPS, "--json")
    assert rc == 0, err
    res = json.loads(out)
    assert set(res) == KEYS_SIM
    assert res["status"] == "converged" and res["epsilon"] == EPS and res["case"] == "i"
    ss = steady()
    for k in ("V", "X", "P", "eta"):
        assert res[k] == pytest.approx(float(getattr(ss, k)), rel=1e-12), k
    # independent: small amplitude, so close to eps^2 x eq. (12) (docs/theory/corrections.md, Corrections, item 14: a few % at 0.4)
    assert res["V"] == pytest.approx(EPS**2 * float(cf.speed(0.5, 10.0, 2.0)), rel=0.02)
    assert res["X"] == pytest.approx(2 * math.pi * res["V"] / 0.5, rel=1e-12)
    assert res["eta"] == pytest.approx(res["V"] ** 2 / res["P"], rel=1e-12)


def test_simulate_readable(capsys):
    rc, out, err = run(capsys, "simulate", *design_args(), "--epsilon", EPS)
    assert rc == 0, err
    ss = steady()
    found = {}
    for line in out.splitlines():
        m = re.match(r"^\s*(V|X|P|eta)\s+(\S+)\s+(\S+)\s+(\S+)\s*$", line)
        if m:
            found[m.group(1)] = tuple(float(x) for x in m.groups()[1:])
    assert set(found) == {"V", "X", "P", "eta"}, out
    lo = {"V": cf.speed, "X": cf.displacement, "P": cf.power, "eta": cf.efficiency}
    for k, (full, lead, ratio) in found.items():
        assert full == pytest.approx(float(getattr(ss, k)), rel=1e-6), k
        assert lead == pytest.approx(EPS**2 * float(lo[k](0.5, 10.0, 2.0)), rel=1e-6), k
        assert ratio == pytest.approx(full / lead, rel=1e-4), k
    assert "converged" in out


def test_simulate_grad_matches_finite_differences(capsys):
    rc, out, err = run(capsys, "simulate", *design_args(), "--epsilon", EPS, "--json",
                       "--grad")
    assert rc == 0, err
    res = json.loads(out)
    assert set(res) == KEYS_SIM | {"grad"}
    grad = res["grad"]
    assert set(grad) == {"V", "X", "P", "eta"}
    for k in grad:
        assert set(grad[k]) == {"omega", "alpha", "delta"}
        assert all(math.isfinite(v) for v in grad[k].values())
    # central differences of the full-model speed (truncation ~ h^2: ~1e-9 relative here)
    h = 1e-5
    fd = (float(steady(omega=0.5 + h).V) - float(steady(omega=0.5 - h).V)) / (2 * h)
    assert grad["V"]["omega"] == pytest.approx(fd, rel=1e-6)
    # X = 2 pi V / omega: dX/domega = 2 pi (V' / omega - V / omega^2) from the same output
    want = 2 * math.pi * (grad["V"]["omega"] / 0.5 - res["V"] / 0.25)
    assert grad["X"]["omega"] == pytest.approx(want, rel=1e-9)
    # and one more column: d V / d delta
    fd = (float(steady(delta=2.0 + h).V) - float(steady(delta=2.0 - h).V)) / (2 * h)
    assert grad["V"]["delta"] == pytest.approx(fd, rel=1e-6)


# ------------------------------------------------------------------------------ bad input
BAD = [
    ("leading-order", "--omega", "-1"),
    ("leading-order", "--omega", "nan"),
    ("leading-order", "--delta", "0"),
    ("leading-order", "--alpha", "-1"),
    ("simulate", "--epsilon", "inf"),
    ("simulate", "--omega", "-1"),
    ("leading-order", "--case", "iv"),
    ("leading-order", "--omega", "abc"),
    ("simulate", "--gamma", "0"),
    ("frobnicate",),
    (),
]


@pytest.mark.parametrize("argv", BAD, ids=lambda a: " ".join(a) or "<none>")
def test_bad_input_exit_2_one_line(capsys, argv):
    rc, out, err = run(capsys, *argv)
    assert rc == 2
    assert out == ""
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and err.endswith("\n"), repr(err)
    assert err.startswith("jaxswim")
    if len(argv) == 3:  # names the offending option's parameter
        assert argv[1].lstrip("-") in err, err


def test_module_entry_point_subprocess():
    """``python -m jaxswim`` runs main() and passes its exit code and stderr through."""
    p = subprocess.run([sys.executable, "-m", "jaxswim", "leading-order", "--delta", "0"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert p.stdout == ""
    assert "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
    assert "delta" in p.stderr


# --------------------------------------------------------------------------------- sweep
COLUMNS = ["case", "omega", "alpha", "delta", "gamma", "epsilon", "V", "X", "P", "eta",
           "status"]


def read_csv(path):
    """Header and rows; every cell of a numeric column must be a plain float literal."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, rows = rows[0], rows[1:]
    numeric = [i for i, c in enumerate(header) if c not in ("case", "status")]
    bad = sorted({rows[r][i] for r in range(len(rows)) for i in numeric
                  if not re.fullmatch(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?|nan|inf|-inf",
                                      rows[r][i])})
    assert not bad, f"non-numeric cells in numeric CSV columns: {bad[:4]}"
    return header, rows


def test_sweep_grid_csv(capsys, tmp_path):
    out_csv = tmp_path / "grid.csv"
    rc, out, err = run(capsys, "sweep", "--case", "i", "--epsilon", EPS,
                       "--omega", "0.1:1:2:log", "--alpha", "5:20:2", "--delta", "1.5:3:2",
                       "--out", out_csv)
    assert rc == 0, err
    header, rows = read_csv(out_csv)
    assert header == COLUMNS
    assert len(rows) == 8
    expect = [(w, a, d) for w in (0.1, 1.0) for a in (5.0, 20.0) for d in (1.5, 3.0)]
    for row, (w, a, d) in zip(rows, expect):  # omega slowest, delta fastest
        rec = dict(zip(header, row))
        assert rec["case"] == "i" and rec["status"] == "converged"
        assert float(rec["omega"]) == pytest.approx(w, rel=1e-14)
        assert float(rec["alpha"]) == pytest.approx(a, rel=1e-14)
        assert float(rec["delta"]) == pytest.approx(d, rel=1e-14)
        assert float(rec["gamma"]) == 3.0 and float(rec["epsilon"]) == EPS
        ss = steady(omega=w, alpha=a, delta=d)
        for k in ("V", "X", "P", "eta"):
            assert float(rec[k]) == pytest.approx(float(getattr(ss, k)), rel=1e-10), k
        assert float(rec["V"]) == pytest.approx(EPS**2 * float(cf.speed(w, a, d)), rel=0.03)


def test_sweep_log_spacing_and_json_summary(capsys, tmp_path):
    out_csv = tmp_path / "log.csv"
    rc, out, err = run(capsys, "sweep", "--epsilon", EPS, "--omega", "0.01:10:8:log",
                       "--alpha", "10:10:1", "--delta", "2:2:1", "--out", out_csv, "--json")
    assert rc == 0, err
    summary = json.loads(out)
    assert {"designs", "seconds", "designs_per_s"} <= set(summary)
    assert summary["designs"] == 8
    assert summary["seconds"] > 0
    assert summary["designs_per_s"] == pytest.approx(8 / summary["seconds"], rel=1e-9)
    header, rows = read_csv(out_csv)
    assert header == COLUMNS and len(rows) == 8
    w = np.array([float(dict(zip(header, r))["omega"]) for r in rows])
    assert w[0] == pytest.approx(0.01, rel=1e-14) and w[-1] == pytest.approx(10, rel=1e-14)
    np.testing.assert_allclose(w[1:] / w[:-1], 1000 ** (1 / 7), rtol=1e-12)  # geometric
    assert not np.allclose(np.diff(w), np.diff(w)[0])  # not linear
    V = np.array([float(dict(zip(header, r))["V"]) for r in rows])
    np.testing.assert_allclose(V, EPS**2 * np.asarray(cf.speed(w, 10.0, 2.0)), rtol=0.03)


@pytest.mark.parametrize("rng", ["1:2", "1:2:x", "a:2:3", "1:2:0", "0:1:3:log", "1:2:3:lin"])
def test_sweep_bad_range(capsys, tmp_path, rng):
    out_csv = tmp_path / "bad.csv"
    rc, out, err = run(capsys, "sweep", "--epsilon", EPS, "--omega", rng, "--alpha", "1:2:2",
                       "--delta", "1:2:2", "--out", out_csv)
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "--omega" in err
    assert not out_csv.exists()


def test_grad_methods_agree_through_the_cli(capsys):
    # implicit (collocation + IFT) against central finite differences of the collocation
    grads = {}
    for method in ("implicit", "fd"):
        assert main(["simulate", "--omega", "0.6", "--alpha", "7", "--delta", "1.5",
                     "--epsilon", "0.3", "--grad", "--grad-method", method, "--json"]) == 0
        grads[method] = json.loads(capsys.readouterr().out)["grad"]
    for k in ("V", "X", "P", "eta"):
        for p in ("omega", "alpha", "delta"):
            a, b = grads["implicit"][k][p], grads["fd"][k][p]
            assert abs(a - b) <= 1e-6 * abs(b), (k, p, a, b)
    assert main(["simulate", "--grad", "--grad-method", "bogus"]) == 2


def test_every_planar_command_takes_the_same_drag_model_flags():
    """``filament``, ``simulate``, ``leading-order``, ``sweep`` and ``optimize`` take the same
    drag-model flags, with the same defaults (one definition in the parser)."""
    import argparse

    from jaxswim._cli import _build_parser

    sub = next(a for a in _build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    flags = ("--hydrodynamics", "--beads", "--table", "--extrapolate")
    seen = {}
    for name in ("filament", "simulate", "leading-order", "sweep", "optimize"):
        opts = {s: a for a in sub.choices[name]._actions for s in a.option_strings}
        assert set(flags) <= set(opts), name
        seen[name] = tuple((f, opts[f].default, opts[f].help) for f in flags)
    assert len(set(seen.values())) == 1, seen
    assert seen["optimize"][0][1] == "rft"
