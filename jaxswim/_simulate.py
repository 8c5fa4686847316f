"""Time-domain simulation with diffrax, and the periodic steady state by shooting.

:func:`simulate` integrates the full nonlinear model (eq. 6) from any state over any span and
returns the trajectory with the work done by the field and the energy dissipated.

:func:`shooting_steady_state` finds the periodic orbit of the angle dynamics by Newton's
method on the period map (its Jacobian by forward-mode autodiff through diffrax), then
integrates one period from it to get the means. It is the time-domain check of the collocation
engine; its periodicity residual is reported, so a result says how far it is converged.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import _lazy
from . import _config
from ._chain import as_chain, single_design
from ._dynamics import angle_rates, angle_rates_and_jacobian, psi, vector_field
from ._leading_order import first_order_orbit
from ._metrics import RESULTS, SteadyState, make_steady_state, raise_if_failed, status_code

diffrax = _lazy.module("diffrax")  # imported on first use (start-up time)


class Trajectory(eqx.Module):
    """A simulated trajectory (what :func:`simulate` returns).

    **Fields:**

    - ``ts``: save times [time], shape (n,).
    - ``q``: the state ``(x, y, theta, phi_1..phi_N)`` there ([length], then [rad]), shape
      (n, N+3).
    - ``work``: work done by the field since ``t0`` [energy], shape (n,).
    - ``dissipated``: energy dissipated by viscosity since ``t0`` [energy], shape (n,).
    - ``result``: diffrax's ``RESULTS`` member (success or the failure).
    - ``stats``: diffrax's solver statistics (a dict, e.g. ``num_steps``).
    """

    ts: jax.Array
    q: jax.Array
    work: jax.Array
    dissipated: jax.Array
    result: diffrax.RESULTS
    stats: dict


#: the smallest absolute tolerance given to the implicit stages' chord solve
ROOT_ATOL_FLOOR = 1e-13


#: ``|lambda|_max T`` (the fastest rate of the angle dynamics at rest times the period) up
#: to which :func:`default_solver` is explicit
EXPLICIT_STIFFNESS = 1e4


@eqx.filter_jit
def _rest_jacobian(sw):
    return angle_rates_and_jacobian(sw, jnp.zeros(sw.links + 1), psi(sw, 0.0))[1]


def stiffness(model) -> float:
    """``max |eig(df/da)| T``: the fastest rate of the angle dynamics ``a' = f(a, psi)`` at
    rest and ``t = 0`` (the elastic and magnetic relaxation of the joints) times the period.
    An explicit solver takes at least about ``stiffness / 3.5`` steps per period (Tsit5's
    stability bound on the negative real axis), whatever the tolerance; an implicit one
    does not (``docs/theory/stability.md``, "The default solver"). Measured: 37 for
    Table I's case i design at epsilon 3, 3.7e3 for case ii at omega 0.05; 750, 7.3e4 and
    1.2e6 for filaments of 4, 12 and 24 links at Sp 3."""
    sw = single_design(model, "stiffness")
    J = np.asarray(_rest_jacobian(sw))
    return float(np.max(np.abs(np.linalg.eigvals(J)))) * 2 * math.pi / float(
        np.asarray(sw.omega))


def default_solver(controller=None, model=None):
    """The solver of :func:`simulate` and :func:`shooting_steady_state` where none is given:
    ``Dopri8`` where ``model`` is given, concrete (not traced) and its :func:`stiffness` is at
    most :data:`EXPLICIT_STIFFNESS`, else Kvaerno5, a stiff-safe 5th-order ESDIRK
    (``docs/theory/stability.md``, "The default solver").

    On the one-link swimmers the implicit solver is the slow one: on Table I's case i
    design at epsilon 3 (stiffness 37) Kvaerno5 took 55958 steps for 10 periods at rtol
    1e-10 (30752 of them rejected: its stage solves and the step-size controller fight),
    Dopri8 766, to the same position within 5e-12 relative; shooting the default design
    (one core, beside a test run) took Kvaerno5 79.5 s with compilation and 4.1 s without,
    Dopri8 13.0 s and 0.48 s, to the same V within 2e-13. A filament is stiff
    (:func:`stiffness`), and there Kvaerno5 is the one that finishes.

    Kvaerno5's stages' chord solve takes the tolerances of ``controller`` (a
    ``diffrax.PIDController``), but an absolute tolerance no smaller than
    ``ROOT_ATOL_FLOOR``. The solve stops when its remaining error is below 1e-2 of its
    tolerance; at :func:`shooting_steady_state`'s atol 1e-14 (diffrax's default copies the
    controller's) that is below round-off for an angle near zero, the chord iteration
    fails, and every failure rejects the step. One period of a 12-link filament at
    epsilon 0.8 then did not finish in 200000 steps (117290 rejected); with the floor it
    takes 5499 (1738 rejected). The floor is a trade: at 1e-12 (with a relative floor of
    1e-10 the same period took 2581 steps) the shooting power at Table I's stiff corner
    (case ii, P = 4.5e-9) moved 1.01e-9 to 1.05e-9 from the collocation's; at 1e-13 it is
    1.0e-10 (7e-12 without a floor). At or
    above the floor (:func:`simulate`'s defaults) the solver is diffrax's default one."""
    if model is not None and _concrete(model) and stiffness(model) <= EXPLICIT_STIFFNESS:
        return diffrax.Dopri8()
    rtol, atol = getattr(controller, "rtol", None), getattr(controller, "atol", None)
    if (not all(isinstance(v, (int, float)) for v in (rtol, atol))
            or atol >= ROOT_ATOL_FLOOR):
        return diffrax.Kvaerno5()
    return diffrax.Kvaerno5(root_finder=diffrax.VeryChord(
        rtol=rtol, atol=ROOT_ATOL_FLOOR, norm=controller.norm))


def _concrete(model) -> bool:
    return not any(isinstance(v, jax.core.Tracer) for v in jax.tree_util.tree_leaves(model))


def transient_solvers(model, controller):
    """The diffrax solvers to try, in order, for a loose transient of ``model`` under
    ``controller``: :func:`default_solver`, then Kvaerno5 should an explicit one spend its
    step budget (the stiffness is measured at rest; the orbit may be stiffer)."""
    first = default_solver(controller, model)
    if isinstance(first, diffrax.Kvaerno5):
        return (first,)
    return (first, default_solver(controller))


def default_controller(rtol=1e-10, atol=1e-12):
    """PID controller at tolerances that keep float64 results at ~1e-9 relative."""
    return diffrax.PIDController(rtol=rtol, atol=atol)


def simulate(model, t1, *, t0=0.0, q0=None, ts=None, solver=None,
             stepsize_controller=None, adjoint=None, max_steps=1_000_000, dt0=None,
             throw=True) -> Trajectory:
    """Integrate the swimmer from ``q0`` (default: rest, ``q = 0``) over ``[t0, t1]``.

    **Arguments:**

    - ``model``: a :class:`~jaxswim.Chain` or :class:`~jaxswim.Swimmer` (its drive
      included); ``t1``, ``t0``: times [time unit].
    - ``q0``: initial ``(x, y, theta, phi_1..phi_N)``, shape (N+3,).
    - ``ts``: save times, shape (n,); default ``[t0, t1]``.
    - ``solver``, ``stepsize_controller``, ``adjoint``, ``max_steps``, ``dt0``: passed to
      ``diffrax.diffeqsolve`` (defaults: Dopri8 for a model that is not stiff, else
      Kvaerno5 (``docs/theory/stability.md``, "The default solver"); PID at rtol 1e-10 /
      atol 1e-12;
      ``RecursiveCheckpointAdjoint``).
    - ``throw``: raise on solver failure (step limit, divergence). With ``throw=False`` the
      failure is in ``Trajectory.result`` (for batches).

    **Returns:** a :class:`Trajectory`.
    """
    _config.ensure_x64()
    sw = single_design(model, "simulate")
    nq = sw.links + 3
    controller = default_controller() if stepsize_controller is None else stepsize_controller
    solver = default_solver(controller, sw) if solver is None else solver
    adjoint = diffrax.RecursiveCheckpointAdjoint() if adjoint is None else adjoint
    q0 = jnp.zeros(nq) if q0 is None else jnp.asarray(q0, jnp.float64)
    if q0.shape != (nq,):
        raise ValueError(f"q0 must have shape ({nq},) (x, y, theta and {sw.links} joint "
                         f"angles); got q0.shape={q0.shape}")
    # times as arrays, never Python floats: a new float would be a new static argument and
    # recompile diffeqsolve
    t0, t1 = jnp.asarray(t0, jnp.float64), jnp.asarray(t1, jnp.float64)
    ts = jnp.stack([t0, t1]) if ts is None else jnp.asarray(ts, jnp.float64)
    if dt0 is None:
        dt0 = 1e-3 * jnp.minimum(2 * math.pi / sw.omega, jnp.abs(t1 - t0))
    dt0 = jnp.asarray(dt0, jnp.float64)
    y0 = jnp.concatenate([q0, jnp.zeros(2)])
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(_vector_field), solver, t0, t1, dt0, y0, args=sw,
        saveat=diffrax.SaveAt(ts=ts), stepsize_controller=controller, adjoint=adjoint,
        max_steps=max_steps, throw=throw,
    )
    ys = sol.ys
    return Trajectory(ts=sol.ts, q=ys[:, :nq], work=ys[:, nq], dissipated=ys[:, nq + 1],
                      result=sol.result, stats=sol.stats)


#: The vector fields as diffrax calls them, jitted: a diffrax solve traces its vector field
#: dozens of times (output shapes, the implicit stages' Jacobians and root finds), and a
#: jitted function is traced once per model structure, then only called.
_vector_field = jax.jit(vector_field)


@jax.jit
def _angle_term(t, a, sw):
    return angle_rates(sw, a, psi(sw, t))


def _one_period(term, sw, y0, solver, controller, max_steps, adjoint=None):
    """The state one period ``T`` after ``y0`` (at ``t = 0``) and diffrax's result.

    An adaptive controller picks the first step itself (``dt0=None``): a first step given as
    a traced number (``T`` is traced) would put diffrax's check of its sign into the
    program as a host callback, and JAX's persistent cache does not store a program that
    holds one. A controller without tolerances (a fixed step) takes ``T / 1000``."""
    T = 2 * math.pi / sw.omega
    dt0 = None if hasattr(controller, "rtol") else T * 1e-3
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(term), solver, 0.0, T, dt0, y0, args=sw,
        stepsize_controller=controller, max_steps=max_steps,
        adjoint=diffrax.RecursiveCheckpointAdjoint() if adjoint is None else adjoint,
        throw=False,
    )
    return sol.ys[-1], sol.result


def _period_map(sw, a0, solver, controller, max_steps):
    return _one_period(_angle_term, sw, a0, solver, controller, max_steps,
                       adjoint=diffrax.ForwardMode())


START = ("leading-order", "rest")


def _check_periods(name, value):
    """The one rule for a number of transient periods: a non-negative integer."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"{name} must be a non-negative integer; got {name}={value!r}")


def shooting_steady_state(model, *, solver=None, stepsize_controller=None,
                          max_steps=200_000, newton_iterations=6, tol=1e-11,
                          start="leading-order", transient_periods: int = 0,
                          throw: bool = True) -> SteadyState:
    """Periodic steady state by Newton shooting on the period map (time-domain reference).

    Starts from the leading-order orbit at ``t = 0``; each of at most ``newton_iterations``
    Newton steps integrates one period and its (N+1)-square sensitivity (one forward-mode
    solve through diffrax); they stop at the first iterate whose periodicity residual is
    below ``tol``, or at the first failed solve. **Budget:** every solve takes at most
    ``max_steps`` steps, so a call integrates at most ``(newton_iterations + 2) * max_steps``
    steps; a solve that spends its budget ends the call with ``integrator_failed``.
    Afterwards one period is integrated from the periodic state with the full model (eq. 6,
    with the work and dissipation integrals) to give the means. ``status`` is
    ``RESULTS.successful`` when the periodicity residual ``max|a(T) - a(0)|``, relative to
    ``max|a(0)|``, is below ``tol`` and every solve succeeded; otherwise
    ``newton_not_converged``, ``integrator_failed`` or ``nonfinite``; ``imprecise`` when
    ``V_error`` (the change of V when that last period is integrated at 1000x looser
    tolerances) exceeds ``1e-3 |V|``. ``throw``: raise on
    failure (default) or return the status, as for :func:`~jaxswim.steady_state`. Defaults:
    :func:`default_solver` (Dopri8 for a model that is not stiff, else Kvaerno5 with its
    stages solved to atol 1e-13) at rtol 1e-12, atol 1e-14.
    A reference for tests and benchmarks, not the fast engine. An adaptive controller picks
    each period's first step itself, so that with an explicit solver the compiled program
    holds no host callback and JAX's persistent cache keeps it (with Kvaerno5 it holds two,
    optimistix's checks of the linear solves that differentiate the stages' root finds).

    **Start and attractor:** ``start`` is ``'leading-order'`` (the default: the orbit of the
    linearised dynamics), ``'rest'`` (all angles 0) or an array of the ``N+1`` angles at
    ``t = 0``; ``transient_periods`` periods are first integrated from it, so that
    ``start='rest', transient_periods=30`` converges to the orbit a swimmer started from
    rest settles on (the attractor), whatever its symmetry.

    **Stability:** the last Newton matrix is ``M - I`` with ``M`` the monodromy, so
    ``floquet`` (its eigenvalues) and ``stable`` come free; an unstable orbit has status
    ``RESULTS.unstable``.

    **Arguments:**

    - ``model``: one :class:`~jaxswim.Swimmer` or :class:`~jaxswim.Chain` design.
    - ``solver``, ``stepsize_controller``: diffrax objects (default: Dopri8 for a model
      that is not stiff, else Kvaerno5, and a PID controller at ``rtol = 1e-12``,
      ``atol = 1e-14``).
    - ``max_steps``: step budget of each diffrax solve (default 200000).
    - ``newton_iterations``: at most this many Newton steps on the period map (default 6).
    - ``tol``: the relative periodicity residual that counts as periodic (default 1e-11).
    - ``start``, ``transient_periods``: see above (defaults ``'leading-order'``, 0).
    - ``throw``: raise on failure (default ``True``) or return the status.

    **Returns:** a :class:`~jaxswim.SteadyState` in the model's units.
    """
    _config.ensure_x64()
    sw = single_design(model, "shooting_steady_state")
    for k, v in (("max_steps", max_steps), ("newton_iterations", newton_iterations)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"{k} must be a positive integer; got {k}={v!r}")
    controller = (default_controller(1e-12, 1e-14) if stepsize_controller is None
                  else stepsize_controller)
    solver = default_solver(controller, sw) if solver is None else solver
    if not isinstance(throw, bool):
        raise ValueError(f"throw must be True or False; got throw={throw!r}")
    _check_periods("transient_periods", transient_periods)
    d = sw.links + 1
    if isinstance(start, str):
        if start not in START:
            raise ValueError(f"start must be one of {', '.join(START)} or an array of {d} "
                             f"angles; got start={start!r}")
        a_start = (first_order_orbit(sw, jnp.zeros(1))[0] if start == "leading-order"
                   else jnp.zeros(d))
    else:
        a_start = jnp.asarray(np.asarray(start, dtype=float))
        if a_start.shape != (d,) or not np.all(np.isfinite(np.asarray(a_start))):
            raise ValueError(f"start must be {d} finite angles (theta and {sw.links} joint "
                             f"angles at t = 0); got start={start!r}")
    # (a static count: the default, 0, compiles no transient loop). The failure check is
    # made here, not in the program: a host callback would keep it out of the persistent
    # cache (raise_if_failed)
    return raise_if_failed(_shoot(sw, a_start, int(transient_periods), solver, controller,
                                  max_steps, newton_iterations, tol), throw)


#: largest allowed ratio of V's error estimate to |V| (the collocation's default too)
PRECISION_TOL = 1e-3


def _both_tolerances(fn, controller):
    """``fn(c)`` stacked over two controllers: ``controller`` and the same with 1000x looser
    ``rtol`` and ``atol`` (for V's error estimate), traced once and run for each (a scan
    over the two tolerances). A controller without tolerances (a fixed step) is called once and its
    result given twice: the difference is then 0 (no estimate)."""
    if not (hasattr(controller, "rtol") and hasattr(controller, "atol")):
        return jax.tree_util.tree_map(lambda x: jnp.stack([x, x]), fn(controller))
    tols = jnp.array([[controller.rtol, controller.atol],
                      [1e3 * controller.rtol, 1e3 * controller.atol]], dtype=jnp.float64)
    at = lambda t: eqx.tree_at(lambda c: (c.rtol, c.atol), controller, (t[0], t[1]))  # noqa: E731
    return jax.lax.scan(lambda _, t: (None, fn(at(t))), None, tols)[1]


@eqx.filter_jit
def _shoot(sw, a_start, transient_periods, solver, controller, max_steps, newton_iterations,
           tol):
    def period(_, a):
        return _period_map(sw, a, solver, controller, max_steps)[0]

    a0 = (jax.lax.fori_loop(0, transient_periods, period, a_start) if transient_periods
          else a_start)

    def residual(a):
        aT, result = _period_map(sw, a, solver, controller, max_steps)
        return aT - a, (aT - a, result)

    def scale(a):
        return jnp.maximum(jnp.max(jnp.abs(a)), 1e-300)

    def cond(c):
        it, _, rel, bad_solve, nonfinite, _ = c
        return (it < newton_iterations) & ~(rel < tol) & ~bad_solve & ~nonfinite

    def newton(c):
        # one period and its sensitivity in one forward-mode solve; stop at the first
        # periodic iterate, or at the first failed solve (its budget spent: no more solves)
        it, a, _, _, _, _ = c
        Jm, (F, result) = jax.jacfwd(residual, has_aux=True)(a)
        rel = jnp.max(jnp.abs(F)) / scale(a)
        bad_solve = result != diffrax.RESULTS.successful
        nonfinite = ~bad_solve & ~(jnp.all(jnp.isfinite(Jm)) & jnp.isfinite(rel))
        stop = bad_solve | nonfinite | (rel < tol)
        step = jnp.where(stop, 0.0, jnp.linalg.solve(Jm, F))
        return it + 1, a - step, rel, bad_solve, nonfinite, Jm

    false = jnp.asarray(False)
    d = a0.shape[0]
    _, a, _, bad_solve, nonfinite, Jm = jax.lax.while_loop(
        cond, newton, (jnp.asarray(0), a0, jnp.asarray(jnp.inf), false, false,
                       jnp.zeros((d, d))))
    # the last Newton matrix is M - I (M the monodromy): the Floquet multipliers come free
    ok_m = jnp.all(jnp.isfinite(Jm))
    floquet = jnp.linalg.eigvals(jnp.where(ok_m, Jm, 0.0) + jnp.eye(d))
    floquet = jnp.where(ok_m, floquet, jnp.nan)
    T = 2 * math.pi / sw.omega
    nq = a.shape[0] + 2

    def finish(a):
        # one diffrax solve, traced once and run for both tolerances (a scan): the period at
        # the controller's tolerances gives V, P and the periodicity residual; at 1000x looser
        # tolerances, V's error (docs/theory/stability.md, "Precision of the mean speed"):
        # the difference bounds the error of the tight solve
        y0 = jnp.concatenate([jnp.zeros(2), a, jnp.zeros(2)])
        def period(ctrl):
            y, result = _one_period(_vector_field, sw, y0, solver, ctrl, max_steps)
            return y, result == diffrax.RESULTS.successful

        ys, oks = _both_tolerances(period, controller)
        y, ok = ys[0], oks[0]
        res = jnp.max(jnp.abs(y[2:nq] - a)) / scale(a)
        V_err = jnp.where(oks[1], jnp.abs(ys[1][0] - y[0]) / T, jnp.inf)
        return res, y, ok, V_err

    def skipped(a):  # a failed Newton solve: no further integration
        nan = jnp.asarray(jnp.nan)
        return nan, jnp.full(nq + 2, jnp.nan), false, nan

    res, y, ok, V_err = jax.lax.cond(bad_solve | nonfinite, skipped, finish, a)
    status = status_code(nonfinite=nonfinite | (ok & ~(jnp.all(jnp.isfinite(y))
                                                       & jnp.isfinite(res))),
                         integrator_failed=bad_solve | ~ok,
                         not_converged=~(res < tol),
                         imprecise=~(V_err <= PRECISION_TOL * jnp.abs(y[0] / T)),
                         unstable=~(jnp.max(jnp.abs(floquet)) < 1),
                         invalid=sw.invalid())
    ss = make_steady_state(sw, V=y[0] / T, P=y[nq] / T, P_dissipation=y[nq + 1] / T,
                           residual=res, status=status, method="shooting", floquet=floquet,
                           V_error=V_err)
    return ss


#: above this |epsilon| a stable collocation orbit is still checked against the attractor
#: reached from rest: two stable orbits coexist for case iii at its Table I speed optimum at
#: epsilon = 3 (docs/theory/stability.md, "Orbit stability")
VERIFY_EPSILON = 1.0


def same_orbit(a: SteadyState, b: SteadyState, rtol: float = 1e-6) -> bool:
    """Whether two steady states are the same orbit (their V and P agree to ``rtol``, V within
    its error estimates)."""
    err = sum(float(s.V_error) for s in (a, b) if s.V_error is not None)
    return (abs(float(a.V) - float(b.V)) <= rtol * abs(float(b.V)) + err
            and abs(float(a.P) - float(b.P)) <= rtol * abs(float(b.P)))


def resolve_attractor(model, first: SteadyState, *, periods: int = 30,
                      verify: bool | None = None, engine: str = "collocation", config=None,
                      **shooting):
    """Check a steady state ``first`` (with its Floquet multipliers) against the orbit a
    swimmer started from rest settles on, and return ``(orbit, why)``:

    - ``first`` unstable (status ``unstable`` or a multiplier ``|mu| >= 1``): the attractor
      from rest (:func:`from_rest`), with ``why = "unstable"``;
    - ``first`` converged and ``verify`` (default ``|epsilon| > VERIFY_EPSILON``): the
      attractor from rest is found too, and where it is another orbit (:func:`same_orbit`
      fails) that orbit is returned with ``why = "multistable"``;
    - otherwise ``(first, None)``.

    ``engine``: ``"collocation"`` (default: :func:`from_rest`, the transient and then the
    full-period collocation, with shooting as its fallback) or ``"shooting"``
    (:func:`shooting_from_rest` only). ``config``: the :class:`~jaxswim.Collocation` of the
    full-period orbit (default: chosen from ``epsilon``). ``shooting`` goes to
    :func:`shooting_steady_state` (e.g. ``max_steps``).
    """
    if verify is not None and not isinstance(verify, bool):
        raise ValueError(f"verify must be True, False or None; got verify={verify!r}")
    if engine not in ("collocation", "shooting"):
        raise ValueError(f"engine must be 'collocation' or 'shooting'; got engine={engine!r}")
    find = (functools.partial(from_rest, config=config) if engine == "collocation"
            else shooting_from_rest)
    mu = None if first.floquet is None else float(np.max(np.abs(np.asarray(first.floquet))))
    if int(first.status) == RESULTS.unstable or (mu is not None and mu >= 1):
        return find(model, periods, **shooting), "unstable"
    if verify is None:
        verify = bool(np.max(np.abs(np.asarray(as_chain(model).epsilon))) > VERIFY_EPSILON)
    if int(first.status) != RESULTS.successful or not verify:
        return first, None
    att = find(model, periods, **shooting)
    if int(att.status) != RESULTS.successful or same_orbit(first, att):
        return first, None
    return dataclasses.replace(att, method=f"{att.method}; the collocation orbit "
                               f"(V = {float(first.V):.6g}) is stable too: multistable"), \
        "multistable"


def attracting_steady_state(model, config=None, *, periods: int = 30,
                            throw: bool = True, verify: bool | None = None) -> SteadyState:
    """The periodic steady state a swimmer started from rest settles on.

    Collocation's half-wave-symmetric orbit with its Floquet multipliers
    (``steady_state(..., stability=True)``); where that orbit is unstable, the orbit reached
    from rest (:func:`from_rest`): ``periods`` periods of transient from rest, then Newton on
    the full-period collocation from there, which finds the attractor whatever its symmetry
    (shooting from rest where that fails; ``docs/theory/stability.md``, "The attractor from
    rest"); where the orbit is not found at all, shooting from rest. A stable orbit need not
    be the one reached from rest when several are stable: with ``verify`` (default:
    ``|epsilon| > VERIFY_EPSILON = 1``) the orbit from rest is found too, and where it is
    another one that one is returned (its ``method`` says so; :func:`resolve_attractor`).
    ``floquet`` and ``stable`` are always set. One design at a time (a diffrax solve).

    **Arguments:**

    - ``model``: a :class:`~jaxswim.Chain` or :class:`~jaxswim.Swimmer` (one design).
    - ``config``: the :class:`~jaxswim.Collocation` (default ``None``: chosen from
      ``epsilon``).
    - ``periods``: transient periods integrated from rest before shooting (default 30).
    - ``throw``: raise on failure (default ``True``) or return the status.
    - ``verify``: also shoot from rest when the collocation orbit is stable (default
      ``None``: above ``|epsilon| = 1``).

    **Returns:** a :class:`~jaxswim.SteadyState` with ``floquet`` and ``stable`` set.
    """
    from ._collocation import collocation_steady_state

    if not isinstance(throw, bool):
        raise ValueError(f"throw must be True or False; got throw={throw!r}")
    ss = collocation_steady_state(model, config, throw=False, stability=True)
    if int(ss.status) in (RESULTS.successful, RESULTS.unstable):
        ss, _ = resolve_attractor(model, ss, periods=periods, verify=verify, config=config)
    else:  # the orbit was not found (or is round-off): the time domain decides
        ss = shooting_from_rest(model, periods)
    return raise_if_failed(ss, throw)


#: tolerances of the transient from rest that starts the full-period collocation: it only
#: has to bring the swimmer near its attractor (the collocation's Newton converges on the
#: orbit itself, to its own tolerance)
TRANSIENT_RTOL, TRANSIENT_ATOL = 1e-7, 1e-9
#: the transient's step budget per period (one design at a time: a bound on its time)
TRANSIENT_STEPS_PER_PERIOD = 20_000


def collocation_from_rest(model, periods: int = 30, config=None) -> SteadyState | None:
    """The attractor from rest by the collocation: ``periods`` periods of transient from rest
    (at ``TRANSIENT_RTOL``, by :func:`transient_solvers`), then Newton on the full-period
    collocation equations (no symmetry imposed) from the state over the next period, and
    the orbit's Floquet multipliers (``docs/theory/stability.md``, "The attractor from
    rest"). Returns the steady state (``throw=False``; ``method`` says how it was found),
    or ``None`` where the transient spent its step budget."""
    from ._collocation import Collocation, _collocation_jit, full_period, node_count

    sw = single_design(model, "attracting_steady_state")
    _check_periods("periods", periods)
    config = Collocation() if config is None else config
    n = config.nodes_for(sw.epsilon, sw.waveform)
    full = full_period(sw)
    m = node_count(full, n)
    T = 2 * math.pi / float(np.asarray(sw.omega))
    ts = periods * T + T * np.arange(m) / m  # the nodes tau_j = 2 pi j / m of one period
    controller = default_controller(TRANSIENT_RTOL, TRANSIENT_ATOL)
    for solver in transient_solvers(sw, controller):
        tr = simulate(sw, float(ts[-1]), ts=jnp.asarray(ts), solver=solver,
                      stepsize_controller=controller,
                      max_steps=TRANSIENT_STEPS_PER_PERIOD * (periods + 1), throw=False)
        ok = tr.result == diffrax.RESULTS.successful and np.all(np.isfinite(np.asarray(tr.q)))
        if ok:
            break
    if not ok:
        return None
    ss = _collocation_jit(full, config, n, True, start=tr.q[:, 2:])
    return dataclasses.replace(ss, method=f"{ss.method} from rest ({periods} periods)")


def from_rest(model, periods: int = 30, config=None, **shooting) -> SteadyState:
    """The orbit a swimmer started from rest settles on: :func:`collocation_from_rest`
    (with the :class:`~jaxswim.Collocation` ``config``) where it converges on a stable
    orbit (seconds), else :func:`shooting_from_rest` (``shooting`` goes to it), which makes
    no assumption on the orbit but integrates the period map and its sensitivities at tight
    tolerances (minutes for many links)."""
    ss = collocation_from_rest(model, periods, config)
    if ss is not None and int(ss.status) == RESULTS.successful:
        return ss
    return shooting_from_rest(model, periods, **shooting)


def shooting_from_rest(model, periods: int = 30, **shooting) -> SteadyState:
    """Shooting from rest after ``periods`` periods of transient (``throw=False``), labelled
    ``method='shooting from rest (P periods)'``: the attractor, whatever its symmetry."""
    att = shooting_steady_state(model, start="rest", transient_periods=periods, throw=False,
                                **shooting)
    return dataclasses.replace(att, method=f"shooting from rest ({periods} periods)")
