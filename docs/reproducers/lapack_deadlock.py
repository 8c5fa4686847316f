"""Minimal reproducer: jaxlib 0.10's batched LAPACK kernels deadlock XLA's CPU runtime.

A Newton-like while loop whose body solves a vmapped batch of small SPD systems by Cholesky
and differentiates through them (jacfwd), so that several batched potrf/trsm kernels are
independent and can run at once. On jaxlib 0.10.x each kernel splits its batch over XLA's
intra-op thread pool and blocks its pool thread until the pieces are done; with two pool
threads (a 2-core machine) two such kernels wait for each other for ever: 0% CPU, every
thread waiting. `python lapack_deadlock.py [batch] [n] [iterations]`; each of the 20 calls
prints a line, so a stall shows as output that stops while the process uses no CPU.
"""
import sys, time
import jax, jax.numpy as jnp
import jax.scipy.linalg as jsl
jax.config.update("jax_enable_x64", True)
batch, n, iters = (int(a) for a in (sys.argv[1:] + ["12", "39", "400"])[:3])

def solve_spd(x):
    M = jnp.eye(n) * (2.0 + jnp.sum(x ** 2)) + 0.1 * jnp.outer(x, x)
    return jsl.cho_solve(jsl.cho_factor(M, lower=True), x)

def residual(X):          # (batch, n) -> (batch, n)
    return jax.vmap(solve_spd)(X) - 0.1 * X

@jax.jit
def newton(X):
    def body(c):
        i, X = c
        J = jax.vmap(jax.jacfwd(solve_spd))(X)            # tangents: more batched kernels
        return i + 1, X - 1e-3 * (residual(X) + jnp.einsum("bij,bj->bi", J, X))
    return jax.lax.while_loop(lambda c: c[0] < iters, body, (0, X))[1]

X = jax.random.normal(jax.random.PRNGKey(0), (batch, n))
t = time.perf_counter()
for k in range(20):
    X = newton(X)
    X.block_until_ready()
    print(f"call {k + 1}/20 done at {time.perf_counter() - t:.1f} s", flush=True)
print("finished", float(jnp.sum(X)), f"{time.perf_counter() - t:.1f} s", jax.__version__)
