"""Export of every kind that exports: the runtime's logits equal the JAX policy's, through both backends."""

from __future__ import annotations

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import marlax.policy
from marlax.deploy import export, runtime
from marlax.errors import MarlaxError
from marlax.experiment import config as cfg
from marlax.experiment import runner
from marlax.experiment.rundir import RunDir
from marlax.networks.policy import masked_logits

BATCH = 5000
SMALL_MLP = ["network.actor_hidden=[8]", "network.critic_hidden=[8]"]
SMALL_MAST = [
    "network.dim=8",
    "network.heads=2",
    "network.ff_hidden=12",  # unlike dim: each layer's shape is its own
    "network.seeds=2",
    "network.actor_hidden=[8]",
    "network.critic_hidden=[8]",
]
# Float32 round-off through MAST's post-norm attention grows with the weights' scale: with its
# initial weights plus noise of 0.1 both backends stay within 2e-6 of JAX, with 0.5 some logits
# differ by 1e-4 (measured), whatever computes them.
NOISE = {"mast": 0.1}
ARENA = "env.id=base_goal_continuous-v0"
SPREAD = "env.id=simple_spread-v3"  # three agents: groups [0, 1, 0] are a real per-set gather

# Each exportable kind: (name, overrides), one per path the exporter takes: the per-set MLP (one
# parameter set per agent), the shared MLP with ids, a gather of groups, the GRU, the per-agent linear
# actors of MAAC and of hysteretic Q (which acts through its own head), central Q's joint form, MAST.
KINDS = {
    "mlp-none": [ARENA, "algo.name=ppo", *SMALL_MLP, "network.activation=relu", "sharing.scheme=none"],
    "mlp-full+id": [
        ARENA,
        "algo.name=ppo",
        *SMALL_MLP,
        "network.actor_hidden=[8,8]",
        "sharing.scheme=full+id",
    ],
    "mlp-groups": [SPREAD, "algo.name=ppo", *SMALL_MLP, "sharing.scheme=[0,1,0]"],
    "gru-full": [ARENA, "algo.name=ppo", *SMALL_MLP, "network.actor_gru=4", "sharing.scheme=full"],
    "maac": [ARENA, "algo.name=maac", "network.kind=linear", "sharing.scheme=none"],
    "hysteretic_q": [ARENA, "algo.name=hysteretic_q", "network.kind=linear", "sharing.scheme=none"],
    "central_q": [
        ARENA,
        "algo.name=central_q",
        "network.kind=linear",
        "network.joint=true",
        "network.bias=true",
        "sharing.scheme=full",
    ],
    "mast": [SPREAD, "algo.name=ppo", "network.kind=mast", *SMALL_MAST, "sharing.scheme=none"],
}


def config_of(overrides: list[str]) -> cfg.Config:
    data: dict = {"train": {"seeds": 2}}
    for text in overrides:
        data = cfg.merge(data, cfg.parse_override(text))
    return cfg.from_dict(data)


def loaded_of(overrides: list[str], key: int = 0, noise: float = 0.5) -> marlax.policy.Loaded:
    """A trained-looking policy in memory: two seeds of their initial parameters plus Gaussian noise
    of scale ``noise`` (so that none is left at its initial zero)."""
    config = config_of(overrides)
    policy, env = marlax.policy.from_config(config)
    keys = jax.random.split(jax.random.PRNGKey(key), 2)
    # One compiled program for both seeds' initialisations (run op by op, a vmapped init compiled
    # every primitive on its own, for seconds a kind); seed by seed (lax.map), as the runner initialises:
    # a vmapped orthogonal initialiser's batched QR can hang XLA:CPU (docs/architecture.md). The
    # noise is drawn by NumPy: a jax.random call per leaf would compile a random kernel per leaf.
    params = jax.jit(lambda ks: jax.lax.map(policy.init, ks))(keys)
    leaves, tree = jax.tree_util.tree_flatten(params)
    rng = np.random.default_rng(key + 1)
    leaves = [(x + noise * rng.normal(size=x.shape)).astype(np.float32) for x in map(np.asarray, leaves)]
    return marlax.policy.Loaded(policy, tree.unflatten([jnp.asarray(x) for x in leaves]), env, config, "", 7)


def unexported_of(overrides: list[str]) -> marlax.policy.Loaded:
    """:func:`loaded_of` with parameter shapes only (``init`` traced, not compiled): whether a
    policy exports is decided by its config and its policy, never by parameter values."""
    config = config_of(overrides)
    policy, env = marlax.policy.from_config(config)
    params = jax.eval_shape(jax.vmap(policy.init), jax.random.split(jax.random.PRNGKey(0), 2))
    return marlax.policy.Loaded(policy, params, env, config, "", 7)


@pytest.fixture(scope="module")
def exports(tmp_path_factory):
    """Every kind exported once (seed 1), with its loaded policy."""
    out = {}
    for name, overrides in KINDS.items():
        loaded = loaded_of(overrides, noise=NOISE.get(name, 0.5))
        folder = export.export_loaded(loaded, tmp_path_factory.mktemp("exports") / name, seed=1)
        out[name] = (loaded, folder)
    return out


def inputs(loaded, rng):
    spec = loaded.env.spec
    obs = rng.normal(size=(BATCH, spec.num_agents, spec.obs_dim)).astype(np.float32)
    mask = rng.random((BATCH, spec.num_agents, spec.action_dim)) < 0.7
    mask[..., 0] = True  # at least one action each
    carry = rng.normal(size=(BATCH, spec.num_agents, loaded.policy.network.carry_size)).astype(np.float32)
    return obs, mask, carry


@pytest.mark.parametrize("name", list(KINDS))
def test_runtime_logits_and_greedy_actions_equal_the_jax_policy(exports, name):
    loaded, folder = exports[name]
    params = loaded.seed(1)
    obs, mask, carry = inputs(loaded, np.random.default_rng(len(name)))
    recurrent = loaded.policy.recurrent

    def outputs(o, c):
        """The logits (from state ``c`` when recurrent), the next state and a fresh state's logits."""
        out = loaded.policy.apply(params, o, carry=c if recurrent else None)
        fresh = loaded.policy.apply(params, o).logits if recurrent else out.logits
        return out.logits, out.carry, fresh

    # One compiled program per kind: the logits do not depend on the mask, which masked_logits
    # applies after the network (as the policy's distribution does).
    logits, step_carry, fresh = jax.jit(outputs)(jnp.asarray(obs), jnp.asarray(carry))
    want = np.asarray(logits)
    want_masked = np.asarray(masked_logits(logits, jnp.asarray(mask)))
    for backend in runtime.BACKENDS:
        run = runtime.load(folder, backend)
        given = carry if recurrent else None
        got = run.logits(obs, carry=given)
        assert got.shape == (BATCH, run.num_agents, run.action_dim) and got.dtype == np.float32
        np.testing.assert_allclose(got, want, atol=1e-5, rtol=1e-5, err_msg=f"{name} {backend}")
        np.testing.assert_allclose(run.logits(obs, mask, given), want_masked, atol=1e-5, rtol=1e-5)
        np.testing.assert_array_equal(run.act(obs, carry=given), want.argmax(-1))
        np.testing.assert_array_equal(run.act(obs, mask, given), want_masked.argmax(-1))
        # One team [N, D] at a time gives the batch's rows.
        np.testing.assert_allclose(
            run.logits(obs[3], carry=None if given is None else given[3]), got[3], atol=1e-6
        )
        if recurrent:
            _, next_carry = run.step(obs, carry)
            np.testing.assert_allclose(next_carry, np.asarray(step_carry), atol=1e-5, rtol=1e-5)
            # A fresh state: zeros.
            np.testing.assert_allclose(run.logits(obs), np.asarray(fresh), atol=1e-5, rtol=1e-5)


def test_the_exported_seed_is_the_one_asked_for(exports):
    loaded, folder = exports["maac"]
    obs, _, _ = inputs(loaded, np.random.default_rng(0))
    got = runtime.load(folder, "numpy").logits(obs[:50])
    seed0 = np.asarray(loaded.policy.apply(loaded.seed(0), jnp.asarray(obs[:50])).logits)
    assert not np.allclose(got, seed0, atol=1e-3)


def test_policy_json_describes_the_actor_the_world_and_its_provenance(exports):
    loaded, folder = exports["central_q"]
    info = json.loads((folder / "policy.json").read_text())
    assert sorted(p.name for p in folder.iterdir()) == sorted(export.FILES)
    assert info["format_version"] == export.FORMAT_VERSION and info["marlax_version"] == marlax.__version__
    assert info["network"]["kind"] == "linear" and info["network"]["joint"] and info["network"]["rows"] == 16
    assert info["sharing"] == {"scheme": "full", "groups": [0, 0], "num_sets": 1, "agent_id": False}
    assert info["world"]["id"] == "base_goal_continuous-v0" and info["world"]["targets"] == [
        [200, 200],
        [300, 200],
    ]
    assert info["observation"]["observation"] == "table1" and info["observation"]["scale"] == 400.0
    assert info["actions"]["moves"] == [[0, 10], [0, -10], [-10, 0], [10, 0]]
    assert (
        info["actions"]["heading_deg"] == [90.0, 270.0, 180.0, 0.0] and info["actions"]["step"] == [10.0] * 4
    )
    assert info["run"]["seed"] == 1 and info["run"]["algo"] == "central_q" and info["run"]["update"] == 7
    assert info["commit"] is None or len(info["commit"]) == 40
    with np.load(folder / "params.npz") as arrays:
        assert sorted(arrays.files) == ["b", "w"] == info["params"]["names"]
        np.testing.assert_array_equal(arrays["w"], np.asarray(loaded.params["actor"]["w"][1]))
    gru = json.loads((exports["gru-full"][1] / "policy.json").read_text())
    assert gru["onnx"]["inputs"] == ["obs", "mask", "carry"] and gru["onnx"]["outputs"] == [
        "logits",
        "carry_out",
    ]
    assert gru["network"]["carry_size"] == 4 and gru["network"]["activation"] == "tanh"


def test_a_second_export_replaces_the_first_and_a_foreign_folder_is_refused(exports, tmp_path):
    loaded, folder = exports["maac"]
    again = export.export_loaded(loaded, folder, seed=0)
    assert again == folder and json.loads((folder / "policy.json").read_text())["run"]["seed"] == 0
    assert [p.name for p in folder.parent.iterdir()] == [folder.name]  # no temporary folder left
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(MarlaxError, match="is not an export"):
        export.export_loaded(loaded, tmp_path, seed=0)
    with pytest.raises(MarlaxError, match="seed 2 is not one of the run's seeds 0..1"):
        export.export_loaded(loaded, tmp_path / "x", seed=2)


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        (
            [SPREAD, "algo.name=ppo", "network.kind=gnn"],
            "network.kind=gnn does not export; the kinds that do",
        ),
        ([SPREAD, "algo.name=ppo", "network.kind=egnn"], "network.kind=egnn does not export"),
        ([SPREAD, "env.options.continuous_actions=true", "algo.name=ppo", *SMALL_MLP], "continuous actions"),
    ],
)
def test_a_kind_that_does_not_export_is_a_one_line_error(overrides, match):
    try:
        loaded = unexported_of(overrides)
    except MarlaxError as err:  # the overrides themselves must be valid
        pytest.fail(str(err))
    with pytest.raises(MarlaxError, match=match) as err:
        export.check_exportable(loaded)
    assert "\n" not in str(err.value) and "mlp, linear, mast" in str(err.value)


def test_export_run_exports_a_trained_run_and_refuses_a_missing_one(tmp_path):
    with pytest.raises(MarlaxError, match="does not exist"):
        export.export_run(tmp_path / "nothing", tmp_path / "out")
    overrides = [
        ARENA,
        "algo.name=maac",
        "network.kind=linear",
        "sharing.scheme=none",
        "train.total_steps=64",
    ]
    config = config_of([*overrides, "train.seeds=1", "train.eval_episodes=2", "train.chunk_updates=1"])
    run = tmp_path / "run"
    runner.train(config, RunDir(run), progress=False, log=lambda _: None)
    out = export.export_run(run, tmp_path / "out")
    loaded = marlax.policy.load(run)
    obs = np.random.default_rng(3).normal(size=(64, 2, 10)).astype(np.float32)
    want = np.asarray(loaded.policy.apply(loaded.seed(0), jnp.asarray(obs)).logits)
    assert np.abs(want).max() > 0  # trained weights, not the zero start
    for backend in runtime.BACKENDS:
        np.testing.assert_allclose(runtime.load(out, backend).logits(obs), want, atol=1e-5, rtol=1e-5)
    info = json.loads((out / "policy.json").read_text())
    assert info["run"]["dir"] == str(run.resolve()) and info["world"]["options"] == {}
    empty = tmp_path / "empty"
    runner_config = run / "config.yaml"
    empty.mkdir()
    (empty / "config.yaml").write_text(runner_config.read_text())
    with pytest.raises(MarlaxError, match="has no checkpoint yet"):
        export.export_run(empty, tmp_path / "out2")
