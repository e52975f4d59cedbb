"""Which XLA backend programs are built for.

Some lowering tricks in marlax (the weight-gradient product of
:func:`marlax.networks.mlp.dense_dot`, for instance) were measured faster on
XLA:CPU only: they route work onto XLA:CPU's fast kernels, and on other
backends they would at best do nothing and at worst cost an extra copy. Code
that uses such a trick asks :func:`on_cpu` and takes the plain version
elsewhere; both versions give the same values up to float rounding (tested).
"""

from __future__ import annotations

import jax


def on_cpu() -> bool:
    """Whether JAX's default backend is XLA:CPU.

    Read at every call, so at trace time, never at import time: a program
    follows the backend it is compiled for even if that is chosen after
    marlax is imported.
    """
    return jax.default_backend() == "cpu"
