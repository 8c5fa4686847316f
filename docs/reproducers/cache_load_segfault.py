"""A large CPU program loaded from JAX's persistent compilation cache crashes the process
(jax and jaxlib 0.9.2, x86-64 with AVX-512).

The first run compiles one jitted function of ``N`` unrolled steps and stores it in the
cache; the second run loads it. On the machine this project is built on (an Intel Xeon with
AVX-512, 2 cores), loading prints pages of ``cpu_aot_loader.cc ... +prefer-no-gather is not
supported on the host machine`` (XLA treats tuning flags as ISA features: jax-ml/jax#38445,
openxla/xla#44565; ``TF_CPP_MIN_LOG_LEVEL=3`` silences them), and for ``N >= 300`` the load
ends in a segmentation fault (exit 139). gdb shows a stack overflow on a thread-pool worker:
about 1980 frames of recursive ``llvm::orc`` materialisation under
``xla::cpu::ObjectLoader::LookupSymbols`` <- ``CpuAotLoader::LoadAotCompilationResult`` <-
``PjRtCpuClient::LoadSerializedExecutable``; ``ulimit -s`` does not help. ``N = 200`` loads
fine (0.19 s against 3.35 s cold).

    python docs/reproducers/cache_load_segfault.py 300   # first run: compiles, prints
    python docs/reproducers/cache_load_segfault.py 300   # second run: segmentation fault
    python docs/reproducers/cache_load_segfault.py 200   # both runs print
"""

import os
import sys
import tempfile
import time

import jax
import jax.numpy as jnp

N = int(sys.argv[1]) if len(sys.argv) > 1 else 300
jax.config.update("jax_enable_x64", True)
jax.config.update("jax_compilation_cache_dir",
                  os.path.join(tempfile.gettempdir(), "jaxswim_cache_segfault"))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)


@jax.jit
def f(x):
    for i in range(N):
        x = jnp.sin(x) @ x + i
    return x


t = time.perf_counter()
y = f(jnp.eye(4) * 1e-3).block_until_ready()
print(f"N = {N}: {time.perf_counter() - t:.2f} s, sum {float(y.sum()):.6g}")
