"""The periodic steady state: collocation vs diffrax shooting vs long integration, physical
invariants, and the small-amplitude limit."""

import math

import diffrax
import jax
import numpy as np
import pytest

import jaxswim as js

STIFF = (5e-5, 1.9e-3, 2.15)  # Table I's efficiency optimum: periods of 1.3e5 t_m


def rel(a, b):
    return abs(float(a) / float(b) - 1.0)


@pytest.mark.parametrize("case,design,eps", [
    ("i", (0.5, 10.0, 2.0), 0.4),
    ("i", STIFF, 0.4),
    ("i", (0.05, 1.0, 5.0), 1.5),
    ("ii", STIFF, 0.4),
    # 46 s of a clean-cache default run (the shooting reference's trace): slow tier
    pytest.param("ii", (2.0, 30.0, 0.5), 1.0, marks=pytest.mark.slow),
    ("iii", STIFF, 0.4),
    ("iii", (0.5, 10.0, 2.0), 1.5),
])
def test_collocation_matches_shooting(case, design, eps):
    sw = js.Swimmer.nondimensional(case, *design, 3.0, eps)
    col = js.steady_state(sw)
    sh = js.shooting_steady_state(sw)
    assert col.status_name() == "converged" and sh.status_name() == "converged"
    for k in ("V", "X", "P", "eta"):
        assert rel(getattr(col, k), getattr(sh, k)) < 1e-9, k


def test_throw_is_checked_outside_the_compiled_program():
    """An eager ``steady_state(throw=True)`` runs the very program of ``throw=False`` and
    checks the status in Python: no second compilation. (A program with the check inside
    holds a host callback, and JAX's persistent cache stores no such program, so every new
    process compiled it again; under ``jit`` the check is in the caller's program:
    test_under_resolved_or_unconverged_is_flagged, slow tier.)"""
    sw = js.Swimmer.nondimensional("i", 0.5, 10.0, 2.0, 3.0, 0.4)
    quiet = js.steady_state(sw, throw=False)
    compiles = []

    def listener(event, secs, **kw):
        if event.endswith("backend_compile_duration"):
            compiles.append(kw.get("fun_name"))

    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        loud = js.steady_state(sw)
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)
    assert compiles == [] and loud.status_name() == "converged"
    assert float(loud.V) == float(quiet.V)


def _host_callbacks(lowered) -> int:
    """How many host callbacks a lowered program holds (its Python CPU callbacks: JAX's
    persistent cache stores no program that holds one). Read from the lowered text, which
    also shows those that a primitive's lowering adds (a jaxpr does not)."""
    return lowered.as_text().count("python_cpu_callback")


def test_shooting_program_holds_no_host_callback():
    """The shooting program of a model that is not stiff (an explicit solver) can go into
    JAX's persistent cache: it holds no host callback. Its adaptive solves pick their first
    step themselves (diffrax checks a given ``dt0`` against the traced span with a
    callback), and ``throw`` is checked after the call. The count does find such a
    callback: a solve with a traced ``dt0`` holds one. (With Kvaerno5, for a stiff model,
    the program holds two: optimistix differentiates the stages' root finds through a
    linear solve that checks its result; docs/validation.md.)"""
    from jaxswim._chain import single_design
    from jaxswim._simulate import _shoot, default_controller, default_solver

    sw = single_design(js.Swimmer.nondimensional("i", 0.5, 10.0, 2.0, 3.0, 0.4), "shooting")
    ctrl = default_controller(1e-12, 1e-14)
    solver = default_solver(ctrl, sw)
    assert isinstance(solver, diffrax.Dopri8)
    args = (sw, jax.numpy.zeros(2), 0, solver, ctrl, 1000, 6, 1e-11)
    assert _host_callbacks(_shoot.lower(*args)) == 0

    def traced_span(T):
        return diffrax.diffeqsolve(diffrax.ODETerm(lambda t, y, a: -y), diffrax.Tsit5(), 0.0,
                                   T, T * 1e-3, 1.0, throw=False).ys
    assert _host_callbacks(jax.jit(traced_span).lower(1.0)) >= 1


@pytest.mark.parametrize("case", js.CASES)
def test_long_integration_from_rest_reaches_the_orbit(case):
    # non-stiff design: the transient dies within a few periods
    sw = js.Swimmer.nondimensional(case, 0.5, 10.0, 2.0, 3.0, 0.6)
    T = 2 * math.pi / 0.5
    # explicit Tsit5 serves this non-stiff design (the default solver for it is Dopri8)
    traj = js.simulate(sw, 25 * T, ts=np.array([24 * T, 25 * T]), solver=diffrax.Tsit5(),
                       stepsize_controller=diffrax.PIDController(rtol=1e-11, atol=1e-13))
    V = (traj.q[1, 0] - traj.q[0, 0]) / T
    P = (traj.work[1] - traj.work[0]) / T
    col = js.steady_state(sw)
    assert rel(V, col.V) < 1e-8 and rel(P, col.P) < 1e-8


@pytest.mark.parametrize("case", js.CASES)
def test_power_by_work_equals_dissipation(case):
    for design, eps in (((0.5, 10.0, 2.0), 0.8), ((0.05, 3.0, 4.0), 1.2), (STIFF, 0.4)):
        ss = js.steady_state(js.Swimmer.nondimensional(case, *design, 3.0, eps))
        assert rel(ss.P, ss.P_dissipation) < 1e-10


def test_general_magnetisation_swims_at_zero_stiffness():
    # Gutman & Or's two-link result: with both links magnetised, k = 0 still swims
    sw = js.Swimmer(r=1.0, l=2.0, gamma=3.0, mu=1.0, k=0.0, h_tail=8.0, h_head=3.0, B0=1.0,
                    omega=0.5, epsilon=0.5)
    ss = js.steady_state(sw)
    lo = js.leading_order(sw)
    assert ss.status_name() == "converged"
    assert abs(float(ss.V)) > 1e-6 and abs(float(lo.V)) > 1e-6
    assert rel(ss.P, ss.P_dissipation) < 1e-10
    # and with only the tail magnetised it does not (V is round-off, and flagged so)
    still = js.steady_state(sw.replace(h_head=0.0), throw=False)
    assert still.status_name() == "imprecise"
    assert abs(float(still.V)) <= float(still.V_error) < 1e-14


@pytest.mark.parametrize("case", js.CASES)
def test_V_even_in_epsilon(case):
    for eps in (0.3, 1.1):
        a = js.steady_state(js.Swimmer.nondimensional(case, 0.7, 5.0, 1.5, 3.0, eps))
        b = js.steady_state(js.Swimmer.nondimensional(case, 0.7, 5.0, 1.5, 3.0, -eps))
        assert rel(a.V, b.V) < 1e-12 and rel(a.P, b.P) < 1e-12


@pytest.mark.parametrize("case", js.CASES)
def test_full_model_tends_to_leading_order_like_eps_squared(case):
    eps = np.array([0.05, 0.1, 0.2, 0.4])
    for design in ((0.5, 10.0, 2.0), (0.1, 2.0, 4.0)):
        lo = js.leading_order(js.Swimmer.nondimensional(case, *design, 3.0))
        for key in ("V", "eta"):
            gaps = []
            for e in eps:
                ss = js.steady_state(js.Swimmer.nondimensional(case, *design, 3.0, e))
                gaps.append(rel(getattr(ss, key), e**2 * getattr(lo, key)))
            slope = np.polyfit(np.log(eps), np.log(gaps), 1)[0]
            assert abs(slope - 2) < 0.2, (key, design, slope, gaps)


def test_fig2a_full_speed_a_few_percent_below_leading_order():
    # docs/theory/corrections.md, Corrections to the paper, item 14: at eps=0.4, gamma=3, alpha=10, delta=2 the full speed is a few percent below
    for w in (0.1, 0.5, 1.5):
        sw = js.Swimmer.nondimensional("i", w, 10.0, 2.0, 3.0, 0.4)
        ratio = float(js.steady_state(sw).V / (0.16 * js.leading_order(sw).V))
        assert 0.9 < ratio < 1.0


def test_case_ii_is_case_i_rescaled_in_the_full_model():
    # the same physical swimmer: t'_m = delta t_m, so omega' = delta omega, alpha' = delta alpha,
    # V' = delta V, X' = X, P' = delta^2 P (length unit r in both)
    for (w, a, d, e) in ((0.4, 8.0, 2.0, 0.5), (1.2, 3.0, 0.7, 1.0)):
        i = js.steady_state(js.Swimmer.nondimensional("i", w, a, d, 3.0, e))
        ii = js.steady_state(js.Swimmer.nondimensional("ii", d * w, d * a, d, 3.0, e))
        assert rel(ii.V, d * i.V) < 1e-11
        assert rel(ii.X, i.X) < 1e-11
        assert rel(ii.P, d**2 * i.P) < 1e-11


def test_default_nodes_resolve_over_the_box():
    rng = np.random.default_rng(1)
    for case in js.CASES:
        for eps in (0.3, 0.6, 1.0, 1.5):
            w = np.exp(rng.uniform(np.log(0.05), np.log(2)))
            a, d = np.exp(rng.uniform(0, np.log(30))), rng.uniform(0.5, 5)
            sw = js.Swimmer.nondimensional(case, w, a, d, 3.0, eps)
            ss, ref = js.steady_state(sw), js.steady_state(sw, js.Collocation(n=48))
            assert ss.status_name() == "converged"
            assert rel(ss.V, ref.V) < 1e-10 and rel(ss.eta, ref.eta) < 1e-10


def test_spectral_convergence_in_nodes():
    # the error falls geometrically with the number of harmonics
    sw = js.Swimmer.nondimensional("i", 0.05, 1.0, 5.0, 3.0, 1.0)
    ref = js.steady_state(sw, js.Collocation(n=48))
    ns = np.array([10, 14, 18])  # node counts the default table compiles anyway
    # (the coarsest is under-resolved by the tail test: throw=False to measure it anyway)
    errs = np.array([rel(js.steady_state(sw, js.Collocation(n=int(n)), throw=False).V, ref.V)
                     for n in ns])
    rate = np.polyfit(ns, np.log(errs), 1)[0]
    assert rate < -1.0 and np.all(np.diff(errs) < 0), errs


def test_under_resolved_or_unconverged_is_flagged():
    sw = js.Swimmer.nondimensional("i", 0.05, 1.0, 5.0, 3.0, 1.5)
    under = js.steady_state(sw, js.Collocation(n=10), throw=False)
    assert under.status_name() == "under_resolved" == js.RESULTS.name(3)
    assert int(under.status) == js.RESULTS.tail_under_resolved
    assert "harmonic tail" in under.reason() and float(under.residual) <= 1e-10
    newton = js.steady_state(sw, js.Collocation(max_iterations=1), throw=False)
    assert newton.status_name() == "not_converged"
    assert int(newton.status) == js.RESULTS.newton_not_converged
    assert "Newton" in newton.reason() and float(newton.residual) > 1e-10
    # the default throws, with the reason, also under jit and vmap
    with pytest.raises(Exception, match="harmonic tail is under-resolved"):
        js.steady_state(sw, js.Collocation(n=10))
    with pytest.raises(Exception, match="Newton's method did not converge"):
        jax.jit(lambda s: js.steady_state(s, js.Collocation(max_iterations=1)).V)(sw)
    ok = js.Swimmer.nondimensional("i", 0.5, 10.0, 2.0, 3.0, 0.4)
    assert js.steady_state(ok).reason() == "" and js.steady_state(ok).status_name() == "converged"
    with pytest.raises(ValueError, match="throw"):
        js.steady_state(ok, throw=1)
    with pytest.raises(ValueError, match="n"):
        js.steady_state(sw, js.Collocation(n=7))


def test_solver_failure_is_reported():
    sw = js.Swimmer.nondimensional("i", 0.5, 10.0, 2.0, 3.0, 0.4)
    traj = js.simulate(sw, 100.0, max_steps=5, throw=False, solver=diffrax.Tsit5())
    assert traj.result != diffrax.RESULTS.successful
    with pytest.raises(Exception, match="(?i)max.*steps|maximum"):
        js.simulate(sw, 100.0, max_steps=5, solver=diffrax.Tsit5())

