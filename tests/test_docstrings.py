"""The public API's docstrings in one style (equinox's, which the API reference renders):
every function and class in ``jaxswim.__all__`` names each of its arguments or fields as
````name```` in a bulleted list under a ``**Arguments:**`` (functions) or ``**Fields:**``
(classes) heading, and every function says what it returns under ``**Returns:**``. The
signature is read from the object itself, so a new argument without its line fails here."""

import inspect
import re

import pytest

import jaxswim as js


def _public():
    for name in js.__all__:
        obj = getattr(js, name)
        if inspect.isfunction(obj) or inspect.isclass(obj):
            yield name, obj


def _parameters(obj):
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):  # an enumeration such as RESULTS
        return []
    return [p.name for p in sig.parameters.values()
            if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD) and p.name != "self"]


@pytest.mark.parametrize("name,obj", list(_public()), ids=[n for n, _ in _public()])
def test_public_docstring_names_every_argument(name, obj):
    doc = inspect.getdoc(obj) or ""
    assert doc.strip(), f"{name} has no docstring"
    params = _parameters(obj)
    heading = "**Fields:**" if inspect.isclass(obj) else "**Arguments:**"
    if params:
        assert heading in doc, f"{name}: no {heading} section"
        section = doc.split(heading, 1)[1]
        # the heading (and an optional note such as "(static)") opens a bulleted list
        assert re.match(r"( \([^)]*\))?\n\n- ", section), f"{name}: {heading} is not a list"
        missing = [p for p in params if f"``{p}``" not in section]
        assert not missing, f"{name}: {heading} does not name {missing}"
    if inspect.isfunction(obj):
        assert "**Returns:**" in doc, f"{name}: no **Returns:** section"
