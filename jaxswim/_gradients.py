"""Every way of differentiating the steady-state metrics, behind one function.

:func:`metric_gradients` returns ``d(V, X, P, eta) / d(params)`` of one nondimensional design
by one of five methods:

- ``'implicit'``: ``jax.jacfwd`` through the collocation engine (what
  :func:`nondimensional_metrics` computes: Fourier collocation, implicit-function theorem at
  the converged orbit). Exact up to the collocation error (~1e-12), cheap, and the same cost
  at every frequency. The default.
- ``'reverse'``: reverse mode (``jax.jacrev``, ``diffrax.RecursiveCheckpointAdjoint``) through
  a diffrax integration of ONE period of the full model, started on the periodic orbit. The
  start ``a0(p)`` is the collocation orbit at ``t = 0`` (``periodic_orbit``'s ``A[0]``), itself
  differentiable, so ``da0/dp`` is included and the result is the derivative of the
  steady-state means (not of a one-period mean from a fixed start). ``V = x(T)/T``,
  ``X = x(T)``, ``P = W(T)/T``, ``eta = V**2/P``.
- ``'forward'``: the same integration in forward mode (``jax.jacfwd``,
  ``diffrax.ForwardMode``). It differentiates the same discrete program as ``'reverse'``, so
  the two agree to round-off.
- ``'naive'``: reverse mode through ``periods`` periods from rest (what a user without a
  periodic solver would write), means over the last period. Its value and its derivative
  carry the transient that is left after ``periods`` periods.
- ``'fd'``: central finite differences of the collocation metrics with relative step
  ``fd_step`` (``h = fd_step * |p|``, or ``fd_step`` where ``p = 0``).

The time-domain methods integrate in the phase ``tau = omega t`` over ``[0, 2 pi]`` (so the
span does not depend on ``omega`` and no derivative with respect to ``t1`` is needed), with
Kvaerno5 (default; or Dopri8 / Tsit5) and a PID controller at ``rtol``/``atol`` (defaults
1e-10 / 1e-12). They differentiate the discretised solver (discretise-then-optimise), so
their derivatives are as accurate as the integration, ~``rtol``.

Compiled kernels are cached per ``(method, params, solver, n_nodes, max_steps)``; the case,
every parameter value, the period count, the FD step and the tolerances are traced, so new
designs (of any case) reuse one compilation; ``'naive'`` shares its kernel with
``'reverse'``, and ``'fd'`` calls the ``'implicit'`` kernel.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from . import _lazy
from . import _config
from ._collocation import Collocation, collocation_steady_state, default_nodes, periodic_orbit
from ._dynamics import vector_field
from ._metrics import CONVERGED
from ._design import PaperCase
from ._model import CASES, Swimmer, canonical_case, preset_swimmer

diffrax = _lazy.module("diffrax")  # imported on first use (start-up time)

METHODS = ("implicit", "reverse", "forward", "naive", "fd")
PARAMETERS = PaperCase.params  # the family names its parameters once
METRICS = ("V", "X", "P", "eta")


# --------------------------------------------------------------------------- time domain
@jax.jit  # traced once per model structure, however often diffrax calls it
def _phase_field(tau, y, sw):
    """``dy/dtau`` of the augmented state ``(x, y, theta, phi, W, E)``, ``tau = omega t``."""
    return vector_field(tau / sw.omega, y, sw) / sw.omega


def _integrate(sw, y0, tau1, saveat_taus, solver, adjoint, rtol, atol, max_steps,
               dtau0=2e-3):
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(_phase_field), solver, 0.0, tau1, dtau0, y0, args=sw,
        saveat=diffrax.SaveAt(ts=saveat_taus),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
        adjoint=adjoint, max_steps=max_steps, throw=False,
    )
    return sol.ys, sol.result == diffrax.RESULTS.successful, sol.stats["num_steps"]


def _means(sw, dx, dW):
    """Metrics from the displacement and work over one period."""
    T = 2 * math.pi / sw.omega
    V, P = dx / T, dW / T
    return jnp.stack([V, dx, P, V**2 / P])


def _periods(sw, n_nodes, from_rest, periods, solver, adjoint, rtol, atol, max_steps):
    """Means over the last of ``periods`` periods from rest (``from_rest``), or over ONE
    period from the (differentiable) collocation orbit's state at ``t = 0``.

    Both are one program (``from_rest`` and ``periods`` are traced), so the ``'reverse'``
    and ``'naive'`` methods share one compilation.
    """
    _, A, res, _, _ = periodic_orbit(sw, n_nodes)
    on_orbit = jnp.concatenate([jnp.zeros(2), A[0], jnp.zeros(2)])
    y0 = jnp.where(from_rest, jnp.zeros(6), on_orbit)
    tau1 = 2 * math.pi * jnp.where(from_rest, periods, 1.0)
    ys, ok, steps = _integrate(sw, y0, tau1, jnp.stack([tau1 - 2 * math.pi, tau1]), solver,
                               adjoint, rtol, atol, max_steps)
    ok = ok & (from_rest | (res <= 1e-10))
    return _means(sw, ys[1, 0] - ys[0, 0], ys[1, 4] - ys[0, 4]), ok, steps


# --------------------------------------------------------------------------- factory
#: the time integrators by name: diffrax class names (resolved on use: diffrax loads lazily)
SOLVERS = {"kvaerno5": "Kvaerno5", "dopri8": "Dopri8", "tsit5": "Tsit5"}


def _swimmer(case_id, p):
    """The preset of case index ``case_id`` (traced: one compilation serves all three cases)
    at ``p = (omega, alpha, delta, gamma, epsilon)``."""
    return preset_swimmer(case_id, p[0], p[1], p[2], p[3], p[4])


def _check_params(params) -> tuple:
    if isinstance(params, str):
        params = (params,)
    params = tuple(params)
    if not params:
        raise ValueError("params must name at least one parameter")
    for p in params:
        if p not in PARAMETERS:
            raise ValueError(f"unknown parameter {p!r}; choose from {PARAMETERS}")
    if len(set(params)) != len(params):
        raise ValueError(f"params must not repeat a parameter; got params={params}")
    return params


def _check_method(method) -> str:
    if method not in METHODS:
        raise ValueError(f"unknown gradient method {method!r}; choose from {METHODS}")
    return method


def _check_solver(solver) -> str:
    if solver not in SOLVERS:
        raise ValueError(f"unknown solver {solver!r}; choose from {tuple(SOLVERS)}")
    return solver


def gradient_function(method, params=("omega", "alpha", "delta"), *, solver="kvaerno5",
                      n_nodes=18, rtol=1e-10, atol=1e-12, max_steps=100_000):
    """The compiled kernel behind :func:`metric_gradients` (cached; for benchmarks and tests).

    **Returns:** ``fn(case_id, p, periods=20.0, fd_step=1e-5)`` with ``case_id`` 0, 1, 2 for
    cases i, ii, iii and ``p = (omega, alpha, delta, gamma, epsilon)`` (5,), all traced (new
    designs, cases, period counts, steps and the tolerances ``rtol, atol`` reuse one
    compilation), giving
    ``(values (4,), jacobian (4, len(params)), ok, steps)``: the metrics ``(V, X, P, eta)``
    as the method computes them, their derivatives in ``params``, a success flag
    (collocation converged / every diffrax solve succeeded) and the number of diffrax steps
    (accepted and rejected; 0 for the collocation methods). ``periods`` is read by
    ``'naive'`` only, ``fd_step`` by ``'fd'`` only.

    ``fn.lower(case_id, p, periods, fd_step)`` lowers the underlying ``jax.jit`` object, so
    ``.compile()`` on it gives XLA's cost and memory analyses. ``'reverse'`` and ``'naive'``
    share one (told apart by a traced flag); ``'fd'`` calls the ``'implicit'`` one
    ``2 len(params) + 1`` times (its ``lower`` is that kernel's).
    """
    method = _check_method(method)
    params = _check_params(params)
    _check_solver(solver)
    kind = {"naive": "reverse", "fd": "implicit"}.get(method, method)
    jitted = _kernel(kind, params, solver, int(n_nodes), int(max_steps))
    bound = _Bound(jitted, method == "naive", float(rtol), float(atol))
    return _CentralDifferences(bound, params) if method == "fd" else bound


class _Bound:
    """A kernel with every argument always passed as an array (one trace for all calls)."""

    def __init__(self, jitted, from_rest, rtol, atol):
        self.jitted, self.from_rest, self.rtol, self.atol = jitted, from_rest, rtol, atol

    def _args(self, case_id, p, periods, fd_step):
        def f64(x):
            return jnp.asarray(x, jnp.float64)

        return (jnp.asarray(case_id, jnp.int32), f64(p), f64(periods), f64(fd_step),
                f64(self.rtol), f64(self.atol), jnp.asarray(self.from_rest))

    def __call__(self, case_id, p, periods=20.0, fd_step=1e-5):
        return self.jitted(*self._args(case_id, p, periods, fd_step))

    def lower(self, case_id, p, periods=20.0, fd_step=1e-5):
        return self.jitted.lower(*self._args(case_id, p, periods, fd_step))


class _CentralDifferences:
    """Central differences of the collocation values, from ``2 len(params) + 1`` calls of the
    compiled ``'implicit'`` kernel (so ``'fd'`` costs no compilation of its own)."""

    def __init__(self, implicit, params):
        self.implicit = implicit
        self.idx = [PARAMETERS.index(p) for p in params]

    def __call__(self, case_id, p, periods=20.0, fd_step=1e-5):
        p = np.asarray(p, dtype=float)
        vals, _, ok, _ = self.implicit(case_id, p)
        ok = bool(ok)
        cols = []
        for j in self.idx:
            h = float(fd_step) * (abs(p[j]) if p[j] != 0 else 1.0)
            e = np.zeros_like(p)
            e[j] = h
            plus, _, ok_p, _ = self.implicit(case_id, p + e)
            minus, _, ok_m, _ = self.implicit(case_id, p - e)
            ok = ok and bool(ok_p) and bool(ok_m)
            cols.append((np.asarray(plus) - np.asarray(minus)) / (2 * h))
        return vals, jnp.asarray(np.stack(cols, axis=-1)), jnp.asarray(ok), jnp.asarray(0)

    def lower(self, case_id, p, periods=20.0, fd_step=1e-5):
        return self.implicit.lower(case_id, p)


@functools.lru_cache(maxsize=64)
def _kernel(kind, params, solver, n_nodes, max_steps):
    _config.ensure_x64()
    solver_cls = getattr(diffrax, SOLVERS[solver])
    idx = np.asarray([PARAMETERS.index(p) for p in params])
    config = Collocation(n=n_nodes)

    def collocation(case_id, p):
        # what nondimensional_metrics does, with the case traced
        ss = collocation_steady_state(_swimmer(case_id, p), config, throw=False)
        return jnp.stack([ss.V, ss.X, ss.P, ss.eta]), ss.status == CONVERGED

    if kind == "implicit":
        def run(case_id, p, periods, rtol, atol, from_rest):
            vals, ok = collocation(case_id, p)
            return vals, ok, jnp.asarray(0)
    else:
        adjoint = (diffrax.RecursiveCheckpointAdjoint() if kind == "reverse"
                   else diffrax.ForwardMode())

        def run(case_id, p, periods, rtol, atol, from_rest):
            return _periods(_swimmer(case_id, p), n_nodes, from_rest, periods, solver_cls(),
                            adjoint, rtol, atol, max_steps)

    def f(sub, case_id, p, periods, rtol, atol, from_rest):
        vals, ok, steps = run(case_id, p.at[idx].set(sub), periods, rtol, atol, from_rest)
        return vals, (vals, ok, steps)

    jac_of = jax.jacrev if kind == "reverse" else jax.jacfwd

    def fn(case_id, p, periods, fd_step, rtol, atol, from_rest):
        p = jnp.asarray(p, jnp.float64)
        jac, (vals, ok, steps) = jac_of(f, has_aux=True)(p[idx], case_id, p, periods, rtol,
                                                           atol, from_rest)
        return vals, jac, ok, steps

    return jax.jit(fn)


def metric_gradients(case, omega, alpha, delta, gamma=3.0, epsilon=0.4, *, method="implicit",
                     params=("omega", "alpha", "delta"), periods=20, fd_step=1e-5,
                     solver="kvaerno5", rtol=1e-10, atol=1e-12, max_steps=100_000,
                     n_nodes=None, return_values=False, check=True):
    """Derivatives of the steady-state ``V, X, P, eta`` of one nondimensional design.

    **Arguments:**

    - ``case``: ``'i'``, ``'ii'`` or ``'iii'``.
    - ``omega``, ``alpha``, ``delta``, ``gamma``, ``epsilon``: the design (numbers), in the
      paper's normalised units of ``case``: drive frequency [1 / t_m], stiffness ratio
      ``t_m / t_k``, size ratio ``l / r``, tail slenderness factor (default 3) and field
      amplitude [rad] (default 0.4).
    - ``method``: ``'implicit'`` (collocation + implicit-function theorem, default),
      ``'reverse'`` / ``'forward'`` (reverse / forward mode through diffrax over one period
      from the periodic orbit), ``'naive'`` (reverse mode through ``periods`` periods from
      rest) or ``'fd'`` (central differences of the collocation metrics, relative step
      ``fd_step``). See the module docstring.
    - ``params``: names among ``omega, alpha, delta, gamma, epsilon`` to differentiate in
      (default ``("omega", "alpha", "delta")``).
    - ``periods``: periods from rest (``'naive'`` only; default 20).
    - ``fd_step``: the relative finite-difference step (``'fd'`` only; default 1e-5).
    - ``solver`` (``'kvaerno5'``, the default, ``'dopri8'`` or ``'tsit5'``), ``rtol``,
      ``atol``, ``max_steps`` (defaults 1e-10, 1e-12, 100000): diffrax options of the
      time-domain methods (PID step-size control).
    - ``n_nodes``: collocation half-period nodes (default: ``default_nodes(epsilon)``).
    - ``return_values``: also return the metrics' values as the method computes them
      (default ``False``).
    - ``check``: raise ``RuntimeError`` when the collocation did not converge or a diffrax
      solve failed (e.g. ``max_steps`` reached; default ``True``); with ``False`` the
      numbers come back as they are.

    **Returns:** ``{metric: {param: derivative}}`` (floats) for ``metric`` in
    ``V, X, P, eta``; with ``return_values=True``, ``(values, gradients)`` where ``values`` is
    ``{metric: value}``.

    Raises ``ValueError`` for an unknown method, parameter or solver, or an invalid design.
    """
    method = _check_method(method)
    params = _check_params(params)
    _check_solver(solver)
    case = canonical_case(case)
    p = np.array([omega, alpha, delta, gamma, epsilon], dtype=float)
    Swimmer.nondimensional(case, *p)  # validates the design (ValueError naming a parameter)
    if not (float(periods) == int(periods) and int(periods) >= 1):
        raise ValueError(f"periods must be a positive integer; got periods={periods!r}")
    if not (float(fd_step) > 0):
        raise ValueError(f"fd_step must be positive; got fd_step={fd_step!r}")
    n = default_nodes(abs(float(epsilon))) if n_nodes is None else int(n_nodes)
    fn = gradient_function(method, params, solver=solver, n_nodes=n, rtol=float(rtol),
                           atol=float(atol), max_steps=int(max_steps))
    vals, jac, ok, _ = fn(CASES.index(case), jnp.asarray(p), float(periods), float(fd_step))
    if check and not bool(ok):
        what = ("the collocation did not converge" if method in ("implicit", "fd")
                else "a diffrax solve failed (max_steps reached? loosen rtol/atol) or the "
                     "starting orbit did not converge")
        raise RuntimeError(f"metric_gradients(method={method!r}): {what} for case={case!r}, "
                           f"omega={omega}, alpha={alpha}, delta={delta}, gamma={gamma}, "
                           f"epsilon={epsilon}")
    vals, jac = np.asarray(vals), np.asarray(jac)
    grads = {m: {q: float(jac[i, j]) for j, q in enumerate(params)}
             for i, m in enumerate(METRICS)}
    if return_values:
        return {m: float(vals[i]) for i, m in enumerate(METRICS)}, grads
    return grads


__all__ = ["METHODS", "METRICS", "PARAMETERS", "SOLVERS", "gradient_function", "metric_gradients"]
