"""The XLA flags the test process and the processes it starts compile with."""

from marlax.hostflags import DEVICES_FLAG, OPT_LEVEL_FLAG

OPT_LEVEL = f"--{OPT_LEVEL_FLAG}=1"  # the marlax command's level (marlax.hostflags.configure)


def with_devices(count: int) -> str:
    """``XLA_FLAGS`` for a subprocess with ``count`` host devices at the tests' optimisation level."""
    return f"--{DEVICES_FLAG}={count} {OPT_LEVEL}"
