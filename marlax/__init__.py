"""marlax: JAX-native cooperative multi-agent reinforcement learning."""

from marlax.envs import make, registered

__version__ = "0.1.0"
__all__ = ["__version__", "make", "registered"]
