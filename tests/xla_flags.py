"""The XLA flags the test process and the processes it starts compile with: the marlax command's
LLVM level and kernel choice (``marlax.hostflags.configure``)."""

from marlax.hostflags import DEVICES_FLAG, OPT_LEVEL_FLAG, kernel_flag

COMPILE_FLAGS = f"--{OPT_LEVEL_FLAG}=1 {kernel_flag()}"  # the marlax command's level and kernels


def with_devices(count: int) -> str:
    """``XLA_FLAGS`` for a subprocess with ``count`` host devices with the tests' compile flags."""
    return f"--{DEVICES_FLAG}={count} {COMPILE_FLAGS}"
