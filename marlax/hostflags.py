"""XLA settings for training on the CPU; they must be in place before JAX creates its CPU backend.

``configure()`` is what the ``marlax`` command runs first; library users may call
it themselves before touching JAX. Flags the user already put in ``XLA_FLAGS``
win over both settings:

* one XLA host device per core (``--xla_force_host_platform_device_count``), so
  seeds, or one seed's environments, can be spread over the cores;
* LLVM backend optimisation level 1 (``--xla_backend_optimization_level=1``)
  instead of XLA's default: on the IPPO chunk program it compiled about 1.1 s
  (15-20%) faster on a 2-core Xeon with the same run time within noise (CPU time
  per update 92 vs 93 ms and 90 vs 87 ms in alternating runs); level 0 compiled
  faster still but ran 3x slower;
* YNNPACK for single dots only (``--xla_cpu_experimental_ynn_fusion_type=individual_dot``):
  by default XLA:CPU also hands reductions and elementwise chains to YNNPACK, whose
  kernels are slow on the small trailing axes of batched worlds (a sum over ``x, y``
  of ``[4096, 6, 6, 2]`` pair offsets took 10 ms of a 35 ms step of ``football-v0``),
  so XLA's own fused loops run those (``benchmarks/xla_kernels.py`` times XLA's
  default, no YNNPACK at all and this setting side by side).

``use_compile_cache()`` (also run by the ``marlax`` command) turns on JAX's
persistent compilation cache, so that a run whose programs were compiled before
(the same preset again, a resumed run, a later evaluation) loads them from disk
instead of compiling them again.
"""

from __future__ import annotations

import os

DEVICES_FLAG = "xla_force_host_platform_device_count"
OPT_LEVEL_FLAG = "xla_backend_optimization_level"
LIBRARY_FUSION_FLAG = "xla_cpu_experimental_ynn_fusion_type"
LIBRARY_FUSIONS = "individual_dot"  # the fusion kinds XLA:CPU hands to YNNPACK (module docstring)
CACHE_ENV = "MARLAX_COMPILE_CACHE"
# Programs that compile faster than this are not worth a disk entry (seconds).
CACHE_MIN_COMPILE_S = 0.5
CACHE_MAX_BYTES = 2 * 1024**3


def usable_cores() -> int:
    """Cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def configure(
    devices: int | None = None, opt_level: int | None = 1, library_fusions: str | None = LIBRARY_FUSIONS
) -> str:
    """Add marlax's CPU flags to ``XLA_FLAGS`` (``devices`` default: one per core; None level:
    leave XLA's default; ``library_fusions``: the YNNPACK fusion kinds, comma-separated, ``""``
    none, None XLA's default); returns the resulting flags."""
    flags = os.environ.get("XLA_FLAGS", "").split()
    if not any(DEVICES_FLAG in f for f in flags):
        flags.append(f"--{DEVICES_FLAG}={devices or usable_cores()}")
    if opt_level is not None and not any(OPT_LEVEL_FLAG in f for f in flags):
        flags.append(f"--{OPT_LEVEL_FLAG}={opt_level}")
    if library_fusions is not None and not any(LIBRARY_FUSION_FLAG in f for f in flags):
        flags.append(kernel_flag(library_fusions))
    os.environ["XLA_FLAGS"] = " ".join(flags)
    return os.environ["XLA_FLAGS"]


def kernel_flag(library_fusions: str = LIBRARY_FUSIONS) -> str:
    """The ``XLA_FLAGS`` entry for which fusions XLA:CPU hands to YNNPACK (``""``: none)."""
    return f"--{LIBRARY_FUSION_FLAG}={library_fusions}"


def compile_cache_dir() -> str | None:
    """The folder for compiled programs: ``$MARLAX_COMPILE_CACHE`` (``off``: none), else
    ``$XDG_CACHE_HOME/marlax/xla`` (``~/.cache/marlax/xla``)."""
    chosen = os.environ.get(CACHE_ENV)
    if chosen is not None:
        return None if chosen.strip().lower() in ("", "off", "0", "false", "none") else chosen
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "marlax", "xla")


def use_compile_cache() -> str | None:
    """Turn on JAX's persistent compilation cache in :func:`compile_cache_dir` unless a cache
    folder is already configured (that one wins); returns the folder in use, or None.

    The cache only saves time: a folder that cannot be created leaves it off (with a warning),
    and a cached program is the same executable XLA would build again (its key covers the
    program, the XLA flags and the jax and jaxlib versions).
    """
    import jax

    current = jax.config.jax_compilation_cache_dir
    if current:
        return current
    path = compile_cache_dir()
    if path is None:
        return None
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as err:
        import warnings

        warnings.warn(f"compilation cache off: cannot create {path} ({err})", stacklevel=2)
        return None
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", CACHE_MIN_COMPILE_S)
    jax.config.update("jax_compilation_cache_max_size", CACHE_MAX_BYTES)
    return path
