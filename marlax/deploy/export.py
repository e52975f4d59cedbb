"""Export a trained actor: ``policy.onnx``, ``params.npz`` and ``policy.json`` in one folder.

``export_run(run_dir, out_dir, seed)`` loads a run with :func:`marlax.policy.load` and
writes, for the parameters of seed ``seed``:

* ``policy.onnx``: the actor as an ONNX graph (opset 23) with inputs ``obs [B, N, D]``
  float32 (the world's observations; the agent id, where the sharing scheme appends one,
  is appended inside), ``mask [B, N, A]`` bool (all True where every action is available;
  :mod:`marlax.deploy.runtime` passes that when given none) and, for a recurrent actor, ``carry [B, N, H]``;
  outputs ``logits [B, N, A]`` (masked actions at ``-1e9``, as the policy's head puts
  them) and ``carry_out [B, N, H]``. ``B`` is free, so one call scores a whole batch.
* ``params.npz``: the actor's parameters as plain named arrays, the flax tree flattened
  with ``/`` between keys (``params/torso/Dense_0/kernel [K, D, H]``; per-set networks keep
  their leading parameter-set axis ``K``).
* ``policy.json``: what a runtime needs to use them without marlax's training side (see
  :func:`describe`).

The graph comes from ``jax2onnx`` (0.17.1), which converts the policy's own actor step
(:meth:`marlax.networks.policy.Policy.step`, as ``Policy.apply`` runs it) for every kind
that exports: the per-agent MLP with any sharing scheme, its GRU, the linear actors and
the MAST kinds. One piece is not converted as it stands: a per-agent network with one
parameter set per agent (``sharing.scheme=none``) or more than
:data:`~marlax.networks.per_agent.GROUPED_SETS` sets evaluates its agents with
``jax.vmap`` over flax's ``Dense``, and jax2onnx replaces ``Dense`` by a primitive of
its own that has no batching rule ("Batching rule for 'linen.dense' not implemented").
The exporter then traces the same network's set-by-set path instead (each set's
matrix products on its own agents' rows, outputs put back in agent order: the path the
network itself takes for a few sets), which computes the same values; the graph holds
one branch per set, so it grows with the number of sets. No graph piece is written by
hand.

Kinds that cannot export get one :class:`~marlax.errors.MarlaxError` line naming those
that can: graph and equivariant networks (``gnn``, ``egnn``, ``e2gn2``) read the world's entities and
``tile-mlp`` its tile grid, which a robot does not receive as its observation vector;
``algo.name=teams`` acts through a policy of its own; and
continuous (Gaussian, or SAC's squashed Gaussian) actors have no greedy discrete action
for the runtime to take. Learners that act greedily on the network's outputs export as
that network: IQL's and the linear Q-learners' values, discrete SAC's and MAAC's logits.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import logging
import math
import os
import pathlib
import shutil
import subprocess
import tempfile
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

import marlax
from marlax.errors import MarlaxError
from marlax.networks.per_agent import PerAgentNetwork
from marlax.networks.policy import MASKED_LOGIT, Policy, masked_logits

FORMAT_VERSION = 1
FILES = ("policy.onnx", "params.npz", "policy.json")
KINDS = ("mlp", "linear", "mast", "mast-i", "mast-e", "mast-n", "mast-g")
OPSET = 23
BASE_GOAL_WORLDS = ("base_goal-v0", "base_goal_continuous-v0")
FEATURE_NAMES = {
    "position": ["self.x", "self.y", "other.x", "other.y"],
    "table1": [
        "target1.x - self.x",
        "target1.y - self.y",
        "target2.x - self.x",
        "target2.y - self.y",
        "target1.x - other.x",
        "target1.y - other.y",
        "target2.x - other.x",
        "target2.y - other.y",
        "other.x - self.x",
        "other.y - self.y",
    ],
    "critic": ["|self - own target|", "|other - other's target|", "|other - self|"],
}


def export_run(run_dir: str | os.PathLike, out_dir: str | os.PathLike, seed: int = 0) -> pathlib.Path:
    """Export the actor of seed ``seed`` of the run in ``run_dir`` to ``out_dir``; returns ``out_dir``."""
    from marlax import policy

    run = pathlib.Path(run_dir)
    if not run.is_dir():
        raise MarlaxError(f"run directory {str(run)!r} does not exist")
    checkpoints = run / "checkpoints"
    if (run / "config.yaml").is_file() and not (checkpoints.is_dir() and any(checkpoints.iterdir())):
        raise MarlaxError(f"{str(run)!r} has no checkpoint yet; run `marlax train {run}` first")
    return export_loaded(policy.load(run), out_dir, seed, run_dir=run)


def export_loaded(
    loaded: Any, out_dir: str | os.PathLike, seed: int = 0, run_dir: str | os.PathLike | None = None
) -> pathlib.Path:
    """Export ``loaded`` (a :class:`marlax.policy.Loaded`) to ``out_dir``, written atomically: into a
    temporary folder beside it, then renamed into place (replacing an earlier export there)."""
    check_exportable(loaded)
    seeds = (
        jax.tree_util.tree_leaves(loaded.params)[0].shape[0]
        if jax.tree_util.tree_leaves(loaded.params)
        else 1
    )
    if not 0 <= seed < seeds:
        raise MarlaxError(f"seed {seed} is not one of the run's seeds 0..{seeds - 1}")
    actor = jax.tree_util.tree_map(np.asarray, loaded.seed(seed)["actor"])
    out = pathlib.Path(out_dir)
    if out.exists() and not (out.is_dir() and (not any(out.iterdir()) or (out / "policy.json").is_file())):
        raise MarlaxError(f"{str(out)!r} exists and is not an export; choose another --out")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = pathlib.Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp"))
    try:
        model = onnx_model(loaded.policy, actor, loaded.env.spec.obs_dim)
        _write(tmp / "policy.onnx", model.SerializeToString())
        arrays = plain_arrays(actor)
        with open(tmp / "params.npz", "wb") as f:
            np.savez(f, **arrays)
            f.flush()
            os.fsync(f.fileno())
        info = describe(loaded, seed, run_dir)
        info["params"] = {"file": "params.npz", "names": sorted(arrays)}
        _write(tmp / "policy.json", (json.dumps(info, indent=2) + "\n").encode())
        _replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def check_exportable(loaded: Any) -> None:
    """Raise a one-line :class:`MarlaxError` unless ``loaded``'s actor is one that exports."""
    kind = loaded.config.network.kind
    policy = loaded.policy
    names = ", ".join(KINDS)
    if kind not in KINDS:
        raise MarlaxError(
            f"network.kind={kind} does not export; the kinds that do: {names} (discrete actions)"
        )
    if policy.continuous:
        raise MarlaxError(
            f"{loaded.env.spec.name} has continuous actions, which do not export; the kinds that do: {names} "
            "(discrete actions)"
        )
    if not isinstance(policy, Policy):
        raise MarlaxError(
            f"algo.name={loaded.config.algo.name} acts through a policy of its own, which does not export; "
            f"the kinds that do: {names} (discrete actions, one policy for the team)"
        )


class _SetBySet(PerAgentNetwork):
    """A per-agent network whose sets are always applied set by set (see the module docstring)."""

    def _per_agent(self, module, params, *xs, method=None):
        if self.assignment.num_sets == 1:
            return super()._per_agent(module, params, *xs, method=method)
        apply = functools.partial(module.apply, method=method)
        return self._grouped(apply, params, xs, xs[0].ndim - 2)


def traceable(policy: Policy) -> Policy:
    """``policy`` with a network jax2onnx can trace (the same values; see the module docstring)."""
    net = policy.network
    if not isinstance(net, PerAgentNetwork) or net.assignment.num_sets == 1:
        return policy
    copy = Policy(
        _SetBySet(net.actor_module, net.critic_module, net.inputs, net.carry_size),
        policy.assignment,
        policy.action_dim,
        policy.continuous,
        policy.centralised,
    )
    return copy


def actor_function(policy: Policy, actor: Any) -> Any:
    """The exported function: ``(obs [B, N, D], mask [B, N, A])`` -> masked ``logits [B, N, A]``, and
    for a recurrent actor ``(obs, mask, carry [B, N, H])`` -> ``(logits, carry_out [B, N, H])``.

    The carry is the caller's (zeros at an episode's first step), so ``first`` is False here."""
    policy = traceable(policy)
    if policy.recurrent:

        def recurrent(obs, mask, carry):
            out, _, carry = policy.step(actor, obs, carry, jnp.zeros(obs.shape[:-2], bool))
            return masked_logits(out, mask), carry

        return recurrent

    def feed_forward(obs, mask):
        return masked_logits(policy.action_params(actor, obs)[0], mask)

    return feed_forward


def onnx_model(policy: Policy, actor: Any, obs_dim: int) -> Any:
    """The actor as an ``onnx.ModelProto`` (inputs and outputs in the module docstring)."""
    import onnx
    from jax2onnx import to_onnx

    n, a, h = policy.num_agents, policy.action_dim, policy.network.carry_size
    specs = [
        jax.ShapeDtypeStruct(("B", n, obs_dim), jnp.float32),
        jax.ShapeDtypeStruct(("B", n, a), jnp.bool_),
    ]
    inputs, outputs = ["obs", "mask"], ["logits"]
    if h:
        specs.append(jax.ShapeDtypeStruct(("B", n, h), jnp.float32))
        inputs.append("carry")
        outputs.append("carry_out")
    actor = jax.tree_util.tree_map(jnp.asarray, actor)
    # The converter's serialiser warns of every shape constant it leaves untyped; the model is
    # checked below, so those lines say nothing a user can act on.
    quiet = logging.getLogger("onnx_ir.serde")
    level, quiet.level = quiet.level, logging.ERROR
    try:
        model = to_onnx(
            actor_function(policy, actor),
            specs,
            model_name="marlax_actor",
            opset=OPSET,
            input_names=inputs,
            output_names=outputs,
        )
    finally:
        quiet.setLevel(level)
    onnx.checker.check_model(model)
    return model


def plain_arrays(tree: Any, prefix: str = "") -> dict[str, np.ndarray]:
    """A nested dict of arrays flattened to ``{"a/b/c": array}``."""
    out: dict[str, np.ndarray] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(plain_arrays(value, f"{name}/"))
        else:
            out[name] = np.asarray(value, np.float32)
    return out


def describe(loaded: Any, seed: int, run_dir: str | os.PathLike | None = None) -> dict[str, Any]:
    """``policy.json``: format, provenance, network, sharing, world, observation and actions."""
    config, policy, env = loaded.config, loaded.policy, loaded.env
    spec = env.spec
    network = {k: _plain(v) for k, v in dataclasses.asdict(config.network).items()}
    network["input_dim"] = spec.obs_dim + (spec.num_agents if policy.assignment.agent_id else 0)
    network["carry_size"] = int(policy.network.carry_size)
    if config.network.kind == "linear":
        network["rows"] = int(policy.network.rows)
    commit, source = _commit(run_dir)
    return {
        "format": "marlax-policy",
        "format_version": FORMAT_VERSION,
        "marlax_version": marlax.__version__,
        "commit": commit,
        "commit_source": source,
        "run": {
            "dir": None if run_dir is None else str(pathlib.Path(run_dir).resolve()),
            "preset": loaded.preset,
            "update": int(loaded.update),
            "seed": int(seed),
            "algo": config.algo.name,
        },
        "network": network,
        "policy": {
            "num_agents": spec.num_agents,
            "obs_dim": spec.obs_dim,
            "action_dim": spec.action_dim,
            "masked_logit": MASKED_LOGIT,
            "greedy": "argmax of the masked logits (first on ties)",
        },
        "sharing": {
            "scheme": _plain(config.sharing.scheme),
            "groups": list(policy.assignment.groups),
            "num_sets": policy.assignment.num_sets,
            "agent_id": policy.assignment.agent_id,
        },
        "onnx": {
            "file": "policy.onnx",
            "opset": OPSET,
            "inputs": ["obs", "mask", "carry"] if policy.recurrent else ["obs", "mask"],
            "outputs": ["logits", "carry_out"] if policy.recurrent else ["logits"],
            "converter": "jax2onnx",
        },
        **_world(config, env),
    }


def _world(config: Any, env: Any) -> dict[str, Any]:
    """The world, observation and action sections (the base/goal worlds' in full)."""
    world: dict[str, Any] = {"id": config.env.id, "options": _plain(dict(config.env.options))}
    if config.env.id not in BASE_GOAL_WORLDS:
        observation = {"function": None, "obs_dim": env.spec.obs_dim}
        return {"world": world, "observation": observation, "actions": {"kind": "discrete"}}
    world.update(
        size=env.size,
        lowest=env.lowest,
        highest=env.highest,
        task=env.task,
        bases=env.bases.tolist(),
        goals=env.goals.tolist(),
        start=env.start.tolist(),
        targets=env.targets.tolist(),
        success_radius=env.success_radius,
        collision_radius=env.collision_radius,
        start_noise=env.start_noise,
        move_noise=env.move_noise,
        swept_collision=env.swept,
        max_steps=env.max_steps,
    )
    observation = {
        "function": "marlax.envs.grid.base_goal_features.observe",
        "observation": env.observation,
        "normalize": env.normalize,
        "self_first": env.self_first,
        "size": env.size,
        "scale": env.size if env.normalize else 1.0,
        "names": FEATURE_NAMES[env.observation],
        "obs_dim": env.spec.obs_dim,
    }
    moves = np.asarray(env.moves, np.float64)
    actions = {
        "kind": "move",
        "moves": env.moves.tolist(),
        "heading_deg": [float(np.degrees(np.arctan2(y, x)) % 360.0) for x, y in moves],
        "step": [float(math.hypot(x, y)) for x, y in moves],
        "units": "px" if config.env.id == "base_goal_continuous-v0" else "cells",
        "frame": "x right, y up; heading counter-clockwise from +x",
    }
    return {"world": world, "observation": observation, "actions": actions}


def _commit(run_dir: str | os.PathLike | None) -> tuple[str | None, str | None]:
    """The run's recorded commit (``summary.json`` or ``config.yaml`` key ``commit``), else the
    repository's ``git rev-parse HEAD`` where marlax is a checkout, else None."""
    if run_dir is not None:
        summary = pathlib.Path(run_dir) / "summary.json"
        if summary.is_file():
            recorded = json.loads(summary.read_text()).get("commit")
            if recorded:
                return str(recorded), "run"
    root = pathlib.Path(marlax.__file__).resolve().parent.parent
    try:
        done = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10
        )
    except (OSError, subprocess.TimeoutExpired):
        return None, None
    head = done.stdout.strip()
    return (head, "repository") if done.returncode == 0 and head else (None, None)


def _plain(value: Any) -> Any:
    """JSON-ready: tuples to lists, numpy scalars to numbers."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _write(path: pathlib.Path, data: bytes) -> None:
    with open(path, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def _replace(tmp: pathlib.Path, out: pathlib.Path) -> None:
    """Rename the finished folder ``tmp`` to ``out``; an earlier export there is moved aside first
    and removed after, so ``out`` is never a half-written export."""
    old = None
    if out.exists():
        old = out.with_name(f".{out.name}.old.{os.getpid()}")
        os.replace(out, old)
    os.replace(tmp, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


__all__ = ["FORMAT_VERSION", "KINDS", "check_exportable", "describe", "export_loaded", "export_run"]
