"""Property-based fuzzing of the CLI's parsers and the Python entry points: random strings,
numbers of every magnitude, NaN, inf, complex and wrong types. The only allowed outcomes are
a valid result (finite, or with an honest status) or a ValueError / exit 2 with one line:
never another exception, never a traceback."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import jaxswim as js
from jaxswim import _sweep as sweep
from jaxswim._cli import main

SETTINGS = settings(max_examples=60, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-1e3, max_value=1e3),
    st.integers(min_value=-10**30, max_value=10**30),
    st.complex_numbers(max_magnitude=1e3),
    st.sampled_from([0.0, -0.0, 1e-300, 1e300, -1e-12, 5e-324]))
junk = st.one_of(numbers, st.text(max_size=12), st.none(), st.dictionaries(st.text(max_size=3),
                                                                          st.integers(), max_size=2),
                 st.lists(st.floats(-10, 10), max_size=3))
text_number = st.one_of(numbers.map(str), st.text(max_size=12))


@SETTINGS
@given(omega=junk, alpha=junk, delta=junk, gamma=junk)
def test_python_entry_points(omega, alpha, delta, gamma):
    try:
        sw = js.Swimmer.nondimensional("i", omega, alpha, delta, gamma, 0.3)
        lo = js.leading_order(sw)  # (a list makes a batch: refused with a ValueError)
    except ValueError:
        return
    vals = [float(v) for v in (lo.V, lo.X, lo.P, lo.eta)]
    assert all(math.isfinite(v) for v in vals), vals
    f = float(js.closed_form.speed(omega, alpha, delta, gamma))
    assert math.isfinite(f)


@SETTINGS
@given(omega=junk, alpha=junk, delta=junk)
def test_closed_forms(omega, alpha, delta):
    try:
        v = np.asarray(js.closed_form.speed(omega, alpha, delta))
    except ValueError:
        return
    assert v.dtype == np.float64  # never complex, never float32


@SETTINGS
@given(name=st.sampled_from(["omega", "epsilon", "delta"]), text=text_number,
       need_n=st.booleans(), sample=st.booleans())
def test_range_parser(name, text, need_n, sample):
    try:
        lo, hi, n, log = sweep.parse_range(name, text, need_n=need_n, sample=sample)
    except ValueError as e:
        assert f"--{name}" in str(e)
        return
    assert isinstance(n, int) and n >= 1 and isinstance(log, bool)


@SETTINGS
@given(omega=text_number, alpha=text_number, delta=text_number, gamma=text_number)
def test_cli_leading_order(capsys, omega, alpha, delta, gamma):
    argv = ["leading-order", f"--omega={omega}", f"--alpha={alpha}", f"--delta={delta}",
            f"--gamma={gamma}", "--json"]
    rc = main(argv)
    out, err = capsys.readouterr()
    assert rc in (0, 2), (argv, rc, err)
    if rc == 2:
        assert len(err.strip().splitlines()) == 1 and err.startswith("jaxswim"), err
    else:
        assert "NaN" not in out and "Infinity" not in out


@SETTINGS
@given(items=st.lists(st.text(max_size=15), min_size=1, max_size=3),
       flag=st.sampled_from(["--fix", "--bounds", "--starts", "--seed"]))
def test_cli_optimize_arguments_refused_before_running(capsys, items, flag):
    # a malformed argument is refused at once (exit 2, one line); a well-formed one is not
    # run here: the last --starts 0 makes every such call fail validation before optimising
    argv = ["optimize"] + [f"{flag}={it}" for it in items] + ["--starts", "0"]
    rc = main(argv)
    _, err = capsys.readouterr()
    assert rc == 2 and len(err.strip().splitlines()) == 1, (argv, err)
