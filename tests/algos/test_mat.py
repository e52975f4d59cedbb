"""MAT (algo.name=mat, network.kind=mat): autoregressive decoding, teacher forcing, learning,
resuming, loading and its config errors. Shapes are tiny and one training config serves both the
learning and the resume test, so the file compiles one learner program."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.flatten_util import ravel_pytree

import marlax
import marlax.policy
from marlax.deploy.export import check_exportable
from marlax.errors import MarlaxError
from marlax.experiment import runner
from marlax.experiment.rundir import METRICS, RunDir

QUIET = {"progress": False, "log": lambda _: None}

# Two agents on simple_spread, 30 updates of 16 worlds x 25 steps (12,000 steps), 4 epochs of one
# minibatch: seed 0 reached a sampled return of about -36 against -45 for uniform random actions
# (which the untrained policy is, to within 1%: its output layer has gain 0.01).
MAT_SPREAD = [
    "algo.name=mat",
    "network.kind=mat",
    "network.dim=16",
    "env.options.num_agents=2",
    "algo.num_envs=16",
    "algo.num_steps=25",
    "algo.update_epochs=4",
    "algo.lr=3e-3",
    "train.total_steps=12000",
    "train.chunk_updates=15",
    "train.eval_episodes=32",
]


def sharp_policy(num_agents: int = 4, **options):
    """A MAT policy on simple_spread whose parameters are moved from their initial values by noise
    of scale 0.3, so that every input moves every output it may depend on by far more than rounding
    (at initialisation the 0.01-gain layers keep those changes near it)."""
    env = marlax.make("simple_spread-v3", num_agents=num_agents)
    policy = marlax.policy.make(env, network="mat", dim=16, heads=2, blocks=2, **options)
    flat, unravel = ravel_pytree(policy.init(jax.random.PRNGKey(0)))
    params = unravel(flat + 0.3 * jax.random.normal(jax.random.PRNGKey(1), flat.shape))
    obs = jax.random.normal(jax.random.PRNGKey(2), (num_agents, env.spec.obs_dim))
    return env, policy, params, obs


def test_each_agent_reads_the_earlier_agents_actions_and_no_later_ones():
    env, policy, params, obs = sharp_policy()
    forced = jax.jit(policy.teacher_forced)
    action = jnp.array([1, 3, 0, 2], jnp.int32)
    base = np.asarray(forced(params["actor"], obs, action))  # [N, A]
    for j in range(4):
        other = np.asarray(forced(params["actor"], obs, action.at[j].set((action[j] + 1) % 5)))
        np.testing.assert_allclose(other[: j + 1], base[: j + 1], atol=1e-6)  # agents 0..j: unchanged
        for i in range(j + 1, 4):  # every later agent reads agent j's action
            assert np.abs(other[i] - base[i]).max() > 1e-3, (i, j)
    # The encoder is not causal: the first agent's logits read the last agent's observation (moved
    # by noise: a constant shift would vanish in the encoder's first layer normalisation).
    shift = jax.random.normal(jax.random.PRNGKey(7), obs.shape[-1:])
    moved = np.asarray(forced(params["actor"], obs.at[3].add(shift), action))
    assert np.abs(moved[0] - base[0]).max() > 1e-3


def test_sequential_acting_gives_the_teacher_forced_logits_of_its_actions():
    env, policy, params, _ = sharp_policy(sharing="full+id")
    batch = 8
    obs = jax.random.normal(jax.random.PRNGKey(3), (batch, 4, env.spec.obs_dim))
    mask = jax.random.bernoulli(jax.random.PRNGKey(4), 0.6, (batch, 4, 5)).at[..., 0].set(True)
    noise = policy.sampling_noise(jax.random.PRNGKey(5), (batch,))
    carry, first = policy.initial_carry((batch,)), jnp.ones((batch,), bool)

    decode = jax.jit(lambda actor, noise: policy.sample_step(actor, obs, carry, first, mask, noise))
    forced = jax.jit(lambda actor, action: policy.teacher_forced(actor, obs, action))
    action, log_prob, _ = decode(params["actor"], noise)  # sampled agent by agent
    logits = np.asarray(forced(params["actor"], action))
    log_p = jax.nn.log_softmax(np.where(mask, logits, -1e9))
    np.testing.assert_allclose(np.take_along_axis(log_p, action[..., None], -1)[..., 0], log_prob, atol=1e-5)
    chosen = np.take_along_axis(np.asarray(mask), np.asarray(action)[..., None], -1)
    assert chosen.all()
    # Without noise, decoding is greedy: each agent's most likely available action given the
    # earlier agents' ones, which the teacher-forced logits of those actions confirm.
    greedy = np.asarray(decode(params["actor"], jnp.zeros_like(noise))[0])
    greedy_logits = np.asarray(forced(params["actor"], jnp.asarray(greedy)))
    np.testing.assert_array_equal(greedy, np.where(mask, greedy_logits, -np.inf).argmax(-1))
    assert not np.array_equal(np.asarray(action), greedy)  # sampling is not greedy


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    config, preset = runner.resolve(None, MAT_SPREAD, seeds=1)
    run = RunDir(tmp_path_factory.mktemp("mat") / "full")
    return config, preset, run, runner.train(config, run, preset, **QUIET)


def test_mat_learns_a_small_spread(trained):
    config, _, _, summary = trained
    assert config.num_updates == 30 and type(config.network).__name__ == "MATNetworkConfig"
    assert summary["finished"] and summary["algo"] == "mat", summary
    assert summary["eval_return_mean"] > summary["random_return_mean"] + 5.0, summary


def test_resumed_mat_equals_the_uninterrupted_run(trained, tmp_path):
    config, preset, full, summary = trained
    part = RunDir(tmp_path / "part")
    assert not runner.train(config, part, preset, stop_after_chunks=1, **QUIET)["finished"]
    resumed = runner.train(config, part, preset, **QUIET)
    assert (full.path / METRICS).read_text() == (part.path / METRICS).read_text()
    assert resumed["eval_return_mean"] == pytest.approx(summary["eval_return_mean"])


def test_a_trained_mat_loads_as_a_policy_that_decodes_greedily_or_samples(trained):
    _, _, full, _ = trained
    loaded = marlax.policy.load(full.path)
    assert type(loaded.policy).__name__ == "MATPolicy"
    obs, state = loaded.env.reset(jax.random.PRNGKey(0))
    mask = loaded.env.action_mask(state)
    out = jax.jit(loaded.policy.apply)(loaded.seed(0), obs, mask)
    assert out.logits.shape == (2, 5) and out.value.shape == (2,)
    act = jax.jit(loaded.policy.act, static_argnames="greedy")
    carry, first = loaded.policy.initial_carry(), jnp.ones((), bool)
    greedy = act(loaded.seed(0)["actor"], None, obs, mask, carry, first, greedy=True)[0]
    np.testing.assert_array_equal(greedy, np.asarray(out.logits).argmax(-1))  # apply: greedy decoding
    keys = jax.random.split(jax.random.PRNGKey(1), 8)
    sampled = {tuple(np.asarray(act(loaded.seed(0)["actor"], k, obs, mask, carry, first)[0])) for k in keys}
    assert len(sampled) > 1  # sampled agent by agent, not the greedy joint action every time
    with pytest.raises(MarlaxError, match="network.kind=mat does not export"):
        check_exportable(loaded)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["algo.name=mat"], "algo.name=mat needs network.kind=mat"),
        (["algo.name=mat", "network.kind=mat", "algo.huber_delta=0"], "algo.huber_delta must be > 0"),
        (["algo.name=mat", "network.kind=mat", "network.dim=10", "network.heads=3"], "divisible by"),
        (["algo.name=mat", "network.kind=mat", "algo.critic=centralised"], "is not one of 'independent'"),
    ],
    ids=["network", "huber", "heads", "critic"],
)
def test_bad_mat_config_is_a_one_line_error(overrides, message):
    with pytest.raises(MarlaxError, match=message) as error:
        runner.resolve(None, overrides)
    assert "\n" not in str(error.value)


def test_mat_refuses_what_it_gives_no_meaning():
    with pytest.raises(MarlaxError, match="continuous") as error:
        marlax.policy.make(marlax.make("simple_spread-v3", continuous_actions=True), network="mat")
    assert "\n" not in str(error.value)
    with pytest.raises(MarlaxError, match="use sharing.scheme=full or full\\+id"):
        marlax.policy.make("simple_spread-v3", network="mat", sharing="none")
