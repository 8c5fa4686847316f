"""Sweeps that outgrow one machine: chunked, spread over devices and processes, resumable.

A sweep is a fixed, ordered list of designs (a Cartesian grid or a reproducible random /
Sobol sample). It is cut into chunks of ``chunk`` designs; each chunk is one padded call of
the jitted engine, split over this process's devices (so each device compiles once), and is
written, as soon as it is done, to ``OUT.parts/chunk_XXXXXXXX.npz`` atomically (temporary
name, fsync, rename, fsync of the folder). A sweep killed at any moment and rerun with
``resume=True`` computes only the chunks that are missing. When every chunk is there the
output (CSV, or Parquet with pyarrow) is written atomically in grid order, chunk by chunk,
and the parts folder is removed.

Designs are generated chunk by chunk (:class:`DesignList`: a lazy grid or sample), so a sweep
needs memory for one chunk, whatever its size; one that cannot fit on the output's disk is
refused before anything is computed. Each chunk file carries what identifies it (its index,
the hash of its designs, the model, the engine and its node count, the jaxswim version) and
is verified, with its CRC, whenever it is read: a chunk that is corrupt or belongs to
another sweep is recomputed with a warning, never used. A fresh sweep (no ``resume``) never
reads old chunks. A lock on ``OUT.lock`` (one byte per process) stops two runs from writing
the same output at once: the second is refused with a ``ValueError``.

Several processes (``jax.distributed``, one per host or GPU) share the chunks round robin:
process ``p`` of ``P`` computes chunks ``i`` with ``i % P == p``; process 0 waits for all
chunk files (a shared file system is assumed) and writes the output.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import math
import os
import shutil
import sys
import time
import warnings

import numpy as np

from ._watchdog import Stalled, watchdog
from . import _config
from ._batch import (METRICS, _progress_reporter, as_family, config_for, evaluate_chunk,
                     finish_status, sanitize)
from ._design import Family, PaperCase
from ._metrics import RESULTS, STATUS_NAMES
from ._model import EPSILON_MAX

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


class DesignList:
    """An ordered list of ``size`` designs, generated on demand: ``take(start, stop)`` gives
    the dict of parameter arrays of designs ``start..stop-1``. Made by :func:`design_list`
    (a Cartesian grid or a random / Sobol sample) or from a dict of arrays; a sweep holds
    one chunk of it in memory at a time."""

    def __init__(self, params, size, take, identity, epsilon_bound):
        self.params, self.size, self._take = tuple(params), int(size), take
        self.identity, self._epsilon_bound = identity, epsilon_bound

    def take(self, start: int, stop: int) -> dict:
        start, stop = max(0, int(start)), min(self.size, int(stop))
        return self._take(start, max(start, stop))

    def epsilon_bound(self) -> float:
        """The largest valid ``|epsilon|`` among the designs (for the node count)."""
        return self._epsilon_bound()

    def __len__(self):
        return self.size


def _valid_epsilon_max(values) -> float:
    e = np.abs(np.asarray(values, dtype=float).ravel())
    e = e[np.isfinite(e) & (e <= EPSILON_MAX)]
    return float(e.max()) if e.size else 0.0


def design_list(ranges: dict, *, sample: str | None = None, n: int | None = None,
                seed: int = 0) -> DesignList:
    """The ordered designs of a sweep, generated lazily (:class:`DesignList`).

    ``ranges`` maps each parameter (in the family's order, e.g. omega, alpha, delta, gamma,
    epsilon) to ``(lo, hi, N, log)``.
    Grid (``sample=None``): the Cartesian product in C order (first slowest, last fastest).
    ``sample='random'`` or ``'sobol'``: ``n`` points, uniform (log-uniform with ``log``) in
    each range, reproducible for a given ``seed`` and the same however they are cut into
    chunks (the random stream is advanced, the Sobol sequence fast-forwarded); Sobol needs
    scipy.
    """
    PARAMS = tuple(ranges)
    if sample is None:
        axes = [grid_values(*ranges[p]) for p in PARAMS]
        shape = tuple(a.size for a in axes)
        size = math.prod(shape)

        def take(start, stop):
            idx = np.unravel_index(np.arange(start, stop, dtype=np.int64), shape)
            return {p: a[i] for p, a, i in zip(PARAMS, axes, idx)}

        ident = dict(kind="grid", axes={p: a.tolist() if a.size <= 4096 else hashlib.sha256(
            a.tobytes()).hexdigest() for p, a in zip(PARAMS, axes)})
        eps = (lambda: _valid_epsilon_max(axes[PARAMS.index("epsilon")])) \
            if "epsilon" in PARAMS else (lambda: 0.0)
        return DesignList(PARAMS, size, take, ident, eps)
    if sample not in ("random", "sobol"):
        raise ValueError(f"--sample must be 'random' or 'sobol'; got --sample={sample!r}")
    if n is None or int(n) < 1:
        raise ValueError(f"--sample needs --n N >= 1; got --n={n!r}")
    n, d = int(n), len(PARAMS)
    if sample == "sobol":
        try:
            from scipy.stats import qmc
        except ImportError as e:  # pragma: no cover - scipy is in the test extra
            raise ValueError("--sample sobol needs scipy (pip install scipy)") from e

    def unit(start, stop):
        if sample == "random":  # rows start.. of default_rng(seed).random((n, d))
            bits = np.random.PCG64(seed)
            bits.advance(start * d)
            return np.random.Generator(bits).random((stop - start, d))
        with warnings.catch_warnings():  # balance is best at powers of 2; any n is allowed
            warnings.simplefilter("ignore", UserWarning)
            engine = qmc.Sobol(d=d, scramble=True, seed=seed)
            if start:
                engine.fast_forward(start)
            return engine.random(stop - start)

    def take(start, stop):
        u, out = unit(start, stop), {}
        for j, p in enumerate(PARAMS):
            lo, hi, _, log = ranges[p]
            if log:
                out[p] = np.exp(np.log(lo) + u[:, j] * (np.log(hi) - np.log(lo)))
            else:
                out[p] = lo + u[:, j] * (hi - lo)
        return out

    ident = dict(kind=sample, seed=int(seed), ranges={p: [ranges[p][0], ranges[p][1],
                                                          bool(ranges[p][3])] for p in PARAMS})
    eps = (lambda: _valid_epsilon_max(ranges["epsilon"][:2])) if "epsilon" in PARAMS \
        else (lambda: 0.0)
    return DesignList(PARAMS, n, take, ident, eps)


def make_designs(ranges: dict, *, sample: str | None = None, n: int | None = None,
                 seed: int = 0) -> dict:
    """:func:`design_list`'s designs as one dict of arrays (all in memory)."""
    designs = design_list(ranges, sample=sample, n=n, seed=seed)
    return designs.take(0, designs.size)


def _as_design_list(family, designs) -> DesignList:
    if isinstance(designs, DesignList):
        missing = [p for p in family.params if p not in designs.params
                   and family.defaults.get(p) is None]
        if missing:
            raise ValueError(f"{missing[0]} is required for {family.describe()}; got "
                             f"{missing[0]}=None")
        return designs
    if not isinstance(designs, dict):
        raise ValueError(f"designs must be a dict of parameter arrays or a DesignList; got "
                         f"designs={designs!r}")
    original, safe, _ = sanitize(family, designs)
    size = next(iter(original.values())).size
    return DesignList(family.params, size,
                      lambda a, b: {k: v[a:b] for k, v in original.items()},
                      dict(kind="arrays", sha256=_fingerprint(family, original)),
                      lambda: float(np.max(np.abs(safe["epsilon"])))
                      if size and "epsilon" in safe else 0.0)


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


#: rough bytes per design on disk: a CSV row (label, parameters, metrics, status) and its
#: chunk file, both present while the output is written
_BYTES_PER_PARAM = 25
_BYTES_PER_DESIGN = 5 * 25 + 12 + 5 * 8 + 16


def _check_disk(out: str, n: int, params: int) -> None:
    """Refuse a sweep whose output and chunks cannot fit on ``out``'s disk."""
    need = n * (_BYTES_PER_DESIGN + params * _BYTES_PER_PARAM)
    try:
        usage = shutil.disk_usage(os.path.dirname(os.path.abspath(out)))
    except OSError:  # pragma: no cover
        return
    if usage.total == 0:  # a pseudo file system (/proc): writing it will say what is wrong
        return
    free = usage.free
    if need > free:
        raise ValueError(f"--out: a sweep of {n:.4g} designs needs about {need / 1e9:.3g} GB on "
                         f"disk (its output and chunks), but {os.path.dirname(os.path.abspath(out))!r} "
                         f"has {free / 1e9:.3g} GB free; sweep fewer designs or write elsewhere; "
                         f"got --out={out!r}")


class _Lock:
    """An exclusive, non-blocking lock on byte ``index`` of ``OUT.lock`` (POSIX record lock:
    released by the kernel if the process dies), so two runs cannot write one sweep."""

    def __init__(self, out: str, index: int, unlink: bool):
        self.path, self.index, self.unlink, self.fd = out + ".lock", int(index), unlink, None

    def __enter__(self):
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as e:
                raise ValueError(f"--out cannot be written: {self.path}: {e.strerror}") from None
            try:
                fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB, 1, self.index)
            except OSError:
                os.close(fd)
                raise ValueError(f"--out {self.path[:-5]!r} is being written by another jaxswim "
                                 f"sweep (it holds {self.path}); wait for it to finish, or "
                                 "use another --out") from None
            try:  # the file may have been removed (and re-created) before we locked it
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self.fd = fd
                return self
            os.close(fd)

    def __exit__(self, *exc):
        # the file carries no information (the kernel holds the lock): its owner removes it
        # however the run ends, a refused --resume or an interrupt included
        if self.unlink:
            try:
                os.remove(self.path)
            except OSError:  # pragma: no cover
                pass
        os.close(self.fd)
        return False


def _chunk_meta(family, config, index, original, stability=False) -> dict:
    """What identifies chunk ``index``: stored in its file and checked when it is read."""
    from . import __version__

    h = hashlib.sha256()
    for p in family.params:
        h.update(np.ascontiguousarray(original[p], dtype=np.float64).tobytes())
    rows = int(next(iter(original.values())).size)
    return dict(index=int(index), rows=rows, designs=h.hexdigest(), model=family.label,
                engine="collocation", nodes=config.n, stability=bool(stability),
                version=__version__)


def _save_chunk(path, meta, res):
    _atomic_write(path, lambda f: np.savez(f, meta=np.array(json.dumps(meta, sort_keys=True)),
                                           **res))


def _load_chunk(path, meta):
    """``(results, None)`` from a chunk file that matches ``meta``, else ``(None, why)``."""
    try:
        with np.load(path, allow_pickle=False) as z:
            got = json.loads(str(z["meta"][()]))
            if got != json.loads(json.dumps(meta)):
                diff = sorted(k for k in set(meta) | set(got) if got.get(k) != meta.get(k))
                return None, f"it belongs to another sweep or version (differs in {', '.join(diff)})"
            res = {k: np.asarray(z[k]) for k in METRICS + ("status",)}  # reads check the CRC
    except Exception as e:  # truncated, empty, not a zip, bad CRC, missing keys ...
        return None, f"it cannot be read ({type(e).__name__}: {e})"
    if any(v.shape != (meta["rows"],) for v in res.values()):
        return None, "its arrays have the wrong length"
    res["status"] = res["status"].astype(np.int32)
    return res, None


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
        # no manifest: whatever chunks are here are not this sweep's, and are never read
        stale = [f for f in os.listdir(parts) if f.startswith("chunk_")]
        for name in stale:
            os.remove(os.path.join(parts, name))
        if stale:
            warnings.warn(f"removed {len(stale)} chunk file(s) without a manifest from {parts} "
                          "(left by another sweep); starting afresh", RuntimeWarning,
                          stacklevel=3)
        _atomic_write(path, lambda f: f.write(json.dumps(manifest).encode()))
    except OSError as e:
        raise ValueError(f"--out cannot be written: {parts}: {e.strerror}") from None
    return manifest


def run_sweep(case, designs, out: str, *, chunk: int | None = None,
              resume: bool = False, progress=None, process_index: int = 0,
              process_count: int = 1, wait_timeout: float = 3600.0, config=None,
              throw: bool = False, stability: bool = False) -> dict:
    """Evaluate ``designs`` (a :class:`DesignList`, or a dict of equal-length arrays, one per
    parameter of the family ``case``: a paper case name or a :class:`Family`) and write
    ``out``.

    **Returns:** the summary ``{"designs","computed","reused","failed","devices",
    "processes","seconds","designs_per_s", …}`` with a count for every
    :class:`~jaxswim.RESULTS` name (``converged``, ``not_converged``, ``invalid``,
    ``under_resolved``, ``nonfinite``, ...), ``reasons`` (message -> count) and
    ``recomputed`` (chunks found corrupt or foreign and computed again, each with a
    ``RuntimeWarning``). Invalid designs are rows with status ``invalid``. With
    ``throw=False`` (the default) only a failure of the sweep itself raises; with
    ``throw=True`` any failed design raises a ``RuntimeError`` too, after the file is
    written. A second run on the same ``out`` while one is running raises ``ValueError``.
    ``stability``: check each orbit's Floquet multipliers (an unstable one gets status
    ``unstable``), as in :func:`~jaxswim.steady_state_batch`; off by default.
    """
    _config.ensure_x64()
    t0 = time.perf_counter()
    family = as_family(case)
    if not isinstance(stability, bool):
        raise ValueError(f"stability must be True or False; got stability={stability!r}")
    check_out(out, resume)
    if out.endswith(".parquet"):
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise ValueError("--out FILE.parquet needs pyarrow (pip install 'jaxswim[parquet]')")
    designs = _as_design_list(family, designs)
    n = designs.size
    _check_disk(out, n, len(family.params))
    size_per = family.angles()
    eps_max = designs.epsilon_bound()
    config = config_for([eps_max]) if config is None else config
    if chunk is None:
        chunk = default_chunk(eps_max if n else 0.0, size_per)
    if int(chunk) < 1:
        raise ValueError(f"--chunk must be >= 1; got --chunk={chunk!r}")
    fingerprint = hashlib.sha256(json.dumps([family.label, designs.identity, n, stability],
                                            sort_keys=True).encode()).hexdigest()
    manifest = dict(model=family.label, designs=int(n), chunk=int(chunk), nodes=config.n,
                    fingerprint=fingerprint)
    parts = out + ".parts"
    with _Lock(out, process_index, unlink=process_index == 0):
        if resume and os.path.exists(out) and not os.path.exists(parts):
            return _finished_already(out, family, designs, t0, process_count)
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
        return _run(family, designs, out, parts, int(manifest["chunk"]), config, progress,
                    process_index, process_count, wait_timeout, throw, t0, stability)


def _chunk_designs(family, designs, chunk, i):
    """``sanitize``'s ``(original, safe, reason)`` for chunk ``i``."""
    return sanitize(family, designs.take(i * chunk, (i + 1) * chunk))


def _run(family, designs, out, parts, chunk, config, progress, process_index, process_count,
         wait_timeout, throw, t0, stability):
    import jax

    n = designs.size
    n_chunks = -(-n // chunk) if n else 0
    size = min(chunk, n)
    recomputed = []

    def compute(i, why=None):
        original, safe, _ = _chunk_designs(family, designs, chunk, i)
        if why is not None:
            warnings.warn(f"chunk {i} in {parts} is not used ({why}): recomputing it",
                          RuntimeWarning, stacklevel=4)
            recomputed.append(i)
        res = evaluate_chunk(family, safe, config, size, stability=stability)
        _save_chunk(_chunk_path(parts, i), _chunk_meta(family, config, i, original, stability),
                    res)
        return res

    def check(i):
        """None when chunk ``i`` is missing, True when it is valid, else why not."""
        path = _chunk_path(parts, i)
        if not os.path.exists(path):
            return None
        original, _, _ = _chunk_designs(family, designs, chunk, i)
        res, why = _load_chunk(path, _chunk_meta(family, config, i, original, stability))
        return True if res is not None else why

    mine = [i for i in range(n_chunks) if i % process_count == process_index]
    rows = lambda i: min(chunk, n - i * chunk)  # noqa: E731
    state = {i: check(i) for i in mine}
    reused = sum(rows(i) for i in mine if state[i] is True)
    report = _progress_reporter(progress, sum(rows(i) for i in mine))
    done = reused
    try:
        for i in mine:
            if state[i] is not True:
                with watchdog(f"sweep's chunk {i}"):
                    compute(i, state[i])
                done += rows(i)
                report(done)
    except KeyboardInterrupt:
        print(f"\njaxswim: interrupted; {done} of {n} designs are saved in {parts}: rerun with "
              "--resume to finish", file=sys.stderr)
        raise
    except Stalled as e:
        raise Stalled(f"{e}; {done} of {n} designs are saved in {parts}: rerun with --resume "
                      "to finish") from None
    computed = done - reused
    summary = dict(designs=int(n), computed=int(computed), reused=int(reused), failed=0,
                   devices=len(jax.local_devices()) * process_count, processes=process_count)
    if process_index == 0:
        deadline = time.time() + wait_timeout
        while not all(os.path.exists(_chunk_path(parts, i)) for i in range(n_chunks)):
            if time.time() > deadline:
                raise RuntimeError(f"timed out waiting for the other processes' chunks in {parts}")
            time.sleep(0.05)
        counts = {name: 0 for name in STATUS_NAMES.values()}
        reasons, failures = {}, []

        def pieces():
            for i in range(n_chunks):
                original, _, reason = _chunk_designs(family, designs, chunk, i)
                res, why = _load_chunk(_chunk_path(parts, i),
                                       _chunk_meta(family, config, i, original, stability))
                if res is None:
                    res = compute(i, why)
                finish_status(res, reason)
                for code, name in STATUS_NAMES.items():
                    counts[name] += int(np.sum(res["status"] == code))
                for r in res["reason"][res["reason"] != ""]:
                    reasons[r] = reasons.get(r, 0) + 1
                bad = np.flatnonzero(res["status"] != 0)
                if bad.size and not failures:
                    j = int(bad[0])
                    failures.append((i * chunk + j, f"{RESULTS.name(res['status'][j])}: "
                                                    f"{res['reason'][j]}"))
                yield original, res

        _write_table(out, family, pieces())
        for name in os.listdir(parts):
            os.remove(os.path.join(parts, name))
        os.rmdir(parts)
        summary["failed"] = n - counts["converged"]
        summary.update(counts)
        summary["reasons"] = reasons
        if throw and summary["failed"]:
            first, why = failures[0]
            raise RuntimeError(f"sweep (written to {out}): {summary['failed']} of {n} designs "
                               f"failed; the first, design {first}: {why} (pass throw=False "
                               "to get per-design status)")
    summary["recomputed"] = sorted(recomputed)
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


def _finished_already(out, family, designs, t0, process_count):
    """``--resume`` of a sweep whose output is complete: check it is the same sweep."""
    t = _read_table(out)
    n = designs.size
    original, _, _ = sanitize(family, designs.take(0, n)) if n else ({}, None, None)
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
                processes=process_count, **counts, reasons={}, recomputed=[],
                seconds=seconds, designs_per_s=None)


def _write_table(out, family, pieces):
    """Write the output from ``pieces`` (an iterator of ``(designs, results)`` per chunk, in
    order), one chunk in memory at a time; atomically (temporary file, then rename)."""
    COLUMNS = columns(family)
    labels = family.label

    def table(original, res):
        m = next(iter(original.values())).size
        cols = {k: np.full(m, v, dtype=object) for k, v in labels.items()}
        cols.update(original)
        for k in METRICS:
            cols[k] = res[k]
        cols["status"] = np.array([STATUS_NAMES[int(s)] for s in res["status"]], dtype=object)
        return cols

    if out.endswith(".parquet"):
        import pyarrow as pa
        import pyarrow.parquet as pq

        def write(f):
            writer = None
            for original, res in pieces:
                cols = table(original, res)
                t = pa.table({c: (cols[c].tolist() if cols[c].dtype == object else cols[c])
                              for c in COLUMNS})
                if writer is None:
                    writer = pq.ParquetWriter(f, t.schema)
                writer.write_table(t)
            if writer is None:  # no designs: an empty table with the columns
                t = pa.table({c: pa.array([], pa.string() if c in labels or c == "status"
                                          else pa.float64()) for c in COLUMNS})
                writer = pq.ParquetWriter(f, t.schema)
                writer.write_table(t)
            writer.close()

        _atomic_write(out, write)
        return

    def write(f):
        f.write((",".join(COLUMNS) + "\n").encode())
        for original, res in pieces:
            cols = table(original, res)
            num = np.stack([np.asarray(cols[c], dtype=float) for c in COLUMNS[len(labels):-1]],
                           axis=1)
            head = [str(v) for v in labels.values()]
            lines = [",".join(head + [repr(float(v)) for v in row] + [st])
                     for row, st in zip(num, cols["status"])]
            if lines:
                f.write(("\n".join(lines) + "\n").encode())

    _atomic_write(out, write)
