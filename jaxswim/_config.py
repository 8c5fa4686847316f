"""Process-wide settings, applied once on import: float64 and the LAPACK thread guard.

Importing :mod:`jaxswim` switches on ``jax_enable_x64``. Because a user could switch it
off again afterwards, every public entry point calls :func:`ensure_x64` at trace time,
which raises instead of silently computing in float32.

jaxlib 0.10.0 to 0.11.0 split every batched LAPACK call (LU, Cholesky, triangular solves)
over XLA's intra-op thread pool and block the calling pool thread until the pieces finish;
two such calls running at once on a 2-thread pool wait for each other for ever
(docs/theory/steady-state.md, "A stall in jaxlib's CPU LAPACK kernels"). ``pyproject.toml``
excludes those releases; if one is installed anyway, :func:`_guard_lapack_threads` sizes the
intra-op pool to one thread (``PJRT_NPROC=1``, read by XLA when the CPU backend starts), with
which the kernels run their batch in the calling thread and cannot deadlock.
"""

import os
import re
import warnings

#: jaxlib releases whose CPU LAPACK kernels can deadlock (inclusive range).
BAD_JAXLIB = ((0, 10, 0), (0, 11, 0))


def _guard_lapack_threads() -> bool:
    """Set ``PJRT_NPROC=1`` when the installed jaxlib is in :data:`BAD_JAXLIB` and the user
    has not sized XLA's CPU pool (``PJRT_NPROC`` / ``NPROC``). Returns whether it did."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        v = tuple(int(p) for p in re.findall(r"\d+", version("jaxlib"))[:3])
    except (PackageNotFoundError, ValueError):
        return False
    if not BAD_JAXLIB[0] <= v <= BAD_JAXLIB[1] or {"PJRT_NPROC", "NPROC"} & set(os.environ):
        return False
    os.environ["PJRT_NPROC"] = "1"
    import sys

    xb = sys.modules.get("jax._src.xla_bridge")
    if xb is not None and getattr(xb, "_backends", None):
        warnings.warn("jaxswim: JAX's CPU backend started before jaxswim was imported, with a "
                      "jaxlib whose LAPACK kernels can deadlock; import jaxswim first or "
                      "install a jaxlib outside 0.10.0-0.11.0", RuntimeWarning, stacklevel=3)
    return True


_guard_lapack_threads()
# XLA's C++ log prints a warning for every executable loaded from the persistent compilation
# cache ("Assume version compatibility. PjRt-IFRT does not track XLA executable versions")
# and, on x86-64 hosts with AVX-512, pages of errors ("Target machine feature
# +prefer-no-gather is not supported on the host machine": XLA takes its tuning flags for
# ISA features, jax-ml/jax#38445): noise to a user. Level 3 keeps only fatal messages; a
# real mismatch of machines cannot come from jaxswim's cache, whose compiled code is kept
# per host CPU (:func:`host_key`). Read once, when jaxlib loads; a user's setting wins.
os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)


def x64_only(fn):
    """Decorator: the function refuses to run (``RuntimeError``) when float64 is off."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        ensure_x64()
        return fn(*args, **kwargs)
    return wrapper


def ensure_x64() -> None:
    """Raise ``RuntimeError`` if JAX's 64-bit mode has been switched off.

    Every public entry point calls it (at trace time), so that a user who switched
    ``jax_enable_x64`` off after importing jaxswim gets an error instead of float32 results.

    **Returns:** ``None`` (it only checks).
    """
    if not jax.config.jax_enable_x64:
        raise RuntimeError(
            "jaxswim requires float64: jax_enable_x64 was switched off after importing "
            "jaxswim. Call jax.config.update('jax_enable_x64', True)."
        )


#: The values of ``$JAXSWIM_CACHE_DIR`` and ``$JAXSWIM_PROGRAMS`` that switch them off.
OFF = ("", "off", "0", "none")

#: Environment variable naming the persistent compilation cache folder of the CLI
#: (``off`` or an empty value disables it).
CACHE_ENV = "JAXSWIM_CACHE_DIR"


def default_cache_dir() -> str | None:
    """The compilation cache folder: ``$JAXSWIM_CACHE_DIR`` if set (``None`` when it is
    ``off`` or empty), else ``$XDG_CACHE_HOME/jaxswim/jax`` (``~/.cache/jaxswim/jax``)."""
    import os

    if CACHE_ENV in os.environ:
        value = os.environ[CACHE_ENV].strip()
        return None if value.lower() in OFF else os.path.expanduser(value)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "jaxswim", "jax")


def host_key() -> str:
    """A short name of this host's CPU (its model and instruction-set flags, hashed): the
    compiled code of the persistent cache is kept in a folder of that name, so code
    compiled for one CPU is never loaded on another (a shared home folder on a cluster)."""
    import hashlib
    import platform

    info = platform.machine() + platform.processor()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith(("model name", "flags", "Features", "CPU part")):
                    info += line
                if line.strip() == "":  # the first processor is enough
                    break
    except OSError:
        pass
    return "xla-" + hashlib.sha256(info.encode()).hexdigest()[:12]


#: Environment variable that switches the stored traced programs off (:data:`OFF`).
PROGRAMS_ENV = "JAXSWIM_PROGRAMS"


def enable_compilation_cache(path: str | None = None, programs: bool | None = None
                             ) -> str | None:
    """Switch on JAX's persistent compilation cache, so that a repeated call with the same
    shapes loads its compiled code from disk instead of compiling again, and keep the
    traced programs of jaxswim's entry points there too, so that it skips tracing as well
    (:mod:`jaxswim._programs`; docs/benchmarks.md, "Start-up"). The CLI does this on every
    call; ``jaxswim --no-cache`` or ``JAXSWIM_CACHE_DIR=off`` turns both off.

    **Arguments:**

    - ``path``: the cache folder (created if missing); default :func:`default_cache_dir`.
    - ``programs``: store the traced programs too (default ``None``: yes, unless
      ``$JAXSWIM_PROGRAMS`` is one of :data:`OFF`).

    **Returns:** the folder used, or ``None`` when disabled or the folder cannot be created
    (then nothing is cached and a warning is printed). The compiled code goes in its
    subfolder :func:`host_key` (one per host CPU), the traced programs in ``programs/``.
    """
    import os
    import sys

    path = default_cache_dir() if path is None else os.path.expanduser(str(path))
    if path is None:
        return None
    try:
        os.makedirs(path, exist_ok=True)
        if not os.access(path, os.W_OK):
            raise PermissionError(f"{path} is not writable")
    except OSError as e:
        print(f"jaxswim: warning: compilation cache disabled ({e})", file=sys.stderr)
        return None
    compiled = os.path.join(path, host_key())  # compiled code: per host CPU
    try:
        os.makedirs(compiled, exist_ok=True)
    except OSError as e:
        print(f"jaxswim: warning: compilation cache disabled ({e})", file=sys.stderr)
        return None
    jax.config.update("jax_compilation_cache_dir", compiled)
    # cache every compilation (the defaults skip those under 1 s, most of a CLI call's)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    from . import _programs

    if programs is None:
        programs = os.environ.get(PROGRAMS_ENV, "on").strip().lower() not in OFF
    _programs.set_directory(path if programs else None)  # the traced programs (jax.export)
    return path
