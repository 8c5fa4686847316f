"""Invalid input under ``jit``/``vmap``: the checks that raise when a model is built from
concrete values cannot run on traced ones, so the engines check the same rules as traced
booleans (``Chain.invalid``) and report status ``invalid`` (2), or raise it with
``throw=True``: never a number with status ``converged``.

The fuzz test draws invalid designs and asserts, for each, that building it eagerly raises
``ValueError`` and that the traced engine's status is ``invalid``.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import jaxswim as js

BASE = js.Swimmer.nondimensional("i", 0.5, 10.0, 2.0, 3.0, 0.4).chain()
CONFIG = js.Collocation(n=12)
status_of = jax.jit(lambda c: js.steady_state(c, CONFIG, throw=False).status)
batch_status = jax.jit(jax.vmap(lambda c: js.steady_state(c, CONFIG, throw=False).status))

# (field, invalid value): the issue's examples and one of each rule
BAD = [("l", -BASE.l), ("omega", -1.0), ("mu", 0.0), ("B0", np.nan), ("gamma", -3.0),
       ("r", -1.0), ("k", -BASE.k), ("epsilon", 20.0), ("h", np.inf * BASE.h)]


def _with(ch, **fields):
    """``ch`` with ``fields`` replaced, bypassing the construction checks (as tracing does)."""
    for name, value in fields.items():
        ch = eqx.tree_at(lambda c, n=name: getattr(c, n), ch,
                         jnp.broadcast_to(jnp.asarray(value, jnp.float64),
                                          jnp.shape(getattr(ch, name))))
    return ch


def test_the_issue_s_traced_inputs_are_invalid_not_converged():
    assert int(status_of(BASE)) == 0
    cases = [dict(l=-BASE.l), dict(omega=-1.0), dict(r=0.0, h_head=0.3),
             dict(h=0.0 * BASE.h, h_head=0.0)]
    for fields in cases:
        with pytest.raises(ValueError):
            dataclasses.replace(BASE, **fields)  # eager: refused when built
        assert int(status_of(_with(BASE, **fields))) == js.INVALID, fields
    # in a batch, only the broken member is flagged
    stack = jax.tree.map(lambda *x: jnp.stack(x), BASE, _with(BASE, omega=-1.0), BASE)
    assert np.asarray(batch_status(stack)).tolist() == [0, js.INVALID, 0]
    with pytest.raises(Exception, match="invalid"):
        jax.block_until_ready(jax.jit(lambda c: js.steady_state(c, CONFIG).V)(
            _with(BASE, omega=-1.0)))


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(BAD), st.floats(0.1, 10.0))
def test_fuzz_traced_status_equals_the_eager_error(bad, scale):
    name, value = bad
    value = np.asarray(value) * (scale if name not in ("epsilon",) else 1.0)
    with pytest.raises(ValueError, match=name):
        dataclasses.replace(BASE, **{name: value})
    assert int(status_of(_with(BASE, **{name: value}))) == js.INVALID
