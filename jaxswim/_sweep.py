"""Sweeps that outgrow one machine: chunked, spread over devices and processes, resumable.

A sweep is a fixed, ordered list of designs (a Cartesian grid or a reproducible random /
Sobol sample). It is cut into chunks of ``chunk`` designs; each chunk is one padded call of
the jitted engine, split over this process's devices (so each device compiles once), and is
written, as soon as it is done, to ``OUT.parts/chunk_XXXXXXXX.npz`` atomically (temporary
name, fsync, rename, fsync of the folder). A sweep killed at any moment and rerun with
``resume=True`` computes only the chunks that are missing. When every chunk is there the
output (CSV, or Parquet with pyarrow) is written atomically in grid order and the parts
folder is removed.

Several processes (``jax.distributed``, one per host or GPU) share the chunks round robin:
process ``p`` of ``P`` computes chunks ``i`` with ``i % P == p``; process 0 waits for all
chunk files (a shared file system is assumed) and writes the output.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import time

import numpy as np

from . import _config
from ._batch import (METRICS, _progress_reporter, as_family, config_for, evaluate_chunk,
                     finish_status, raise_failures, sanitize)
from ._design import Family, PaperCase
from ._metrics import STATUS_NAMES

MANIFEST = "manifest.json"


def columns(family: Family) -> tuple:
    """The output columns: the family's label (``case`` or ``links``), its parameters, the
    metrics and the status."""
    return tuple(family.label) + family.params + METRICS + ("status",)


#: columns of a paper-case sweep (kept for compatibility)
COLUMNS = columns(PaperCase("i"))


def parse_range(name: str, text: str, *, need_n: bool = True, sample: bool = False):
    """``LO:HI:N[:log]`` -> ``(lo, hi, n, log)``; a bare number is a one-point range. With
    ``sample`` (``--sample``), ranges are ``LO:HI[:log]``: a point count ``N`` is refused."""
    parts = str(text).split(":")
    if len(parts) == 1:
        try:
            v = float(parts[0])
        except ValueError:
            raise ValueError(f"--{name} must be a number or LO:HI:N[:log]; got --{name}={text!r}")
        return v, v, 1, False
    log = len(parts) in (3, 4) and parts[-1] == "log"
    body = parts[:-1] if log else parts
    if sample and len(body) != 2:
        raise ValueError(f"--{name}: with --sample give LO:HI or LO:HI:log (the number of "
                         f"designs is --n); got --{name}={text!r}")
    if len(body) not in ((3,) if need_n else (2, 3)):
        raise ValueError(f"--{name} must be LO:HI:N or LO:HI:N:log; got --{name}={text!r}")
    try:
        lo, hi = float(body[0]), float(body[1])
        n = int(body[2]) if len(body) == 3 else 1
    except ValueError:
        raise ValueError(f"--{name} must be LO:HI:N[:log] with numbers; got --{name}={text!r}")
    if n < 1:
        raise ValueError(f"--{name} needs N >= 1 points; got --{name}={text!r}")
    if log and not (lo > 0 and hi > 0):
        raise ValueError(f"--{name} with :log needs LO, HI > 0; got --{name}={text!r}")
    return lo, hi, n, log


def grid_values(lo, hi, n, log) -> np.ndarray:
    if n == 1 and lo == hi:  # one point (also inf, e.g. --delta inf: no cargo)
        return np.array([float(lo)])
    return np.geomspace(lo, hi, n) if log else np.linspace(lo, hi, n)


def make_designs(ranges: dict, *, sample: str | None = None, n: int | None = None,
                 seed: int = 0) -> dict:
    """The ordered designs of a sweep.

    ``ranges`` maps each parameter (in the family's order, e.g. omega, alpha, delta, gamma,
    epsilon) to ``(lo, hi, N, log)``.
    Grid (``sample=None``): the Cartesian product in C order (first slowest, last fastest).
    ``sample='random'`` or ``'sobol'``: ``n`` points, uniform (log-uniform with ``log``) in
    each range, reproducible for a given ``seed``; Sobol needs scipy.
    """
    PARAMS = tuple(ranges)
    if sample is None:
        axes = [grid_values(*ranges[p]) for p in PARAMS]
        mesh = np.meshgrid(*axes, indexing="ij")
        return {p: m.ravel() for p, m in zip(PARAMS, mesh)}
    if sample not in ("random", "sobol"):
        raise ValueError(f"--sample must be 'random' or 'sobol'; got --sample={sample!r}")
    if n is None or int(n) < 1:
        raise ValueError(f"--sample needs --n N >= 1; got --n={n!r}")
    n = int(n)
    if sample == "random":
        u = np.random.default_rng(seed).random((n, len(PARAMS)))
    else:
        try:
            from scipy.stats import qmc
        except ImportError as e:  # pragma: no cover - scipy is in the test extra
            raise ValueError("--sample sobol needs scipy (pip install scipy)") from e
        import warnings

        with warnings.catch_warnings():  # balance is best at powers of 2; any n is allowed
            warnings.simplefilter("ignore", UserWarning)
            u = qmc.Sobol(d=len(PARAMS), scramble=True, seed=seed).random(n)
    out = {}
    for j, p in enumerate(PARAMS):
        lo, hi, _, log = ranges[p]
        if log:
            out[p] = np.exp(np.log(lo) + u[:, j] * (np.log(hi) - np.log(lo)))
        else:
            out[p] = lo + u[:, j] * (hi - lo)
    return out


def default_chunk(epsilon_max: float, angles: int = 2) -> int:
    """Designs per chunk from the available memory: each design's Newton system holds a few
    (angles m)^2 float64 matrices; keep a chunk under 1/8 of the free memory, 16..16384."""
    m = config_for([epsilon_max]).n
    per_design = 64 * (angles * m) ** 2 * 8
    try:
        avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):  # pragma: no cover
        avail = 2**32
    c = int(avail / 8 / per_design)
    return int(min(16384, max(16 if angles > 2 else 256, 2 ** int(math.log2(max(c, 1))))))


def _fingerprint(family, designs) -> str:
    h = hashlib.sha256(json.dumps(family.label, sort_keys=True).encode())
    for p in family.params:
        h.update(np.ascontiguousarray(designs[p], dtype=np.float64).tobytes())
    return h.hexdigest()


def _fsync_dir(path):
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _atomic_write(path, write):
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "wb") as f:
        write(f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    _fsync_dir(os.path.dirname(os.path.abspath(path)))


def _chunk_path(parts, i):
    return os.path.join(parts, f"chunk_{i:08d}.npz")


def check_out(out: str, resume: bool = False) -> None:
    """Refuse an output path that cannot be written, before anything is computed: a
    ``ValueError`` naming ``--out``. Its folder must exist (it is not created)."""
    if not (out.endswith(".csv") or out.endswith(".parquet")):
        raise ValueError(f"--out must end in .csv or .parquet; got --out={out!r}")
    folder = os.path.dirname(os.path.abspath(out))
    if os.path.isdir(out):
        raise ValueError(f"--out is a folder, not a file; got --out={out!r}")
    if os.path.exists(folder) and not os.path.isdir(folder):
        raise ValueError(f"--out's folder {folder!r} is a file, not a folder; got --out={out!r}")
    if not os.path.isdir(folder):
        raise ValueError(f"--out's folder {folder!r} does not exist (create it first); got "
                         f"--out={out!r}")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ValueError(f"--out's folder {folder!r} is not writable; got --out={out!r}")
    for path in (out, out + ".parts"):
        if os.path.exists(path) and not os.access(path, os.W_OK):
            raise ValueError(f"--out cannot be written ({path!r} is read-only); got "
                             f"--out={out!r}")


def _open_parts(parts, manifest, resume):
    path = os.path.join(parts, MANIFEST)
    if os.path.exists(path):
        try:
            with open(path) as f:
                old = json.load(f)
            if not isinstance(old, dict):
                raise ValueError("not a JSON object")
        except (OSError, ValueError) as e:
            raise ValueError(f"{path} is not a jaxswim sweep manifest ({e}); remove {parts} to "
                             "start again") from None
        if not resume:
            raise ValueError(f"{parts} holds an unfinished sweep: rerun with --resume to "
                             "finish it, or remove the folder to start again")
        if old.get("fingerprint") != manifest["fingerprint"] or old.get("model") != manifest[
                "model"] or old.get("designs") != manifest["designs"]:
            raise ValueError(f"--resume refused: {parts} belongs to a sweep with different "
                             f"parameters ({old.get('model')}, {old.get('designs')} "
                             "designs); use the same parameters or another --out")
        return old
    try:
        os.makedirs(parts, exist_ok=True)
        _atomic_write(path, lambda f: f.write(json.dumps(manifest).encode()))
    except OSError as e:
        raise ValueError(f"--out cannot be written: {parts}: {e.strerror}") from None
    return manifest


def run_sweep(case, designs: dict, out: str, *, chunk: int | None = None,
              resume: bool = False, progress=None, process_index: int = 0,
              process_count: int = 1, wait_timeout: float = 3600.0, config=None,
              throw: bool = False) -> dict:
    """Evaluate ``designs`` (dict of equal-length arrays, one per parameter of the family
    ``case``: a paper case name or a :class:`Family`) and write ``out``.

    **Returns:** the summary ``{"designs","computed","reused","failed","devices",
    "processes","seconds","designs_per_s", …}`` with a count for every
    :class:`~jaxswim.RESULTS` name (``converged``, ``not_converged``, ``invalid``,
    ``under_resolved``, ``nonfinite``, ...) and ``reasons`` (message -> count). Invalid
    designs are rows with status ``invalid``. With ``throw=False`` (the default) only a
    failure of the sweep itself raises; with ``throw=True`` any failed design raises a
    ``RuntimeError`` too, after the file is written.
    """
    import jax

    _config.ensure_x64()
    t0 = time.perf_counter()
    family = as_family(case)
    check_out(out, resume)
    if out.endswith(".parquet"):
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise ValueError("--out FILE.parquet needs pyarrow (pip install 'jaxswim[parquet]')")
    original, safe, reason = sanitize(family, designs)
    n = reason.size
    size_per = family.chain(family.safe).links + 1
    config = config_for(safe["epsilon"]) if config is None else config
    if chunk is None:
        chunk = default_chunk(float(np.max(np.abs(safe["epsilon"]))) if n else 0.0, size_per)
    if int(chunk) < 1:
        raise ValueError(f"--chunk must be >= 1; got --chunk={chunk!r}")
    manifest = dict(model=family.label, designs=int(n), chunk=int(chunk), nodes=config.n,
                    fingerprint=_fingerprint(family, original))
    parts = out + ".parts"
    if resume and os.path.exists(out) and not os.path.exists(parts):
        return _finished_already(out, family, original, t0, process_count)
    if process_index == 0:
        manifest = _open_parts(parts, manifest, resume)
    else:
        deadline = time.time() + wait_timeout
        while not os.path.exists(os.path.join(parts, MANIFEST)):
            if time.time() > deadline:
                raise RuntimeError(f"timed out waiting for {parts}/{MANIFEST}")
            time.sleep(0.05)
        with open(os.path.join(parts, MANIFEST)) as f:
            manifest = json.load(f)
    chunk = int(manifest["chunk"])
    n_chunks = -(-n // chunk) if n else 0
    mine = [i for i in range(n_chunks) if i % process_count == process_index]
    todo = [i for i in mine if not os.path.exists(_chunk_path(parts, i))]
    reused = sum(min(chunk, n - i * chunk) for i in mine if i not in todo)
    report = _progress_reporter(progress, sum(min(chunk, n - i * chunk) for i in mine))
    done = reused
    size = min(chunk, n)
    try:
        for i in todo:
            sl = slice(i * chunk, min((i + 1) * chunk, n))
            res = evaluate_chunk(family, {k: a[sl] for k, a in safe.items()}, config, size)
            _atomic_write(_chunk_path(parts, i), lambda f, r=res: np.savez(f, **r))
            done += sl.stop - sl.start
            report(done)
    except KeyboardInterrupt:
        print(f"\njaxswim: interrupted; {done} of {n} designs are saved in {parts}: rerun with "
              "--resume to finish", file=sys.stderr)
        raise
    computed = done - reused
    summary = dict(designs=int(n), computed=int(computed), reused=int(reused), failed=0,
                   devices=len(jax.local_devices()) * process_count, processes=process_count)
    if process_index == 0:
        deadline = time.time() + wait_timeout
        while not all(os.path.exists(_chunk_path(parts, i)) for i in range(n_chunks)):
            if time.time() > deadline:
                raise RuntimeError(f"timed out waiting for the other processes' chunks in {parts}")
            time.sleep(0.05)
        res = {k: np.empty(n) for k in METRICS}
        res["status"] = np.empty(n, dtype=np.int32)
        for i in range(n_chunks):
            with np.load(_chunk_path(parts, i)) as z:
                sl = slice(i * chunk, min((i + 1) * chunk, n))
                for k in res:
                    res[k][sl] = z[k]
        finish_status(res, reason)
        _write_table(out, family, original, res)
        for name in os.listdir(parts):
            os.remove(os.path.join(parts, name))
        os.rmdir(parts)
        counts = {name: int(np.sum(res["status"] == code)) for code, name in STATUS_NAMES.items()}
        summary["failed"] = n - counts["converged"]
        summary.update(counts)
        reasons = {}
        for r in res["reason"][res["reason"] != ""]:
            reasons[r] = reasons.get(r, 0) + 1
        summary["reasons"] = reasons
        if throw:
            raise_failures(res, f"sweep (written to {out})")
    seconds = time.perf_counter() - t0
    summary["seconds"] = seconds
    summary["designs_per_s"] = (computed / seconds) if seconds > 0 else None
    return summary


def _read_table(out):
    if out.endswith(".parquet"):
        import pyarrow.parquet as pq

        t = pq.read_table(out).to_pydict()
        return {k: np.asarray(v) for k, v in t.items()}
    data = np.genfromtxt(out, delimiter=",", names=True, dtype=None, encoding="utf-8")
    data = np.atleast_1d(data)
    return {k: np.asarray(data[k]) for k in data.dtype.names}


def _finished_already(out, family, original, t0, process_count):
    """``--resume`` of a sweep whose output is complete: check it is the same sweep."""
    t = _read_table(out)
    n = next(iter(original.values())).size
    same = (all(p in t for p in family.params) and len(t[family.params[0]]) == n
            and all(np.array_equal(np.asarray(t[p], float), a, equal_nan=True)
                    for p, a in original.items())
            and all(k in t and all(str(c) == str(v) for c in t[k])
                    for k, v in family.label.items()))
    if not same:
        raise ValueError(f"--resume refused: {out} holds a sweep with different parameters; "
                         "use the same parameters or another --out")
    counts = {name: int(np.sum(t["status"] == name)) for name in STATUS_NAMES.values()}
    seconds = time.perf_counter() - t0
    return dict(designs=int(n), computed=0, reused=int(n),
                failed=int(n) - counts["converged"], devices=None,
                processes=process_count, **counts, reasons={}, seconds=seconds,
                designs_per_s=None)


def _write_table(out, family, original, res):
    n = next(iter(original.values())).size
    COLUMNS = columns(family)
    (label, value), = family.label.items()
    cols = {label: np.full(n, value, dtype=object)}
    for p, a in original.items():
        cols[p] = a
    for k in METRICS:
        cols[k] = res[k]
    cols["status"] = np.array([STATUS_NAMES[int(s)] for s in res["status"]], dtype=object)
    if out.endswith(".parquet"):
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.table({c: (cols[c].tolist() if cols[c].dtype == object else cols[c])
                          for c in COLUMNS})
        _atomic_write(out, lambda f: pq.write_table(table, f))
        return

    def write(f):
        f.write((",".join(COLUMNS) + "\n").encode())
        num = np.stack([cols[c] for c in COLUMNS[1:-1]], axis=1)
        lines = [",".join([str(value)] + [repr(float(v)) for v in row] + [st])
                 for row, st in zip(num, cols["status"])]
        f.write(("\n".join(lines) + ("\n" if lines else "")).encode())

    _atomic_write(out, write)
