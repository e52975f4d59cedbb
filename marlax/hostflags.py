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
  faster still but ran 3x slower.
"""

from __future__ import annotations

import os

DEVICES_FLAG = "xla_force_host_platform_device_count"
OPT_LEVEL_FLAG = "xla_backend_optimization_level"


def usable_cores() -> int:
    """Cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def configure(devices: int | None = None, opt_level: int | None = 1) -> str:
    """Add marlax's CPU flags to ``XLA_FLAGS`` (``devices`` default: one per core; None level:
    leave XLA's default); returns the resulting flags."""
    flags = os.environ.get("XLA_FLAGS", "").split()
    if not any(DEVICES_FLAG in f for f in flags):
        flags.append(f"--{DEVICES_FLAG}={devices or usable_cores()}")
    if opt_level is not None and not any(OPT_LEVEL_FLAG in f for f in flags):
        flags.append(f"--{OPT_LEVEL_FLAG}={opt_level}")
    os.environ["XLA_FLAGS"] = " ".join(flags)
    return os.environ["XLA_FLAGS"]
