"""Heavy dependencies imported when first used, not when jaxswim is imported.

``import jaxswim`` should cost little more than ``import jax`` (docs/benchmarks.md,
"Start-up"): diffrax (with optimistix and lineax) and optax are needed only by the
time-domain engines and the optimisers. :func:`module` returns the module if it is already
imported, else a stand-in (the standard library's ``importlib.util.LazyLoader``) that
imports it on first attribute access.
"""

from __future__ import annotations

import importlib.util
import sys


def module(name: str):
    """The module ``name``, imported on first attribute access."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.find_spec(name)
    if spec is None:
        raise ImportError(f"jaxswim needs the package {name!r}: pip install {name}")
    loader = importlib.util.LazyLoader(spec.loader)
    spec.loader = loader
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    loader.exec_module(mod)
    return mod
