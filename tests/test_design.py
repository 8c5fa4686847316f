"""Model families (the one place where parameter names live), the filament through every
layer (batch, sweep, optimise, CLI), and the one-way dependencies of the package."""

from __future__ import annotations

import ast
import json
import math
import os

import numpy as np
import pytest

import jaxswim as js
from jaxswim._cli import main

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CFG = js.Collocation(n=10)


def run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def test_paper_family_builds_the_swimmer_preset():
    fam = js.PaperCase("ii")
    p = dict(omega=0.5, alpha=10.0, delta=2.0, gamma=3.0, epsilon=0.4)
    a = js.steady_state(fam.chain(p), CFG)
    b = js.steady_state(js.Swimmer.nondimensional("ii", **p), CFG)
    assert float(a.V) == pytest.approx(float(b.V), rel=1e-13)
    assert fam.design == ("omega", "alpha", "delta")


@pytest.mark.parametrize("bad,word", [
    (dict(sp=-1.0), "sp"), (dict(sp=math.nan), "sp"), (dict(kappa0=-1.0), "kappa0"),
    (dict(delta=math.inf, mh=1.0), "mh"), (dict(mn=0.0), "moment"), (dict(sp=1 + 2j), "sp"),
    (dict(spp=1.0), "spp"),
])
def test_filament_family_check_names_the_parameter(bad, word):
    p = dict(js.Filament.safe)
    p.update(bad)
    with pytest.raises(ValueError, match=word):
        js.Filament(4).check(p)


@pytest.mark.parametrize("links", [0, -3, 2.5, "4", True])
def test_filament_links_must_be_a_positive_integer(links):
    with pytest.raises(ValueError, match="links"):
        js.Filament(links)


def test_filament_batch_matches_single_designs_and_flags_invalid():
    sp = np.array([2.0, 5.0, -1.0])
    res = js.steady_state_batch(js.Filament(4), sp=sp, mn=2.0, delta=10.0, epsilon=0.3)
    assert list(res["status"]) == [0, 0, 2] and "sp" in res["reason"][2]
    assert np.isnan(res["V"][2])
    for i in range(2):
        ss = js.steady_state(js.Chain.filament(4, sp[i], 2.0, 10.0, epsilon=0.3))
        assert res["V"][i] == pytest.approx(float(ss.V), rel=1e-10)


def test_filament_sweep_cli_columns_and_values(capsys, tmp_path):
    out = tmp_path / "f.csv"
    rc, o, e = run(capsys, "sweep", "--links", 3, "--sp", "1:10:3:log", "--mn", "2",
                   "--delta", "inf", "--epsilon", "0.3", "--out", out, "--json")
    assert rc == 0, e
    lines = out.read_text().splitlines()
    assert lines[0] == "links,sp,mn,delta,mh,kappa0,gamma,epsilon,V,X,P,eta,status"
    rows = [r.split(",") for r in lines[1:]]
    # no cargo, uniform links: fore-aft symmetric, V = 0 to round-off (relative to P), which
    # the status says (V is zero within its error estimate)
    assert len(rows) == 3 and all(r[-1] == "imprecise" for r in rows)
    assert all(abs(float(r[8])) < 1e-12 * float(r[10]) for r in rows)


@pytest.mark.parametrize("argv,word", [
    (["sweep", "--links", "3", "--omega", "1", "--sp", "1", "--mn", "1", "--delta", "1",
      "--epsilon", "0.3", "--out", "x.csv"], "--omega"),
    (["sweep", "--links", "3", "--mn", "1", "--delta", "1", "--epsilon", "0.3", "--out",
      "x.csv"], "--sp"),
    (["sweep", "--links", "0", "--sp", "1", "--mn", "1", "--delta", "1", "--epsilon", "0.3",
      "--out", "x.csv"], "links"),
    (["filament", "--links", "0", "--sp", "3", "--mn", "2", "--delta", "10"], "links"),
    (["filament", "--links", "4", "--sp", "0", "--mn", "2", "--delta", "10"], "sp"),
    (["filament", "--links", "4", "--sp", "3", "--mn", "2", "--delta", "inf", "--mh", "1"],
     "mh"),
    (["filament", "--links", "4", "--sp", "3", "--mn", "2", "--delta", "10", "--model",
      "full"], "epsilon"),
    (["optimize", "--links", "4", "--fix", "omega=1"], "sp"),
    (["optimize", "--mh", "1"], "--mh"),
])
def test_chain_cli_bad_input_exit_2(capsys, argv, word):
    rc, out, err = run(capsys, *argv)
    assert rc == 2 and out == "" and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and word in err


def test_filament_cli_json_keys_and_gradient(capsys):
    rc, out, err = run(capsys, "filament", "--links", 4, "--sp", 3, "--mn", 2, "--delta",
                       10, "--epsilon", 0.3, "--grad", "--json")
    assert rc == 0, err
    d = json.loads(out)
    for k in ("links", "sp", "mn", "delta", "mh", "kappa0", "gamma", "epsilon", "model", "V",
              "X", "P", "eta", "status"):
        assert k in d
    assert d["model"] == "full" and d["status"] == "converged"
    assert d["X"] == pytest.approx(2 * math.pi * d["V"], rel=1e-12)
    # the CLI gradient against central differences of the CLI values
    h = 1e-5 * 3
    vals = []
    for sp in (3 - h, 3 + h):
        rc, o, _ = run(capsys, "filament", "--links", 4, "--sp", sp, "--mn", 2, "--delta", 10,
                       "--epsilon", 0.3, "--json")
        vals.append(json.loads(o)["V"])
    fd = (vals[1] - vals[0]) / (2 * h)
    assert d["grad"]["V"]["sp"] == pytest.approx(fd, rel=1e-6)
    rc, out, _ = run(capsys, "filament", "--links", 4, "--sp", 3, "--mn", 2, "--delta", "inf",
                     "--json")
    d = json.loads(out)
    assert d["model"] == "leading-order" and d["delta"] == "inf"


def test_optimize_filament_goes_through_the_model():
    res = js.optimize("V", links=2, fix={"delta": 10.0, "sp": 3.0}, n_starts=2)
    assert res.converged and res.design["delta"] == 10.0 and res.sp == 3.0
    lo = js.leading_order(js.Chain.filament(2, res.sp, res.mn, res.delta))
    assert res.V == pytest.approx(float(lo.V), rel=1e-12)
    # a local maximum in mn: both neighbours are lower
    for f in (0.98, 1.02):
        other = js.leading_order(js.Chain.filament(2, res.sp, res.mn * f, res.delta))
        assert float(other.V) < res.V


def test_optimize_refuses_out_of_range_fixed_values():
    with pytest.raises(ValueError, match="omega"):
        js.optimize("V", "i", fix={"omega": 1e-300})
    with pytest.raises(ValueError, match="omega"):
        js.optimize("V", "i", bounds={"omega": (1e-300, 1e-299)})


def _imports(module):
    with open(os.path.join(ROOT, "jaxswim", f"{module}.py")) as f:
        tree = ast.parse(f.read())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            names.add(node.module)
    return names


def test_dependencies_point_one_way():
    engines = {"_collocation", "_leading_order", "_simulate", "_optimize", "_batch",
               "_sweep", "_gradients", "_predict", "_cli"}
    for data in ("_units", "_presets", "_model", "_chain", "_design"):
        assert not (_imports(data) & engines), data
    with open(os.path.join(ROOT, "jaxswim", "_cli.py")) as f:
        assert "spec_from_file_location" not in f.read()  # loads no script by path


def test_the_package_has_no_import_circle():
    """Every relative import of every module (those inside functions too: a deferred import
    is a circle in disguise) points one way: the graph of ``jaxswim/*.py`` has no cycle."""
    graph = {}
    for f in os.listdir(os.path.join(ROOT, "jaxswim")):
        if f.endswith(".py"):
            with open(os.path.join(ROOT, "jaxswim", f)) as fh:
                tree = ast.parse(fh.read())
            deps = set()
            for node in ast.walk(tree):
                if isinstance(node, ast.ImportFrom) and node.level == 1:
                    deps.update([node.module.split(".")[0]] if node.module
                                else [a.name for a in node.names])
            graph[f[:-3]] = deps
    assert {"_optimize", "_params", "_profiles", "_waveforms", "_solver"} <= set(graph)
    state = {}

    def visit(m, path):
        state[m] = "open"
        for d in sorted(graph[m] & set(graph)):
            assert state.get(d) != "open", " -> ".join(path + [d])
            if d not in state:
                visit(d, path + [d])
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])


def test_filament_reports_an_unstable_orbit(capsys):
    """``filament`` checks the orbit's stability as ``simulate`` does (the second adversarial
    pass: eps = 3 gave an unstable orbit reported ``converged``). With ``--no-attractor``:
    status ``unstable``, ``stable`` false, the multiplier and a warning; a stable orbit says
    so; ``--attractor`` and ``--no-attractor`` need the full model. (Without the flag the
    attractor from rest replaces the unstable orbit: the slow test below.)"""
    rc = main(["filament", "--links", "8", "--sp", "3", "--mn", "2", "--delta", "10",
               "--epsilon", "3", "--json", "--no-attractor"])
    cap = capsys.readouterr()
    out = json.loads(cap.out)
    assert rc == 0 and out["status"] == "unstable" and out["stable"] is False
    assert out["floquet_radius"] > 1 and "without --no-attractor" in cap.err
    rc = main(["filament", "--links", "8", "--sp", "3", "--mn", "2", "--delta", "10",
               "--epsilon", "0.3", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["status"] == "converged" and out["stable"] is True
    assert out["floquet_radius"] < 1 and "unstable_orbit" not in out
    for flag in ("--attractor", "--no-attractor"):
        rc = main(["filament", "--links", "8", "--sp", "3", "--mn", "2", "--delta", "10",
                   flag])
        assert rc == 2 and f"{flag} applies only to --model full" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.full_optimisation  # mostly running (tests/conftest.py)
def test_filament_reports_the_attractor_from_rest(capsys):
    """Without ``--no-attractor`` the unstable orbit of eps = 3 is replaced by the attractor
    from rest (the issue's 8-link example), as ``attracting_steady_state`` finds it; the
    unstable orbit is kept under ``unstable_orbit`` and ``--grad`` is refused with the
    reason (its gradients would be the unstable orbit's)."""
    args = ["filament", "--links", "8", "--sp", "3", "--mn", "2", "--delta", "10",
            "--epsilon", "3", "--json", "--grad"]
    rc = main(args)
    cap = capsys.readouterr()
    out = json.loads(cap.out)
    assert rc == 0 and out["status"] == "converged" and out["stable"] is True
    assert out["floquet_radius"] < 1 < out["unstable_orbit"]["floquet_radius"]
    assert "reporting the attractor reached from rest" in cap.err
    assert out["grad"] is None and "refused" in out["grad_reason"]
    att = js.attracting_steady_state(js.Chain.filament(8, 3.0, 2.0, 10.0, epsilon=3.0))
    assert out["V"] == pytest.approx(float(att.V), rel=1e-9)
    assert out["V"] * out["unstable_orbit"]["V"] < 0  # the symmetry is broken
