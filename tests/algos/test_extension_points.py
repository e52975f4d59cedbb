"""A learner and a team network defined here, outside the package, train through the ordinary runner."""

from __future__ import annotations

import dataclasses

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import struct

import marlax.policy
from marlax.algos.base import Placement, scan_updates
from marlax.envs.wrappers import EpisodeStats, VecEnv
from marlax.errors import MarlaxError
from marlax.experiment import config as cfg
from marlax.experiment import runner
from marlax.experiment.rundir import EVAL, METRICS, RunDir
from marlax.fields import doc
from marlax.networks.team import TeamNetwork
from marlax.registry import LEARNERS, NETWORKS
from tests.cut_back import cut_back, resume
from tests.experiment.tiny import tiny

QUIET = dict(progress=False, log=lambda _: None)


@dataclasses.dataclass(frozen=True)
class ReinforceConfig:
    """Plain REINFORCE: the return of each rollout's steps, no baseline."""

    name: str = doc("reinforce", "learner")
    num_envs: int = doc(4, "environments per seed")
    num_steps: int = doc(8, "steps per update")
    lr: float = doc(1e-2, "step size of plain gradient ascent")

    @property
    def batch_steps(self) -> int:
        return self.num_envs * self.num_steps


@struct.dataclass
class ReinforceState:
    params: dict
    env_state: object
    obs: jax.Array
    key: jax.Array
    update: jax.Array


@dataclasses.dataclass
class Reinforce:
    config: object
    env: object
    policy: object
    vec: VecEnv
    chunk_updates: int
    metric_names: tuple = ("loss", "episode_return", "env_steps")
    finite_metrics: tuple = ("loss",)

    def init(self, key):
        param_key, env_key, key = jax.random.split(key, 3)
        obs, env_state = self.vec.reset(env_key)
        return ReinforceState(self.policy.init(param_key), env_state, obs, key, jnp.zeros((), jnp.int32))

    def update(self, state):
        algo = self.config.algo
        key, rollout_key = jax.random.split(state.key)

        def step(carry, step_key):
            obs, env_state = carry
            act_key, env_key = jax.random.split(step_key)
            mask = self.vec.action_mask(env_state)
            dist = self.policy.apply(state.params, obs, mask).dist
            action = dist.sample(seed=act_key)
            obs2, env_state, reward, _, _, info = self.vec.step(env_key, env_state, action)
            return (obs2, env_state), (
                obs,
                mask,
                action,
                reward,
                info["episode_return"].sum(-1),
                info["episode_end"],
            )

        (obs, env_state), (obs_t, mask_t, action_t, reward_t, ret_t, end_t) = jax.lax.scan(
            step, (state.obs, state.env_state), jax.random.split(rollout_key, algo.num_steps)
        )
        returns = jnp.cumsum(reward_t[::-1], axis=0)[::-1]  # [T, E, N] reward-to-go within the rollout

        def loss(params):
            log_prob = self.policy.apply(params, obs_t, mask_t).dist.log_prob(action_t)
            return -(log_prob * returns).mean()

        value, grads = jax.value_and_grad(loss)(state.params)
        params = jax.tree_util.tree_map(lambda p, g: p - algo.lr * g, state.params, grads)
        ended = end_t.astype(jnp.float32)
        episodes = ended.sum()
        update = state.update + 1
        metrics = {
            "loss": value,
            "episode_return": jnp.where(
                episodes > 0, (ret_t * ended).sum() / jnp.maximum(episodes, 1), jnp.nan
            ),
            "env_steps": update * algo.batch_steps,
        }
        return ReinforceState(params, env_state, obs, key, update), metrics

    def update_chunk(self, state, active):
        return scan_updates(self.update, state, active, self.chunk_updates)


def build_reinforce(config, env, placement: Placement):
    policy, _ = marlax.policy.from_config(config, env)
    vec = VecEnv(
        EpisodeStats(env), config.algo.num_envs // placement.data_shards, sync_axis=placement.seed_axis
    )
    return Reinforce(config, env, policy, vec, config.chunk_updates)


class MeanPoolTorso(nn.Module):
    """Each agent's features from its own input and the team's mean: ``[..., N, D] -> [..., N, W]``."""

    width: int

    @nn.compact
    def __call__(self, x, entities=None):
        pooled = jnp.broadcast_to(x.mean(axis=-2, keepdims=True), x.shape)
        return nn.tanh(nn.Dense(self.width)(jnp.concatenate([x, pooled], axis=-1)))


@dataclasses.dataclass(frozen=True)
class MeanPoolConfig:
    kind: str = doc("meanpool", "network kind")
    width: int = doc(16, "feature width")


def build_meanpool(options, inputs):
    def accepts(assignment):
        if assignment.agent_id:
            return "network.kind=meanpool is permutation-invariant by design; agent ids give it no meaning"
        return None

    torso = MeanPoolTorso(options.width)
    return TeamNetwork(torso, MeanPoolTorso(options.width), inputs, accepts=accepts)


@pytest.fixture
def registered():
    LEARNERS.register("reinforce", ReinforceConfig, build_reinforce, "test learner")
    NETWORKS.register("meanpool", MeanPoolConfig, build_meanpool, "test team network")
    yield
    LEARNERS.unregister("reinforce")
    NETWORKS.unregister("meanpool")


REINFORCE = [
    "algo.name=reinforce",
    "network.actor_hidden=[16]",
    "network.critic_hidden=[16]",
    "train.total_steps=192",
    "train.chunk_updates=2",
    "train.eval_episodes=4",
]


def config_of(overrides: list[str], seeds: int = 2):
    """The config of ``overrides`` over the defaults (no preset: the presets set PPO's fields)."""
    data: dict = {"train": {"seeds": seeds}}
    for text in overrides:
        data = cfg.merge(data, cfg.parse_override(text))
    return cfg.from_dict(data), ""


def test_a_learner_from_outside_the_package_trains_resumes_and_evaluates(tmp_path, registered):
    config, preset = config_of(REINFORCE)
    assert type(config.algo) is ReinforceConfig and config.num_updates == 6
    full = RunDir(tmp_path / "full")
    summary = runner.train(config, full, preset, **QUIET)
    assert summary["finished"] and np.isfinite(summary["eval_return_mean"])
    rows = full.read_rows(METRICS)
    assert len(rows) == 12 and set(rows[0]) >= {"loss", "episode_return", "env_steps"}
    # Resumed from the checkpoint after update 4 (a copy cut back to it: tests/cut_back.py), the run
    # trains the same last chunk.
    part = cut_back(full, tmp_path / "part", 4)
    resumed = resume(config, part, 4, preset)
    assert (full.path / METRICS).read_text() == (part.path / METRICS).read_text()
    assert resumed["eval_return_mean"] == pytest.approx(summary["eval_return_mean"])
    # The parameters moved, and the standalone policy loads them without the learner.
    loaded = marlax.policy.load(full.path)
    fresh = jax.eval_shape(loaded.policy.init, jax.random.PRNGKey(0))
    assert jax.tree_util.tree_structure(fresh) == jax.tree_util.tree_structure(loaded.seed(0))
    out = loaded.policy.apply(loaded.seed(0), jnp.zeros((3, loaded.env.spec.obs_dim)))
    assert out.logits.shape == (3, 5) and out.value.shape == (3,)
    # A field of another learner is refused for this one.
    with pytest.raises(MarlaxError, match="algo.clip_eps does not belong to algo.name=reinforce"):
        config_of([*REINFORCE, "algo.clip_eps=0.1"])


@pytest.mark.parametrize(
    "overrides",
    [
        ["algo.name=ppo", "algo.critic=independent"],
        ["algo.name=ppo", "algo.critic=centralised"],
        ["algo.name=a2c", "algo.critic=independent"],
        ["algo.name=a2c", "algo.critic=centralised", "sharing.scheme=none"],
    ],
    ids=["ppo", "mappo", "a2c", "maa2c-nops"],
)
def test_a_team_network_from_outside_the_package_trains(tmp_path, registered, overrides):
    learner = [o for o in tiny(*overrides) if not o.startswith("network.")]
    config, preset = runner.resolve(None, [*learner, "network.kind=meanpool", "network.width=8"], seeds=1)
    summary = runner.train(config, RunDir(tmp_path / "run"), preset, **QUIET)
    assert summary["finished"] and summary["network"] == "meanpool"
    rows = RunDir(tmp_path / "run").read_rows(METRICS)
    assert all(np.isfinite(float(r["policy_loss"])) for r in rows)
    # The team network mixes agents: one agent's action parameters depend on another's observation.
    policy = marlax.policy.make("simple_spread-v3", network="meanpool", sharing="full", width=8)
    params = policy.init(jax.random.PRNGKey(0))
    obs = jax.random.normal(jax.random.PRNGKey(1), (3, policy.network.inputs.obs_dim))
    a = policy.apply(params, obs).logits
    b = policy.apply(params, obs.at[2].add(1.0)).logits
    assert not np.allclose(a[0], b[0])


def test_a_combination_without_meaning_is_a_one_line_error(registered):
    with pytest.raises(MarlaxError, match="agent ids give it no meaning"):
        runner.compile_learner(runner.resolve(None, ["network.kind=meanpool", "sharing.scheme=full+id"])[0])


@pytest.mark.parametrize("env_id", ["simple_spread-v3", "lbf-v0", "simple_tag-v3"])
@pytest.mark.parametrize("sharing", ["full", "none", "full+id", "types"])
def test_policy_make_gives_distributions_and_values(env_id, sharing):
    env = marlax.make(env_id)
    policy = marlax.policy.make(env, network="mlp", sharing=sharing, actor_hidden=(8,), critic_hidden=(8,))
    params = policy.init(jax.random.PRNGKey(0))
    obs, state = env.reset(jax.random.PRNGKey(1))
    out = policy.apply(params, obs, env.action_mask(state))
    n, a = env.spec.num_agents, env.spec.action_dim
    assert out.logits.shape == (n, a) and out.value.shape == (n,)
    masked = ~np.asarray(env.action_mask(state))
    assert np.all(np.asarray(out.dist.probs)[masked] < 1e-6)
    central = marlax.policy.make(env, sharing=sharing, critic="centralised", actor_hidden=(8,))
    value = central.apply(central.init(jax.random.PRNGKey(0)), obs, state=env.global_state(state)).value
    assert value.shape == (n,)


def test_policy_make_rejects_unknown_options():
    with pytest.raises(MarlaxError, match="network 'mlp' has no option 'width'"):
        marlax.policy.make("simple_spread-v3", width=3)


def test_loaded_policy_evaluates_as_the_run_did(tmp_path):
    config, preset = runner.resolve(None, tiny("sharing.scheme=full+id"), seeds=2)
    run = RunDir(tmp_path / "run")
    runner.train(config, run, preset, **QUIET)
    loaded = marlax.policy.load(run.path)
    res = runner.evaluate_policy(loaded.config, loaded.env, loaded.policy, loaded.params, 4, "sample")
    final = [r for r in run.read_rows(EVAL) if r["mode"] == "sample" and r["phase"] == "final"]
    np.testing.assert_allclose(
        res["return"].mean(axis=1), [float(r["return_mean"]) for r in final], rtol=1e-6
    )
