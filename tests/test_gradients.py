"""Exact time-averaged gradients through the collocation engine (implicit-function theorem)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxswim as js


def metrics(case, p, gamma=3.0, eps=0.4):
    """(V, X, P, eta) as a function of p = (omega, alpha, delta)."""
    V, X, P, eta, _ = js.nondimensional_metrics(case, p[0], p[1], p[2], gamma, eps)
    return jnp.stack([V, X, P, eta])


def central_fd(f, p, h_rel=1e-5):
    cols = []
    for j in range(len(p)):
        h = h_rel * abs(p[j])
        e = np.zeros(len(p))
        e[j] = h
        cols.append((np.asarray(f(p + e)) - np.asarray(f(p - e))) / (2 * h))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("case", js.CASES)
def test_jacobian_matches_central_differences(case):
    p = np.array([0.4, 6.0, 1.8])
    f = jax.jit(lambda q: metrics(case, q))
    jac = np.asarray(jax.jacfwd(f)(jnp.asarray(p)))
    fd = central_fd(f, p)
    np.testing.assert_allclose(jac, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())


def test_forward_and_reverse_agree_and_epsilon_gamma_gradients():
    def f(w, a, d, g, e):
        return js.nondimensional_metrics("i", w, a, d, g, e)[3]  # eta

    args = (0.7, 4.0, 2.5, 3.0, 0.9)
    rev = jax.grad(f, argnums=(0, 1, 2, 3, 4))(*args)
    fwd = jax.jacfwd(f, argnums=(0, 1, 2, 3, 4))(*args)
    np.testing.assert_allclose(np.array(rev), np.array(fwd), rtol=1e-10)
    for j in (3, 4):  # gamma and epsilon against finite differences
        h = 1e-5 * args[j]
        up = list(args); up[j] += h
        dn = list(args); dn[j] -= h
        fd = (f(*up) - f(*dn)) / (2 * h)
        np.testing.assert_allclose(rev[j], fd, rtol=1e-6)


def test_gradient_with_respect_to_physical_parameters():
    def V(k):
        sw = js.Swimmer(r=1.0, l=2.0, gamma=3.0, mu=1.0, k=k, h_tail=8.0, h_head=0.0, B0=1.0,
                        omega=0.5, epsilon=0.5)
        return js.steady_state(sw).V

    g = jax.grad(V)(5.0)
    fd = (V(5.0 + 1e-5) - V(5.0 - 1e-5)) / 2e-5
    np.testing.assert_allclose(g, fd, rtol=1e-6)


def test_stiff_corner_gradient():
    p = np.array([5e-5, 1.9e-3, 2.15])
    f = jax.jit(lambda q: metrics("i", q))
    jac = np.asarray(jax.jacrev(f)(jnp.asarray(p)))
    fd = central_fd(f, p, 1e-4)
    np.testing.assert_allclose(jac, fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())


def test_vmap_of_grad_equals_python_loop():
    rng = np.random.default_rng(3)
    P = jnp.asarray(np.stack([np.exp(rng.uniform(np.log(0.05), np.log(2), 6)),
                              np.exp(rng.uniform(0, np.log(30), 6)),
                              rng.uniform(0.5, 5, 6)], axis=1))
    g = jax.jit(jax.vmap(jax.grad(lambda q: metrics("ii", q)[0])))
    batched = np.asarray(g(P))
    single = jax.jit(jax.grad(lambda q: metrics("ii", q)[0]))
    looped = np.stack([np.asarray(single(P[i])) for i in range(P.shape[0])])
    np.testing.assert_allclose(batched, looped, rtol=1e-12, atol=1e-18)


def test_leading_order_gradient_is_small_epsilon_limit():
    # d(V/eps^2)/d(omega) of the full model -> d V_lo / d omega, at rate eps^2
    p = jnp.array([0.5, 10.0, 2.0])
    lo = jax.grad(lambda q: js.closed_form.speed(q[0], q[1], q[2], 3.0))(p)
    gaps = []
    eps = np.array([0.05, 0.1, 0.2])
    for e in eps:
        full = jax.grad(lambda q: metrics("i", q, eps=e)[0] / e**2)(p)
        gaps.append(np.max(np.abs(np.asarray(full) / np.asarray(lo) - 1)))
    slope = np.polyfit(np.log(eps), np.log(gaps), 1)[0]
    assert abs(slope - 2) < 0.2, gaps
