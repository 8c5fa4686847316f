"""Float64 policy: jaxswim always runs in double precision.

Importing :mod:`jaxswim` switches on ``jax_enable_x64``. Because a user could switch it
off again afterwards, every public entry point calls :func:`ensure_x64` at trace time,
which raises instead of silently computing in float32.
"""

import jax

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
    """Raise ``RuntimeError`` if JAX's 64-bit mode has been switched off."""
    if not jax.config.jax_enable_x64:
        raise RuntimeError(
            "jaxswim requires float64: jax_enable_x64 was switched off after importing "
            "jaxswim. Call jax.config.update('jax_enable_x64', True)."
        )


#: Environment variable naming the persistent compilation cache folder of the CLI
#: (``off`` or an empty value disables it).
CACHE_ENV = "JAXSWIM_CACHE_DIR"


def default_cache_dir() -> str | None:
    """The compilation cache folder: ``$JAXSWIM_CACHE_DIR`` if set (``None`` when it is
    ``off`` or empty), else ``$XDG_CACHE_HOME/jaxswim/jax`` (``~/.cache/jaxswim/jax``)."""
    import os

    if CACHE_ENV in os.environ:
        value = os.environ[CACHE_ENV].strip()
        return None if value in ("", "off", "0", "none") else os.path.expanduser(value)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "jaxswim", "jax")


def enable_compilation_cache(path: str | None = None) -> str | None:
    """Switch on JAX's persistent compilation cache, so that a repeated call with the same
    shapes loads its compiled code from disk instead of compiling again (the CLI does this
    on every call; ``jaxswim --no-cache`` or ``JAXSWIM_CACHE_DIR=off`` turns it off).

    **Arguments:** ``path``: the cache folder (created if missing); default
    :func:`default_cache_dir`. **Returns:** the folder used, or ``None`` when disabled or
    the folder cannot be created (then nothing is cached and a warning is printed).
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
    jax.config.update("jax_compilation_cache_dir", path)
    # cache every compilation (the defaults skip those under 1 s, most of a CLI call's)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return path
