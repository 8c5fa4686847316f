"""The CLI's persistent compilation cache: where it lives, how to switch it off, and that a
cached call gives the same result as a compiled one."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import jax

import jaxswim as js
from jaxswim import _config


def test_cache_folder_rules(tmp_path, monkeypatch):
    monkeypatch.setenv("JAXSWIM_CACHE_DIR", str(tmp_path / "c"))
    assert _config.default_cache_dir() == str(tmp_path / "c")
    for off in ("off", "", "0"):
        monkeypatch.setenv("JAXSWIM_CACHE_DIR", off)
        assert _config.default_cache_dir() is None and js.enable_compilation_cache() is None
    monkeypatch.delenv("JAXSWIM_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert _config.default_cache_dir() == str(tmp_path / "xdg" / "jaxswim" / "jax")


def test_unusable_cache_folder_warns_and_disables(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    before = jax.config.jax_compilation_cache_dir
    assert js.enable_compilation_cache(str(blocker / "sub")) is None
    assert "compilation cache disabled" in capsys.readouterr().err
    assert jax.config.jax_compilation_cache_dir == before


def run(args, cache):
    env = dict(os.environ, JAXSWIM_CACHE_DIR=str(cache))
    p = subprocess.run([sys.executable, "-m", "jaxswim", *args], env=env, capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


def test_cli_fills_the_cache_and_reuses_it_with_the_same_result(tmp_path):
    cache = tmp_path / "cache"
    argv = ["simulate", "--omega", "0.7", "--json"]
    first = run(argv, cache)
    compiled = cache / _config.host_key()  # compiled code: per host CPU
    entries = set(os.listdir(compiled))
    assert any("collocation" in e for e in entries), entries
    second = run(argv, cache)
    assert second == first and first["status"] == "converged"
    assert set(os.listdir(compiled)) == entries  # nothing new compiled
    none = tmp_path / "none"
    assert run(["--no-cache", *argv], none) == first and not none.exists()
