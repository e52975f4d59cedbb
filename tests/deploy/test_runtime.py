"""The runtime without JAX: a process where ``import jax`` fails loads exports and acts."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import jax.numpy as jnp
import numpy as np
import pytest

from marlax.deploy import export, runtime
from marlax.envs.grid.base_goal import BaseGoalState
from marlax.errors import MarlaxError
from tests.deploy.test_export import ARENA, SMALL_MLP, loaded_of

POSITIONS = [
    [[100.0, 100.0], [100.0, 300.0]],
    [[180.5, 150.25], [260.0, 222.0]],
    [[12.0, 390.0], [399.0, 0.5]],
]
LINEAR = [ARENA, "algo.name=maac", "network.kind=linear", "sharing.scheme=none"]
MLP = [ARENA, "algo.name=ppo", *SMALL_MLP, "network.actor_hidden=[16,16]", "sharing.scheme=full+id"]

# Run in a fresh interpreter: any import of jax, jaxlib or flax fails, then an export is used through
# both backends; prints what it computed as JSON (and which of those modules got loaded: none may).
NO_JAX = textwrap.dedent(
    """
    import json, sys
    import importlib.abc

    class Refuse(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in ("jax", "jaxlib", "flax"):
                raise ImportError(f"{name} is not allowed here")
            return None

    sys.meta_path.insert(0, Refuse())
    try:
        import jax  # noqa: F401
        raise SystemExit("import jax worked")
    except ImportError:
        pass
    import numpy as np
    from marlax.deploy import runtime

    folder, positions = sys.argv[1], np.asarray(json.loads(sys.argv[2]), np.float32)
    out = {}
    for backend in runtime.BACKENDS:
        run = runtime.load(folder, backend)
        obs = np.stack([run.observe(p) for p in positions])
        out[backend] = {
            "obs": obs.tolist(),
            "act": run.act(obs).tolist(),
            "logits": run.logits(obs).tolist(),
            "decide": [[run.decide(p, i) for i in range(2)] for p in positions],
        }
    out["modules"] = sorted(m for m in sys.modules if m.split(".")[0] in ("jax", "jaxlib", "flax"))
    print(json.dumps(out))
    """
)


@pytest.fixture(scope="module")
def exports(tmp_path_factory):
    root = tmp_path_factory.mktemp("runtime")
    return {
        name: (loaded, export.export_loaded(loaded, root / name))
        for name, loaded in (("linear", loaded_of(LINEAR)), ("mlp", loaded_of(MLP)))
    }


@pytest.mark.parametrize("name", ["linear", "mlp"])
def test_a_process_where_jax_cannot_be_imported_observes_and_acts_like_the_jax_policy(exports, name):
    loaded, folder = exports[name]
    done = subprocess.run(
        [sys.executable, "-c", NO_JAX, str(folder), json.dumps(POSITIONS)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.splitlines()[-1])
    assert result["modules"] == []
    env, params = loaded.env, loaded.seed(0)
    obs = np.stack(
        [
            np.asarray(env.observe(BaseGoalState(step=jnp.zeros((), jnp.int32), pos=jnp.asarray(p))))
            for p in POSITIONS
        ]
    )
    logits = np.asarray(loaded.policy.apply(params, jnp.asarray(obs)).logits)
    for backend in runtime.BACKENDS:
        got = result[backend]
        np.testing.assert_allclose(got["obs"], obs, atol=1e-6)
        np.testing.assert_allclose(got["logits"], logits, atol=1e-5, rtol=1e-5)
        assert got["act"] == logits.argmax(-1).tolist() == got["decide"]


def test_decide_is_observe_then_act_for_the_robot_it_names(exports):
    """``decide`` (the robot's decision path; its time is measured by the deployment demo) is
    ``act(observe(positions))[index]``."""
    rng = np.random.default_rng(0)
    positions = rng.uniform(0, 400, size=(300, 2, 2)).astype(np.float32)
    for name in ("linear", "mlp"):
        run = runtime.load(exports[name][1], "numpy")
        for i, p in enumerate(positions):
            assert run.decide(p, i % 2) == run.act(run.observe(p))[i % 2]


def test_a_recurrent_runtime_keeps_its_state_in_decide_until_reset(tmp_path):
    loaded = loaded_of([ARENA, "algo.name=ppo", *SMALL_MLP, "network.actor_gru=4", "sharing.scheme=full"])
    folder = export.export_loaded(loaded, tmp_path / "gru")
    params = loaded.seed(0)
    robots = [runtime.load(folder, "numpy") for _ in range(2)]  # one runtime per robot, as deployed
    carry = jnp.zeros((1, 2, 4))
    for p in POSITIONS:
        obs = robots[0].observe(np.asarray(p))[None]
        out = loaded.policy.apply(params, jnp.asarray(obs), carry=carry)
        carry = out.carry
        want = np.asarray(out.logits[0]).argmax(-1).tolist()
        assert [robot.decide(np.asarray(p), i) for i, robot in enumerate(robots)] == want
    robots[0].reset()
    fresh = loaded.policy.apply(params, jnp.asarray(robots[0].observe(np.asarray(POSITIONS[1]))[None]))
    assert robots[0].decide(np.asarray(POSITIONS[1]), 0) == int(np.asarray(fresh.logits[0, 0]).argmax())


def test_bad_inputs_and_folders_are_one_line_errors(exports, tmp_path):
    run = runtime.load(exports["linear"][1], "numpy")
    with pytest.raises(MarlaxError, match=r"observations must be \[N, D\] or \[B, N, D\] with N=2, D=10"):
        run.logits(np.zeros((2, 9), np.float32))
    with pytest.raises(MarlaxError, match=r"positions must be \[2, 2\]"):
        run.observe(np.zeros(4))
    with pytest.raises(MarlaxError, match="unknown runtime backend 'tflite'; allowed: onnx, numpy"):
        runtime.load(exports["linear"][1], "tflite")
    with pytest.raises(MarlaxError, match="is not a policy export"):
        runtime.load(tmp_path, "numpy")
    assert run.moves.shape == (4, 2) and run.targets.tolist() == [[200, 200], [300, 200]]
    assert (run.success_radius, run.collision_radius) == (5.0, 10.0)
