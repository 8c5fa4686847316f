"""Traced programs kept on disk, so that a repeated call skips tracing as well as compiling.

JAX's persistent compilation cache stores compiled code, but every new process still traces
and lowers the Python function before it can look the code up: for the optimiser of
``jaxswim optimize`` that is most of a call (docs/benchmarks.md, "Start-up"). A
:class:`Stored` function keeps, next to the compilation cache, the *lowered* program
(``jax.export``: StableHLO with its input and output structure) of each signature it has
been called with; a later process loads it, and the compilation cache then supplies the
compiled code.

A stored program is found by a key of everything that decides what the trace would give:

- the program's name and the caller's options (``key``: e.g. the objective and the model
  family of an optimiser, whose closures the trace depends on);
- the input structure: the tree, every array's shape, dtype and weak type, and the value of
  every non-array leaf;
- a fingerprint of the installed code: the text of every jaxswim source file, the jax and
  jaxlib versions and the backend, so that a changed source file or a new release never
  loads a stale program.

Storing is off unless :func:`jaxswim.enable_compilation_cache` has named a folder (the CLI
does; ``jaxswim --no-cache`` or ``JAXSWIM_CACHE_DIR=off`` switches both off). Inside a trace
(a caller's ``jit``, ``grad`` or ``vmap``) a :class:`Stored` function is just the function:
exported programs are not differentiable here, and the enclosing trace needs the function's
own. A program that cannot be exported or loaded (a host callback, an unreadable file) falls
back to ``jax.jit`` silently: storing only ever saves time.
"""

from __future__ import annotations

import functools
import hashlib
import os
import pickle
import sys

import equinox as eqx
import jax
import numpy as np

#: Subfolder of the compilation cache that holds the stored programs.
SUBDIR = "programs"

_state = {"dir": None}


def set_directory(path: str | None) -> None:
    """Store programs under ``path/programs`` (``None``: store nothing)."""
    _state["dir"] = None if path is None else os.path.join(path, SUBDIR)


def directory() -> str | None:
    """The folder stored programs go to, or ``None`` when storing is off."""
    return _state["dir"]


def source_digest(root: str) -> str:
    """SHA-256 of the names and text of every ``.py`` file under ``root``."""
    h = hashlib.sha256()
    for folder, dirs, files in sorted(os.walk(root)):
        dirs.sort()
        for name in sorted(files):
            if name.endswith(".py"):
                path = os.path.join(folder, name)
                h.update(os.path.relpath(path, root).encode())
                with open(path, "rb") as f:
                    h.update(f.read())
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def fingerprint() -> str:
    """A digest of the installed jaxswim sources, jax, jaxlib and the default backend."""
    import jaxlib

    h = hashlib.sha256(source_digest(os.path.dirname(os.path.abspath(__file__))).encode())
    h.update(f"jax {jax.__version__} jaxlib {jaxlib.__version__}".encode())
    h.update(f" backend {jax.default_backend()} x64 {jax.config.jax_enable_x64}".encode())
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def _prepare_lapack() -> None:
    """Initialise jaxlib's CPU LAPACK kernels before a loaded program runs.

    jaxlib binds its LAPACK kernels to scipy's routines when a linear-algebra operation is
    first *lowered*; a deserialised program lowers none, and its first LU or eigensolve then
    jumps through an unset pointer (a segmentation fault, jax 0.9: docs/benchmarks.md,
    "Start-up"). Lowering one small solve does the binding, as any traced program would."""
    try:  # what the lowering rules call (jaxlib 0.4.3x to 0.9)
        from jaxlib import lapack

        lapack.prepare_lapack_call("getrf_ffi", np.float64)
    except Exception:  # another jaxlib: lower a solve, which calls it whatever it is named
        import jax.numpy as jnp

        jax.jit(jnp.linalg.solve).lower(jnp.eye(1), jnp.ones(1))


def _aval(x):
    """``(shape, dtype, weak_type)`` of an input as ``jax.jit`` sees it (a Python number is
    weakly typed)."""
    a = jax.typeof(x) if hasattr(jax, "typeof") else jax.core.get_aval(x)
    return tuple(a.shape), np.dtype(a.dtype), bool(getattr(a, "weak_type", False))


def _is_tracer(x) -> bool:
    return isinstance(x, jax.core.Tracer)


class _Entry:
    """One loaded program, called with the input leaves; it rebuilds the output's tree."""

    def __init__(self, blob, template, out_static):
        # the output's tree is rebuilt here from a template (its arrays numbered): a
        # pickled tree definition of a custom node is not safe to reuse in another process
        _prepare_lapack()
        self.exported = jax.export.deserialize(blob)
        self.out_tree = jax.tree.structure(template)
        self.out_static = out_static
        self.call = jax.jit(self.exported.call)

    def __call__(self, leaves):
        out = self.call(*leaves)
        return eqx.combine(jax.tree.unflatten(self.out_tree, out), self.out_static)


class Stored:
    """``fun`` under ``jax.jit``, whose lowered program is kept on disk per input signature
    (see the module's docstring). Arrays are traced; other leaves are static, as under
    ``equinox.filter_jit``, except Python numbers with ``scalars="traced"``.

    **Arguments:** ``fun``: a pure function of pytrees of arrays; ``name``: a label for the
    files; ``key``: a string of the options the trace depends on beyond the arguments
    (``None``: the function is never stored, e.g. a user's callable objective);
    ``scalars``: ``"static"`` (the default, as ``equinox.filter_jit``: a Python number is
    part of the program) or ``"traced"`` (as ``jax.jit``: a Python number is a weakly typed
    input, so a new value needs no new program, e.g. an iteration count).
    """

    def __init__(self, fun, name: str, key: str | None = "", scalars: str = "static"):
        if scalars not in ("static", "traced"):
            raise ValueError(f"scalars must be 'static' or 'traced'; got scalars={scalars!r}")
        self.fun, self.name, self.key = fun, name, key
        self.traced_scalars = scalars == "traced"
        self.jitted = jax.jit(fun) if self.traced_scalars else eqx.filter_jit(fun)
        self._memory = {}
        functools.update_wrapper(self, fun)

    def _dynamic(self, x) -> bool:
        return eqx.is_array(x) or (self.traced_scalars and isinstance(x, (bool, int, float))
                                   and not isinstance(x, np.generic))

    def __call__(self, *args, **kwargs):
        folder = directory()
        if folder is None or self.key is None:
            return self.jitted(*args, **kwargs)
        dyn, static = eqx.partition((args, kwargs), self._dynamic)
        leaves, tree = jax.tree.flatten(dyn)
        if any(_is_tracer(x) for x in leaves):
            return self.jitted(*args, **kwargs)
        digest = self._digest(leaves, tree, static)
        entry = None if digest is None else self._memory.get(digest)
        if entry is None and digest is not None:
            path = os.path.join(folder, f"{self.name}-{digest[:32]}.bin")
            entry = self._load(path)
            if entry is None:
                entry = self._export(path, leaves, tree, static)
            self._memory[digest] = entry
        if not entry:  # not storable: the function under jit
            return self.jitted(*args, **kwargs)
        return entry(leaves)

    # -- internals
    def _digest(self, leaves, tree, static):
        avals = tuple(_aval(x) for x in leaves)
        with np.printoptions(threshold=sys.maxsize):  # an array in a static field: whole
            text = repr((self.name, self.key, str(tree), static, avals, fingerprint()))
        if " at 0x" in text:  # an object known only by its address: no stable key
            return None
        return hashlib.sha256(text.encode()).hexdigest()

    def _load(self, path):
        """The stored program; ``False`` where a marker says it cannot be stored; ``None``
        where nothing usable is there (missing, partial or unreadable: trace afresh)."""
        if os.path.exists(path + ".none"):
            return False
        try:
            with open(path, "rb") as f:
                return _Entry(*pickle.load(f))
        except Exception:
            return None

    def _export(self, path, leaves, tree, static):
        box = {}

        def flat(*xs):
            a, kw = eqx.combine(jax.tree.unflatten(tree, xs), static)
            out = self.fun(*a, **kw)
            out_dyn, box["static"] = eqx.partition(out, eqx.is_array)
            out_leaves, box["tree"] = jax.tree.flatten(out_dyn)
            return out_leaves

        flat.__name__ = flat.__qualname__ = self.name.replace("-", "_")  # for JAX's logs
        specs = [jax.ShapeDtypeStruct(a[0], a[1], weak_type=a[2]) for a in map(_aval, leaves)]
        try:
            blob = jax.export.export(jax.jit(flat))(*specs).serialize()
            template = jax.tree.unflatten(box["tree"], range(box["tree"].num_leaves))
            payload = pickle.dumps((blob, template, box["static"]))
            # the program as a later process will load it (serialisation keeps no weak
            # types on the outputs): this process computes with the same one
            entry = _Entry(*pickle.loads(payload))
        except Exception:  # not exportable (e.g. a host callback) or not picklable
            entry, payload, path = False, b"", path + ".none"  # later processes: jit at once
        try:
            os.makedirs(os.path.dirname(path), exist_ok=True)
            tmp = f"{path}.{os.getpid()}.tmp"
            with open(tmp, "wb") as f:
                f.write(payload)
            os.replace(tmp, path)  # atomic: a concurrent reader sees all of it or nothing
        except OSError:
            pass
        return entry


def stored(name: str, key: str | None = ""):
    """Decorator form of :class:`Stored`."""
    return lambda fun: Stored(fun, name, key)
