"""Soft actor-critic: learns a continuous particle task, resumes exactly, trains discrete and
centralised (MASAC) variants, and every sharing scheme lays out its parameter sets."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import marlax.policy
from marlax.algos.sac import SoftPolicy
from marlax.errors import MarlaxError
from marlax.experiment import config as cfg
from marlax.experiment import runner
from marlax.experiment.checkpoint import Checkpoints
from marlax.experiment.rundir import METRICS, RunDir
from tests.cut_back import cut_back, resume
from tests.xla_flags import OPTIMISED

QUIET = dict(progress=False, log=lambda _: None)
CONTINUOUS = ["env.id=simple_spread-v3", "env.options.continuous_actions=true"]
TINY = [
    "algo.name=sac",
    "algo.num_envs=4",
    "algo.num_steps=2",
    "algo.batch_size=16",
    "algo.learning_starts=16",
    "algo.buffer_size=256",
    "network.actor_hidden=[8]",
    "network.critic_hidden=[8]",
    "train.total_steps=128",
    "train.chunk_updates=4",
    "train.eval_episodes=2",
]


def config_of(overrides: list[str], seeds: int = 1, sharing: object = "full") -> cfg.Config:
    """The config of ``overrides`` over the defaults (no preset: presets set PPO's fields)."""
    data: dict = {"train": {"seeds": seeds}, "sharing": {"scheme": sharing}}
    for text in overrides:
        data = cfg.merge(data, cfg.parse_override(text))
    return cfg.from_dict(data)


def test_sac_learns_continuous_spread(tmp_path):
    config = config_of(
        [
            *CONTINUOUS,
            "algo.name=sac",
            "algo.num_envs=8",
            "algo.gradient_steps=2",
            "algo.batch_size=128",
            "algo.actor_lr=1e-3",
            "algo.critic_lr=1e-3",
            "algo.alpha_lr=1e-3",
            # 2500 updates: the sampled policy scores about -54 here, 7 above the bar (-57 after 2250,
            # -53 after the 3000 this test ran before).
            "train.total_steps=20000",
            "train.chunk_updates=1250",
            "train.eval_episodes=32",
            OPTIMISED,
        ]
    )
    summary = runner.train(config, RunDir(tmp_path / "run"), **QUIET)
    # Both evaluations use the same evaluator, episodes and keys; random scores about -80 here.
    assert summary["eval_return_mean"] > summary["random_return_mean"] + 15.0, summary


def test_masac_resumes_exactly_and_the_buffer_is_optional_in_checkpoints(tmp_path):
    masac = [*CONTINUOUS, *TINY, "algo.critic=centralised"]
    config = config_of(masac, sharing="none")
    full = RunDir(tmp_path / "full")
    runner.train(config, full, **QUIET)
    # Resumed from the checkpoint after 3 of its 4 chunks (a copy cut back to it: tests/cut_back.py).
    part = cut_back(full, tmp_path / "part", 12)
    resume(config, part, 12)
    assert (full.path / METRICS).read_text() == (part.path / METRICS).read_text()
    rows = full.read_rows(METRICS)
    assert float(rows[0]["critic_loss"]) == 0.0 < float(rows[-1]["critic_loss"])  # waits for 16 transitions

    # Without the buffer, checkpoints are smaller and a resumed run refills before updating again.
    light = config_of([*masac, "algo.checkpoint_buffer=false"], sharing="none")
    lean = RunDir(tmp_path / "lean")
    runner.train(light, lean, stop_after_chunks=2, **QUIET)
    size = lambda run: sum(f.stat().st_size for f in run.checkpoints.rglob("*") if f.is_file())  # noqa: E731
    assert size(lean) < size(part)
    checkpoints = Checkpoints(lean.checkpoints)
    try:
        assert checkpoints.manager.item_metadata(checkpoints.latest())["buffer"] is None
    finally:
        checkpoints.close()
    assert runner.train(light, lean, **QUIET)["finished"]
    resumed = lean.read_rows(METRICS)
    assert float(resumed[8]["critic_loss"]) == 0.0  # update 9: the fresh buffer holds 8 of 16 transitions
    assert float(resumed[9]["critic_loss"]) > 0.0

    # The standalone policy acts with the trained tanh-squashed head inside the world's box.
    loaded = marlax.policy.load(full.path)
    assert isinstance(loaded.policy, SoftPolicy)
    obs, env_state = loaded.env.reset(jax.random.PRNGKey(0))
    out = loaded.policy.apply(loaded.seed(0), obs, state=loaded.env.global_state(env_state))  # MASAC's Q
    action = np.asarray(out.dist.sample(seed=jax.random.PRNGKey(1)))
    assert action.shape == (3, 5) and action.min() >= 0.0 and action.max() <= 1.0
    greedy = np.asarray(loaded.policy.greedy(loaded.seed(0)["actor"], obs, None))
    assert greedy.min() >= 0.0 and greedy.max() <= 1.0 and out.value.shape == (3,)


def test_discrete_sac_trains_on_a_masked_grid(tmp_path):
    overrides = [*TINY, "env.id=lbf-v0", "env.options.size=5", "algo.autotune=false"]
    config = config_of(overrides, seeds=2, sharing="none")  # two seeds: the vmapped program
    summary = runner.train(config, RunDir(tmp_path / "run"), **QUIET)
    rows = RunDir(tmp_path / "run").read_rows(METRICS)
    assert summary["finished"] and len(rows) == 2 * config.num_updates
    last = rows[-1]
    assert np.isfinite(float(last["critic_loss"])) and float(last["critic_loss"]) > 0.0
    assert np.isfinite(float(last["actor_loss"])) and float(last["entropy"]) > 0.0
    assert float(last["alpha"]) == pytest.approx(0.2)  # fixed temperature


@pytest.mark.parametrize(
    ("scheme", "sets", "continuous"),
    [
        ("none", 4, False),
        ("full", 1, True),
        ("full+id", 1, False),
        ("types", 2, True),
        ([0, 0, 1, 1], 2, False),
    ],
    ids=["none", "full", "full+id", "types", "list"],
)
def test_every_sharing_scheme_lays_out_actor_and_twin_critics(scheme, sets, continuous):
    overrides = [
        "algo.name=sac",
        "env.id=simple_tag-v3",
        "network.actor_hidden=[8]",
        "network.critic_hidden=[8]",
    ]
    if continuous:
        overrides.append("env.options.continuous_actions=true")
    config = config_of(overrides, sharing=scheme)
    policy, env = marlax.policy.from_config(config)
    assert isinstance(policy, SoftPolicy) and policy.continuous is continuous
    params = jax.jit(policy.init)(jax.random.PRNGKey(0))
    assert {x.shape[0] for x in jax.tree_util.tree_leaves(params["actor"])} == {sets}
    assert {x.shape[:2] for x in jax.tree_util.tree_leaves(params["critic"])} == {(2, sets)}
    # Agents given the same input: those in one parameter set agree, those in another do not.
    obs = jnp.ones((env.spec.num_agents, env.spec.obs_dim))
    q = np.asarray(jax.jit(lambda p, o: policy.apply(p, o).value)(params, obs))
    groups = policy.assignment.groups
    for i in range(len(groups)):
        for j in range(i + 1, len(groups)):
            same = groups[i] == groups[j] and not policy.assignment.agent_id  # an id tells agents apart
            assert np.isclose(q[i], q[j]) == same, (i, j, q)


def test_sac_refuses_what_it_cannot_learn_from():
    with pytest.raises(MarlaxError, match="network.actor_gru must be 0"):
        runner.compile_learner(config_of([*TINY, "network.actor_gru=8"]))
    with pytest.raises(MarlaxError, match="algo.buffer_size"):
        config_of([*TINY, "algo.buffer_size=4"])
    with pytest.raises(MarlaxError, match="algo.tau must be in"):
        config_of([*TINY, "algo.tau=0"])


def test_offpolicy_chunks_compile_without_ynnpack_and_match_the_ynnpack_build():
    """The off-policy learners' chunk leaves YNNPACK out on the CPU (``algo.cpu_chunk_options``);
    ``train.xla_options`` wins option by option, and the two builds agree to float rounding."""
    from marlax.hostflags import LIBRARY_FUSION_FLAG

    ynn = "LIBRARY_FUSION_TYPE_INDIVIDUAL_DOT"
    overrides = [*CONTINUOUS, *TINY, "algo.critic=centralised"]
    plain, with_ynn = (
        config_of(overrides),
        config_of([*overrides, f"train.xla_options={{{LIBRARY_FUSION_FLAG}: {ynn}}}"]),
    )
    assert runner.chunk_options(plain) == {LIBRARY_FUSION_FLAG: ""}
    assert runner.chunk_options(with_ynn) == {LIBRARY_FUSION_FLAG: ynn}
    assert runner.chunk_options(config_of(["algo.name=ppo"])) is None  # on-policy: the process's flags
    outputs = []
    for config in (plain, with_ynn):
        compiled = runner.compile_learner(config)
        state = compiled.start(runner.seed_keys(config))
        for _ in range(2):  # the second chunk takes gradient steps (learning_starts = 16)
            state, metrics = compiled.chunk(state, np.int32(config.chunk_updates))
        outputs.append(jax.device_get((state.params, metrics)))
    jax.tree_util.tree_map(
        lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-5), outputs[0], outputs[1]
    )
    assert float(np.abs(np.asarray(outputs[0][1]["critic_loss"])).sum()) > 0  # it did learn


def test_masac_spread_is_benchmarls_off_policy_setting():
    """The preset ``benchmarks/offpolicy_throughput.py`` times beside BenchMARL's MASAC: 6,000
    frames from 10 worlds, then 1,000 gradient steps of 128 (6 env steps per gradient step)."""
    from marlax.experiment import presets

    config = cfg.from_dict(presets.load("masac_spread"))
    algo = config.algo
    assert (algo.name, algo.critic, config.sharing.scheme) == ("sac", "centralised", "full")
    assert (algo.num_envs, algo.batch_steps, algo.gradient_steps, algo.batch_size) == (10, 6000, 1000, 128)
    assert algo.buffer_size == 1_000_000 and algo.learning_starts == algo.batch_steps
    assert list(config.network.actor_hidden) == list(config.network.critic_hidden) == [64, 64]
    assert config.env.options == {"continuous_actions": True, "max_cycles": 100}
