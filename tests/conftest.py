"""Test setup: a persistent compilation cache keeps the suite within its time budget."""

import os
import pathlib

import jax

_CACHE = pathlib.Path(
    os.environ.get("MARLAX_TEST_CACHE", pathlib.Path(__file__).parent.parent / ".jax_cache")
)
jax.config.update("jax_compilation_cache_dir", str(_CACHE))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
