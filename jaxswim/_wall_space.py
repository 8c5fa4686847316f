"""A swimmer in space over a wall: its drift towards or away from the wall and the height at
which it is trapped (``docs/theory/wall.md``, "The chain in space over the wall").

:func:`wall_drift_in_space` finds, at each height ``h`` of joint 0 over the wall, the orbit
of :func:`jaxswim.periodic_orbit_in_space` with the drift subtracted: the chain's shape and
its height over the wall repeat every period while joint 0 drifts along the wall's normal at
the rate ``V_z(h)`` (an unknown of the shooting), which is the swimmer's normal drift there
to leading order in ``V_z T / h``. A height where ``V_z`` changes sign is an exact periodic
orbit of the model (the drift is zero there); it traps the swimmer when ``V_z`` falls
through zero as ``h`` grows (``dV_z/dh < 0``: pushed back towards it from either side) and
the shape's multipliers are inside the unit circle; with ``dV_z/dh > 0`` it repels. The
zeros are polished by the Illinois method on ``V_z(h)``.
"""

from __future__ import annotations

import dataclasses
import sys
import time

import numpy as np

from . import _config
from ._checks import _real_array, _show
from ._metrics import RESULTS
from ._space_drive import (SETTLE, TOL, TWIST_RATIO, _check_chain, _check_positive,
                           check_drive, periodic_orbit_in_space)

#: Illinois iterations on a sign change of ``V_z(h)``, and their stopping rule on the height.
MAX_POLISH = 30
POLISH_TOL = 1e-9


@dataclasses.dataclass(frozen=True)
class WallDrift:
    """The drift of a chain in space over a wall against the height
    (:func:`wall_drift_in_space`). Units are the chain's.

    **Fields:**

    - ``heights`` (n,): joint 0's height over the wall at ``t = 0`` on each orbit [length].
    - ``drift`` (n,): the normal drift ``V_z(h)`` [length / time] (positive: away from the
      wall); ``velocity`` (n, 3): the mean velocity (its ``z`` entry is ``drift``); ``V``
      (n,): the speed parallel to the wall.
    - ``tilt`` (n,): the mean elevation of the cargo's axis (from its centre towards joint
      0) over the wall's plane [rad]: positive, the tail raised.
    - ``largest_multiplier`` (n,): the largest ``|mu|`` of the shape's Floquet multipliers
      at that height (the height held).
    - ``status`` (n,): :class:`~jaxswim.RESULTS` codes of the orbits (``successful``: found
      and stable with the height held).
    - ``zeros``: a tuple of dicts ``{height, drift, stable, slope, V, tilt,
      largest_multiplier, status, state}``, one per sign change of ``drift`` between neighbouring finite heights,
      polished (``slope``: ``dV_z/dh`` there, from the bracket's last secant; ``stable``:
      ``slope < 0`` and every shape multiplier inside the unit circle; ``state``: the orbit's
      state at ``t = 0``, joint 0 at the origin, a ``start`` for
      :func:`jaxswim.simulate_in_space` with ``wall=height``).
    - ``verdict``: ``"trapped"`` (a stable zero), ``"attracted"`` (every drift found is
      towards the wall), ``"repelled"`` (every one away from it), ``"repelled from a
      height"`` (only unstable zeros: the swimmer leaves it either way) or ``"undecided"``
      (no orbit found).
    - ``seconds``: the wall time of the whole call.
    """

    heights: np.ndarray
    drift: np.ndarray
    velocity: np.ndarray
    V: np.ndarray
    tilt: np.ndarray
    largest_multiplier: np.ndarray
    status: np.ndarray
    zeros: tuple
    verdict: str
    seconds: float

    def status_name(self):
        """The statuses as strings, one per height."""
        return [RESULTS.name(int(s)) for s in self.status]

    def to_dict(self) -> dict:
        """JSON-ready: lists and floats, statuses by name."""
        return dict(heights=self.heights.tolist(), drift=self.drift.tolist(),
                    velocity=self.velocity.tolist(), V=self.V.tolist(), tilt=self.tilt.tolist(),
                    largest_multiplier=self.largest_multiplier.tolist(),
                    status=self.status_name(), zeros=[
                        {**z, "status": RESULTS.name(int(z["status"])),
                         "state": z["state"].tolist()} for z in self.zeros],
                    verdict=self.verdict, seconds=self.seconds)


def _point(orbit):
    """``(drift, velocity, V, tilt, largest |mu|, status)`` of one orbit (floats)."""
    vel = np.asarray(orbit.velocity, float)
    return (float(vel[2]), vel, float(np.hypot(vel[0], vel[1])), float(orbit.tilt),
            float(np.max(np.abs(np.asarray(orbit.multipliers)))), int(orbit.status))


def wall_drift_in_space(model, field=None, *, heights, settle: int = SETTLE,
                        twist=TWIST_RATIO, axial_drag=1.0, rtol=1e-10, tol=TOL,
                        max_steps=100_000, progress=False) -> WallDrift:
    """The normal drift, tilt and trapping heights of a chain in space over a no-slip wall
    (module docstring; ``docs/theory/wall.md``, "The chain in space over the wall").

    **Arguments:**

    - ``model``: a :class:`~jaxswim.Chain` or :class:`~jaxswim.Swimmer` with RFT drag and a
      cargo (``r > 0``), one design; its ``wall`` is ignored (``heights`` replaces it).
    - ``field``: a :class:`~jaxswim.SpaceDrive`, or ``None`` (default: the chain's own
      planar drive, in the plane parallel to the wall).
    - ``heights``: joint 0's heights over the wall [length], shape (n,), n >= 1, each above
      the cargo's radius and the tail's radius; visited in the order given, each orbit
      started from the last one found (so an order from far to near follows one branch).
    - ``settle``: field periods integrated from rest (with the height held) before the
      first Newton solve (default 10); a height whose Newton solve from its neighbour fails
      is solved again after ``settle`` periods.
    - ``twist``, ``axial_drag``, ``rtol``, ``tol``, ``max_steps``: as in
      :func:`jaxswim.periodic_orbit_in_space`.
    - ``progress``: print one line per height to stderr (default ``False``).

    **Returns:** a :class:`WallDrift`.
    """
    _config.ensure_x64()
    fn = "wall_drift_in_space"
    ch = _check_chain(model, fn, wall=True)
    field = check_drive(field, fn)
    hs = _real_array("heights", heights)
    if hs.ndim != 1 or hs.size < 1:
        raise ValueError(f"heights must be a 1-D array of at least one height; got "
                         f"heights.shape={hs.shape}")
    if not np.all(np.isfinite(hs)):
        raise ValueError(f"heights must be finite; got heights={_show(hs)}")
    _check_positive("settle", settle, integer=True, allow_zero=True)
    for name, v in (("twist", twist), ("axial_drag", axial_drag), ("rtol", rtol),
                    ("tol", tol)):
        _check_positive(name, v)
    _check_positive("max_steps", max_steps, integer=True)
    models = [ch.replace(wall=float(h)) for h in hs]  # each height checked by Chain
    t0 = time.perf_counter()
    kw = dict(twist=twist, axial_drag=axial_drag, rtol=rtol, tol=tol, max_steps=max_steps,
              throw=False)
    start = None

    def solve(m, start):
        o = periodic_orbit_in_space(m, field, start=start, settle=settle if start is None
                                    else 0, **kw)
        if start is not None and int(o.status) != RESULTS.successful:
            retry = periodic_orbit_in_space(m, field, start=start, settle=max(settle, 1), **kw)
            if int(retry.status) == RESULTS.successful or not np.isfinite(float(o.residual)):
                o = retry
        return o

    rows, states = [], []
    for i, m in enumerate(models):
        o = solve(m, start)
        p = _point(o)
        rows.append(p)
        states.append(np.asarray(o.state))
        if np.isfinite(float(o.residual)):
            start = o.state
        if progress:
            print(f"[{fn}] h={hs[i]:.6g}: V_z={p[0]:.6e} V={p[2]:.6e} tilt={p[3]:.4e} "
                  f"|mu|max={p[4]:.4f} {RESULTS.name(p[5])} ({time.perf_counter() - t0:.1f} s)",
                  file=sys.stderr, flush=True)
    drift = np.array([r[0] for r in rows])
    status = np.array([r[5] for r in rows])
    found = status != RESULTS.newton_not_converged
    found &= status != RESULTS.integrator_failed
    found &= np.isfinite(drift)
    zeros = []
    for i in range(len(hs) - 1):
        if found[i] and found[i + 1] and drift[i] * drift[i + 1] < 0:
            zeros.append(_polish(ch, field, hs[i], hs[i + 1], drift[i], drift[i + 1],
                                 states[i], kw))
    if any(z["stable"] for z in zeros):
        verdict = "trapped"
    elif zeros:
        verdict = "repelled from a height"
    elif not np.any(found):
        verdict = "undecided"
    elif np.all(drift[found] < 0):
        verdict = "attracted"
    elif np.all(drift[found] > 0):
        verdict = "repelled"
    else:
        verdict = "undecided"
    return WallDrift(heights=hs, drift=drift, velocity=np.stack([r[1] for r in rows]),
                     V=np.array([r[2] for r in rows]), tilt=np.array([r[3] for r in rows]),
                     largest_multiplier=np.array([r[4] for r in rows]), status=status,
                     zeros=tuple(zeros), verdict=verdict,
                     seconds=time.perf_counter() - t0)


def _polish(ch, field, a, b, fa, fb, start, kw):
    """The zero of ``V_z(h)`` between heights ``a`` and ``b`` (``fa fb < 0``) by the
    Illinois method, each orbit started from the last; a dict (:class:`WallDrift`)."""
    points = [(a, fa), (b, fb)]  # every height evaluated, for the slope
    for _ in range(MAX_POLISH):
        c = (a * fb - b * fa) / (fb - fa)
        o = periodic_orbit_in_space(ch.replace(wall=float(c)), field, start=start, settle=0,
                                    **kw)
        fc = float(o.velocity[2])
        if not np.isfinite(fc):
            break
        start = o.state
        points.append((c, fc))
        if fc == 0.0:
            break
        if fc * fb < 0:
            a, fa = b, fb
        else:
            fa = fa / 2
        b, fb = c, fc
        if abs(b - a) <= POLISH_TOL * max(1.0, abs(c)):
            break
    # the slope: the secant of the two evaluated heights nearest the zero on either side
    pts = sorted(points, key=lambda p: abs(p[0] - c))
    lo = next((p for p in pts if p[0] < c), pts[0])
    hi = next((p for p in pts if p[0] > c), pts[-1])
    slope = (hi[1] - lo[1]) / (hi[0] - lo[0]) if hi[0] != lo[0] else float("nan")
    d, vel, V, tilt, mu, st = _point(o)
    return dict(height=float(c), stable=bool(slope < 0 and mu < 1.0 and
                                              st == RESULTS.successful),
                slope=float(slope), V=V, tilt=tilt, largest_multiplier=mu, status=st,
                drift=d, state=np.asarray(o.state))
