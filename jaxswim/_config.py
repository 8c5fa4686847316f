"""Float64 policy: jaxswim always runs in double precision.

Importing :mod:`jaxswim` switches on ``jax_enable_x64``. Because a user could switch it
off again afterwards, every public entry point calls :func:`ensure_x64` at trace time,
which raises instead of silently computing in float32.
"""

import jax

jax.config.update("jax_enable_x64", True)


def ensure_x64() -> None:
    """Raise ``RuntimeError`` if JAX's 64-bit mode has been switched off."""
    if not jax.config.jax_enable_x64:
        raise RuntimeError(
            "jaxswim requires float64: jax_enable_x64 was switched off after importing "
            "jaxswim. Call jax.config.update('jax_enable_x64', True)."
        )
