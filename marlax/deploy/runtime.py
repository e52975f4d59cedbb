"""Run an exported actor without JAX: onnxruntime on ``policy.onnx``, or numpy alone on ``params.npz``.

``load(export_dir, backend="onnx" | "numpy")`` reads an export of :mod:`marlax.deploy.export`
and returns a :class:`Runtime`. Both backends compute the same logits as the JAX policy
(to float rounding): the ONNX graph is the converted policy, and the numpy backend
evaluates the network that ``policy.json`` names from its plain arrays:

* ``mlp``: the hidden layers with their activation, each agent with its parameter set
  (gathered by ``sharing.groups``), then the GRU cell when ``network.actor_gru > 0``
  (the carry is the caller's; zeros start an episode), then the output layer.
* ``linear``: ``w[a] . x (+ b)`` per agent with its set, or the joint form's values
  maximised over the other agents' actions.
* ``mast`` and its ablations: the set-transformer actor (embedding, attention or MLP
  blocks with post-layer normalisation, decoder MLP) and each set's output head.

The agent id, where the sharing scheme appends one, is appended here, so both backends
take the world's own observations. A robot computes those from tracker positions with
:meth:`Runtime.observe`, the world's feature function
(:mod:`marlax.envs.grid.base_goal_features`) run on numpy with the world options the
policy was trained on.

Nothing here imports JAX, flax, or a module that does (a test runs it where ``import
jax`` fails).
"""

from __future__ import annotations

import json
import math
import os
import pathlib
from typing import Any

import numpy as np

from marlax.envs.grid import base_goal_features
from marlax.errors import MarlaxError

BACKENDS = ("onnx", "numpy")
FORMAT_VERSION = 1
LAYER_NORM_EPS = 1e-6  # flax.linen.LayerNorm's default


def load(export_dir: str | os.PathLike, backend: str = "onnx") -> Runtime:
    """The exported actor in ``export_dir`` run by ``backend`` (``"onnx"`` or ``"numpy"``)."""
    if backend not in BACKENDS:
        raise MarlaxError(f"unknown runtime backend {backend!r}; allowed: {', '.join(BACKENDS)}")
    folder = pathlib.Path(export_dir)
    path = folder / "policy.json"
    if not path.is_file():
        raise MarlaxError(f"{str(folder)!r} is not a policy export (it has no policy.json)")
    try:
        description = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise MarlaxError(f"{path} is not valid JSON (line {err.lineno})") from None
    version = description.get("format_version")
    if version != FORMAT_VERSION:
        raise MarlaxError(
            f"{path} has export format version {version!r}; this runtime reads {FORMAT_VERSION}"
        )
    if backend == "onnx":
        evaluate: Any = _Onnx(folder / "policy.onnx", description)
    else:
        with np.load(folder / "params.npz") as data:
            arrays = {name: data[name] for name in data.files}
        evaluate = _numpy_network(description, _tree(arrays))
    return Runtime(description, evaluate, backend)


class Runtime:
    """An exported actor: logits, greedy actions and, for the base/goal worlds, observations.

    Attributes:
        description: ``policy.json``.
        backend: ``"onnx"`` or ``"numpy"``.
        num_agents, obs_dim, action_dim: ``N``, ``D`` (the world's, before any agent id), ``A``.
        carry_size: ``H``, the recurrent state's width (0: feed-forward).
        moves: ``[A, 2]`` each action's displacement (px on the continuous world).
        targets: ``[2, 2]`` robot ``i``'s target in this model's task.
        success_radius, collision_radius: from the world options (px).
    """

    def __init__(self, description: dict[str, Any], evaluate: Any, backend: str):
        self.description = description
        self.backend = backend
        self._evaluate = evaluate
        policy = description["policy"]
        self.num_agents = int(policy["num_agents"])
        self.obs_dim = int(policy["obs_dim"])
        self.action_dim = int(policy["action_dim"])
        self.carry_size = int(description["network"]["carry_size"])
        self._masked = np.float32(policy["masked_logit"])
        world, observation = description["world"], description["observation"]
        self._features = observation.get("function") is not None
        if self._features:
            self.moves = np.asarray(description["actions"]["moves"], np.float32)
            self.targets = np.asarray(world["targets"], np.float32)
            self.success_radius = float(world["success_radius"])
            self.collision_radius = float(world["collision_radius"])
            self._observation = (
                observation["observation"],
                bool(observation["normalize"]),
                bool(observation["self_first"]),
                float(observation["size"]),
            )
        self._carry = self.initial_carry((1,))

    def initial_carry(self, batch_shape: tuple[int, ...] = ()) -> np.ndarray:
        """Zero recurrent state ``[*batch_shape, N, H]``, the state at an episode's first step."""
        return np.zeros((*batch_shape, self.num_agents, self.carry_size), np.float32)

    def step(
        self, obs: np.ndarray, carry: np.ndarray | None = None, mask: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """``obs [N, D]`` or ``[B, N, D]``, ``carry`` of the same lead shape ``[..., N, H]`` (None:
        zeros), ``mask [..., N, A]`` -> masked ``logits [..., N, A]`` float32 and the next carry."""
        obs = np.asarray(obs, np.float32)
        if obs.shape[-2:] != (self.num_agents, self.obs_dim) or obs.ndim not in (2, 3):
            raise MarlaxError(
                f"observations must be [N, D] or [B, N, D] with N={self.num_agents}, D={self.obs_dim}; "
                f"got {list(obs.shape)}"
            )
        single = obs.ndim == 2
        batch = obs[None] if single else obs
        lead = batch.shape[0]
        if carry is None:
            carry = self.initial_carry((lead,))
        else:
            carry = np.asarray(carry, np.float32)
            carry = carry[None] if single else carry
            if carry.shape != (lead, self.num_agents, self.carry_size):
                raise MarlaxError(
                    f"carry must be [..., N, H] = [..., {self.num_agents}, {self.carry_size}] like the "
                    f"observations; got {list(carry.shape)}"
                )
        if mask is not None:
            mask = np.asarray(mask, bool)
            mask = mask[None] if single else mask
            if mask.shape != (lead, self.num_agents, self.action_dim):
                raise MarlaxError(
                    f"mask must be [..., N, A] = [..., {self.num_agents}, {self.action_dim}]; "
                    f"got {list(mask.shape)}"
                )
        logits, carry = self._evaluate(batch, mask, carry)
        if mask is not None and self.backend == "numpy":
            logits = np.where(mask, logits, self._masked)
        logits = np.asarray(logits, np.float32)
        return (logits[0], carry[0]) if single else (logits, carry)

    def logits(
        self, obs: np.ndarray, mask: np.ndarray | None = None, carry: np.ndarray | None = None
    ) -> np.ndarray:
        """Masked logits ``[..., N, A]`` float32 of ``obs [N, D]`` or ``[B, N, D]`` (see :meth:`step`)."""
        return self.step(obs, carry, mask)[0]

    def act(
        self, obs: np.ndarray, mask: np.ndarray | None = None, carry: np.ndarray | None = None
    ) -> np.ndarray:
        """Greedy actions ``[..., N]`` int: the argmax of the masked logits (the first on ties)."""
        return np.argmax(self.logits(obs, mask, carry), axis=-1)

    def observe(self, positions: np.ndarray) -> np.ndarray:
        """``[2, D]`` float32: the world's observation of two robots at ``positions [2, 2]`` (px)."""
        if not self._features:
            raise MarlaxError(
                f"this export's world {self.description['world']['id']} has no position features; "
                "observe works for base_goal-v0 and base_goal_continuous-v0"
            )
        observation, normalize, self_first, size = self._observation
        pos = np.asarray(positions, np.float32)
        if pos.shape != (2, 2):
            raise MarlaxError(f"positions must be [2, 2] (two robots' x, y); got {list(pos.shape)}")
        return base_goal_features.observe(pos, self.targets, observation, normalize, self_first, size, xp=np)

    def reset(self) -> None:
        """Zero the recurrent state :meth:`decide` keeps (at the start of an episode)."""
        self._carry = self.initial_carry((1,))

    def decide(self, positions: np.ndarray, index: int) -> int:
        """Robot ``index``'s greedy action from both robots' ``positions [2, 2]`` (px): :meth:`observe`
        then the team's logits; a recurrent actor's state is kept between calls (:meth:`reset`)."""
        obs = self.observe(positions)[None]  # [1, 2, D]
        logits, carry = self._evaluate(obs, None, self._carry)
        self._carry = carry
        return int(np.argmax(logits[0, index]))


class _Onnx:
    """``policy.onnx`` on onnxruntime's CPU provider, one thread (a robot's small batches)."""

    def __init__(self, path: pathlib.Path, description: dict[str, Any]):
        import onnxruntime

        if not path.is_file():
            raise MarlaxError(f"{str(path.parent)!r} has no policy.onnx")
        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = 1
        options.inter_op_num_threads = 1
        self.session = onnxruntime.InferenceSession(
            str(path), sess_options=options, providers=["CPUExecutionProvider"]
        )
        self.recurrent = int(description["network"]["carry_size"]) > 0
        policy = description["policy"]
        self.agents_actions = (int(policy["num_agents"]), int(policy["action_dim"]))
        self.all_actions = np.ones((1, *self.agents_actions), bool)

    def __call__(self, obs, mask, carry):
        if mask is None:  # the graph's mask input is required: every action available
            if self.all_actions.shape[0] != obs.shape[0]:
                self.all_actions = np.ones((obs.shape[0], *self.agents_actions), bool)
            mask = self.all_actions
        feeds = {"obs": obs, "mask": mask}
        if not self.recurrent:
            (logits,) = self.session.run(["logits"], feeds)
            return logits, carry
        feeds["carry"] = carry
        logits, carry = self.session.run(["logits", "carry_out"], feeds)
        return logits, carry


def _tree(arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    """``{"a/b/c": array}`` -> nested dicts (the inverse of the export's flattening)."""
    tree: dict[str, Any] = {}
    for name, value in arrays.items():
        *path, leaf = name.split("/")
        node = tree
        for key in path:
            node = node.setdefault(key, {})
        node[leaf] = value.astype(np.float32)
    return tree


def _numpy_network(description: dict[str, Any], params: dict[str, Any]) -> Any:
    kind = description["network"]["kind"]
    if kind == "mlp":
        return _MLP(description, params["params"])
    if kind == "linear":
        return _Linear(description, params)
    if kind.startswith("mast"):
        return _MAST(description, params)
    raise MarlaxError(f"this runtime has no numpy form of network.kind={kind}")


def _with_id(obs: np.ndarray, agent_id: bool) -> np.ndarray:
    """``obs [B, N, D]`` with agent ``i``'s one-hot id appended when the scheme asks for one."""
    if not agent_id:
        return obs
    b, n, _ = obs.shape
    return np.concatenate([obs, np.broadcast_to(np.eye(n, dtype=np.float32), (b, n, n))], axis=-1)


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


def _relu(x: np.ndarray) -> np.ndarray:
    return np.maximum(x, 0.0)


ACTIVATIONS = {"tanh": np.tanh, "relu": _relu}


class _PerSet:
    """Dense layers per parameter set: ``[K, I, O]`` kernels gathered once to each agent's ``[N, I, O]``."""

    def __init__(self, groups: list[int]):
        self.groups = np.asarray(groups)
        self.shared = int(self.groups.max()) == 0

    def layer(self, dense: dict[str, np.ndarray] | np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """``(kernel, bias)``: ``[I, O]`` and ``[O]`` when every agent shares one set, else per agent
        ``[N, I, O]`` and ``[N, 1, O]``."""
        kernel = dense["kernel"] if isinstance(dense, dict) else dense
        bias = dense.get("bias") if isinstance(dense, dict) else None
        if self.shared:
            return kernel[0], None if bias is None else bias[0]
        return kernel[self.groups], None if bias is None else bias[self.groups][:, None, :]

    def apply(self, x: np.ndarray, layer: tuple[np.ndarray, np.ndarray | None]) -> np.ndarray:
        """``x`` (agent-major ``[N, B, I]``, or ``[B N, I]`` when shared) through one layer."""
        kernel, bias = layer
        out = x @ kernel
        return out if bias is None else out + bias


class _MLP:
    """The ``mlp`` actor: hidden layers, optional GRU, output layer, each agent with its set."""

    def __init__(self, description: dict[str, Any], params: dict[str, Any]):
        net, sharing = description["network"], description["sharing"]
        self.agent_id = bool(sharing["agent_id"])
        self.act = ACTIVATIONS[net["activation"]]
        self.gru = int(net["actor_gru"])
        self.sets = _PerSet(sharing["groups"])
        torso = params["torso"]
        self.hidden = [self.sets.layer(torso[f"Dense_{i}"]) for i in range(len(net["actor_hidden"]))]
        self.out = self.sets.layer(params["out"])
        if self.gru:
            self.gru_input = self.sets.layer(params["gru_input"])
            self.gru_hidden = self.sets.layer(params["gru_hidden"])
            bias = params["gru_candidate_bias"]
            self.candidate_bias = bias[0] if self.sets.shared else bias[self.sets.groups][:, None, :]

    def __call__(self, obs, mask, carry):
        x = _with_id(obs, self.agent_id)
        b, n, _ = x.shape
        sets = self.sets
        # Shared: one [B N, I] matrix product per layer; per agent: agent-major [N, B, I] batches.
        x = x.reshape(b * n, -1) if sets.shared else x.transpose(1, 0, 2)
        for layer in self.hidden:
            x = self.act(sets.apply(x, layer))
        if self.gru:
            h = carry.reshape(b * n, -1) if sets.shared else carry.transpose(1, 0, 2)
            x_r, x_z, x_n = np.split(sets.apply(x, self.gru_input), 3, axis=-1)
            h_r, h_z, h_n = np.split(sets.apply(h, self.gru_hidden), 3, axis=-1)
            r = _sigmoid(x_r + h_r)
            z = _sigmoid(x_z + h_z)
            cand = np.tanh(x_n + r * (h_n + self.candidate_bias))
            x = (1.0 - z) * cand + z * h
            carry = x.reshape(b, n, -1) if sets.shared else x.transpose(1, 0, 2)
        out = sets.apply(x, self.out)
        logits = out.reshape(b, n, -1) if sets.shared else out.transpose(1, 0, 2)
        return logits, carry


class _Linear:
    """The ``linear`` actor: ``w[a] . x (+ b)`` per agent, or the joint form's marginal maxima."""

    def __init__(self, description: dict[str, Any], params: dict[str, Any]):
        net, sharing = description["network"], description["sharing"]
        self.agent_id = bool(sharing["agent_id"])
        self.joint = bool(net["joint"])
        self.num_agents = int(description["policy"]["num_agents"])
        self.action_dim = int(description["policy"]["action_dim"])
        groups = np.asarray(sharing["groups"])
        w, b = params["w"], params.get("b")
        if self.joint:
            self.w, self.b = w[0].T.copy(), None if b is None else b[0]  # [D, A ** N], []
        else:
            self.w = w[groups].transpose(0, 2, 1).copy()  # [N, D, A]
            self.b = None if b is None else b[groups][:, None, None]  # [N, 1, 1]

    def __call__(self, obs, mask, carry):
        x = _with_id(obs, self.agent_id)
        if self.joint:
            q = x[:, 0, :] @ self.w  # [B, A ** N]
            if self.b is not None:
                q = q + self.b
            n = self.num_agents
            grid = q.reshape(q.shape[0], *(self.action_dim,) * n)  # one axis per agent, agent 0 first
            out = [grid.max(axis=tuple(1 + j for j in range(n) if j != i)) for i in range(n)]
            return np.stack(out, axis=-2), carry
        h = x.transpose(1, 0, 2) @ self.w  # [N, B, A]
        if self.b is not None:
            h = h + self.b
        return h.transpose(1, 0, 2), carry


def _dense(x: np.ndarray, p: dict[str, np.ndarray]) -> np.ndarray:
    return x @ p["kernel"] + p["bias"]


def _layer_norm(x: np.ndarray, p: dict[str, np.ndarray]) -> np.ndarray:
    # flax's LayerNorm with its defaults: variance as E[x^2] - E[x]^2 (clipped at 0), eps 1e-6.
    mean = x.mean(-1, keepdims=True)
    var = np.maximum((x * x).mean(-1, keepdims=True) - mean * mean, 0.0)
    return (x - mean) / np.sqrt(var + LAYER_NORM_EPS) * p["scale"] + p["bias"]


def _row_ff(x: np.ndarray, p: dict[str, Any]) -> np.ndarray:
    # flax numbers the layers as they are built: the outer Dense(d) is Dense_0, the inner Dense_1.
    return _dense(_relu(_dense(x, p["Dense_1"])), p["Dense_0"])


def _attention(x: np.ndarray, y: np.ndarray, p: dict[str, Any]) -> np.ndarray:
    """flax's multi-head dot-product attention, queries ``x [B, n, d]`` over ``y [B, m, d]``."""
    q = np.einsum("bnd,dhk->bnhk", x, p["query"]["kernel"]) + p["query"]["bias"]
    k = np.einsum("bmd,dhk->bmhk", y, p["key"]["kernel"]) + p["key"]["bias"]
    v = np.einsum("bmd,dhk->bmhk", y, p["value"]["kernel"]) + p["value"]["bias"]
    q = q / np.float32(math.sqrt(q.shape[-1]))
    logits = np.einsum("bnhk,bmhk->bhnm", q, k)
    logits = logits - logits.max(-1, keepdims=True)
    weights = np.exp(logits)
    weights = weights / weights.sum(-1, keepdims=True)
    mixed = np.einsum("bhnm,bmhk->bnhk", weights, v)
    return np.einsum("bnhk,hkd->bnd", mixed, p["out"]["kernel"]) + p["out"]["bias"]


def _mab(x: np.ndarray, y: np.ndarray, p: dict[str, Any]) -> np.ndarray:
    h = _layer_norm(x + _attention(x, y, p["MultiHeadDotProductAttention_0"]), p["LayerNorm_0"])
    return _layer_norm(h + _row_ff(h, p["RowFF_0"]), p["LayerNorm_1"])


def _row_block(x: np.ndarray, p: dict[str, Any]) -> np.ndarray:
    h = _layer_norm(x, p["LayerNorm_0"])
    return _layer_norm(h + _row_ff(h, p["RowFF_0"]), p["LayerNorm_1"])


def _joint_block(x: np.ndarray, p: dict[str, Any]) -> np.ndarray:
    flat = x.reshape(x.shape[0], -1)  # [B, n d]
    # As in rFF, the outer Dense(n d) is Dense_0 and the inner one Dense_1.
    mixed = _dense(_relu(_dense(flat, p["Dense_1"])), p["Dense_0"]).reshape(x.shape)
    h = _layer_norm(x + mixed, p["LayerNorm_0"])
    return _layer_norm(h + _row_ff(h, p["RowFF_0"]), p["LayerNorm_1"])


class _MAST:
    """The MAST actors: ``MLP(mixer(SEB(o)))`` then each set's head (see ``marlax.networks.mast``)."""

    def __init__(self, description: dict[str, Any], params: dict[str, Any]):
        net, sharing = description["network"], description["sharing"]
        self.agent_id = bool(sharing["agent_id"])
        self.attention = net["kind"] in ("mast", "mast-i", "mast-g")
        self.act = ACTIVATIONS[net["activation"]]
        self.layers = len(net["actor_hidden"])
        self.torso = params["torso"]["params"]
        groups = np.asarray(sharing["groups"])
        self.head = params["head"][groups]  # [N, F, A]
        self.bias = params["bias"][groups]  # [N, A]

    def __call__(self, obs, mask, carry):
        x = _with_id(obs, self.agent_id)
        seb = self.torso["SharedEmbedding_0"]
        e = _dense(x, seb["embed"])
        if self.attention:
            z = _mab(e, e, seb["SAB_0"]["MAB_0"])
            h = _mab(z, z, self.torso["SAB_0"]["MAB_0"])
        else:
            z = _row_block(e, seb["RowBlock_0"])
            h = _joint_block(z, self.torso["JointBlock_0"])
        mlp = self.torso["MLP_0"]
        for i in range(self.layers):
            h = self.act(_dense(h, mlp[f"Dense_{i}"]))
        return np.einsum("bnf,nfa->bna", h, self.head) + self.bias, carry


__all__ = ["BACKENDS", "Runtime", "load"]
