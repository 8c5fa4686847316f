"""Second and third derivatives through the periodic steady state (implicit-function theorem
to every order, ``docs/theory/steady-state.md``, "Derivatives"), against central differences of the exact
lower-order derivative."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxswim as js

POINT = {"i": (0.5, 10.0, 2.0), "ii": (0.5, 2.0, 2.0), "iii": (0.5, 2.0, 2.0)}


def metrics(case, eps):
    config = js.Collocation(n=js.default_nodes(eps))

    def f(x):  # x = (omega, alpha, delta) -> (V, X, P, eta)
        return jnp.stack(js.nondimensional_metrics(case, x[0], x[1], x[2], 3.0, eps,
                                                   config=config)[:4])

    return f


def central(fn, x, rel_step=1e-4):
    """Central differences of ``fn`` (array-valued) in each coordinate of ``x``."""
    cols = []
    for i in range(x.size):
        h = rel_step * abs(float(x[i]))
        e = np.zeros(x.size)
        e[i] = h
        cols.append((np.asarray(fn(jnp.asarray(x + e))) - np.asarray(fn(jnp.asarray(x - e))))
                    / (2 * h))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("case", [js.CASES[0]] + [pytest.param(c, marks=pytest.mark.slow) for c in js.CASES[1:]])
@pytest.mark.parametrize("eps", [0.3, pytest.param(0.8, marks=pytest.mark.slow)])
def test_hessian_equals_differences_of_the_exact_gradient(case, eps):
    f = metrics(case, eps)
    x = np.array(POINT[case])
    jac = jax.jit(jax.jacrev(f))
    H = np.asarray(jax.jit(jax.jacfwd(jax.jacrev(f)))(jnp.asarray(x)))  # (4, 3, 3)
    H_fd = central(jac, x)
    for k, name in enumerate(("V", "X", "P", "eta")):
        print(name, "\n", H[k], "\n", H_fd[k])
        np.testing.assert_allclose(H[k], H_fd[k], rtol=1e-6, atol=1e-6 * np.abs(H[k]).max(),
                                   err_msg=name)
        np.testing.assert_allclose(H[k], H[k].T, rtol=1e-9, atol=1e-12 * np.abs(H[k]).max())


@pytest.mark.slow
def test_forward_over_reverse_equals_reverse_over_forward_and_third_derivative():
    f = metrics("i", 0.3)
    x = jnp.asarray(POINT["i"])
    fr = np.asarray(jax.jit(jax.jacfwd(jax.jacrev(f)))(x))
    rf = np.asarray(jax.jit(jax.jacrev(jax.jacfwd(f)))(x))
    np.testing.assert_allclose(fr, rf, rtol=1e-10, atol=1e-13 * np.abs(fr).max())
    # third derivative of V along a direction u: d/ds (u^T H(x + s u) u) at s = 0, forward
    # over forward over reverse (u^T H u as a Hessian-vector product): the same numbers, to
    # 1e-15, as u^T hessian(V) u and its grad in s, which took 120 s against 45 s cold
    u = jnp.asarray([0.6, -0.3, 0.74])
    V = lambda y: f(y)[0]  # noqa: E731
    curv = jax.jit(lambda y: jax.jvp(jax.grad(V), (y,), (u,))[1] @ u)
    third = float(jax.jit(lambda s: jax.jvp(lambda t: curv(x + t * u), (s,), (1.0,))[1])(0.0))
    h = 1e-4
    fd = (float(curv(x + h * u)) - float(curv(x - h * u))) / (2 * h)
    print("third derivative", third, fd)
    assert abs(third / fd - 1) <= 1e-5


def test_second_derivative_of_the_issue_example():
    # the defect's reproduction: grad(grad(V))(omega) was -1.89e-3, differences -2.82e-4
    f = lambda w: js.nondimensional_metrics("i", w, 10.0, 2.0, 3.0, 0.3)[0]  # noqa: E731
    g = jax.jit(jax.grad(f))
    h2 = float(jax.jit(jax.grad(jax.grad(f)))(0.5))
    fd = (float(g(0.5 + 1e-4)) - float(g(0.5 - 1e-4))) / 2e-4
    assert abs(h2 / fd - 1) <= 1e-6


STIFF = (5e-5, 1.9e-3, 2.15)  # Table I's efficiency optimum: periods of 1.3e5 t_m


@pytest.mark.parametrize("case", [js.CASES[0]] + [pytest.param(c, marks=pytest.mark.slow) for c in js.CASES[1:]])
def test_hessian_at_the_stiff_corner(case):
    """The stiff corner (omega = 5e-5, alpha = 1.9e-3: periods 1e5 times the relaxation
    time), where the orbit's dependence on omega and alpha is nearly singular."""
    f = metrics(case, 0.3)
    x = np.array(STIFF)
    jac = jax.jit(jax.jacrev(f))
    H = np.asarray(jax.jit(jax.jacfwd(jax.jacrev(f)))(jnp.asarray(x)))
    H_fd = central(jac, x)
    for k, name in enumerate(("V", "X", "P", "eta")):
        print(name, "\n", H[k], "\n", H_fd[k])
        np.testing.assert_allclose(H[k], H_fd[k], rtol=1e-6, atol=1e-6 * np.abs(H[k]).max(),
                                   err_msg=name)
