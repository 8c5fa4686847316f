"""Inputs that used to crash or pass silently: each is refused with a ValueError (Python) or
exit code 2 and one line (CLI) naming the parameter, before anything is computed."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxswim as js
from jaxswim._cli import main


def cli(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


# ------------------------------------------------------------------------- amplitude range
def test_epsilon_range_everywhere(capsys):
    with pytest.raises(ValueError, match="epsilon must be within"):
        js.Swimmer.nondimensional("i", 0.5, 10, 2, 3, 1e6)
    with pytest.raises(ValueError, match="epsilon must be within"):
        js.Chain.filament(2, 3.0, 2.0, 10.0, epsilon=-11.0)
    with pytest.raises(ValueError, match="epsilon"):
        js.default_nodes(1e300)
    assert js.default_nodes(10.0) == 172  # the ceiling of the node count
    res = js.steady_state_batch("i", omega=0.5, alpha=10, delta=2, epsilon=[0.4, 1e6])
    assert list(res["status"]) == [js.CONVERGED, js.INVALID] and "epsilon" in res["reason"][1]
    for eps in ("1e6", "1e300", "-10.5"):
        rc, out, err = cli(capsys, "simulate", "--epsilon", eps)
        assert rc == 2 and "epsilon must be within" in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("argv,name", [
    (["optimize", "--fix", "alpha=1e300"], "alpha"),
    (["optimize", "--links", "2", "--fix", "mn=1e300"], "mn"),
])
def test_optimizer_fixes_out_of_range(capsys, argv, name):
    rc, out, err = cli(capsys, *argv)
    assert rc == 2 and err.startswith(f"jaxswim: error: {name} must") and len(err.splitlines()) == 1


# ------------------------------------------------------------------------- non-real input
@pytest.mark.parametrize("bad", [0.5 + 1j, np.complex128(0.5), {"a": 1}, "abc", None])
def test_non_real_parameters_are_refused_by_name(bad):
    with pytest.raises(ValueError, match="omega must be a real number"):
        js.Swimmer.nondimensional("i", bad, 10, 2, 3, 0.4)
    with pytest.raises(ValueError, match="omega"):
        js.closed_form.speed(bad, 10.0, 2.0)
    with pytest.raises(ValueError, match="omega must be a real number"):
        js.Swimmer(r=1.0, l=2.0, gamma=3.0, mu=1.0, k=1.0, h_tail=1.0, h_head=0.0, B0=1.0,
                   omega=bad, epsilon=0.1)


def test_real_inputs_still_work_under_jit_and_vmap():
    f = jax.vmap(lambda w: js.steady_state(js.Swimmer.nondimensional("i", w, 10.0, 2.0, 3.0,
                                                                     0.4)).V)
    V = np.asarray(f(jnp.array([0.5, 0.6])))
    assert V[0] == pytest.approx(4.7657711160878e-4, rel=1e-9) and np.all(np.isfinite(V))
    assert float(js.Swimmer.nondimensional("i", np.int64(1), 10, 2).omega) == 1.0


# ------------------------------------------------------------------------- float32 refused
def test_public_functions_refuse_float32():
    sw = js.Swimmer.nondimensional("i", 0.5, 10.0, 2.0, 3.0, 0.4)
    ch = js.Chain.filament(2, 3.0, 2.0, 10.0, epsilon=0.3)
    calls = {"closed_form.speed": lambda: js.closed_form.speed(0.5, 10.0, 2.0),
             "Swimmer.nondimensional": lambda: js.Swimmer.nondimensional("i", 0.5, 10, 2),
             "rates": lambda: js.rates(ch, np.zeros(5), 0.1),
             "bodies": lambda: js.bodies(ch, np.zeros(5)),
             "periodic_orbit": lambda: js.periodic_orbit(sw, 10),
             "leading_order": lambda: js.leading_order(sw)}
    jax.config.update("jax_enable_x64", False)
    try:
        for name, call in calls.items():
            with pytest.raises(RuntimeError, match="float64"):
                call()
    finally:
        jax.config.update("jax_enable_x64", True)
    assert float(js.closed_form.speed(0.5, 10.0, 2.0)) > 0


# ------------------------------------------------------------------------- CLI flags
GRID = ["--epsilon", "0.4", "--omega", "0.5", "--alpha", "10", "--delta", "2"]


@pytest.mark.parametrize("extra,needle", [
    (["--seed=-1"], "--seed"),
    (["--n", "5"], "--n applies only with --sample"),
    (["--num-processes", "0"], "--num-processes"),
    (["--process-id", "3", "--num-processes", "2"], "--process-id"),
    (["--process-id=-1"], "--process-id"),
])
def test_sweep_flags_refused(capsys, tmp_path, extra, needle):
    rc, out, err = cli(capsys, "sweep", *GRID, "--out", tmp_path / "s.csv", *extra)
    assert rc == 2 and needle in err and len(err.splitlines()) == 1
    assert not list(tmp_path.iterdir())  # nothing computed, nothing written


def test_sample_refuses_point_counts(capsys, tmp_path):
    rc, out, err = cli(capsys, "sweep", "--sample", "sobol", "--n", "4", "--epsilon", "0.4",
                       "--omega", "0.1:1:3", "--alpha", "10", "--delta", "2", "--out",
                       tmp_path / "s.csv")
    assert rc == 2 and "--omega: with --sample" in err


def test_unwritable_out_refused_before_computing(capsys, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for out, needle in ((tmp_path / "missing" / "s.csv", "does not exist"),
                        (blocker / "s.csv", "is a file, not a folder"),
                        (tmp_path, "must end in .csv"),
                        ("/proc/jaxswim-test.csv", "cannot be written")):
        rc, o, err = cli(capsys, "sweep", *GRID, "--out", out)
        assert rc == 2 and needle in err and len(err.splitlines()) == 1, (out, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_garbage_manifest_is_named(capsys, tmp_path):
    out = tmp_path / "g.csv"
    parts = tmp_path / "g.csv.parts"
    parts.mkdir()
    (parts / "manifest.json").write_text("{garbage")
    rc, o, err = cli(capsys, "sweep", *GRID, "--out", out, "--resume")
    assert rc == 2 and "manifest.json is not a jaxswim sweep manifest" in err


def test_empty_swimmer_file_name(capsys):
    rc, o, err = cli(capsys, "swimmer", "--file", "")
    assert rc == 2 and "--file needs a file name" in err


# ------------------------------------------------------------------------- batched models
def test_a_batched_model_error_names_the_batched_field():
    import equinox as eqx

    ch = js.Chain.filament(4, 3.0, 2.0, 10.0, epsilon=0.3)
    batched_r = eqx.tree_at(lambda c: c.r, ch, jnp.ones(4) * ch.r)
    with pytest.raises(ValueError, match=r"batched model \(r\.shape=\(4,\)\): use jax\.vmap"):
        js.steady_state(batched_r)
    batched_l = eqx.tree_at(lambda c: c.l, ch, jnp.ones((2, 4)) * ch.l)
    with pytest.raises(ValueError, match=r"batched model \(l\.shape=\(2, 4\)\)"):
        js.steady_state(batched_l)


def test_a_boolean_is_not_a_number():
    for build in (lambda: js.Swimmer.nondimensional("i", 0.5, 10.0, 2.0, 3.0, True),
                  lambda: js.Swimmer.nondimensional("i", True, 10.0, 2.0),
                  lambda: js.Chain.filament(4, 3.0, 2.0, 10.0, epsilon=True)):
        with pytest.raises(ValueError, match="must be a real number"):
            build()


def test_batch_api_says_how_to_pass_a_batched_model():
    sw = jax.vmap(lambda w: js.Swimmer.nondimensional("i", w, 10.0, 2.0, 3.0, 0.4))(
        jnp.array([0.5, 1.0]))
    with pytest.raises(ValueError, match=r"jax\.vmap\(lambda m: js\.steady_state\(m, throw=False"):
        js.steady_state_batch(sw)
    ss = jax.vmap(lambda m: js.steady_state(m, throw=False))(sw)  # the way it names
    single = js.steady_state(js.Swimmer.nondimensional("i", 1.0, 10.0, 2.0, 3.0, 0.4))
    assert ss.status.shape == (2,) and np.all(np.asarray(ss.status) == 0)
    assert float(ss.V[1]) == pytest.approx(float(single.V), rel=1e-12)


def test_an_optimisation_with_nothing_free_is_refused_at_once(capsys):
    import time

    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="nothing to optimise: every parameter is fixed"):
        js.optimize("V", "i", fix=dict(omega=0.5, alpha=10.0, delta=2.0))
    rc, out, err = cli(capsys, "optimize", "--method", "newton", "--fix", "omega=0.5",
                       "--fix", "alpha=10", "--fix", "delta=2")
    assert rc == 2 and err.count("\n") == 1 and "nothing to optimise" in err
    assert time.perf_counter() - t0 < 10
