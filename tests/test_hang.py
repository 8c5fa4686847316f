"""Never hang: the LAPACK deadlock of jaxlib 0.10.0-0.11.0 is kept out, and a call that stops
making progress ends with a clear error (docs/theory/steady-state.md, "A stall in jaxlib's CPU
LAPACK kernels").

The bead-model commands that deadlocked XLA's CPU runtime on two threads with the other core
busy run here, with a CPU burner on the other core, under pytest-timeout: they must finish
in their normal time. The default of 12 spheres per link runs in the default suite, 16, 24
and 32 in the slow tier.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxswim import _config
from jaxswim._watchdog import STALL_ENV, Stalled, stall_seconds, watchdog

HANG = ["simulate", "--case", "i", "--omega", "0.5713", "--alpha", "10.88", "--delta", "1.7017",
        "--epsilon", "0.4", "--gamma", "3", "--hydrodynamics", "interacting", "--json"]


@pytest.fixture
def burner():
    """A process that keeps one core busy, as a user's other work would."""
    p = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    yield p
    p.kill()
    p.wait()


def _run_cli(args, timeout):
    # fully optimised programs, as a user runs them (conftest.py compiles the test
    # session's own with little optimisation)
    env = dict(os.environ, JAXSWIM_STALL_SECONDS="60", JAX_DISABLE_MOST_OPTIMIZATIONS="0")
    return subprocess.run([sys.executable, "-m", "jaxswim", *args], capture_output=True,
                          text=True, timeout=timeout, env=env)


@pytest.mark.timeout(420)
def test_bead_model_simulate_finishes_with_the_other_core_busy(burner):
    p = _run_cli(HANG, timeout=400)
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert out["status"] == "converged" and out["hydrodynamics"]["beads"] == 12
    assert np.isfinite(out["V"]) and out["V"] > 0


@pytest.mark.slow
@pytest.mark.timeout(1500)
@pytest.mark.parametrize("beads", [16, 24, 32])
def test_finer_bead_models_finish_with_the_other_core_busy(burner, beads):
    p = _run_cli([*HANG, "--beads", str(beads)], timeout=1400)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["status"] == "converged"


def test_a_stalled_wait_for_xla_ends_with_a_clear_error():
    """A compiled program that waits for ever, using no CPU (a host callback that sleeps):
    the watchdog ends the call with the stall's reason. Where XLA runs the callback on the
    waiting thread the error arrives wrapped in XLA's runtime error, with the same text."""

    def sleepy(x):
        time.sleep(8.0)
        return x

    body = lambda i, y: jax.pure_callback(sleepy, jax.ShapeDtypeStruct((), jnp.float64), y)  # noqa: E731
    f = jax.jit(lambda x: jax.lax.fori_loop(0, 1, body, x))
    t0 = time.perf_counter()
    with pytest.raises(Exception, match="stopped making progress during the test wait") as e:
        with watchdog("test wait", stall_s=1.5):
            float(f(1.0))
    assert isinstance(e.value, (Stalled, RuntimeError))
    assert time.perf_counter() - t0 < 7.0


def test_watchdog_stays_quiet_while_work_is_done_and_can_be_switched_off(monkeypatch):
    with watchdog("busy", stall_s=1.0):
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < 2.5:  # CPU-bound: never a stall
            sum(range(1000))
    with watchdog("idle but off", stall_s=0):
        time.sleep(1.2)
    monkeypatch.setenv(STALL_ENV, "0")
    assert stall_seconds() == 0
    for bad in ("soon", "-1"):
        monkeypatch.setenv(STALL_ENV, bad)
        with pytest.raises(ValueError, match=STALL_ENV):
            stall_seconds()


def test_a_cli_call_that_stalls_exits_1_with_the_reason(monkeypatch, capsys):
    from jaxswim import _cli

    monkeypatch.setenv(STALL_ENV, "1.5")
    monkeypatch.setattr(_cli, "_leading", lambda args: time.sleep(6) or 0)
    assert _cli.main(["leading-order"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "stopped making progress" in err and "PJRT_NPROC" in err


def test_the_deadlocking_jaxlib_releases_are_excluded_or_guarded(monkeypatch):
    import importlib.metadata as md

    installed = tuple(int(v) for v in md.version("jaxlib").split(".")[:3])
    lo, hi = _config.BAD_JAXLIB
    assert not lo <= installed <= hi or os.environ.get("PJRT_NPROC") == "1"
    for env in ("PJRT_NPROC", "NPROC"):
        monkeypatch.delenv(env, raising=False)
    monkeypatch.setattr(md, "version", lambda name: "0.10.2")
    with pytest.warns(RuntimeWarning, match="started before jaxswim was imported"):
        assert _config._guard_lapack_threads() and os.environ["PJRT_NPROC"] == "1"
    monkeypatch.setenv("PJRT_NPROC", "4")  # the user's own setting wins
    assert not _config._guard_lapack_threads() and os.environ["PJRT_NPROC"] == "4"
    monkeypatch.delenv("PJRT_NPROC")
    for good in ("0.9.2", "0.11.1"):
        monkeypatch.setattr(md, "version", lambda name, v=good: v)
        assert not _config._guard_lapack_threads() and "PJRT_NPROC" not in os.environ
