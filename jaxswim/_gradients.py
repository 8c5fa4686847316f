"""Every way of differentiating the steady-state metrics, behind one function.

:func:`metric_gradients` returns ``d(V, X, P, eta) / d(params)`` of one nondimensional design
by one of five methods:

- ``'implicit'``: ``jax.jacfwd`` through :func:`nondimensional_metrics` (Fourier collocation,
  implicit-function theorem at the converged orbit). Exact up to the collocation error
  (~1e-12), cheap, and the same cost at every frequency. The default.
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
Kvaerno5 and a PID controller at ``rtol``/``atol`` (defaults 1e-10 / 1e-12).

Compiled functions are cached per ``(case, method, params, options)``; every parameter value
is traced, so new designs of a case reuse one compilation.
"""

from __future__ import annotations

import functools
import math

import diffrax
import jax
import jax.numpy as jnp
import numpy as np

from . import _config
from ._batch import nondimensional_metrics
from ._collocation import Collocation, default_nodes, periodic_orbit
from ._dynamics import vector_field
from ._metrics import CONVERGED
from ._model import Swimmer, canonical_case

METHODS = ("implicit", "reverse", "forward", "naive", "fd")
PARAMETERS = ("omega", "alpha", "delta", "gamma", "epsilon")
METRICS = ("V", "X", "P", "eta")


# --------------------------------------------------------------------------- time domain
def _phase_field(tau, y, sw):
    """``dy/dtau`` of the augmented state ``(x, y, theta, phi, W, E)``, ``tau = omega t``."""
    return vector_field(tau / sw.omega, y, sw) / sw.omega


def _integrate(sw, y0, tau1, saveat_taus, adjoint, rtol, atol, max_steps, dtau0=2e-3):
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(_phase_field), diffrax.Kvaerno5(), 0.0, tau1, dtau0, y0, args=sw,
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


def _one_period(sw, n_nodes, adjoint, rtol, atol, max_steps):
    """One period from the (differentiable) collocation orbit's state at ``t = 0``."""
    _, A, res, _, _ = periodic_orbit(sw, n_nodes)
    y0 = jnp.concatenate([jnp.zeros(2), A[0], jnp.zeros(2)])
    ys, ok, steps = _integrate(sw, y0, 2 * math.pi, jnp.array([2 * math.pi]), adjoint,
                               rtol, atol, max_steps)
    return _means(sw, ys[-1, 0], ys[-1, 4]), ok & (res <= 1e-10), steps


def _from_rest(sw, periods, adjoint, rtol, atol, max_steps):
    """``periods`` periods from rest; means over the last one."""
    tau1 = 2 * math.pi * periods
    ys, ok, steps = _integrate(sw, jnp.zeros(6), tau1, jnp.stack([tau1 - 2 * math.pi, tau1]),
                               adjoint, rtol, atol, max_steps)
    return _means(sw, ys[1, 0] - ys[0, 0], ys[1, 4] - ys[0, 4]), ok, steps


# --------------------------------------------------------------------------- factory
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


@functools.lru_cache(maxsize=64)
def gradient_function(case, method, params=("omega", "alpha", "delta"), *, n_nodes=18,
                      periods=20, fd_step=1e-5, rtol=1e-10, atol=1e-12, max_steps=100_000):
    """The compiled kernel behind :func:`metric_gradients` (cached; for benchmarks).

    **Returns:** a jitted ``fn(p)`` of ``p = (omega, alpha, delta, gamma, epsilon)`` (5,)
    giving ``(values (4,), jacobian (4, len(params)), ok, steps)``: the metrics
    ``(V, X, P, eta)`` as the method computes them, their derivatives in ``params``, a
    success flag (collocation converged / every diffrax solve succeeded) and the number of
    diffrax steps (0 for the collocation methods). ``periods`` is used by ``'naive'`` only,
    ``fd_step`` by ``'fd'`` only.
    """
    _config.ensure_x64()
    case = canonical_case(case)
    method = _check_method(method)
    params = _check_params(params)
    idx = jnp.asarray([PARAMETERS.index(p) for p in params])
    config = Collocation(n=int(n_nodes))
    reverse = diffrax.RecursiveCheckpointAdjoint()
    forward = diffrax.ForwardMode()

    def swimmer(p):
        return Swimmer.nondimensional(case, p[0], p[1], p[2], p[3], p[4])

    def collocation(p):
        V, X, P, eta, status = nondimensional_metrics(case, *p, config=config)
        return jnp.stack([V, X, P, eta]), status == CONVERGED

    def as_function_of(sub_fn):
        # f(sub; p) with the differentiated entries of p replaced by sub
        def f(sub, p):
            out, aux = sub_fn(p.at[idx].set(sub))
            return out, (out, aux)
        return f

    if method == "implicit":
        def h(p):
            vals, ok = collocation(p)
            return vals, (ok, jnp.asarray(0))

        f = as_function_of(h)

        def fn(p):
            jac, (vals, (ok, steps)) = jax.jacfwd(f, has_aux=True)(p[idx], p)
            return vals, jac, ok, jnp.asarray(steps)

    elif method in ("reverse", "forward", "naive"):
        if method == "naive":
            run = lambda sw: _from_rest(sw, periods, reverse, rtol, atol, max_steps)  # noqa: E731
        else:
            adj = reverse if method == "reverse" else forward
            run = lambda sw: _one_period(sw, n_nodes, adj, rtol, atol, max_steps)  # noqa: E731

        def g(p):
            vals, ok, steps = run(swimmer(p))
            return vals, (ok, steps)

        f = as_function_of(g)
        jac_of = jax.jacfwd if method == "forward" else jax.jacrev

        def fn(p):
            jac, (vals, (ok, steps)) = jac_of(f, has_aux=True)(p[idx], p)
            return vals, jac, ok, steps

    else:  # fd
        def fn(p):
            sub = p[idx]
            h = fd_step * jnp.where(sub == 0, 1.0, jnp.abs(sub))
            eye = jnp.eye(len(params))
            shifts = jnp.concatenate([eye * h, -eye * h])  # (2k, k)
            pts = jax.vmap(lambda s: p.at[idx].add(s))(shifts)
            vals_pm, ok_pm = jax.vmap(collocation)(pts)
            k = len(params)
            jac = ((vals_pm[:k] - vals_pm[k:]) / (2 * h)[:, None]).T
            vals, ok = collocation(p)
            return vals, jac, ok & jnp.all(ok_pm), jnp.asarray(0)

    return jax.jit(fn)


def metric_gradients(case, omega, alpha, delta, gamma=3.0, epsilon=0.4, *, method="implicit",
                     params=("omega", "alpha", "delta"), periods=20, fd_step=1e-5,
                     rtol=1e-10, atol=1e-12, max_steps=100_000, n_nodes=None,
                     return_values=False, check=True):
    """Derivatives of the steady-state ``V, X, P, eta`` of one nondimensional design.

    **Arguments:**

    - ``case``: ``'i'``, ``'ii'`` or ``'iii'``; ``omega, alpha, delta, gamma, epsilon``: the
      design (numbers), in the paper's normalised units of ``case``.
    - ``method``: ``'implicit'`` (collocation + implicit-function theorem, default),
      ``'reverse'`` / ``'forward'`` (reverse / forward mode through diffrax over one period
      from the periodic orbit), ``'naive'`` (reverse mode through ``periods`` periods from
      rest) or ``'fd'`` (central differences of the collocation metrics, relative step
      ``fd_step``). See the module docstring.
    - ``params``: names among ``omega, alpha, delta, gamma, epsilon`` to differentiate in.
    - ``periods``: periods from rest (``'naive'`` only). ``fd_step``: ``'fd'`` only.
    - ``rtol, atol, max_steps``: diffrax (Kvaerno5 + PID) options of the time-domain methods.
    - ``n_nodes``: collocation half-period nodes (default: ``default_nodes(epsilon)``).
    - ``return_values``: also return the metrics' values as the method computes them.
    - ``check``: raise ``RuntimeError`` when the collocation did not converge or a diffrax
      solve failed (e.g. ``max_steps`` reached); with ``False`` the numbers come back as
      they are.

    **Returns:** ``{metric: {param: derivative}}`` (floats) for ``metric`` in
    ``V, X, P, eta``; with ``return_values=True``, ``(values, gradients)`` where ``values`` is
    ``{metric: value}``.

    Raises ``ValueError`` for an unknown method or parameter, or an invalid design.
    """
    method = _check_method(method)
    params = _check_params(params)
    case = canonical_case(case)
    p = np.array([omega, alpha, delta, gamma, epsilon], dtype=float)
    Swimmer.nondimensional(case, *p)  # validates the design (ValueError naming a parameter)
    if int(periods) < 1:
        raise ValueError(f"periods must be a positive integer; got periods={periods!r}")
    if not (fd_step > 0):
        raise ValueError(f"fd_step must be positive; got fd_step={fd_step!r}")
    n = default_nodes(abs(epsilon)) if n_nodes is None else int(n_nodes)
    fn = gradient_function(case, method, params, n_nodes=n, periods=int(periods),
                           fd_step=float(fd_step), rtol=float(rtol), atol=float(atol),
                           max_steps=int(max_steps))
    vals, jac, ok, _ = fn(jnp.asarray(p))
    if check and not bool(ok):
        what = ("the collocation did not converge" if method in ("implicit", "fd")
                else "a diffrax solve failed (raise max_steps or loosen rtol/atol?) or the "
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


__all__ = ["metric_gradients", "gradient_function", "METHODS", "PARAMETERS", "METRICS"]
