"""Stored traced programs (jaxswim._programs): a repeated call in a new process loads the
lowered program instead of tracing it, gives bit-identical results, and never loads a
program traced from other code, options, shapes or static values."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxswim as js
from jaxswim import _programs


class Pair(eqx.Module):
    a: jax.Array
    b: jax.Array
    label: str = eqx.field(static=True, default="x")


def _fun(p: Pair, scale):
    """A small program with a complex LU solve and a custom output structure."""
    m = jnp.array([[2.0, 1.0], [0.5, 3.0]]) * scale + p.a[:, None] * jnp.eye(2)
    z = jnp.linalg.solve(1j * m - jnp.eye(2), p.b.astype(jnp.complex128))
    return Pair(jnp.abs(z), jnp.real(z) * p.b, p.label + "!"), jnp.sum(p.a)


@pytest.fixture
def folder(tmp_path, monkeypatch):
    monkeypatch.setitem(_programs._state, "dir", str(tmp_path / "programs"))
    return tmp_path / "programs"


def _files(folder):
    return sorted(p.name for p in folder.iterdir()) if folder.exists() else []


def _equal(x, y):
    return jax.tree.all(jax.tree.map(lambda u, v: bool(np.array_equal(u, v)), x, y))


ARGS = (Pair(jnp.array([0.3, 0.7]), jnp.array([1.0, -2.0])), jnp.asarray(1.5))


def test_stored_program_round_trip_is_exact_and_skips_tracing(folder, monkeypatch):
    ref = eqx.filter_jit(_fun)(*ARGS)
    first = _programs.Stored(_fun, "t", "k")(*ARGS)
    assert _equal(first, ref) and first[0].label == "x!"
    assert len(_files(folder)) == 1 and _files(folder)[0].startswith("t-")
    # a new instance (as in a new process) loads the file: tracing would fail here
    monkeypatch.setattr(_programs.Stored, "_export", lambda *a: pytest.fail("traced again"))
    again = _programs.Stored(_fun, "t", "k")
    assert _equal(again(*ARGS), ref)
    other = (Pair(jnp.array([1.3, 0.2]), jnp.array([0.5, 4.0])), jnp.asarray(-0.5))
    assert _equal(again(*other), eqx.filter_jit(_fun)(*other))  # same shapes: same program


def test_anything_that_changes_the_trace_changes_the_file(folder, monkeypatch):
    _programs.Stored(_fun, "t", "k")(*ARGS)
    n = 1
    changed = [
        lambda: _programs.Stored(_fun, "t", "other option")(*ARGS),  # the caller's key
        lambda: _programs.Stored(_fun, "t", "k")(  # a shape
            ARGS[0], jnp.ones((2, 2))),
        lambda: _programs.Stored(_fun, "t", "k")(  # a static value
            Pair(ARGS[0].a, ARGS[0].b, "y"), ARGS[1]),
        lambda: _programs.Stored(_fun, "t", "k")(  # a dtype
            ARGS[0], jnp.asarray(1, jnp.int32)),
    ]
    for change in changed:
        change()
        n += 1
        assert len(_files(folder)) == n
    # another release or edited source: a new fingerprint, never the old file
    monkeypatch.setattr(_programs, "fingerprint", lambda: "another release")
    _programs.Stored(_fun, "t", "k")(*ARGS)
    assert len(_files(folder)) == n + 1


def test_fingerprint_covers_the_sources(tmp_path):
    fp = _programs.fingerprint()
    assert len(fp) == 64 and fp == _programs.fingerprint()
    assert jax.__version__ and isinstance(fp, str)
    # a copy of the package's sources digests alike; an edit to any one file changes it
    import shutil

    src = os.path.dirname(_programs.__file__)
    copy = tmp_path / "jaxswim"
    shutil.copytree(src, copy, ignore=shutil.ignore_patterns("__pycache__"))
    assert _programs.source_digest(str(copy)) == _programs.source_digest(src)
    edited = copy / "_helix.py"
    edited.write_text(edited.read_text() + "\n# an edit\n")
    assert _programs.source_digest(str(copy)) != _programs.source_digest(src)


def test_a_damaged_file_is_traced_afresh(folder):
    ref = eqx.filter_jit(_fun)(*ARGS)
    _programs.Stored(_fun, "t", "k")(*ARGS)
    (path,) = folder.iterdir()
    path.write_bytes(b"half a file")
    assert _equal(_programs.Stored(_fun, "t", "k")(*ARGS), ref)
    assert path.stat().st_size > 100  # rewritten whole


def test_unexportable_program_falls_back_to_jit_and_says_so_on_disk(folder):
    def noisy(x):
        jax.debug.callback(lambda v: None, x)
        return 2 * x

    f = _programs.Stored(noisy, "cb", "k")
    assert float(f(jnp.asarray(3.0))) == 6.0
    assert _files(folder) and _files(folder)[0].endswith(".none")
    assert float(_programs.Stored(noisy, "cb", "k")(jnp.asarray(4.0))) == 8.0


def test_inside_a_trace_and_without_a_key_it_is_the_function(folder):
    f = _programs.Stored(lambda x: jnp.sin(x) * x, "g", "k")
    g = jax.grad(f)(0.7)
    assert g == pytest.approx(np.cos(0.7) * 0.7 + np.sin(0.7), rel=1e-15)
    assert jnp.allclose(jax.vmap(f)(jnp.arange(3.0)), jnp.sin(jnp.arange(3.0)) * jnp.arange(3.0))
    assert _files(folder) == []
    assert float(_programs.Stored(lambda x: x + 1, "n", None)(jnp.asarray(1.0))) == 2.0
    assert _files(folder) == []


def test_off_unless_switched_on(tmp_path, monkeypatch):
    monkeypatch.setitem(_programs._state, "dir", None)
    monkeypatch.setenv("JAXSWIM_CACHE_DIR", str(tmp_path / "c"))
    monkeypatch.setenv("JAXSWIM_PROGRAMS", "off")
    before = _programs.directory()
    try:
        js.enable_compilation_cache()
        assert _programs.directory() is None
        js.enable_compilation_cache(programs=True)
        assert _programs.directory() == str(tmp_path / "c" / "programs")
    finally:
        _programs.set_directory(before)
        js.enable_compilation_cache()  # the session's own settings back


def _cli(args, cache):
    env = dict(os.environ, JAXSWIM_CACHE_DIR=str(cache), JAXSWIM_PROGRAMS="on",
               JAX_LOG_COMPILES="1")
    p = subprocess.run([sys.executable, "-m", "jaxswim", *args], env=env,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    return json.loads(p.stdout), p.stderr


def test_cli_second_call_loads_instead_of_tracing(tmp_path):
    """In a new process, the loaded program runs (jaxlib binds its LAPACK kernels on the
    first lowering: a loaded program without that binding crashed, jax 0.9) and the leading
    order is not traced again."""
    argv = ["leading-order", "--case", "ii", "--json"]
    first, log1 = _cli(argv, tmp_path)
    second, log2 = _cli(argv, tmp_path)
    assert second == first
    assert "tracing + transforming leading_order for" in log1
    assert "tracing + transforming leading_order for" not in log2
    assert any(n.startswith("leading-order-") for n in os.listdir(tmp_path / "programs"))


def test_traced_scalars_need_no_new_program(folder):
    """As under ``jax.jit``, an iteration count passed as a Python number is an input: a new
    value reuses the program (the design solver's loop is called with a new ``stop`` for
    every chunk of iterations)."""
    traces = []

    def loop(x, stop, tol):
        traces.append(1)
        return jax.lax.fori_loop(0, stop, lambda i, v: v * 0.5 + tol, x)

    f = _programs.Stored(loop, "loop", "k", scalars="traced")
    for stop in (1, 2, 5):
        assert float(f(jnp.asarray(8.0), stop, 0.25)) == pytest.approx(
            float(jax.jit(loop)(8.0, stop, 0.25)), rel=1e-15)
    assert len(_files(folder)) == 1
    assert len(traces) == 2  # once for the export, once for the reference jit
    g = _programs.Stored(lambda x, n: x * n, "static", "k")  # the default: n is static
    g(jnp.asarray(2.0), 3)
    g(jnp.asarray(2.0), 4)
    assert len(_files(folder)) == 3
    with pytest.raises(ValueError, match="scalars"):
        _programs.Stored(loop, "bad", "k", scalars="dynamic")
