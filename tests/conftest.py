"""Test-session settings.

* The CLI's persistent compilation cache stays off (in-process CLI calls would otherwise
  switch it on for the whole session and write to the user's cache); tests/test_cache.py
  switches it on explicitly, in subprocesses and temporary folders.
* Compiled programs are dropped after every test module. On the CPU, XLA's LLVM JIT maps a
  few memory regions per executable and keeps them while the executable is cached; a
  pytest-xdist worker that runs many modules would otherwise reach the kernel's per-process
  mapping limit (``vm.max_map_count``, 65530 by default), and LLVM then aborts the worker
  inside a compilation ("Fatal Python error: Aborted" in ``backend_compile_and_load``).
"""

import gc
import os

os.environ["JAXSWIM_CACHE_DIR"] = "off"

import jax  # noqa: E402
import pytest  # noqa: E402


def _mappings():
    try:
        with open("/proc/self/maps") as f:
            return sum(1 for _ in f)
    except OSError:  # not Linux
        return 0


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs(request):
    yield
    before = _mappings()
    jax.clear_caches()
    gc.collect()
    log = os.environ.get("JAXSWIM_TEST_MAPS")  # diagnostics: a file to append counts to
    if log:
        with open(log, "a") as f:
            f.write(f"{os.getpid()} {request.module.__name__} {before} {_mappings()}\n")
