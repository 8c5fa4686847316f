"""Small dense linear algebra written in jax.numpy, without LAPACK custom calls.

jaxlib 0.10's CPU LAPACK kernels split a vmapped batch over XLA's intra-op thread pool and
wait for it; two such kernels running at once on a 2-thread pool can wait for each other for
ever (a stall with every worker idle, seen on this project's 2-core machines inside vmapped
Newton loops: ``docs/theory/steady-state.md``, "Solving the collocation equations"). The solves on the hot
path are small (``N + 1`` square), so they are done here in plain XLA operations instead.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np


#: the adjugate of a 2x2 matrix is ``M`` reversed in both axes, transposed, times these signs
#: (exact; two cheap operations in place of eight component slices: less to trace and to
#: differentiate)
_ADJ_SIGN = np.array([[1.0, -1.0], [-1.0, 1.0]])


def solve2(M, v):
    """Solve a 2x2 system by Cramer's rule. ``M`` (2, 2), ``v`` (2,) or (2, k)."""
    det = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    return ((jnp.flip(M, (0, 1)).T * _ADJ_SIGN) / det) @ v


def inverse(M):
    """Inverse of a square (real or complex) matrix ``M`` (d, d): Cramer's rule for ``d <= 2``,
    else Gauss-Jordan elimination with partial pivoting (``O(d^3)``, ``d`` vectorised steps)."""
    d = M.shape[0]
    eye = jnp.eye(d, dtype=M.dtype)
    if d == 1:
        return eye / M
    if d == 2:
        return solve2(M, eye)
    rows = jnp.arange(d)

    def step(i, aug):
        col = jnp.where(rows >= i, jnp.abs(aug[:, i]), -1.0)
        p = jnp.argmax(col)
        aug = aug[jnp.where(rows == i, p, jnp.where(rows == p, i, rows))]  # swap rows i, p
        row = aug[i] / aug[i, i]
        aug = aug - aug[:, i, None] * row[None, :]
        return aug.at[i].set(row)

    return jax.lax.fori_loop(0, d, step, jnp.concatenate([M, eye], axis=1))[:, d:]
