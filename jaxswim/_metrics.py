"""Periodic steady-state metrics and per-design status codes."""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp


class RESULTS:
    """Why a result failed: integer status codes with a name and a message each, in the
    spirit of ``optimistix.RESULTS`` / ``diffrax.RESULTS``.

    Codes are plain ``int32`` values so that they ``vmap``, live in numpy arrays and are
    written to sweep files by name (:meth:`name`); :meth:`message` says what went wrong and
    what to try. ``successful`` (0) is the only success.

    - ``successful`` (0, ``"converged"``);
    - ``newton_not_converged`` (1, ``"not_converged"``): Newton's error estimate (its last
      relative step, or that times ``theta / (1 - theta)`` once it contracts by ``theta``)
      stayed above ``tol`` within ``max_iterations`` (collocation), or the periodicity residual above
      ``tol`` (shooting);
    - ``invalid_input`` (2, ``"invalid"``): a parameter is out of its domain (batches and sweeps
      give the parameter and its value in ``reason``);
    - ``tail_under_resolved`` (3, ``"under_resolved"``): Newton converged but the highest
      retained harmonic exceeds ``tail_tol`` of the largest: more nodes are needed;
    - ``nonfinite`` (4, ``"nonfinite"``): a NaN or infinity appeared;
    - ``max_iterations`` (5, ``"max_iterations"``): the optimiser stopped at its iteration or
      evaluation limit before its stopping rule held;
    - ``integrator_failed`` (6, ``"integrator_failed"``): a diffrax solve failed (step limit,
      step size collapse);
    - ``line_search_failed`` (7, ``"line_search_failed"``): the optimiser's line search found
      no further decrease (the objective is flat to rounding) before its stopping rule held;
    - ``unstable`` (8, ``"unstable"``): the equations are solved, but the periodic orbit has a
      Floquet multiplier ``|mu| >= 1`` (``steady_state(..., stability=True)``, shooting): it
      is not the orbit a swimmer settles on;
    - ``imprecise`` (9, ``"imprecise"``): the orbit is solved, but ``V``'s error estimate
      ``V_error`` exceeds ``precision_tol`` of ``|V|``: the mean speed is lost to round-off
      (stiff, slow designs whose speed is many orders below their oscillation);
    - ``outside_table`` (10, ``"outside_table"``): the orbit bends past ``|phi| <= pi/2``,
      the range of a tabulated drag (``Hydrodynamics(table=...)``), where the table does
      not hold;
    - ``nonpositive`` (11, ``"nonpositive"``): the optimiser's start has an objective
      ``<= 0`` (the design swims against the case's direction, or not at all), where the
      logarithmic objective ``log f`` is undefined: that start cannot be optimised;
    - ``subproblem_failed`` (12, ``"subproblem_failed"``): SLSQP (the waveform optimiser's
      constrained solver) could not solve its quadratic subproblem (exit modes 2-7).
    """

    successful = 0
    newton_not_converged = 1
    invalid_input = 2
    tail_under_resolved = 3
    nonfinite = 4
    max_iterations = 5
    integrator_failed = 6
    line_search_failed = 7
    unstable = 8
    imprecise = 9
    outside_table = 10
    nonpositive = 11
    subproblem_failed = 12

    _names = ("converged", "not_converged", "invalid", "under_resolved", "nonfinite",
              "max_iterations", "integrator_failed", "line_search_failed", "unstable",
              "imprecise", "outside_table", "nonpositive", "subproblem_failed")
    _messages = (
        "",
        "Newton's method did not converge (its error estimate stayed above tol within "
        "max_iterations)",
        "the input is invalid",
        "the harmonic tail is under-resolved (the highest retained harmonic exceeds tail_tol "
        "of the largest; use more nodes, Collocation(n=...))",
        "a non-finite value (NaN or inf) appeared",
        "the optimiser hit its iteration limit before its stopping rule held",
        "the time integrator failed (diffrax: step limit or step-size collapse)",
        "the line search could not improve the objective any further (flat to rounding) "
        "before the stopping rule held",
        "the periodic orbit is unstable (a Floquet multiplier has |mu| >= 1): it is not the "
        "steady state a swimmer settles on; shooting_steady_state(start='rest', "
        "transient_periods=...) (the CLI's default) finds the attracting orbit",
        "V is not resolved: its error estimate V_error (two independent evaluations of the "
        "mean and the orbit's error) exceeds precision_tol of |V|, so V is round-off, not a "
        "result; report |V| < V_error",
        "the orbit bends past the tabulated drag's range |phi| <= pi/2 "
        "(Hydrodynamics(table=...)); use table=0 (the drag evaluated directly)",
        "the objective is not positive at this start (the design swims against the case's "
        "direction, or not at all), where its logarithm is undefined, so the start cannot be "
        "optimised; try other starts, or log_objective=False",
        "the constrained solver (SLSQP) could not solve its quadratic subproblem (singular, "
        "inconsistent or rank-deficient constraints); try other starts",
    )

    @classmethod
    def codes(cls) -> range:
        return range(len(cls._names))

    @classmethod
    def name(cls, code) -> str:
        """The short name of a status code (the sweep files' ``status`` column)."""
        return cls._names[int(code)]

    @classmethod
    def message(cls, code) -> str:
        """What a status code means ('' for success)."""
        return cls._messages[int(code)]

    @classmethod
    def from_name(cls, name: str) -> int:
        try:
            return cls._names.index(name)
        except ValueError:
            raise ValueError(f"status must be one of {', '.join(cls._names)}; got "
                             f"status={name!r}") from None


#: Per-design status codes (``SteadyState.status``), kept as module constants.
CONVERGED = RESULTS.successful
NOT_CONVERGED = RESULTS.newton_not_converged
INVALID = RESULTS.invalid_input
STATUS_NAMES = {c: RESULTS.name(c) for c in RESULTS.codes()}


def status_code(*, nonfinite, not_converged, under_resolved=False, integrator_failed=False,
                unstable=False, imprecise=False, outside_table=False, invalid=False):
    """The :class:`RESULTS` code of one result from its failure tests (traced booleans), the
    most basic failure first: non-finite, integrator, an orbit outside a tabulated drag's
    range (the cause of any Newton, resolution or precision failure then), Newton,
    resolution, precision, then stability (multipliers that overflow, as in the stiffest
    corner where ``V`` is round-off anyway, do not hide the precision failure)."""
    code = jnp.where(unstable, RESULTS.unstable, RESULTS.successful)
    for test, c in ((imprecise, RESULTS.imprecise),
                    (under_resolved, RESULTS.tail_under_resolved),
                    (not_converged, RESULTS.newton_not_converged),
                    (outside_table, RESULTS.outside_table),
                    (integrator_failed, RESULTS.integrator_failed),
                    (nonfinite, RESULTS.nonfinite),
                    (invalid, RESULTS.invalid_input)):  # a broken rule outranks its symptoms
        code = jnp.where(test, c, code)
    return code.astype(jnp.int32)


def raise_if_failed(ss: "SteadyState", throw: bool) -> "SteadyState":
    """With ``throw``, an ``eqx.EquinoxRuntimeError`` carrying the :class:`RESULTS` message
    when the status is not ``successful`` (any member of a batch); otherwise ``ss``
    unchanged.

    A concrete result (an eager call) is checked here, in Python. A traced one (inside a
    caller's ``jit``, ``grad`` or ``vmap``) gets the check in its program
    (``eqx.branched_error_if``, a host callback). So a solver's own compiled program should
    be built with ``throw=False`` and its result passed here: JAX's persistent compilation
    cache does not store a program that holds a host callback, so an eager call with the
    check inside would compile afresh in every process."""
    if not throw:
        return ss
    msgs = [f"steady state ({ss.method}) failed: {RESULTS.message(c) or 'ok'}; "
            "pass throw=False to get the status instead" for c in RESULTS.codes()]
    if not isinstance(ss.status, jax.core.Tracer):
        import numpy as np

        codes = np.asarray(ss.status).ravel()
        bad = codes != RESULTS.successful
        if np.any(bad):
            raise eqx.EquinoxRuntimeError(msgs[int(codes[np.argmax(bad)])])
        return ss
    V = eqx.branched_error_if(ss.V, ss.status != RESULTS.successful, ss.status, msgs)
    return eqx.tree_at(lambda s: s.V, ss, V)


class StatusNames:
    """``status_name()`` and ``reason()`` of a result with a ``status`` field of
    :class:`RESULTS` codes (one design or a batch): the one statement of them for every
    result type."""

    def status_name(self):
        """The status as a string (for one design), or a list of strings (for a batch)."""
        import numpy as np

        s = np.asarray(self.status)
        if s.ndim == 0:
            return RESULTS.name(s)
        return [RESULTS.name(v) for v in s.ravel()]

    def reason(self):
        """The :class:`RESULTS` message ('' when converged), or a list of them for a batch."""
        import numpy as np

        s = np.asarray(self.status)
        if s.ndim == 0:
            return RESULTS.message(s)
        return [RESULTS.message(v) for v in s.ravel()]


def raise_failures(status, what: str, reasons=None) -> None:
    """``throw=True`` for batches (eager results, after they are computed and written): a
    ``RuntimeError`` naming how many of the designs' ``status`` codes are not
    ``successful`` and the first failure's index (in the flattened ``status``), its status
    and its reason (``reasons[i]`` where given, else the status's message)."""
    import numpy as np

    codes = np.asarray(status).ravel()
    bad = np.flatnonzero(codes != RESULTS.successful)
    if bad.size:
        i = int(bad[0])
        reason = RESULTS.message(int(codes[i])) if reasons is None else reasons[i]
        raise RuntimeError(f"{what}: {bad.size} of {codes.size} designs failed; the first, "
                           f"design {i}: {RESULTS.name(int(codes[i]))}: {reason} (pass "
                           "throw=False to get per-design status)")


def redo_subset(out, idx, fn, *inputs):
    """``out`` (a batched result) with the designs at the indices ``idx`` replaced by
    ``fn`` of the same designs of ``inputs`` (batched pytrees): a second, costlier solve
    for the few designs that need it."""
    import jax
    import jax.numpy as jnp

    idx = jnp.asarray(idx)
    part = fn(*jax.tree_util.tree_map(lambda x: x[idx], inputs))
    return jax.tree_util.tree_map(lambda a, b: a.at[idx].set(b), out, part)


class SteadyState(StatusNames, eqx.Module):
    """Means over one period of the periodic steady state, in the swimmer's units.

    Scalars for one design (a leading batch axis under ``vmap``).

    **Fields:**

    - ``V``: mean speed of the joint along x [length / time] (positive towards the tail at
      rest).
    - ``X``: displacement per cycle, ``V T`` with ``T = 2 pi / omega`` [length].
    - ``P``: mean power of the field (work of the magnetic torque over ``T``)
      [energy / time]; ``P_dissipation``: mean viscous dissipation [energy / time] (equal to
      ``P`` in the steady state).
    - ``eta``: ``V^2 / P`` (the paper's normalisation) [1 / (viscosity length)]; 0 where
      ``P <= 0``.
    - ``eta_lighthill``: ``C V^2 / P``, with ``C = 6 pi mu r + 2 pi mu L / gamma`` the drag
      of the rigid straight swimmer along x (dimensionless).
    - ``residual``: how far from periodic / from solving the collocation equations
      (relative: Newton's error estimate, or the shooting's periodicity residual).
    - ``status``: a :class:`RESULTS` code (int32; 0 is success): ``status_name()`` and
      ``reason()`` say which failure.
    - ``method``: name of the engine (static; default ``""``), e.g. ``"collocation(n=10)"``.
    - ``floquet``: the orbit's Floquet multipliers (complex, ``(N+1,)``: eigenvalues of the
      one-period monodromy matrix of the angles), and ``stable``: ``max |mu| < 1`` (bool).
      Computed by shooting always and by collocation with ``stability=True``; ``None``
      (default) otherwise.
    - ``V_error``: an estimate of the absolute error of ``V`` [length / time]
      (``docs/theory/stability.md``, "Precision of the mean speed"); where it exceeds
      ``precision_tol`` of ``|V|`` the status is ``RESULTS.imprecise``. ``None`` (default)
      where not estimated.
    """

    V: jax.Array
    X: jax.Array
    P: jax.Array
    P_dissipation: jax.Array
    eta: jax.Array
    eta_lighthill: jax.Array
    residual: jax.Array
    status: jax.Array
    method: str = eqx.field(static=True, default="")
    floquet: jax.Array | None = None
    stable: jax.Array | None = None
    V_error: jax.Array | None = None

    @property
    def converged(self):
        return self.status == CONVERGED


def straight_drag(ch):
    """Drag coefficient of the rigid straight chain along its axis,
    ``C = 6 pi mu r + 2 pi mu L / gamma`` (``L`` the total tail length); near a wall
    (``Chain.wall``) with the wall's factors of ``jaxswim/_wall.py``."""
    from ._wall import slender_log_factor, sphere_wall_factors

    L = jnp.sum(ch.l, axis=-1)
    wall = getattr(ch, "wall", None)
    if wall is None:
        return 6 * math.pi * ch.mu * ch.r + 2 * math.pi * ch.mu * L / ch.gamma
    k_t = sphere_wall_factors(wall, ch.r)[0]
    return (6 * math.pi * ch.mu * ch.r * k_t
            + 2 * math.pi * ch.mu * L / slender_log_factor(ch.gamma, L, wall))


def make_steady_state(sw, *, V, P, P_dissipation, residual, status, method, floquet=None,
                      V_error=None):
    """A :class:`SteadyState` from the means of a chain ``sw`` (V, P, dissipation), its
    :class:`RESULTS` code ``status`` and, optionally, its Floquet multipliers."""
    stable = None if floquet is None else jnp.max(jnp.abs(floquet)) < 1
    T = 2 * math.pi / sw.omega
    drag = straight_drag(sw)
    # epsilon = 0 gives V = P = 0: eta is then 0 (its limit), never 0/0
    ratio = jnp.where(P > 0, V**2 / jnp.where(P > 0, P, 1.0), 0.0)
    return SteadyState(V=V, X=V * T, P=P, P_dissipation=P_dissipation, eta=ratio,
                       eta_lighthill=drag * ratio, residual=residual, status=status,
                       method=method, floquet=floquet, stable=stable, V_error=V_error)
