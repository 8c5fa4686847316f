"""A deserialised jax.export program that calls LAPACK crashes a fresh process (jax 0.9.2).

jaxlib binds its CPU LAPACK kernels to scipy's routines (``jaxlib.lapack.prepare_lapack_call``)
when a linear-algebra operation is first *lowered*. A program loaded with
``jax.export.deserialize`` lowers none, so in a process that has not lowered one itself its
first LU factorisation jumps through an unset pointer: a segmentation fault. Lowering any
small solve first (``--bind``) avoids it; ``jaxswim._programs`` does that before it loads a
stored program.

    python docs/reproducers/export_lapack_segfault.py    # first run: exports, prints
    python docs/reproducers/export_lapack_segfault.py    # second run: segmentation fault
    python docs/reproducers/export_lapack_segfault.py --bind   # prints
"""

import os
import sys
import tempfile

import jax
import jax.numpy as jnp

jax.config.update("jax_enable_x64", True)
path = os.path.join(tempfile.gettempdir(), "jaxswim_export_lapack.bin")


def f(J, w):
    return jnp.linalg.solve(1j * w * jnp.eye(2) - J, jnp.array([1j, 0.0]))


if not os.path.exists(path):
    spec = (jax.ShapeDtypeStruct((2, 2), jnp.float64), jax.ShapeDtypeStruct((), jnp.float64))
    with open(path, "wb") as out:
        out.write(jax.export.export(jax.jit(f))(*spec).serialize())
if "--bind" in sys.argv:
    jax.jit(jnp.linalg.solve).lower(jnp.eye(1), jnp.ones(1))
with open(path, "rb") as src:
    exported = jax.export.deserialize(bytearray(src.read()))
print(jax.jit(exported.call)(jnp.array([[1.0, 2.0], [3.0, 4.0]]), 0.5))
