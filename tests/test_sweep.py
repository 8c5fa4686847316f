"""Sweeps: chunked, resumable after SIGKILL, identical on 4 emulated devices and on two
processes, per-design status; property-based checks of `simulate` and `leading-order`."""

import math
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import jaxswim as js
from jaxswim import _sweep as sweep
from jaxswim._cli import main

GRID = ["--case", "i", "--epsilon", "0.4", "--omega", "0.1:1.5:5:log", "--alpha", "1:20:5:log",
        "--delta", "0.5:4:4"]  # 100 designs


def run_cli(args, env_extra=None, **kw):
    env = dict(os.environ, **(env_extra or {}))
    return subprocess.Popen([sys.executable, "-m", "jaxswim", "sweep", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kw)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted single-process, single-device sweep (in process)."""
    out = str(tmp_path_factory.mktemp("ref") / "ref.csv")
    assert main(["sweep", *GRID, "--out", out, "--chunk", "8"]) == 0
    with open(out, "rb") as f:
        return f.read()


def test_grid_order_and_values(reference):
    lines = reference.decode().splitlines()
    assert lines[0] == "case,omega,alpha,delta,gamma,epsilon,V,X,P,eta,status"
    rows = [line.split(",") for line in lines[1:]]
    assert len(rows) == 100
    w = np.array([float(r[1]) for r in rows])
    d = np.array([float(r[3]) for r in rows])
    assert np.all(np.diff(w[::20]) > 0) and np.allclose(d[:4], [0.5, 1.6666666666666667,
                                                                2.8333333333333335, 4.0])
    assert all(r[-1] == "converged" for r in rows)
    # a row equals the single-design engine
    r = rows[37]
    ss = js.steady_state(js.Swimmer.nondimensional("i", *map(float, r[1:6])))
    assert abs(float(r[6]) / float(ss.V) - 1) < 1e-12


def test_sigkill_then_resume_gives_the_same_file(tmp_path, reference):
    out = str(tmp_path / "s.csv")
    parts = out + ".parts"
    p = run_cli([*GRID, "--out", out, "--chunk", "1"])
    deadline = time.time() + 120
    while time.time() < deadline:
        if os.path.isdir(parts) and any(n.startswith("chunk_") and n.endswith(".npz")
                                        for n in os.listdir(parts)):
            break
        time.sleep(0.002)
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    done = [n for n in os.listdir(parts) if n.endswith(".npz")]
    assert 0 < len(done) < 100, "the kill should land part-way"
    assert not os.path.exists(out)
    assert main(["sweep", *GRID, "--out", out, "--chunk", "1", "--resume", "--json"]) == 0
    with open(out, "rb") as f:
        assert f.read() == reference
    assert not os.path.exists(parts)


def test_resume_with_other_parameters_is_refused(tmp_path, capsys):
    out = str(tmp_path / "s.csv")
    os.makedirs(out + ".parts")
    designs = sweep.make_designs({p: (1.0, 1.0, 1, False) for p in js._batch.PARAMS})
    with open(os.path.join(out + ".parts", "manifest.json"), "w") as f:
        f.write('{"case": "i", "designs": 1, "chunk": 1, "fingerprint": "other"}')
    assert main(["sweep", *GRID, "--out", out, "--resume"]) == 2
    assert "different" in capsys.readouterr().err
    assert not os.path.exists(out + ".lock")  # a refused resume leaves no lock behind
    with pytest.raises(ValueError, match="resume"):
        sweep.run_sweep("i", designs, out)
    assert not os.path.exists(out + ".lock")


def test_four_emulated_devices_identical(tmp_path, reference):
    out = str(tmp_path / "d4.csv")
    p = run_cli([*GRID, "--out", out, "--chunk", "8", "--json"],
                {"XLA_FLAGS": "--xla_force_host_platform_device_count=4"})
    stdout, stderr = p.communicate(timeout=300)
    assert p.returncode == 0, stderr.decode()
    assert '"devices": 4' in stdout.decode()
    with open(out, "rb") as f:
        assert f.read() == reference


def test_two_processes_identical(tmp_path, reference):
    out = str(tmp_path / "p2.csv")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    common = [*GRID, "--out", out, "--chunk", "8", "--coordinator", f"127.0.0.1:{port}",
              "--num-processes", "2"]
    procs = [run_cli([*common, "--process-id", str(i), "--json"]) for i in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    for p, (o, e) in zip(procs, outs):
        assert p.returncode == 0, e.decode()
    assert '"processes": 2' in outs[0][0].decode()
    with open(out, "rb") as f:
        assert f.read() == reference


def test_mixed_valid_invalid_and_unconverged(tmp_path):
    designs = dict(omega=np.array([0.5, 0.5, np.nan, 0.5, 0.5, 0.5]),
                   alpha=np.array([10.0, 10.0, 1.0, -1.0, 10.0, 10.0]),
                   delta=np.array([2.0, 0.0, 1.0, 1.0, 2.0, 2.0]),
                   gamma=np.full(6, 3.0), epsilon=np.array([0.0, 0.4, 0.4, 0.4, 0.4, 0.0]))
    out = str(tmp_path / "m.csv")
    # one Newton iteration cannot converge at epsilon = 0.4, but it can at epsilon = 0
    s = sweep.run_sweep("i", designs, out, chunk=4, config=js.Collocation(n=14,
                                                                         max_iterations=1))
    assert (s["converged"], s["not_converged"], s["invalid"]) == (2, 1, 3) and s["failed"] == 4
    assert any("delta" in r for r in s["reasons"]) and any("omega" in r for r in s["reasons"])
    rows = [line.split(",") for line in open(out).read().splitlines()[1:]]
    assert [r[-1] for r in rows] == ["converged", "invalid", "invalid", "invalid",
                                     "not_converged", "converged"]
    for r in rows:
        vals = [float(v) for v in r[6:10]]
        if r[-1] == "invalid":
            assert all(math.isnan(v) for v in vals)
        else:
            assert all(math.isfinite(v) for v in vals)
    # with the default configuration the valid ones converge and are right
    out2 = str(tmp_path / "m2.csv")
    s2 = sweep.run_sweep("i", designs, out2, chunk=4)
    assert (s2["converged"], s2["invalid"]) == (3, 3)
    row = open(out2).read().splitlines()[5].split(",")
    ref = js.steady_state(js.Swimmer.nondimensional("i", 0.5, 10.0, 2.0, 3.0, 0.4))
    assert abs(float(row[6]) / float(ref.V) - 1) < 1e-12


def test_samples_are_reproducible():
    ranges = {"omega": (0.1, 1.0, 1, True), "alpha": (1.0, 10.0, 1, False),
              "delta": (0.5, 2.0, 1, False), "gamma": (3.0, 3.0, 1, False),
              "epsilon": (0.1, 0.5, 1, False)}
    for kind in ("random", "sobol"):
        a = sweep.make_designs(ranges, sample=kind, n=16, seed=7)
        b = sweep.make_designs(ranges, sample=kind, n=16, seed=7)
        c = sweep.make_designs(ranges, sample=kind, n=16, seed=8)
        assert all(np.array_equal(a[k], b[k]) for k in a)
        assert not np.array_equal(a["omega"], c["omega"])
        assert np.all((a["omega"] >= 0.1) & (a["omega"] <= 1.0))
        assert np.all((a["epsilon"] >= 0.1) & (a["epsilon"] <= 0.5))


def test_bad_sweep_input_exits_2(tmp_path, capsys):
    out = str(tmp_path / "x.csv")
    for bad in (["--omega", "1:2"], ["--out", str(tmp_path / "x.txt")], ["--sample", "sobol"],
                ["--chunk", "0"], ["--epsilon", "inf"]):
        args = dict(zip(GRID[::2], GRID[1::2]))
        args["--out"] = out
        args.update(dict(zip(bad[::2], bad[1::2])))
        argv = ["sweep"] + [x for kv in args.items() for x in kv]
        assert main(argv) == 2, bad
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "Traceback" not in err[0]
    assert not os.path.exists(out)


finite = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=st.sampled_from(js.CASES), omega=finite, alpha=finite, delta=finite,
       gamma=st.one_of(st.just(3.0), finite))
def test_property_leading_order(case, omega, alpha, delta, gamma):
    try:
        lo = js.leading_order(js.Swimmer.nondimensional(case, omega, alpha, delta, gamma))
    except ValueError as e:
        assert any(n in str(e) for n in ("omega", "alpha", "delta", "gamma"))
        return
    vals = [float(v) for v in (lo.V, lo.X, lo.P, lo.eta)]
    assert all(math.isfinite(v) for v in vals), (case, omega, alpha, delta, gamma, vals)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=st.sampled_from(js.CASES),
       omega=st.floats(1e-4, 1e2), alpha=st.floats(0.0, 1e3), delta=st.floats(0.1, 20.0),
       gamma=st.floats(1.0, 8.0), epsilon=st.floats(-1.5, 1.5))
def test_property_full_model(case, omega, alpha, delta, gamma, epsilon):
    ss = js.steady_state(js.Swimmer.nondimensional(case, omega, alpha, delta, gamma, epsilon),
                         js.Collocation(n=26), throw=False)
    vals = [float(v) for v in (ss.V, ss.X, ss.P, ss.eta)]
    if ss.status_name() == "converged":
        assert all(math.isfinite(v) for v in vals)
        assert abs(float(ss.P) - float(ss.P_dissipation)) <= 1e-8 * abs(float(ss.P)) + 1e-300
    elif ss.status_name() == "imprecise":  # V is round-off (e.g. alpha = 0: V = 0 exactly)
        assert math.isfinite(float(ss.V_error)) and ss.reason() != ""
        assert abs(float(ss.V)) < 1e3 * float(ss.V_error)  # consistent with the status
        # the rest of the orbit is fine: power still balances dissipation
        assert abs(float(ss.P) - float(ss.P_dissipation)) <= 1e-8 * abs(float(ss.P)) + 1e-300
    else:  # allowed, but flagged with a reason: never an unflagged NaN
        assert ss.status_name() in ("not_converged", "under_resolved", "nonfinite")
        assert ss.reason() != ""


def test_parquet_output_matches_csv(tmp_path, reference):
    pq = pytest.importorskip("pyarrow.parquet")
    out = str(tmp_path / "s.parquet")
    assert main(["sweep", *GRID, "--out", out, "--chunk", "8"]) == 0
    t = pq.read_table(out).to_pydict()
    assert list(t) == reference.decode().splitlines()[0].split(",")
    rows = [line.split(",") for line in reference.decode().splitlines()[1:]]
    assert t["status"] == [r[-1] for r in rows]
    assert np.array_equal(np.array(t["V"]), np.array([float(r[6]) for r in rows]))


def test_results_bit_identical_however_the_batch_is_cut():
    rng = np.random.default_rng(5)
    n = 40
    w = np.exp(rng.uniform(np.log(0.05), np.log(2), n))
    a, d = np.exp(rng.uniform(0, np.log(30), n)), rng.uniform(0.5, 5, n)
    base = js.steady_state_batch("i", w, a, d, 3.0, 0.4, chunk=8)
    for chunk in (1, 13, 40):
        r = js.steady_state_batch("i", w, a, d, 3.0, 0.4, chunk=chunk)
        for k in ("V", "X", "P", "eta"):
            assert np.array_equal(r[k], base[k]), (chunk, k)


# --- sweep files that cannot lie: chunk identity, corruption, stale parts, locks, lazy grids

def _chunks(out):
    parts = out + ".parts"
    return sorted(os.path.join(parts, n) for n in os.listdir(parts) if n.startswith("chunk_"))


def _interrupted_sweep(tmp_path, name="c.csv"):
    """A sweep of GRID in chunks of 8 whose output was not written (the parts are left as an
    interruption before the final write would leave them)."""
    out = str(tmp_path / name)
    designs = sweep.design_list({"omega": (0.1, 1.5, 5, True), "alpha": (1.0, 20.0, 5, True),
                                 "delta": (0.5, 4.0, 4, False), "gamma": (3.0, 3.0, 1, False),
                                 "epsilon": (0.4, 0.4, 1, False)})
    real = sweep._write_table
    sweep._write_table = lambda *a: (_ for _ in ()).throw(KeyboardInterrupt)
    try:
        with pytest.raises(KeyboardInterrupt):
            sweep.run_sweep("i", designs, out, chunk=8)
    finally:
        sweep._write_table = real
    return out, designs


@pytest.mark.parametrize("damage", ["swapped", "truncated", "empty", "bad_crc", "version"])
def test_damaged_or_foreign_chunks_are_recomputed_on_resume(tmp_path, reference, damage,
                                                            monkeypatch):
    out, designs = _interrupted_sweep(tmp_path)
    files = _chunks(out)
    assert len(files) == 13
    victim = files[3]
    if damage == "swapped":  # another chunk's file copied over this one
        with open(files[5], "rb") as f:
            data = f.read()
    else:
        with open(victim, "rb") as f:
            data = f.read()
        if damage == "truncated":
            data = data[: len(data) // 2]
        elif damage == "empty":
            data = b""
        elif damage == "bad_crc":  # flip a byte inside the stored V array
            i = data.index(b"V.npy") + 200
            data = data[:i] + bytes([data[i] ^ 0xFF]) + data[i + 1:]
    if damage == "version":
        monkeypatch.setattr(js, "__version__", "0.0.0-other")
    else:
        with open(victim, "wb") as f:
            f.write(data)
    with pytest.warns(RuntimeWarning, match="recomputing") as rec:
        s = sweep.run_sweep("i", designs, out, chunk=8, resume=True)
    if damage == "version":  # every chunk came from "another version"
        assert s["recomputed"] == list(range(13)) and s["reused"] == 0
        assert "version" in str(rec[0].message)
    else:
        assert s["recomputed"] == [3] and s["reused"] == 100 - 8 and s["computed"] == 8
    with open(out, "rb") as f:
        assert f.read() == reference


def test_fresh_sweep_never_reads_old_chunks(tmp_path, reference, capsys):
    # a parts folder whose manifest is gone; one chunk has a valid identity but doctored values
    out, _ = _interrupted_sweep(tmp_path)
    victim = _chunks(out)[3]
    with np.load(victim) as z:
        doctored = {k: z[k] for k in z.files}
    doctored["V"] = 2 * doctored["V"]
    with open(victim, "wb") as f:
        np.savez(f, **doctored)
    os.remove(os.path.join(out + ".parts", "manifest.json"))
    assert main(["sweep", *GRID, "--out", out, "--chunk", "8", "--json"]) == 0
    assert "removed 13 chunk file(s) without a manifest" in capsys.readouterr().err
    with open(out, "rb") as f:
        assert f.read() == reference
    # with the manifest kept, a fresh run (no --resume) is refused, not silently reused
    out2, _ = _interrupted_sweep(tmp_path, "d.csv")
    assert main(["sweep", *GRID, "--out", out2, "--chunk", "8"]) == 2
    assert "--resume" in capsys.readouterr().err


def test_a_second_run_on_the_same_output_is_refused(tmp_path, capsys):
    out = str(tmp_path / "l.csv")
    holder = subprocess.Popen(
        [sys.executable, "-c", "import fcntl, os, sys, time; fd = os.open(sys.argv[1], "
         "os.O_RDWR | os.O_CREAT); fcntl.lockf(fd, fcntl.LOCK_EX, 1, 0); print('locked', "
         "flush=True); time.sleep(60)", out + ".lock"], stdout=subprocess.PIPE)
    try:
        assert holder.stdout.readline().strip() == b"locked"
        assert main(["sweep", *GRID, "--out", out, "--resume"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "being written by another jaxswim sweep" in err
        assert not os.path.exists(out + ".parts")
    finally:
        holder.kill()
        holder.wait()
    # the holder gone (its lock released by the kernel), the sweep runs and removes the lock
    assert main(["sweep", "--case", "i", "--epsilon", "0.4", "--omega", "0.5", "--alpha", "1:2:2",
                 "--delta", "1", "--out", out]) == 0
    assert not os.path.exists(out + ".lock") and os.path.exists(out)


def test_lazy_grid_and_samples_match_the_eager_designs():
    ranges = {"omega": (0.1, 1.5, 7, True), "alpha": (1.0, 20.0, 3, False),
              "delta": (0.5, 4.0, 5, False), "gamma": (3.0, 3.0, 1, False),
              "epsilon": (0.1, 0.4, 2, False)}
    for kw in ({}, dict(sample="random", n=50, seed=3), dict(sample="sobol", n=50, seed=3)):
        lazy = sweep.design_list(ranges, **kw)
        full = lazy.take(0, lazy.size)
        pieces = [lazy.take(a, a + 9) for a in range(0, lazy.size, 9)]
        for p in full:
            assert np.array_equal(np.concatenate([q[p] for q in pieces]), full[p])
        if not kw:
            mesh = np.meshgrid(*[sweep.grid_values(*ranges[p]) for p in ranges], indexing="ij")
            for p, m in zip(ranges, mesh):
                assert np.array_equal(full[p], m.ravel())
    rng = np.random.default_rng(3).random((50, 5))
    assert np.array_equal(sweep.design_list(ranges, sample="random", n=50, seed=3).take(
        0, 50)["alpha"], 1.0 + rng[:, 1] * 19.0)
    # a grid of 1e18 designs is generated chunk by chunk: its last chunk is at hand at once
    huge = sweep.design_list({"omega": (1.0, 2.0, 10**6, False), "alpha": (1.0, 2.0, 10**6, False),
                              "delta": (1.0, 2.0, 10**6, False)})
    assert huge.size == 10**18
    last = huge.take(huge.size - 3, huge.size)
    assert np.array_equal(last["delta"], np.linspace(1.0, 2.0, 10**6)[-3:])
    assert np.all(last["omega"] == 2.0)


def test_a_grid_too_large_for_the_disk_is_refused_before_computing(tmp_path, capsys):
    out = str(tmp_path / "huge.csv")
    t0 = time.perf_counter()
    assert main(["sweep", "--case", "i", "--omega", "1:2:1000000", "--alpha", "1:2:1000000",
                 "--delta", "1:2:1000000", "--epsilon", "0.4", "--out", out]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "1e+18 designs" in err and "GB free" in err
    assert time.perf_counter() - t0 < 30
    assert not os.path.exists(out) and not os.path.exists(out + ".parts")
    assert not os.path.exists(out + ".lock")
