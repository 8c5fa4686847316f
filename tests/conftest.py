"""Test-session settings.

* One persistent compilation cache serves the whole session: both pytest-xdist workers, the
  in-process CLI calls and the CLI subprocesses (which inherit ``JAXSWIM_CACHE_DIR``). A
  program that one test file compiled is loaded, not compiled again, by every later file
  (the compiled programs are dropped from memory after each file, below). The folder is
  ``.jax_cache`` at the repository root (git-ignored; a clean clone starts empty), or
  ``$JAXSWIM_TEST_CACHE`` (``off`` switches the cache off). It is never the user's own
  cache. JAX keys each entry on the program, its shapes, the compile options and the
  jax/jaxlib versions, so a stale entry can never be loaded.
* Compiled programs are dropped after every test module. On the CPU, XLA's LLVM JIT maps a
  few memory regions per executable and keeps them while the executable is cached; a
  pytest-xdist worker that runs many modules would otherwise reach the kernel's per-process
  mapping limit (``vm.max_map_count``, 65530 by default), and LLVM then aborts the worker
  inside a compilation ("Fatal Python error: Aborted" in ``backend_compile_and_load``).
"""

import gc
import os

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.environ["JAXSWIM_CACHE_DIR"] = os.environ.get("JAXSWIM_TEST_CACHE",
                                                 os.path.join(_ROOT, ".jax_cache"))

import jax  # noqa: E402
import pytest  # noqa: E402

import jaxswim  # noqa: E402

jaxswim.enable_compilation_cache()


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
