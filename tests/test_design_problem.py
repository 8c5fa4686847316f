"""One way to pose a design problem: every optimiser keeps every model field, the drag model
included, and the mixed problems (profiles with filament parameters, profiles with the
waveform) work.

Oracles: the reported optimum's metrics against a fresh evaluation of the returned design
with the same drag model (1e-10 relative); the drag model's own effect (a bead-model optimum
is not the RFT one); the budgets and the peak bound at the returned design; a mixed problem
never worse than the one it contains."""

import dataclasses
import json

import jax
import numpy as np
import pytest

import jaxswim as js
from jaxswim import _profiles, _waveforms
from jaxswim._chain import Chain
from jaxswim._cli import main
from jaxswim._problem import family_chain

LINKS = 3
#: the links of the profile problems under RFT: tests/test_profiles.py's, whose compiled
#: programs the two files share (conftest.GROUPS)
PROFILE_LINKS = 8
KINDS = ("rft", "beads", "interacting")
BODY = {"sp": 3.0, "mn": 2.0, "delta": 10.0}


def _family(kind, links=LINKS):
    return js.Filament(links, js.Hydrodynamics(kind, beads=3) if kind != "rft" else "rft")


def _rel(a, b):
    return abs(a - b) / max(abs(b), 1e-300)


def _same(a, b):
    """Equal pytrees: the same structure (static fields included) and equal leaves."""
    la, ta = jax.tree_util.tree_flatten(a)
    lb, tb = jax.tree_util.tree_flatten(b)
    return ta == tb and all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(la, lb))


def _base_chains():
    """Chains whose fields with a default are set away from it (a waveform, a bead drag model,
    a wall), so that a transform that rebuilt a chain field by field would show. A wall and a
    bead model cannot go together, so there are two chains, and every such field is away from
    its default in at least one of them."""
    beads = _family("beads", 4).chain({**BODY, "mh": 0.5, "kappa0": 2.0, "gamma": 3.0,
                                       "epsilon": 0.3})
    beads = beads.replace(waveform=js.Waveform([1.0, 0.2], [0.0, 0.1]))
    walled = beads.replace(hydrodynamics="rft", wall=5.0)
    for f in dataclasses.fields(Chain):
        if f.default is not dataclasses.MISSING:
            assert any(not _same(getattr(c, f.name), f.default) for c in (beads, walled)), \
                f.name
    return beads, walled


@pytest.mark.parametrize("transform, changed", [
    (lambda ch: _profiles.apply_profiles(ch, _profiles._groups(4, ("magnetisation", "stiffness")),
                                         np.linspace(-0.3, 0.3, 7)), {"k", "h"}),
    (lambda ch: _waveforms.with_drive(ch, np.array([0.5, 0.5]), np.array([0.1, 0.0]),
                                      "direction", False), {"waveform"}),
], ids=["profiles", "waveform"])
def test_no_chain_field_is_dropped(transform, changed):
    """Every field of the dataclass (so a new field is covered without editing this test)
    survives the optimisers' changes of a chain, except the ones each one sets."""
    for ch in _base_chains():
        out = transform(ch)
        for f in dataclasses.fields(Chain):
            if f.default is not dataclasses.MISSING and _same(getattr(ch, f.name), f.default):
                continue  # at its default in this chain: a drop would not show here
            same = _same(getattr(out, f.name), getattr(ch, f.name))
            assert same != (f.name in changed), f.name


@pytest.mark.parametrize("kind", KINDS)
def test_family_chain_carries_the_drag_model(kind):
    fam = _family(kind)
    ch = family_chain(fam, {**BODY, "mh": 0.0, "kappa0": 2.0, "gamma": 3.0, "epsilon": 0.0})
    assert ch.hydrodynamics == fam.hydrodynamics
    case = js.PaperCase("i", fam.hydrodynamics if kind != "rft" else "rft")
    ch = family_chain(case, {"omega": 0.5, "alpha": 10.0, "delta": 2.0, "gamma": 3.0,
                             "epsilon": 0.0})
    assert ch.hydrodynamics == case.hydrodynamics


def _lo_V(ch):
    return float(js.leading_order(ch).V)


class _Optima(dict):
    """Profile optima by drag model, each computed once, when first asked for."""

    def __missing__(self, kind):
        fam = _family(kind, PROFILE_LINKS if kind == "rft" else LINKS)
        self[kind] = js.optimize("V", fam, free="stiffness,magnetisation")
        return self[kind]


@pytest.fixture(scope="module")
def profile_optima():
    return _Optima()


@pytest.mark.parametrize("kind", [
    "rft", pytest.param("beads", marks=pytest.mark.slow),
    pytest.param("interacting", marks=pytest.mark.slow)])
def test_profile_optimum_is_its_drag_models(profile_optima, kind):
    res = profile_optima[kind]
    hyd = _family(kind).hydrodynamics
    assert res.converged and res.family.hydrodynamics == hyd
    ch = res.chain()
    assert ch.hydrodynamics == hyd
    assert _rel(res.V, _lo_V(ch)) < 1e-10
    if kind != "rft":  # the drag model matters: evaluated under RFT it is another number
        assert _rel(res.V, _lo_V(ch.replace(hydrodynamics="rft"))) > 1e-3


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
def test_parameter_optimum_is_its_drag_models(kind):
    fam = _family(kind)
    res = js.optimize("V", fam, fix={"mn": 2.0, "delta": 10.0}, n_starts=2)
    assert res.converged
    q = {**res.design, **res.constants, "gamma": res.gamma, "epsilon": 0.0}
    assert _rel(res.V, _lo_V(fam.chain(q))) < 1e-10
    assert _same(res.chain(), fam.chain(q))  # the result's own swimmer is that chain


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
def test_waveform_optimum_is_its_drag_models(kind):
    """The issue's bug: the waveform optimiser rebuilt the chain and dropped the drag model."""
    fam = _family(kind)
    res = js.optimize("V", fam, waveform=2, fix=BODY, n_starts=2)
    assert res.converged
    q = {**res.design, "mh": 0.0, "kappa0": 2.0, "gamma": 3.0, "epsilon": 0.0}
    ch = fam.chain(q).replace(waveform=res.waveform)
    assert _rel(res.V, _lo_V(ch)) < 1e-10
    assert _same(res.chain(), ch)  # the result's own swimmer is that chain
    assert res.to_dict()["hydrodynamics"] == {"kind": kind, "beads": None if kind == "rft" else 3}
    if kind != "rft":
        assert _rel(res.V, _lo_V(ch.replace(hydrodynamics="rft"))) > 1e-3


def test_profiles_with_sp_beat_profiles_alone(profile_optima):
    """``free`` = profiles + ``sp``: one problem in the product of the budgets and the box;
    its optimum is at least the profiles-only one (which it contains, from the same start),
    its sp moved, and its metrics are those of its design."""
    alone = profile_optima["rft"]
    both = js.optimize("V", _family("rft", PROFILE_LINKS), free="stiffness,magnetisation,sp")
    assert both.converged and both.free == ("magnetisation", "stiffness", "sp")
    assert both.value >= alone.value * (1 - 1e-9)
    assert abs(both.constants["sp"] - BODY["sp"]) > 1e-3 and both.start == {"sp": 3.0}
    assert "sp" not in both.at_bound
    assert _rel(both.V, _lo_V(both.chain())) < 1e-10
    assert max(both.residuals.values()) < 1e-12


@pytest.mark.slow
def test_newton_on_the_budgets_converges_faster():
    """Projected Newton with the Lagrangian's curvature on the budget manifold: the same
    optimum as L-BFGS in fewer iterations (without the curvature term it took more)."""
    free = "stiffness,magnetisation,sp"
    lb = js.optimize("V", _family("rft"), free=free)
    nt = js.optimize("V", _family("rft"), free=free, method="newton")
    assert nt.converged and _rel(nt.value, lb.value) < 1e-10
    assert nt.iterations < lb.iterations and nt.grad_norm < 1e-8


@pytest.mark.slow
def test_profiles_with_the_waveform():
    """Profiles and a 2-harmonic waveform together (SLSQP, the budgets as equalities): the
    returned design keeps the budgets exactly and the peak bound, its metrics are its own,
    and it is at least the sinusoid's optimum of the same profiles problem."""
    fam = _family("rft")
    res = js.optimize("V", fam, free="stiffness,magnetisation", waveform=2, n_starts=2)
    assert res.converged and res.free == ("magnetisation", "stiffness")
    k, h = np.asarray(res.profiles["k"]), np.asarray(res.profiles["h"])
    assert abs(h.sum() / LINKS - 1) < 1e-12 and abs((1 / k[1:]).sum() / (LINKS - 1) - 1) < 1e-12
    assert res.peak <= 1 + 1e-12
    groups = _profiles._groups(LINKS, res.free)
    ch = _profiles.apply_profiles(fam.chain({**BODY, "mh": 0.0, "kappa0": 2.0, "gamma": 3.0,
                                             "epsilon": 0.0}), groups,
                                  np.asarray(res.profiles["y"]))
    ch = ch.replace(waveform=res.waveform)
    assert _rel(res.V, _lo_V(ch)) < 1e-10
    assert _same(res.chain(), ch)  # the result's own swimmer is that chain
    assert res.gain >= 1 - 1e-9
    # one after the other: the profiles at the sinusoid, then the waveform with them held.
    # Its sinusoid reference is then the profile problem itself, and the joint optimum is at
    # least the sequential one
    prof = js.optimize("V", fam, free="stiffness,magnetisation")
    seq = js.optimize("V", fam, waveform=2, n_starts=2, profiles=prof, fix=BODY)
    assert seq.converged and seq.free == ()
    np.testing.assert_allclose(seq.profiles["k"], prof.k, rtol=1e-14)
    np.testing.assert_allclose(seq.profiles["h"], prof.h, rtol=1e-14)
    assert _rel(seq.sinusoid["V"], prof.V) < 1e-10
    assert _rel(seq.V, _lo_V(seq.chain())) < 1e-10  # the held profiles are in its swimmer
    np.testing.assert_allclose(seq.chain().h, prof.chain().h, rtol=1e-14)
    assert res.value >= seq.value * (1 - 1e-9)


@pytest.mark.slow
def test_profiles_with_the_waveform_under_the_bead_model():
    """A mixed problem on a drag model other than RFT, posed as a ``Problem``: the profiles
    and a 2-harmonic drive of a 3-link bead-model tail. Its swimmer keeps the bead model,
    its V is that swimmer's (1e-10), the budgets hold, and it is not the RFT number."""
    fam = _family("beads")
    prob = js.Problem("V", fam, free="stiffness,magnetisation", waveform=2)
    res = prob.solve(n_starts=1)
    assert res.converged and res.family.hydrodynamics == fam.hydrodynamics
    ch = res.chain()
    assert ch.hydrodynamics == fam.hydrodynamics and _rel(res.V, _lo_V(ch)) < 1e-10
    h = np.asarray(res.profiles["h"])
    assert abs(h.sum() / LINKS - 1) < 1e-12 and res.peak <= 1 + 1e-12
    assert _rel(res.V, _lo_V(ch.replace(hydrodynamics="rft"))) > 1e-3
    assert res.gain >= 1 - 1e-9


@pytest.mark.parametrize("kw,match", [
    (dict(profiles={"k": [2.0, 1.0, 1.0], "h": [1.0, 1.0, 1.0]},
          free="stiffness"), "not both"),
    (dict(profiles={"k": [2.0, 1.0], "h": [1.0, 1.0, 1.0]}), r"profiles\['k'\] must be 3"),
    (dict(profiles={"k": [2.0, 1.0, 1.0], "h": [1.0, -1.0, 1.0]}), r"profiles\['h'\]"),
    (dict(profiles=[1.0, 2.0]), "ProfileResult or a mapping"),
])
def test_held_profiles_are_checked(kw, match):
    with pytest.raises(ValueError, match=match):
        js.optimize("V", _family("rft"), waveform=2, **kw)


def test_held_profiles_need_a_filament_and_a_waveform():
    prof = {"k": [2.0, 1.0, 1.0], "h": [1.0, 1.0, 1.0]}
    with pytest.raises(ValueError, match="needs a filament"):
        js.optimize("V", "i", waveform=2, profiles=prof)
    with pytest.raises(ValueError, match="profiles applies to a waveform optimisation only"):
        js.optimize("V", _family("rft"), profiles=prof)


@pytest.mark.slow
def test_cli_filament_takes_the_drag_model(capsys):
    argv = ["filament", "--links", "3", "--sp", "3", "--mn", "2", "--delta", "10", "--json"]
    assert main(argv) == 0
    rft = json.loads(capsys.readouterr().out)
    assert main(argv + ["--hydrodynamics", "beads", "--beads", "3"]) == 0
    beads = json.loads(capsys.readouterr().out)
    assert rft["hydrodynamics"]["kind"] == "rft" and beads["hydrodynamics"]["kind"] == "beads"
    ch = _family("beads").chain({**BODY, "mh": 0.0, "kappa0": 2.0, "gamma": 3.0,
                                 "epsilon": 0.0})
    assert _rel(beads["V"], _lo_V(ch)) < 1e-10 and _rel(beads["V"], rft["V"]) > 1e-3


@pytest.mark.slow
def test_cli_profiles_take_the_drag_model(capsys, profile_optima):
    assert main(["optimize", "--links", str(LINKS), "--free", "stiffness,magnetisation",
                 "--hydrodynamics", "beads", "--beads", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["hydrodynamics"] == {"kind": "beads", "beads": 3}
    assert _rel(out["V"], profile_optima["beads"].V) < 1e-10


@pytest.mark.parametrize("bad", [
    {"sp": 2e3}, {"sp": 0.0}, {"sp": float("nan")}, {"mn": 2e6}, {"delta": 0.0},
    {"delta": 1e7}, {"mh": -2e6}, {"kappa0": -1.0}, {"gamma": 0.0}, {"epsilon": 11.0},
    {"mn": 0.0}, {"delta": float("inf"), "mh": 1.0}])
def test_one_owner_of_the_filament_rules(bad):
    """``Chain.filament`` and the ``Filament`` family (batches, sweeps, optimisers, CLI)
    refuse the same values with the same message: one statement of the rules."""
    p = {"sp": 3.0, "mn": 2.0, "delta": 10.0, "mh": 0.0, "kappa0": 2.0, "gamma": 3.0,
         "epsilon": 0.0, **bad}
    with pytest.raises(ValueError) as chain_err:
        js.Chain.filament(4, **p)
    with pytest.raises(ValueError) as family_err:
        js.Filament(4).check(p)
    assert str(chain_err.value) == str(family_err.value)


def test_every_result_is_a_design_result(profile_optima):
    """Every optimiser's result has one interface: ``DesignResult.FIELDS``,
    ``to_dict()`` and the design's parameters by name."""
    prof = profile_optima["rft"]
    params = js.optimize("V", "i")  # the Table I program, compiled by other tests too
    for res, names in ((prof, ("sp", "mn", "delta")), (params, ("omega", "alpha", "delta"))):
        assert isinstance(res, js.DesignResult)
        for name in js.DesignResult.FIELDS:
            getattr(res, name)
        assert isinstance(res.design, dict) and set(res.design) == set(names)
        assert getattr(res, names[0]) == res.design[names[0]]
        assert isinstance(res.to_dict(), dict)
        with pytest.raises(AttributeError):
            res.no_such_parameter
    # one result type: every optimiser's result class is built on the same fields, first and
    # in the same order (one declaration, jaxswim._problem.SolvedDesign)
    n = len(js.DesignResult.FIELDS)
    for cls in (js.OptimizeResult, js.ProfileResult, js.WaveformResult, js.HelixDesignResult,
                js.SpaceDesignResult):
        assert issubclass(cls, js.DesignResult)
        names = tuple(f.name for f in dataclasses.fields(cls))
        assert names[:n] == js.DesignResult.FIELDS, cls.__name__


def test_profiles_of_a_filament_without_cargo(profile_optima):
    """A fixed parameter enters exactly, infinity included (``delta = inf``: no cargo), with
    the same compiled program: the body's fixed parameters never pass through a log."""
    with_cargo = profile_optima["rft"]
    free = js.optimize("V", _family("rft", PROFILE_LINKS), free="stiffness,magnetisation",
                       fix={"delta": float("inf")})
    assert free.converged and free.constants["delta"] == float("inf")
    assert np.isfinite(free.V) and _rel(free.V, with_cargo.V) > 1e-3
    assert _rel(free.V, _lo_V(free.chain())) < 1e-10


# --------------------------------------------------------------------- the problem as data
@pytest.mark.parametrize("kw,match", [
    (dict(objective="Q"), "objective must be one of"),
    (dict(model="full"), "needs an amplitude"),
    (dict(epsilon=0.3), "epsilon-free"),
    (dict(fix={"zz": 1.0}), r"fix names must be among omega, alpha, delta; got fix\['zz'\]"),
    (dict(fix={"omega": 1.0, "alpha": 1.0, "delta": 1.0}), "nothing to optimise"),
    (dict(bounds={"omega": (2.0, 1.0)}), "lo < hi"),
    (dict(gamma=-1.0), "gamma must be positive"),
    (dict(family=js.ConicalFilament(3)), "optimize_in_space"),
    (dict(free="stiffness"), "a profile optimisation needs a filament"),
    (dict(family=js.Filament(4), free="stiffness", fix={"omega": 1.0}), r"fix\['omega'\]"),
    (dict(family=js.Filament(4), bounds_ratio=(0.5, 2.0)), "pass free="),
    (dict(constraint="rms"), "applies to a waveform optimisation only"),
    (dict(waveform=0), "harmonics K must be an integer >= 1"),
    (dict(waveform=2, constraint="box"), "constraint must be one of"),
    (dict(waveform=2, objective=lambda m: m["V"]), "takes objective 'V', 'X' or 'eta'"),
    (dict(waveform=2, profiles={"k": [1.0], "h": [1.0]}), "profiles= needs a filament"),
])
def test_a_problem_is_checked_when_it_is_made(kw, match):
    """Every rule of a problem is checked by ``Problem`` itself, before anything is traced:
    a problem that exists can be solved."""
    with pytest.raises(ValueError, match=match):
        js.Problem(**kw)


def test_a_problem_owns_its_data():
    fix = {"alpha": 10.0}
    prob = js.Problem("X", "ii", fix=fix)
    fix["alpha"] = 1.0  # the caller's dict changes; the problem does not
    assert prob.fix == {"alpha": 10.0} and prob.family == js.PaperCase("ii")
    assert prob.kind == "parameters"
    assert js.Problem(family=js.Filament(4), free="stiffness").kind == "profiles"
    assert js.Problem(waveform=3).kind == "waveform"
    full = prob.replace(model="full", epsilon=0.4)  # checked again
    assert (full.model, full.epsilon, full.fix) == ("full", 0.4, {"alpha": 10.0})
    with pytest.raises(ValueError, match="needs an amplitude"):
        prob.replace(model="full")
    with pytest.raises(dataclasses.FrozenInstanceError):
        prob.model = "full"
    with pytest.raises(ValueError, match=r"gamma is part of the problem.*got gamma=4.0"):
        js.optimize(prob, gamma=4.0)
    with pytest.raises(ValueError, match="links is part of the problem"):
        js.optimize(prob, links=4)


def test_a_problem_is_the_same_call_and_gives_its_swimmer():
    """``optimize(Problem(...), **options)`` is ``optimize(..., **options)`` (the same
    numbers, bit for bit), and the result's ``chain()`` is the swimmer whose leading order
    is the reported optimum (1e-10). (The paper's cases share one compiled program with
    tests/test_optimize.py's Table I.)"""
    case = js.PaperCase("ii")
    prob = js.Problem("V", case, fix={"alpha": 17.0})
    res = prob.solve(n_starts=2)
    again = js.optimize("V", "ii", fix={"alpha": 17.0}, n_starts=2)
    assert res.value == again.value and res.design == again.design
    ch = res.chain()
    assert _rel(res.V, _lo_V(ch)) < 1e-10
    assert _same(ch, case.chain({**res.design, "gamma": 3.0, "epsilon": 0.0}))


def test_a_profile_problem_is_the_same_call(profile_optima):
    res = profile_optima["rft"]
    prob = js.Problem("V", _family("rft", PROFILE_LINKS), free="stiffness,magnetisation")
    again = js.optimize(prob)
    assert again.value == res.value and np.array_equal(again.y, res.y)
