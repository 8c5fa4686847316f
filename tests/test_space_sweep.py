"""Sweeps in space: the filament (jaxswim._design.ConicalFilament) and the rigid helix
(HelixFamily) through jaxswim/_sweep.py (docs/guides/sweeps.md, "In space").

What it holds, against which oracle:
- every row of a sweep is its design's synchronous state computed alone (``jaxswim
  conical``, unbatched: V, X, P, eta to 1e-10 relative, measured 1.7e-12; X = 2 pi V /
  omega; the status),
  in grid order;
- a sweep's numbers do not depend on how it is cut into chunks (bit-identical);
- an invalid design is a row with status ``invalid`` and NaN values, naming its parameter,
  and does not spoil the batch;
- the command line writes the library's file; bad input exits 2 with one line;
- the planar design problems refuse the family in space, naming ``optimize_in_space``;
- a helix sweep's rows, synchronous and stepped out, are each design alone by ``jaxswim
  helix`` (1e-10 synchronous; 1e-8 for the slip orbit's means, integrated at rtol 1e-9),
  with an invalid design as a row.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math

import numpy as np
import pytest

import jaxswim as js
from jaxswim import _sweep as sweep
from jaxswim._cli import main

N = 4
FAM = js.ConicalFilament(N)
#: a head-driven tail (the guide's): sp x cone, in grid order (sp slowest)
SP, CONE = (2.0, 3.0, 4.0), (0.4, 0.8, 1.2)
FIXED = dict(mn=0.0, delta=5.0, mh=4.0, kappa0=2.0, gamma=3.0, omega=0.1)


def grid():
    s, c = np.meshgrid(SP, CONE, indexing="ij")
    return dict(sp=s.ravel(), cone=c.ravel(), **{k: np.full(s.size, v) for k, v in FIXED.items()})


def rows(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def single():
    """Each design alone, by ``jaxswim conical`` (unbatched: another program, the one
    tests/test_chain_space.py compiles)."""
    d, out = grid(), []
    for i in range(d["sp"].size):
        argv = ["conical", "--links", str(N), "--json"] + [
            a for k in ("sp", "mn", "delta", "mh", "kappa0", "gamma", "cone", "omega")
            for a in (f"--{k}", repr(float(d[k][i])))]
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            assert main(argv) == 0
        out.append(json.loads(buf.getvalue()))
    return out


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("space") / "a.csv")
    summary = sweep.run_sweep(FAM, grid(), out, chunk=4)
    return out, summary


def test_rows_are_the_single_designs(swept, single):
    out, summary = swept
    assert summary["designs"] == 9 and summary["converged"] == 9
    r = rows(out)
    assert list(r[0])[:3] == ["links", "field", "sp"] and r[0]["field"] == "rotating"
    d = grid()
    for i, row in enumerate(r):
        assert float(row["sp"]) == d["sp"][i] and float(row["cone"]) == d["cone"][i]
        assert row["status"] == single[i]["status"] == "converged"
        for k in ("V", "X", "P", "eta"):
            # each solve stops at a residual of 1e-12: two programs agree to 1e-10 (as the
            # CLI and the batch do in tests/test_chain_space.py; measured 1.7e-12)
            assert float(row[k]) == pytest.approx(single[i][k], rel=1e-10, abs=0), (i, k)
        assert float(row["X"]) == pytest.approx(2 * math.pi * float(row["V"]) / 0.1, rel=1e-14)


def test_chunking_is_bit_identical(swept, tmp_path):
    out, _ = swept
    other = str(tmp_path / "b.csv")
    sweep.run_sweep(FAM, grid(), other, chunk=8)  # the same padded program, cut otherwise
    assert open(other).read() == open(out).read()


def test_invalid_designs_are_rows(tmp_path):
    d = grid()
    d["cone"][1] = 4.0
    d["mh"][4] = 0.0  # with mn = 0: no moment
    out = str(tmp_path / "c.csv")
    summary = sweep.run_sweep(FAM, d, out, chunk=8)
    assert summary["invalid"] == 2 and summary["converged"] == 7
    r = rows(out)
    assert r[1]["status"] == r[4]["status"] == "invalid" and math.isnan(float(r[1]["V"]))
    reasons = summary["reasons"]
    assert any("cone must lie in [0, pi]" in k for k in reasons), reasons
    assert any("at least one magnetic moment" in k for k in reasons), reasons


def test_cli_writes_the_library_file(swept, tmp_path, capsys):
    out, _ = swept
    cli = str(tmp_path / "cli.csv")
    argv = ["sweep", "--conical", "--links", str(N), "--sp", "2:4:3", "--mn", "0", "--delta",
            "5", "--mh", "4", "--cone", "0.4:1.2:3", "--omega", "0.1", "--chunk", "4",
            "--out", cli, "--json"]
    assert main(argv) == 0
    assert open(cli).read() == open(out).read()


@pytest.mark.parametrize("argv, match", [
    (["--epsilon", "0.4"], "--epsilon does not apply to --conical"),
    (["--stability"], "--stability does not apply"),
    (["--alpha", "1"], "--alpha does not apply"),
    (["--hydrodynamics", "beads"], "RFT drag only"),
])
def test_cli_bad_input(argv, match, tmp_path, capsys):
    base = ["sweep", "--conical", "--links", "2", "--sp", "3", "--mn", "0", "--delta", "5",
            "--mh", "4", "--cone", "0.8", "--omega", "0.1", "--out", str(tmp_path / "x.csv")]
    code = main(base + argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and match in err[0], err


@pytest.mark.parametrize("argv, match", [
    (["--sp", "3", "--mn", "0", "--delta", "5", "--mh", "4", "--omega", "0.1"],
     "needs --cone"),
    (["--sp", "3", "--mn", "0", "--delta", "5", "--cone", "1"], "needs --omega"),
])
def test_cli_missing_parameter(argv, match, tmp_path, capsys):
    code = main(["sweep", "--conical", "--links", "2", *argv, "--out", str(tmp_path / "y.csv")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and match in err[0], err


def test_planar_sweeps_refuse_the_cone(tmp_path, capsys):
    code = main(["sweep", "--links", "2", "--sp", "3", "--mn", "2", "--delta", "5",
                 "--epsilon", "0.4", "--cone", "1", "--out", str(tmp_path / "z.csv")])
    assert code == 2 and "--cone applies only to --conical" in capsys.readouterr().err


def test_planar_problems_refuse_the_family_in_space():
    with pytest.raises(ValueError, match="optimize_in_space"):
        js.optimize("V", FAM)
    with pytest.raises(ValueError, match="optimize_helix"):
        js.optimize("V", js.HelixFamily())
    with pytest.raises(ValueError, match="links must be a positive integer"):
        js.ConicalFilament(0)


#: the guide's helix (radius 1, pitch 3, 2.5 turns, a cargo of radius 0.5, moment across the
#: axis): synchronous at omega = 0.01, stepped out at 0.2 (step-out near 0.023)
HELIX = dict(radius=1.0, turns=2.5, gamma=3.0, cargo=0.5, B0=1.0, cone=math.pi / 2)


def helix_cli(pitch, omega):
    argv = ["helix", "--json", "--pitch", repr(pitch), "--omega", repr(omega)] + [
        a for k, v in HELIX.items() for a in (f"--{k}", repr(v))]
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(argv) == 0
    return json.loads(buf.getvalue())


def test_helix_rows_are_the_single_designs(tmp_path, capsys):
    """A synchronous, a stepped-out (its slip orbit's means) and an invalid helix in one
    sweep, each row against ``jaxswim helix`` on that design alone (the synchronous to
    1e-10, the slip orbit, integrated at rtol 1e-9, to 1e-8)."""
    pitch, omega = np.array([3.0, 3.0, 0.0]), np.array([0.01, 0.2, 0.01])
    d = dict(pitch=pitch, omega=omega, **{k: np.full(3, v) for k, v in HELIX.items()})
    out = str(tmp_path / "h.csv")
    summary = sweep.run_sweep(js.HelixFamily(), d, out)
    assert summary["converged"] == 2 and summary["invalid"] == 1
    r = rows(out)
    assert list(r[0])[:5] == ["model", "mx", "my", "mz", "radius"]
    assert r[2]["status"] == "invalid" and "pitch must be non-zero" in next(iter(
        summary["reasons"]))
    for i, (regime, tol) in enumerate((("synchronous", 1e-10), ("asynchronous", 1e-8))):
        one = helix_cli(float(pitch[i]), float(omega[i]))
        assert one["regime"] == regime and r[i]["status"] == one["status"] == "converged"
        for k in ("V", "X", "P", "eta"):
            assert float(r[i][k]) == pytest.approx(one[k], rel=tol, abs=0), (i, k)
    # the CLI writes the same file
    cli = str(tmp_path / "cli.csv")
    assert main(["sweep", "--helix", "--radius", "1", "--pitch", "3", "--turns", "2.5",
                 "--cargo", "0.5", "--B0", "1", "--omega", "0.01", "--out", cli]) == 0
    assert rows(cli)[0] == r[0]


@pytest.mark.parametrize("argv, match", [
    (["--sp", "3"], "--sp does not apply to --helix"),
    (["--epsilon", "0.3"], "--epsilon does not apply to --helix"),
    (["--moment", "1,0"], "--moment must be MX,MY,MZ"),
    (["--moment", "0,0,0"], "moment must be three finite numbers, not all zero"),
])
def test_helix_cli_bad_input(argv, match, tmp_path, capsys):
    base = ["sweep", "--helix", "--radius", "1", "--pitch", "3", "--turns", "2.5", "--B0", "1",
            "--omega", "0.01", "--out", str(tmp_path / "x.csv")]
    code = main(base + argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and match in err[0], err


def test_helix_flags_belong_to_helix(tmp_path, capsys):
    code = main(["sweep", "--links", "2", "--sp", "3", "--mn", "2", "--delta", "5",
                 "--epsilon", "0.4", "--radius", "1", "--out", str(tmp_path / "z.csv")])
    assert code == 2 and "--radius applies only to --helix" in capsys.readouterr().err
