"""The chain in space (jaxswim/_chain3d.py; docs/theory/helix.md, "The chain in space").

What it holds, against which oracle:
- the planar engine is its exact restriction: at random planar states the spatial balance's
  twists equal the planar rates (paper's cases i and iii, the 8-link filament with and without
  cargo) to round-off, and every out-of-plane component is exactly zero;
- a time integration in space from rest stays in the plane and follows the planar one;
- the planar orbit's in-plane Floquet multipliers from the spatial monodromy equal the planar
  engine's (slow), the out-of-plane block decouples exactly.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxswim as js
from jaxswim import _chain3d as C
from jaxswim._chain import as_chain
from jaxswim._dynamics import drive, rates
from jaxswim._so3 import quat_to_matrix

MODELS = {
    "case-i": lambda: js.Swimmer.nondimensional("i", 0.5, 10.0, 2.0, 3.0, 0.4),
    "case-iii": lambda: js.Swimmer.nondimensional("iii", 0.5, 10.0, 2.0, 3.0, 0.4),
    "filament": lambda: js.Chain.filament(8, 3.0, 2.0, 10.0, epsilon=0.6),
    "filament-no-cargo": lambda: js.Chain.filament(8, 3.0, 2.0, float("inf"), epsilon=0.6),
}


@pytest.mark.parametrize("name", list(MODELS))
def test_planar_engine_is_the_exact_restriction(name):
    ch = as_chain(MODELS[name]())
    N = ch.l.shape[0]
    rng = np.random.default_rng(7)

    @jax.jit
    def both(q, t):
        qd = rates(ch, q, drive(ch, ch.omega * t))
        y = C.planar_state(ch, q)
        Qs = jax.vmap(quat_to_matrix)(y[3:].reshape(N + 1, 4))
        return qd, C.twists3d(ch, Qs, C.field_in_space(ch, t))

    for _ in range(4):
        q = jnp.asarray(rng.normal(size=N + 3) * 0.7)
        qd, u = both(q, rng.uniform(0, 10))
        W = u[3:].reshape(N + 1, 3)
        beta_dot = jnp.concatenate([qd[2:3], qd[2] + jnp.cumsum(qd[3:])])
        scale = float(jnp.max(jnp.abs(qd)))
        assert float(jnp.max(jnp.abs(u[:2] - qd[:2]))) <= 1e-13 * scale
        assert float(jnp.max(jnp.abs(W[:, 2] - beta_dot))) <= 1e-12 * scale
        assert float(jnp.max(jnp.abs(W[:, :2]))) == 0.0 and float(u[2]) == 0.0


@pytest.mark.slow
def test_time_integration_in_space_follows_the_plane():
    sw = MODELS["case-i"]()
    T = 2 * np.pi / 0.5
    ts = jnp.linspace(0.0, 3 * T, 7)
    _, ys = js.simulate_in_space(sw, 3 * T, ts=ts)
    tr = js.simulate(sw, 3 * T, ts=ts)
    N = 1
    q = ys[:, 3:].reshape(-1, N + 1, 4)
    beta = 2 * jnp.arctan2(q[..., 3], q[..., 0])
    beta_planar = jnp.stack([tr.q[:, 2], tr.q[:, 2] + tr.q[:, 3]], axis=1)
    assert float(jnp.max(jnp.abs(ys[:, 2]))) == 0.0  # stays in the plane
    assert float(jnp.max(jnp.abs(q[..., 1:3]))) == 0.0
    np.testing.assert_allclose(ys[:, :2], tr.q[:, :2], rtol=0, atol=1e-9)
    np.testing.assert_allclose(beta, beta_planar, rtol=0, atol=1e-9)


@pytest.mark.slow
def test_in_plane_multipliers_equal_the_planar_engine():
    ch = as_chain(MODELS["case-i"]())
    r = js.stability_in_space(ch)
    ss = js.steady_state(ch, stability=True)
    np.testing.assert_allclose(np.sort(np.abs(np.asarray(r["in_plane"]))),
                               np.sort(np.abs(np.asarray(ss.floquet))), rtol=1e-7, atol=1e-14)
    assert r["coupling"] == 0.0 and r["return_error"] < 1e-10
    assert r["neutral"] == 1 and r["stable_3d"]


@pytest.mark.slow
def test_cli_stability_3d(capsys):
    import json

    from jaxswim._cli import main

    rc = main(["--no-cache", "simulate", "--stability-3d", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["stable_3d"] is True and out["neutral_modes"] == 1
    assert 0 < out["out_of_plane_radius"] < 1


@pytest.mark.slow
def test_cli_filament_stability_3d(capsys):
    import json

    from jaxswim._cli import main

    args = ["--no-cache", "filament", "--links", "4", "--sp", "3", "--mn", "2", "--delta", "10",
            "--epsilon", "0.6", "--stability-3d", "--json"]
    assert main(args) == 0
    out = json.loads(capsys.readouterr().out)
    ch = js.Chain.filament(4, 3.0, 2.0, 10.0, epsilon=0.6)
    r = js.stability_in_space(ch)
    assert out["stable_3d"] is bool(r["stable_3d"]) and out["neutral_modes"] == r["neutral"]
    assert main(args[:-4] + ["--stability-3d"]) == 2  # needs --epsilon (the full model)
    assert "--stability-3d applies only to --model full" in capsys.readouterr().err
