"""Shared test configuration: float64 everywhere (the tolerances below assume it)."""

import jax

jax.config.update("jax_enable_x64", True)
