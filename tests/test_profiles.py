"""Profile optimisation of the filament (stiffness and magnetisation along the tail).

Oracles: the budgets (magnetic moment, interior compliance) are exact at every point the
projection returns and at the optimum; the optimum satisfies the first-order (KKT)
conditions, checked by finite differences along feasible directions, independently of the
optimiser's own gradient; at N = 1 the attachment profile is the paper's case (i)
optimisation over alpha (an exact change of units, docs/theory/; the paper's closed form
maximised by scipy); the full model's optimum
tends to the leading order's as epsilon -> 0 at the rate epsilon^2.

Shapes are shared to keep compilation small: N = 8 with both profiles (leading order),
N = 1 attachment, N = 4 magnetisation (full model and leading order).
"""

from __future__ import annotations

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxswim as js
from jaxswim import _profiles as P
from jaxswim._cli import main

BOTH = ("stiffness", "magnetisation")
N = 8


@pytest.fixture(scope="module")
def best8():
    return js.optimize("V", links=N, free=BOTH, fix=dict(sp=3.0, mn=2.0, delta=10.0))


def _groups(n=N, free=BOTH):
    return P._groups(n, P.check_free(free, n))


# ------------------------------------------------------------------------ constraints
@pytest.mark.parametrize("ratio", [(0.1, 10.0), (0.5, 2.0), (1.0, 3.0)])
def test_projection_keeps_the_budgets_exactly(ratio):
    groups = _groups()
    lo, hi = ratio
    proj = jax.jit(jax.vmap(lambda y: P.project(y, groups, lo, hi)))
    rng = np.random.default_rng(3)
    Y = rng.normal(0.0, 3.0, (200, 2 * N - 1))
    Z = np.asarray(proj(jnp.asarray(Y)))
    for z in Z:
        res = P.budget_residuals(N, groups, z)
        assert res["moment"] < 1e-12 and res["compliance"] < 1e-12, res
        assert np.all(z >= np.log(lo) - 1e-14) and np.all(z <= np.log(hi) + 1e-14)
        # in physical terms: sum h_j = m L and sum_{j>=1} 1/k_j = (N - 1) l / A
        prof = P.profiles_of(N, groups, z, 2.0)
        assert abs(prof["h"].sum() / N - 1) < 1e-12
        assert abs((1 / prof["k"][1:]).sum() / (N - 1) - 1) < 1e-12
        assert prof["k"][0] == 2.0
    # a feasible point is its own projection; projecting twice changes nothing
    Z2 = np.asarray(proj(jnp.asarray(Z)))
    np.testing.assert_allclose(Z2, Z, rtol=0, atol=1e-13)


def test_projection_is_the_kl_nearest_point():
    """Per budget group the projection minimises the KL divergence sum w log(w/v) - w + v
    over the feasible ratios w, for v = exp(sigma y): no feasible perturbation of it does
    better."""
    groups = _groups()
    rng = np.random.default_rng(7)
    y = rng.normal(0.0, 2.0, 2 * N - 1)
    z = np.asarray(P.project(jnp.asarray(y), groups, 0.1, 10.0))
    for g in groups:
        sl = slice(g.start, g.start + g.size)
        v, w = np.exp(g.sigma * y[sl]), np.exp(g.sigma * z[sl])
        a, b = 0.1, 10.0  # the ratios' bounds, for either sign of the budget

        def kl(w):
            return np.sum(w * np.log(w / v) - w + v)

        base = kl(w)
        for _ in range(200):
            i, j = rng.choice(g.size, 2, replace=False)
            t = rng.uniform(-1e-3, 1e-3)
            w2 = w.copy()
            w2[i] += t
            w2[j] -= t
            if np.all((w2 >= a) & (w2 <= b)):
                assert kl(w2) >= base - 1e-12


def test_optimum_keeps_budgets_and_improves(best8):
    r = best8
    assert isinstance(r, js.ProfileResult)
    assert r.converged and r.status == "converged"
    assert r.residuals["moment"] < 1e-12 and r.residuals["compliance"] < 1e-12
    assert abs(r.h.sum() / N - 1) < 1e-12
    assert abs((1 / r.k[1:]).sum() / (N - 1) - 1) < 1e-12
    assert r.k[0] == 2.0  # the attachment stays as given
    assert np.all(r.h >= 0.1 - 1e-12) and np.all(r.h <= 10 + 1e-12)
    assert np.all(r.k[1:] >= 0.1 - 1e-12) and np.all(r.k[1:] <= 10 + 1e-12)
    # the uniform filament is the start: V can only improve
    uniform = js.leading_order(js.Chain.filament(N, 3.0, 2.0, 10.0))
    assert r.uniform["V"] == pytest.approx(float(uniform.V), rel=1e-12)
    assert r.V > r.uniform["V"] and r.gain == pytest.approx(r.V / r.uniform["V"], rel=1e-14)
    # the reported metrics are the model's at the reported profiles
    ch = js.Chain.filament(N, 3.0, 2.0, 10.0)
    ch = ch.replace(k=np.asarray(ch.k)[1] * r.k, h=np.asarray(ch.h)[0] * r.h)  # A/l, m l
    assert float(js.leading_order(ch).V) == pytest.approx(r.V, rel=1e-10)


def test_optimum_satisfies_kkt_by_finite_differences(best8):
    """No feasible direction increases log V to first order: central differences of log V
    (the model itself, not the optimiser's gradient) along random directions that keep both
    budgets to first order, do not leave the box and move only entries not at a bound, or
    move entries at a bound inwards against a free one."""
    r = best8
    groups = _groups()
    f = jax.jit(lambda y: jnp.log(js.leading_order(
        P.profile_chain(N, groups, y, jnp.asarray([3.0, 2.0, 10.0, 0.0, 2.0, 3.0, 0.0]))).V))
    y = jnp.asarray(r.y)
    lo, hi = np.log(0.1), np.log(10.0)
    at_lo, at_hi = r.y <= lo + 1e-9, r.y >= hi - 1e-9
    rng = np.random.default_rng(11)
    h = 1e-5
    worst = -np.inf
    for _ in range(40):
        d = rng.normal(size=r.y.size)
        d[at_lo] = np.abs(d[at_lo])   # inwards only
        d[at_hi] = -np.abs(d[at_hi])
        for g in groups:  # keep each budget to first order: move the free entries
            sl = slice(g.start, g.start + g.size)
            nu = g.sigma * np.exp(g.sigma * r.y[sl])
            free = ~(at_lo[sl] | at_hi[sl])
            dd = d[sl].copy()
            dd[free] -= (dd @ nu) / (nu[free] @ nu[free]) * nu[free]
            d[sl] = dd
        d /= np.linalg.norm(d)
        slope = (float(f(y + h * d)) - float(f(y - h * d))) / (2 * h)
        worst = max(worst, slope)
    # rounding of log V (~1e-13) over 2h: ~1e-8; the optimiser stopped at |grad| < 1e-8
    assert worst < 3e-7, worst
    # and the optimiser's own measure
    assert r.grad_norm < 1e-8


@pytest.mark.parametrize("objective", ["X", "eta"])
def test_other_objectives(best8, objective):
    """X and eta share V's compiled problem (the objective is a traced index); each optimum
    beats the uniform filament in its own objective, keeps the budgets, and its reported
    value is that metric."""
    r = js.optimize(objective, links=N, free=BOTH, fix=dict(sp=3.0, mn=2.0, delta=10.0))
    assert r.converged and r.value == getattr(r, objective)
    assert r.gain > 1 and r.gain == pytest.approx(r.value / r.uniform[objective], rel=1e-14)
    assert max(r.residuals.values()) < 1e-12
    # maximising X = 2 pi V / omega at fixed omega is maximising V
    if objective == "X":
        np.testing.assert_allclose(r.h, best8.h, rtol=1e-6)


# ----------------------------------------------------------------------- the oracles
def test_one_link_attachment_is_the_paper_alpha_optimum():
    """N = 1, the attachment spring free (no budget applies): the filament is the paper's
    case (i) swimmer (one link, a constant moment h = m L) with omega_i = t_m = 2 gamma /
    (3 Mn A delta^3), alpha = 16 kappa0 / Mn and V_i = V omega_i delta (docs/theory/optimisation.md,
    "Profile optimisation"). The optimal attachment must be the alpha that maximises the
    paper's closed-form V at that omega and delta (found here by scipy, independently)."""
    from scipy.optimize import minimize_scalar

    g, mn, delta = 3.0, 2.0, 2.0
    w = 0.5  # omega_i
    A = 2 * g / (3 * mn * delta**3 * w)
    sp = A ** -0.25
    r = js.optimize("V", links=1, free="attachment", fix=dict(sp=sp, mn=mn, delta=delta),
                    constants=dict(kappa0=1.0), bounds_ratio=(1e-3, 1e3), gtol=1e-11)
    best = minimize_scalar(lambda la: -float(js.closed_form.speed(w, math.exp(la), delta, g)),
                           bounds=(math.log(0.1), math.log(1e3)), method="bounded",
                           options=dict(xatol=1e-12))
    alpha = math.exp(best.x)
    assert 16 * r.k[0] / mn == pytest.approx(alpha, rel=1e-6)
    assert r.V * w * delta == pytest.approx(-best.fun, rel=1e-12)
    assert r.at_bound == [] and r.converged


@pytest.mark.slow
def test_full_model_optimum_tends_to_leading_order():
    """N = 4, magnetisation free (an interior optimum): the full model's optimal profile at epsilon tends to the
    leading order's, and V(eps) / eps^2 to its V, both at the rate eps^2."""
    kw = dict(links=4, free="magnetisation", fix=dict(sp=3.0, mn=2.0, delta=10.0))
    lo = js.optimize("V", **kw)
    dh, dv = [], []
    eps = (0.2, 0.1)
    for e in eps:
        full = js.optimize("V", model="full", epsilon=e, **kw)
        assert full.residuals["moment"] < 1e-12
        dh.append(np.max(np.abs(full.h - lo.h)))
        dv.append(abs(full.V / e**2 / lo.V - 1))
    for d in (dh, dv):
        rate = np.log(d[0] / d[1]) / np.log(eps[0] / eps[1])
        assert 1.7 < rate < 2.3, (d, rate)


def test_seed_reproducible_and_uniform_first(best8):
    kw = dict(links=N, free=BOTH, fix=dict(sp=3.0, mn=2.0, delta=10.0), throw=False)
    a = js.optimize("V", n_starts=3, seed=5, **kw)
    b = js.optimize("V", n_starts=3, seed=5, **kw)
    c = js.optimize("V", n_starts=3, seed=6, **kw)
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_array_equal(a.starts["value"], b.starts["value"])
    np.testing.assert_array_equal(a.starts["evaluations"], b.starts["evaluations"])
    # another seed: other random starts (the first start is the uniform filament in both)
    assert a.starts["evaluations"][0] == c.starts["evaluations"][0]
    assert not np.array_equal(a.starts["evaluations"][1:], c.starts["evaluations"][1:])
    # the default is one start, the uniform filament; the same optimum as start 0 here
    assert best8.starts["value"].shape == (1,)
    assert best8.value == pytest.approx(a.starts["value"][0], rel=1e-9)
    assert a.value >= best8.value * (1 - 1e-9)


# ------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kw, match", [
    (dict(free="stiff"), "unknown profile 'stiff'"),
    (dict(free=()), "at least one profile"),
    (dict(free=("stiffness", "stiffness")), "twice"),
    (dict(free="stiffness", bounds_ratio=(10, 0.1)), "lo <= hi"),
    (dict(free="stiffness", bounds_ratio=(0, 10)), "positive"),
    (dict(free="stiffness", bounds_ratio=(-1, 10)), "positive"),
    (dict(free="stiffness", bounds_ratio=(2, 10)), "contain 1"),
    (dict(free="stiffness", bounds_ratio=(0.1,)), "pair"),
    (dict(free="stiffness", links=2), "at least 3 links"),
    (dict(free="magnetisation", links=1), "at least 2 links"),
    (dict(free="attachment", constants=dict(kappa0=0.0)), "kappa0=0.0"),
    (dict(free="magnetisation", fix=dict(mn=0.0)), "mn=0.0"),
    (dict(free="stiffness", fix=dict(omega=1.0)), "fix names"),
    (dict(free="stiffness", bounds={"sp": (1, 2)}), "bounds apply to the filament "
     "parameters freed"),
    (dict(free="stiffness,delta", bounds={"delta": (20, 30)}), "outside its bounds"),
    (dict(free="stiffness,omega"), "unknown profile 'omega'"),
    (dict(free="stiffness", method="bfgs"), "method must be one of"),
    (dict(free="stiffness", links=None), "needs a filament"),
    (dict(bounds_ratio=(0.1, 10)), "pass free="),
    (dict(free="stiffness", model="full"), "epsilon=None"),
    (dict(free="stiffness", epsilon=0.3), "epsilon-free"),
])
def test_bad_input_raises_value_error(kw, match):
    kw = {"links": N, **kw}
    with pytest.raises(ValueError, match=match):
        js.optimize("V", **kw)


def run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def test_cli_json(capsys, best8):
    rc, out, err = run(capsys, "optimize", "--links", N, "--sp", 3, "--mn", 2, "--delta", 10,
                       "--free", "stiffness,magnetisation", "--json")
    assert rc == 0, err
    res = json.loads(out)
    for k in ("links", "objective", "model", "sp", "mn", "delta", "value", "V", "X", "P",
              "eta", "grad_norm", "iterations", "converged", "at_bound", "status",
              "evaluations", "profiles", "uniform", "gain"):
        assert k in res, k
    assert res["V"] == pytest.approx(best8.V, rel=1e-12)
    assert res["profiles"]["k"] == pytest.approx(list(best8.k), rel=1e-12)
    assert res["profiles"]["h"] == pytest.approx(list(best8.h), rel=1e-12)
    assert res["uniform"]["V"] == pytest.approx(best8.uniform["V"], rel=1e-12)
    assert res["gain"] == pytest.approx(best8.V / best8.uniform["V"], rel=1e-12)
    rc, out, err = run(capsys, "optimize", "--links", N, "--free", "stiffness,magnetisation")
    assert rc == 0 and "gain:" in out and "profiles:" in out


@pytest.mark.parametrize("argv, match", [
    (["--links", 8, "--free", "stiff"], "unknown profile"),
    (["--links", 8, "--free", "stiffness", "--bounds-ratio", "10:0.1"], "lo <= hi"),
    (["--links", 8, "--free", "stiffness", "--bounds-ratio", "x"], "--bounds-ratio"),
    (["--links", 2, "--free", "stiffness"], "at least 3 links"),
    (["--free", "stiffness"], "--links"),
    (["--links", 8, "--sp", 3], "--sp applies only with --free"),
    (["--links", 8, "--free", "stiffness", "--fix", "sp=3"], "--fix does not apply"),
])
def test_cli_bad_input_exit_2(capsys, argv, match):
    rc, out, err = run(capsys, "optimize", *argv)
    assert rc == 2 and out == ""
    assert match in err and len(err.strip().splitlines()) == 1, err
