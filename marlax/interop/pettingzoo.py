"""marlax worlds as PettingZoo ``ParallelEnv`` s with Gymnasium spaces (needs ``pip install pettingzoo``).

``parallel_env("lbf-v0", size=8)`` builds a registered world and wraps it;
``to_parallel(world)`` wraps a world already built (wrappers such as ``TimeLimit`` or
``AgentId`` included). The result follows PettingZoo's parallel API:

* ``possible_agents``: the world's ``agent_names`` where it has them (JaxMARL worlds),
  else ``agent_0 .. agent_{N-1}``, in the order of the agent axis;
* ``observation_space(agent)``: ``Box(-inf, inf, (obs_size,), float32)`` of the agent's
  true size (``spec.obs_sizes``, no padding); ``action_space(agent)``: ``Discrete(n)``
  of its true number of actions, or ``Box(low, high, (size,), float32)``;
* ``reset(seed=, options=)``: a seed starts a fresh JAX key; without one the key
  continues from the last episode (the first unseeded reset draws a random seed).
  ``options`` are accepted and ignored;
* ``step(actions)``: every live agent's action; returns observations, rewards (floats),
  terminations, truncations and infos keyed by agent. marlax ends episodes for the whole
  team, so at an episode's end every agent is terminated (or truncated) and ``agents``
  empties; ``reset`` starts the next episode. Stepping an ended episode is an error;
* ``infos[agent]``: ``"action_mask"`` (``int8`` of the agent's true action count) where the
  world masks actions (it overrides ``action_mask``, e.g. LBF or SMAX; a world can say
  so with a ``masks_actions`` attribute), and the world's ``info`` entries from each
  step: scalars as floats, per-agent ``[N]`` entries as the agent's value;
* ``state()``: ``global_state`` of the current state (``state_space`` is its Box);
* ``render()``: with ``render_mode="rgb_array"``, an ``[H, W, 3]`` ``uint8`` frame drawn by
  the world's matplotlib renderer (worlds without one offer no render mode).

The wrapper holds no logic of the world: reset and step are the world's own, compiled once
per world (wrappers of the same world object share the programs, kept on the object) with the key split and
everything the host reads (observations, rewards, flags, masks, info) packed into one
float32 vector, fetched with one ``device_get`` per call. The state and the key stay on the
device.
"""

from __future__ import annotations

import contextlib
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from marlax.envs.core import Discrete, MultiAgentEnv
from marlax.errors import MarlaxError

try:
    import gymnasium
    from pettingzoo import ParallelEnv
except ImportError as err:  # pragma: no cover - exercised only without the packages
    raise ImportError(f"marlax.interop.pettingzoo needs pettingzoo: pip install pettingzoo ({err})") from err


def parallel_env(env_id: str, *, render_mode: str | None = None, **options: Any) -> MarlaxParallelEnv:
    """``marlax.make(env_id, **options)`` as a PettingZoo ``ParallelEnv``."""
    from marlax.envs.core import make

    return MarlaxParallelEnv(make(env_id, **options), render_mode=render_mode)


def to_parallel(env: MultiAgentEnv, render_mode: str | None = None) -> MarlaxParallelEnv:
    """A built marlax world (or wrapped world) as a PettingZoo ``ParallelEnv``."""
    return MarlaxParallelEnv(env, render_mode=render_mode)


def masks_actions(env: MultiAgentEnv) -> bool:
    """Whether ``env`` masks actions beyond the padding of heterogeneous action spaces."""
    world = env.unwrapped
    flag = getattr(world, "masks_actions", None)
    if flag is not None:
        return bool(flag)
    return type(world).action_mask is not MultiAgentEnv.action_mask


def renders(env: MultiAgentEnv) -> bool:
    """Whether the world under ``env`` has a matplotlib renderer."""
    return type(env.unwrapped).render is not MultiAgentEnv.render


class _Programs:
    """The compiled reset, step and global state of one world, and the layout of what they pack."""

    def __init__(self, env: MultiAgentEnv):
        spec = env.spec
        self.n, self.d, self.a = spec.num_agents, spec.obs_dim, spec.action_dim
        self.masked = masks_actions(env)
        self.info_keys: list[tuple[str, bool]] = []  # (name, per agent), filled when step is traced

        def host_part(obs: jax.Array, state: Any) -> list[jax.Array]:
            parts = [obs.reshape(-1).astype(jnp.float32)]
            if self.masked:
                parts.append(env.action_mask(state).reshape(-1).astype(jnp.float32))
            return parts

        def reset(key: jax.Array):
            key, sub = jax.random.split(key)
            obs, state = env.reset(sub)
            return key, state, jnp.concatenate(host_part(obs, state))

        def step(key: jax.Array, state: Any, actions: jax.Array):
            key, sub = jax.random.split(key)
            obs, state, reward, terminated, truncated, info = env.step(sub, state, actions)
            flags = jnp.stack([terminated, truncated]).astype(jnp.float32)
            parts = [*host_part(obs, state), reward.astype(jnp.float32).reshape(-1), flags]
            keys = []
            for name in sorted(info):
                value = info[name]
                if value.ndim == 0 or value.shape == (self.n,):
                    keys.append((name, value.ndim == 1))
                    parts.append(value.astype(jnp.float32).reshape(-1))
            self.info_keys = keys
            return key, state, jnp.concatenate(parts)

        self.reset = jax.jit(reset)
        self.step = jax.jit(step)
        self.global_state = jax.jit(env.global_state)


_CACHE_ATTRIBUTE = "_marlax_pettingzoo_programs"


def _programs(env: MultiAgentEnv) -> _Programs:
    """The programs of ``env``, built once per world object (kept on it, so they go with it)."""
    programs = getattr(env, _CACHE_ATTRIBUTE, None)
    if programs is None:
        programs = _Programs(env)
        with contextlib.suppress(AttributeError, TypeError):  # slotted objects: programs per wrapper
            object.__setattr__(env, _CACHE_ATTRIBUTE, programs)
    return programs


class MarlaxParallelEnv(ParallelEnv):
    """A marlax world behind PettingZoo's parallel API (module docstring)."""

    def __init__(self, env: MultiAgentEnv, render_mode: str | None = None):
        spec = env.spec
        self.env = env
        self.spec = spec
        self.metadata = {
            "name": spec.name,
            "render_modes": ["rgb_array"] if renders(env) else [],
            "is_parallelizable": True,
        }
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            allowed = ", ".join(self.metadata["render_modes"]) or "none: the world has no renderer"
            raise MarlaxError(
                f"render_mode {render_mode!r} is not offered by {spec.name}; allowed: {allowed}"
            )
        self.render_mode = render_mode
        names = getattr(env.unwrapped, "agent_names", None)
        if names is None or len(names) != spec.num_agents:
            names = [f"agent_{i}" for i in range(spec.num_agents)]
        self.possible_agents = list(names)
        self.agents: list[str] = []
        self.observation_spaces = {
            a: gymnasium.spaces.Box(-np.inf, np.inf, (size,), np.float32)
            for a, size in zip(self.possible_agents, spec.obs_sizes, strict=True)
        }
        self.action_spaces = {
            a: (
                gymnasium.spaces.Discrete(space.n)
                if isinstance(space, Discrete)
                else gymnasium.spaces.Box(space.low, space.high, tuple(space.shape), np.float32)
            )
            for a, space in zip(self.possible_agents, spec.action_spaces, strict=True)
        }
        self.state_space = gymnasium.spaces.Box(-np.inf, np.inf, (spec.state_dim,), np.float32)
        self._programs = _programs(env)
        self._sizes = spec.action_sizes
        self._discrete = spec.discrete
        self._key: jax.Array | None = None
        self._state: Any = None
        self._figure: Any = None

    def observation_space(self, agent: str) -> gymnasium.spaces.Space:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> gymnasium.spaces.Space:
        return self.action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._key = jax.random.PRNGKey(int(seed) % 2**32)
        elif self._key is None:
            self._key = jax.random.PRNGKey(int(np.random.SeedSequence().entropy) % (2**31))
        self._key, self._state, packed = self._programs.reset(self._key)
        flat = np.array(jax.device_get(packed))
        self.agents = list(self.possible_agents)
        obs, masks, _ = self._unpack_obs(flat)
        return obs, self._infos(masks, flat, None)

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise MarlaxError(f"{self.spec.name}: the episode has ended (or not begun); call reset()")
        try:
            if self._discrete:
                batch = np.fromiter((actions[a] for a in self.possible_agents), np.int32, len(self._sizes))
            else:
                batch = np.zeros((len(self._sizes), self._programs.a), np.float32)
                for i, a in enumerate(self.possible_agents):
                    batch[i, : self._sizes[i]] = np.asarray(actions[a], np.float32).reshape(-1)
        except KeyError as err:
            raise MarlaxError(f"{self.spec.name}: no action for live agent {err.args[0]!r}") from None
        self._key, self._state, packed = self._programs.step(self._key, self._state, batch)
        flat = np.array(jax.device_get(packed))
        obs, masks, offset = self._unpack_obs(flat)
        n = len(self.possible_agents)
        rewards = dict(zip(self.possible_agents, flat[offset : offset + n].tolist(), strict=True))
        terminated, truncated = bool(flat[offset + n]), bool(flat[offset + n + 1])
        terminations = dict.fromkeys(self.possible_agents, terminated)
        truncations = dict.fromkeys(self.possible_agents, truncated)
        infos = self._infos(masks, flat, offset + n + 2)
        if terminated or truncated:
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def _unpack_obs(self, flat: np.ndarray):
        p = self._programs
        obs_block = flat[: p.n * p.d].reshape(p.n, p.d)
        obs = {
            a: obs_block[i, :size]
            for i, (a, size) in enumerate(zip(self.possible_agents, self.spec.obs_sizes, strict=True))
        }
        offset = p.n * p.d
        masks = None
        if p.masked:
            masks = flat[offset : offset + p.n * p.a].reshape(p.n, p.a).astype(np.int8)
            offset += p.n * p.a
        return obs, masks, offset

    def _infos(self, masks: np.ndarray | None, flat: np.ndarray, offset: int | None):
        infos: dict[str, dict[str, Any]] = {a: {} for a in self.possible_agents}
        if masks is not None:
            for i, a in enumerate(self.possible_agents):
                infos[a]["action_mask"] = masks[i, : self._sizes[i]]
        if offset is None:
            return infos
        n = len(self.possible_agents)
        for name, per_agent in self._programs.info_keys:
            if per_agent:
                for i, a in enumerate(self.possible_agents):
                    infos[a][name] = float(flat[offset + i])
                offset += n
            else:
                value = float(flat[offset])
                for a in self.possible_agents:
                    infos[a][name] = value
                offset += 1
        return infos

    def state(self) -> np.ndarray:
        if self._state is None:
            raise MarlaxError(f"{self.spec.name}: call reset() before state()")
        return np.asarray(self._programs.global_state(self._state))

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gymnasium.logger.warn(
                "render() without a render_mode; build the env with render_mode='rgb_array'"
            )
            return None
        if self._state is None:
            raise MarlaxError(f"{self.spec.name}: call reset() before render()")
        if self._figure is None:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            self._figure = Figure(figsize=(4, 4), dpi=80)
            FigureCanvasAgg(self._figure)
            self._figure.add_subplot(1, 1, 1)
        figure = self._figure
        axes = figure.axes[0]
        axes.clear()
        self.env.render(self._state, axes)
        figure.canvas.draw()
        return np.asarray(figure.canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        self._figure = None
