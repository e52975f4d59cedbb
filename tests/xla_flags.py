"""The XLA flags the test process and the processes it starts compile with.

The suite's programs are compile-bound: most run a few hundred environment steps, so compiling
them takes far longer than running them. The tests therefore compile as the runner compiles its
run-once programs (``marlax.experiment.runner.RUN_ONCE_COMPILER_OPTIONS``: LLVM level 0 and the
elemental emitters), with the marlax command's kernel choice (``marlax.hostflags``). Measured on
``tests/networks/test_mast.py`` with a cold cache on 2 cores: 171 s of CPU against 305 s at the
marlax command's level 1. Every process of a test compiles alike, so runs compared across
processes still match bit for bit.
"""

from marlax.experiment.runner import RUN_ONCE_COMPILER_OPTIONS
from marlax.hostflags import DEVICES_FLAG, OPT_LEVEL_FLAG, kernel_flag

_FAST = " ".join(f"--{name}={str(value).lower()}" for name, value in RUN_ONCE_COMPILER_OPTIONS.items())
assert OPT_LEVEL_FLAG in _FAST
COMPILE_FLAGS = f"{_FAST} {kernel_flag()}"  # the run-once programs' options, the marlax kernels


# For the tests whose training runs far longer than it compiles (the learning tests): their chunk
# program compiles as the marlax command compiles it (LLVM level 1, the fusion emitters).
OPTIMISED = "train.xla_options={xla_backend_optimization_level: 1, xla_cpu_use_fusion_emitters: true}"


def with_devices(count: int) -> str:
    """``XLA_FLAGS`` for a subprocess with ``count`` host devices with the tests' compile flags."""
    return f"--{DEVICES_FLAG}={count} {COMPILE_FLAGS}"
