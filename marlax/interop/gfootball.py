"""The real Google Research Football (``gfootball`` 2.10.2) behind ``football-v0``'s contract.

GRF is a C++ game engine played on the host, a few hundred steps a second per process, so it
is not a JAX world: :class:`GRFBatch` steps ``B`` GRF environments in worker processes (one
engine each, stepped in parallel) and speaks marlax's shapes: ``simple115v2`` observations
``[B, N, 115]``, action masks ``[B, N, 19]`` (every action of GRF's default set is always
valid), rewards ``[B, N]`` and episode ends ``[B]``. :func:`state_from_raw` turns GRF's raw
observation into a :class:`~marlax.envs.football.types.FootballState`, so marlax's world
observes what GRF observed and networks that read entities (MAST, the graph networks) get them;
:meth:`GRFBatch.get_state` and :meth:`GRFBatch.set_state` pass GRF's own snapshots (pickled
engine states), so a recorded GRF state can start an episode as marlax's ``start_from`` does.
``marlax eval RUN --in-reference`` plays a ``football-v0`` policy here through
:mod:`marlax.interop.reference_eval`.

Options map one to one: ``scenario`` is GRF's ``env_name``, ``controlled`` its
``number_of_left_players_agent_controls`` (0: the outfield players) and ``rewards`` its reward
string (``scoring`` or ``scoring,checkpoints``). The difficulties and the episode limit come from
GRF's scenario file, as marlax's defaults do; marlax's own scenarios
(``academy_5_vs_2_with_keeper``, ``academy_2_vs_3_with_keeper``) and the shaping options have no
counterpart in GRF and are one-line errors.

Each worker is a fresh interpreter running this module (``python -m marlax.interop.gfootball``)
on one end of a socket pair: the engine holds global state that a forked copy of a process that
already ran one would share, and unlike ``multiprocessing``'s ``spawn`` it does not import the
caller's main script again. A worker imports gfootball and NumPy, not JAX. Its
environment uses GRF's ``v2`` action set: the default set's 19 actions with ``football-v0``'s
ids, and one more, ``builtin_ai`` (:data:`BUILTIN_AI`), which lets GRF's own AI play the player.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import subprocess
import sys
from collections.abc import Sequence
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

from marlax.errors import MarlaxError

NOT_IN_GRF = ("academy_5_vs_2_with_keeper", "academy_2_vs_3_with_keeper")
"""marlax's own scenarios (the BMRL paper's, which GRF does not ship)."""

BUILTIN_AI = 19
"""GRF's ``action_builtin_ai`` in its ``v2`` action set: the engine's AI plays the player this step."""

REPLY_TIMEOUT_S = 120.0
"""Longest wait for a worker's answer (an engine's first reset loads its assets: about a second)."""


def grf_kwargs(scenario: str, controlled: int, rewards: str, seed: int) -> dict[str, Any]:
    """``gfootball.env.create_environment`` arguments for a ``football-v0`` world's options."""
    if scenario in NOT_IN_GRF:
        raise MarlaxError(
            f"football: {scenario} is marlax's own scenario (the BMRL paper's), GRF has no such level; "
            f"the real GRF plays every other scenario"
        )
    return {
        "env_name": scenario,
        "representation": "simple115v2",
        "rewards": rewards,
        "number_of_left_players_agent_controls": int(controlled),
        "other_config_options": {"action_set": "v2", "game_engine_random_seed": int(seed)},
    }


def _as_rows(x: Any, n: int) -> np.ndarray:
    """GRF gives one agent's observation as ``[115]`` and K agents' as ``[K, 115]``."""
    return np.asarray(x, np.float32).reshape(n, -1)


def _worker(conn: Any, kwargs: dict[str, Any], agents: int) -> None:
    """One GRF environment, answering ``(command, argument)`` messages on ``conn``."""
    import gfootball.env as football_env

    env = football_env.create_environment(**kwargs)
    core = env.unwrapped
    while True:
        command, arg = conn.recv()
        try:
            if command == "reset":
                core._config["game_engine_random_seed"] = int(arg)
                obs = env.reset()
                conn.send(("ok", (_as_rows(obs, agents), core.observation())))
            elif command == "step":
                obs, reward, done, info = env.step(list(np.asarray(arg).reshape(-1)))
                rewards = np.asarray(reward, np.float32).reshape(agents)
                conn.send(("ok", (_as_rows(obs, agents), rewards, bool(done), core.observation())))
            elif command == "get_state":
                conn.send(("ok", core.get_state()))
            elif command == "set_state":
                core.set_state(arg)
                raw = core.observation()
                conn.send(("ok", (_as_rows(_simple115(env, raw), agents), raw)))
            elif command == "close":
                env.close()
                conn.send(("ok", None))
                return
            else:
                conn.send(("error", f"unknown command {command!r}"))
        except Exception as exc:  # the parent raises it as a one-line error
            conn.send(("error", f"{type(exc).__name__}: {exc}"))


def _simple115(env: Any, raw: list[dict[str, Any]]) -> np.ndarray:
    """``simple115v2`` of raw observations through the environment's own representation wrapper."""
    wrapper = env
    while wrapper is not None and type(wrapper).__name__ != "Simple115StateWrapper":
        wrapper = getattr(wrapper, "env", None)
    if wrapper is None:
        raise MarlaxError("gfootball: the environment has no simple115v2 wrapper")
    return np.asarray(wrapper.observation(raw), np.float32)


class GRFBatch:
    """``size`` GRF environments in worker processes, stepped in parallel.

    Args:
        scenario: GRF's scenario name (``env_name``).
        controlled: left players the agents control (0: the scenario's outfield players).
        rewards: ``scoring`` or ``scoring,checkpoints``.
        size: environments (worker processes).
        seed: the workers' engines are created with seeds ``seed``, ``seed + 1``, ...
    """

    def __init__(self, scenario: str, controlled: int, rewards: str, size: int, seed: int = 0):
        from marlax.envs.football import scenarios

        built = scenarios.build_teams(scenarios.get(scenario), controlled, 0.0, 0.0)
        self.agents = len(built.controlled)
        self.size = size
        self._conns: list[Connection] = []
        self._procs: list[subprocess.Popen] = []
        env = {**os.environ, "PYTHONWARNINGS": "ignore"}  # gym 0.25's deprecation notices
        for b in range(size):
            parent, child = mp.Pipe()
            kwargs = grf_kwargs(scenario, self.agents, rewards, seed + b)
            args = [sys.executable, "-m", __name__, str(child.fileno()), json.dumps(kwargs), str(self.agents)]
            proc = subprocess.Popen(
                args,
                pass_fds=(child.fileno(),),
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
            child.close()
            self._conns.append(parent)
            self._procs.append(proc)
        self.raw: list[list[dict[str, Any]]] = [[] for _ in range(size)]
        """Each environment's last raw observations, one dictionary per agent (GRF's ``raw``)."""

    def _ask(self, indices: Sequence[int], command: str, args: Sequence[Any]) -> list[Any]:
        """Send ``command`` to the workers ``indices`` (all before any answer), then collect."""
        for b, arg in zip(indices, args, strict=True):
            self._conns[b].send((command, arg))
        out = []
        for b in indices:
            if not self._conns[b].poll(REPLY_TIMEOUT_S):
                raise MarlaxError(
                    f"gfootball: worker {b} gave no answer to {command!r} in {REPLY_TIMEOUT_S:.0f} s"
                )
            status, value = self._conns[b].recv()
            if status != "ok":
                raise MarlaxError(f"gfootball: worker {b} failed on {command!r}: {value}")
            out.append(value)
        return out

    def reset(self, seeds: Sequence[int]) -> np.ndarray:
        """New episodes, each engine seeded with its ``seeds`` entry: ``simple115v2`` ``[B, N, 115]``."""
        replies = self._ask(range(self.size), "reset", list(seeds))
        self.raw = [raw for _, raw in replies]
        return np.stack([obs for obs, _ in replies])

    def reset_one(self, index: int, seed: int) -> np.ndarray:
        """A new episode in environment ``index`` alone (an auto-reset): its ``simple115v2`` ``[N, 115]``."""
        obs, raw = self._ask([index], "reset", [seed])[0]
        self.raw[index] = raw
        return obs

    def step(
        self, actions: np.ndarray, alive: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Step the environments with ``actions [B, N]`` (GRF action ids); those not ``alive [B]``
        are left as they are. Returns ``(obs [B, N, 115], rewards [B, N], done [B])``, zeros for
        the environments not stepped."""
        alive = np.ones(self.size, bool) if alive is None else np.asarray(alive, bool)
        stepped = [int(b) for b in np.flatnonzero(alive)]
        obs = np.zeros((self.size, self.agents, 115), np.float32)
        rewards = np.zeros((self.size, self.agents), np.float32)
        done = np.zeros(self.size, bool)
        replies = self._ask(stepped, "step", [np.asarray(actions[b], np.int64) for b in stepped])
        for b, (o, r, d, raw) in zip(stepped, replies, strict=True):
            obs[b], rewards[b], done[b], self.raw[b] = o, r, d, raw
        return obs, rewards, done

    def get_state(self, index: int) -> bytes:
        """GRF's snapshot of environment ``index`` (its pickled engine state)."""
        return self._ask([index], "get_state", [None])[0]

    def set_state(self, index: int, state: bytes) -> np.ndarray:
        """Put environment ``index`` into a snapshot of :meth:`get_state`; returns its
        ``simple115v2`` ``[N, 115]``."""
        obs, raw = self._ask([index], "set_state", [state])[0]
        self.raw[index] = raw
        return obs

    def close(self) -> None:
        for conn, proc in zip(self._conns, self._procs, strict=True):
            try:
                conn.send(("close", None))
                conn.poll(10.0)
            except (BrokenPipeError, OSError):
                pass
            try:
                proc.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            conn.close()
        self._conns, self._procs = [], []

    def __enter__(self) -> GRFBatch:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def sticky_moves(sticky: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(direction, sprint, dribble)`` ``[...]`` of GRF's sticky actions ``[..., 10]`` (its 8
    directions, sprint, dribble): the direction as ``football-v0``'s action id 1..8, 0 for none."""
    sticky = np.asarray(sticky)
    moving = sticky[..., :8].any(axis=-1)
    direction = np.where(moving, sticky[..., :8].argmax(axis=-1) + 1, 0)
    return direction, sticky[..., 8].astype(bool), sticky[..., 9].astype(bool)


def state_from_raw(agents_raw: Sequence[dict[str, Any]], teams: Any, limit: int) -> Any:
    """A :class:`~marlax.envs.football.types.FootballState` of GRF's raw observations (one
    dictionary per agent, the left team's view) for a world with ``teams`` and episode ``limit``.

    Positions, directions, the ball, its owner, the game mode, the score and the step count are
    GRF's, and each agent's active player gets its sticky direction, sprint and dribble; what GRF
    does not observe (the other players' sticky actions, stuns, kick cooldowns, the pass in
    flight) starts at rest, as after a reset.
    """
    import jax.numpy as jnp

    from marlax.envs.football import constants as C
    from marlax.envs.football.types import FootballState

    raw = agents_raw[0]
    left, right = np.asarray(raw["left_team"], np.float32), np.asarray(raw["right_team"], np.float32)
    if (len(left), len(right)) != (teams.num_left, teams.num_right):
        raise MarlaxError(
            f"gfootball: the raw observation has {len(left)} left and {len(right)} right players; the "
            f"world has {teams.num_left} and {teams.num_right}"
        )
    pos = np.concatenate([left, right])
    vel = np.concatenate(
        [
            np.asarray(raw["left_team_direction"], np.float32),
            np.asarray(raw["right_team_direction"], np.float32),
        ]
    )
    owner_team, owner_player = int(raw["ball_owned_team"]), int(raw["ball_owned_player"])
    owner = -1 if owner_team < 0 else owner_player + (teams.num_left if owner_team == 1 else 0)
    p, n = teams.num_players, len(teams.controlled)
    # GRF's ball height is its centre's, in metres; marlax's is above the grass, in pitch units
    # (kept exact, even a little below the grass, so marlax's observation of it is GRF's).
    ball = np.asarray(raw["ball"], np.float64)
    ball_vel = np.asarray(raw["ball_direction"], np.float64)
    ball[2] = (ball[2] - C.BALL_REST_Z) / C.HEIGHT_METRES
    ball_vel[2] = ball_vel[2] / C.HEIGHT_METRES
    sticky = np.zeros((p, 10), np.uint8)  # GRF shows the sticky actions of the active player only
    for view in agents_raw:
        sticky[int(view["active"])] = np.asarray(view["sticky_actions"], np.uint8)[:10]
    direction, sprint, dribble = sticky_moves(sticky)
    return FootballState(
        step=jnp.asarray(limit + 1 - int(raw["steps_left"]), jnp.int32),  # GRF: limit + 1 left at a reset
        pos=jnp.asarray(pos),
        vel=jnp.asarray(vel),
        direction=jnp.asarray(direction, jnp.int32),
        sprint=jnp.asarray(sprint),
        dribble=jnp.asarray(dribble),
        stun=jnp.zeros((p,), jnp.int32),
        cooldown=jnp.zeros((p,), jnp.int32),
        ball_pos=jnp.asarray(ball, jnp.float32),
        ball_vel=jnp.asarray(ball_vel, jnp.float32),
        owner=jnp.asarray(owner, jnp.int32),
        last_touch=jnp.asarray(owner_team if owner_team >= 0 else -1, jnp.int32),
        game_mode=jnp.asarray(int(raw["game_mode"]), jnp.int32),
        mode_timer=jnp.zeros((), jnp.int32),
        score=jnp.asarray(np.asarray(raw["score"], np.int32)),
        checkpoints=jnp.zeros((n,), jnp.int32),
        passer=jnp.asarray(-1, jnp.int32),
        pass_x=jnp.zeros((), jnp.float32),
    )


if __name__ == "__main__":  # a worker of GRFBatch: python -m marlax.interop.gfootball FD KWARGS AGENTS
    _worker(Connection(int(sys.argv[1])), json.loads(sys.argv[2]), int(sys.argv[3]))
