"""The host loop: compiled chunks of updates, then logs, checkpoints, evaluation, plots.

``train(config, run)`` runs a whole experiment in a run directory; called on a
directory that already holds a checkpoint it resumes from it, and because the
checkpoint is the learner's whole state (keys included), the resumed metrics
equal those of an uninterrupted run. Seeds are one ``vmap`` axis; when several
host devices exist (one per core), the seed axis is sharded across them so each
core trains its own seeds.

The runner speaks to a learner only through :class:`~marlax.algos.base.Learner`
(``init``, ``update_chunk``, its metric names, its policy and ``state.params``),
so a registered learner trains, checkpoints, resumes and evaluates here with no
edit of this module.
"""

from __future__ import annotations

import collections
import dataclasses
import json
import math
import os
import time
import weakref
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import jax
import numpy as np

from marlax import backend
from marlax.algos.base import Learner, Placement, checkpointed, env_axes, resumed
from marlax.curriculum.learner import build_learner
from marlax.envs.core import make
from marlax.errors import MarlaxError
from marlax.experiment import config as cfg
from marlax.experiment import presets
from marlax.experiment.checkpoint import Checkpoints
from marlax.experiment.evaluate import episodes
from marlax.experiment.rundir import EVAL, METRICS, SUMMARY, RunDir, float_rows
from marlax.experiment.tensorboard import open_log

EVAL_SEED_OFFSET = 1_000_003


class TrainingDiverged(RuntimeError):
    """A loss became NaN or infinite; the last good checkpoint is kept."""


def resolve(
    target: str | None, overrides: list[str] | None = None, seeds: int | None = None
) -> tuple[cfg.Config, str]:
    """The config of preset ``target`` (default preset if None) with ``--set`` overrides."""
    name = target or presets.DEFAULT_PRESET
    data = presets.load(name)
    for text in overrides or []:
        data = cfg.merge(data, cfg.parse_override(text))
    if seeds is not None:
        data = cfg.merge(data, {"train": {"seeds": seeds}})
    config = cfg.from_dict(data)
    make(config.env.id, **config.env.options)  # validate the environment and its options now
    return config, name


def seed_slots(num_seeds: int) -> int:
    """Seed slots: the seeds, padded to a multiple of the host devices so every core trains as many.

    The padding slots train further seeds whose results are discarded; they are
    used only when data-parallel training does not fit the config (see
    :func:`data_shards`, which otherwise takes seeds that do not split evenly).
    """
    count = len(jax.devices())
    return num_seeds if num_seeds == 1 else -(-num_seeds // count) * count


def seed_sharding(slots: int) -> jax.sharding.Sharding | None:
    """Shard the seed axis over the host devices (None on a single device)."""
    devices = jax.devices()
    count = len(devices)
    if count == 1 or slots % count:
        return None
    mesh = jax.sharding.Mesh(np.array(devices[:count]), ("seed",))
    return jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("seed"))


@dataclasses.dataclass
class Compiled:
    """A learner and its compiled, seed-vmapped functions over ``slots`` seed slots.

    ``chunk(state, active)`` runs ``learner.chunk_updates`` updates of which the
    first ``active`` (an int32 scalar) take effect; one program serves every chunk.

    ``init`` builds the state on one device; :meth:`start` also places it where
    ``chunk`` expects it (``placement``: the seed sharding, or None when ``init``
    already places it). ``state_shardings`` is where the state's leaves live (a
    sharding, or a tree of them that prefixes the state; None: one device).
    Initialising straight into the seed sharding (``out_shardings`` on ``init``)
    deadlocked XLA:CPU (jax 0.10.2) in the batched QR of the orthogonal
    initialiser whenever a device held several seeds; building on one device and
    moving the result does not.
    """

    learner: Learner
    init: Callable
    chunk: Callable
    sharding: Any
    slots: int
    placement: Any = None
    state_shardings: Any = None

    def start(self, keys: jax.Array) -> Any:
        """The initial state for ``keys [slots, 2]``, placed for ``chunk``."""
        state = self.init(keys)
        return state if self.placement is None else jax.device_put(state, self.placement)

    def state_spec(self, keys: jax.Array) -> Any:
        """Shapes, dtypes and shardings of ``start(keys)``, without computing it (for compiling
        ``chunk`` ahead of time)."""
        spec = jax.eval_shape(self.init, keys)
        if self.state_shardings is None:
            return spec

        def place(sharding: Any, subtree: Any) -> Any:
            return jax.tree_util.tree_map(
                lambda s: jax.ShapeDtypeStruct(s.shape, s.dtype, sharding=sharding), subtree
            )

        is_sharding = lambda x: isinstance(x, jax.sharding.Sharding)  # noqa: E731
        return jax.tree_util.tree_map(place, self.state_shardings, spec, is_leaf=is_sharding)


# XLA:CPU options for programs that run once per run (building the initial state): LLVM level 0 and
# the elemental emitters instead of the fusion emitters. Compiling the LBF preset's initialisation
# took 1.4 s instead of 3.1 s; the program then runs in 24 ms instead of 7 ms. Other backends, where
# this was not measured (and the options do not exist), compile with their defaults.
RUN_ONCE_COMPILER_OPTIONS = {"xla_backend_optimization_level": 0, "xla_cpu_use_fusion_emitters": False}


def run_once_options() -> dict[str, Any] | None:
    """:data:`RUN_ONCE_COMPILER_OPTIONS` on the CPU backend, None elsewhere."""
    return RUN_ONCE_COMPILER_OPTIONS if backend.on_cpu() else None


def chunk_options(config: cfg.Config) -> dict[str, Any] | None:
    """The training chunk's compiler options (None: the process's flags): the learner's own
    choice on the CPU backend (``algo.cpu_chunk_options``, e.g. the off-policy learners' kernels),
    then ``train.xla_options``, which wins option by option."""
    own = getattr(config.algo, "cpu_chunk_options", None) if backend.on_cpu() else None
    return {**(own or {}), **config.train.xla_options} or None


# The name of the vmap axis of seed slots (VecEnv agrees over it on whether to reset).
SEED_AXIS = "seeds"


def data_shards(config: cfg.Config) -> int:
    """Host devices each seed trains on data-parallel: all of them when the seeds do not split
    evenly over the devices (one seed, or 3 seeds on 2 cores) and the learner can split its
    updates (``config.algo.splits_over``), else 1 (seeds sharded instead).

    Splitting every seed's environments instead of padding the seeds wastes no
    compute (3 seeds on 2 cores would otherwise train 4 slots); it costs an
    all-reduce per gradient step.
    """
    count = len(jax.devices())
    algo = config.algo
    splits = getattr(algo, "splits_over", None)
    fits = splits(count, config) if splits is not None else algo.num_envs % count == 0
    return count if count > 1 and config.train.seeds % count and fits else 1


# The learners this process built most recently, by everything that makes their programs: training a
# config again in the same process (a study's repeated config, a run stopped and resumed, an
# evaluation after training) reuses the jitted functions, whose traced and compiled programs JAX
# keeps, instead of tracing and lowering every program again (about 6 s for a tiny config on 2
# cores, even when the executables come from the compilation cache).
_LEARNERS: collections.OrderedDict[str, Compiled] = collections.OrderedDict()
LEARNERS_KEPT = 4


def compile_learner(
    config: cfg.Config, chunk_updates: int | None = None, groups: tuple[int, ...] | None = None
) -> Compiled:
    """:func:`build_compiled`, reusing the one this process last built for the same config, chunk
    length and groups (:data:`LEARNERS_KEPT` of them are kept). A file the config names (a
    curriculum's demonstrations) is part of the key by its size and modification time, so a file
    written again between two trainings builds the learner again."""
    key = learner_key(config, chunk_updates, groups)
    if key in _LEARNERS:
        _LEARNERS.move_to_end(key)
        return _LEARNERS[key]
    compiled = build_compiled(config, chunk_updates, groups)
    _LEARNERS[key] = compiled
    while len(_LEARNERS) > LEARNERS_KEPT:
        _LEARNERS.popitem(last=False)
    return compiled


def learner_key(
    config: cfg.Config, chunk_updates: int | None = None, groups: tuple[int, ...] | None = None
) -> str:
    """What makes :func:`build_compiled`'s programs: the config, chunk length and groups, the files
    the config names (size and modification time) and this process's devices."""
    settings = cfg.to_dict(config)
    files = [[v, *_stamp(v)] for v in _strings(settings) if os.path.isfile(v)]
    return json.dumps(
        [settings, chunk_updates, groups, files, [str(d) for d in jax.devices()]],
        sort_keys=True,
        default=str,
    )


def _strings(tree: Any) -> list[str]:
    """Every string in a nest of dicts, lists and tuples."""
    if isinstance(tree, str):
        return [tree]
    if isinstance(tree, dict):
        tree = list(tree.values())
    if isinstance(tree, (list, tuple)):
        return [s for item in tree for s in _strings(item)]
    return []


def _stamp(path: str) -> tuple[int, int]:
    info = os.stat(path)
    return info.st_size, info.st_mtime_ns


def build_compiled(
    config: cfg.Config, chunk_updates: int | None = None, groups: tuple[int, ...] | None = None
) -> Compiled:
    """Build and ``jit`` the seed-vmapped learner, placed over the host devices.

    Seeds that split evenly over the devices are sharded over them (one share per
    core); otherwise (one seed, or 3 on 2 cores) every seed trains data-parallel, its
    environments split over the devices. ``groups``: the assignment a stage of the run
    decided (``sharing.scheme=seps``, :func:`sharing_stage`); the learner sees it as an
    explicit list of groups, so it needs no knowledge of the stage.
    """
    if groups is not None:
        config = dataclasses.replace(
            config, sharing=dataclasses.replace(config.sharing, scheme=tuple(groups))
        )
    if chunk_updates is not None:
        config = dataclasses.replace(
            config, train=dataclasses.replace(config.train, chunk_updates=chunk_updates)
        )
    env = make(config.env.id, **config.env.options)
    shards = data_shards(config)
    slots = config.train.seeds if shards > 1 else seed_slots(config.train.seeds)
    sharding = None if shards > 1 else seed_sharding(slots)
    local = slots if sharding is None else slots // len(sharding.mesh.devices.flat)  # seeds per device
    # Vmapped seeds agree on whether to reset (VecEnv's sync_axis), so the reset stays a real branch.
    placement = Placement("env" if shards > 1 else None, shards, None if local == 1 else SEED_AXIS)
    learner = build_learner(config, env, placement)  # algos.build, under the curriculum when it is on
    if shards > 1:
        return _data_parallel(config, env, placement, learner, slots)
    init = jax.jit(init_seeds(learner.init, slots), compiler_options=run_once_options())
    options = chunk_options(config)
    if sharding is None:
        chunk = jax.jit(chunk_over_seeds(learner, slots), donate_argnums=0, compiler_options=options)
    else:
        # Each device runs its own seeds (shard_map): nothing crosses devices, the seed axis the
        # reset branch agrees over is the device's own, and one seed per device is not vmapped.
        spec = jax.sharding.PartitionSpec("seed")
        chunk = jax.jit(
            jax.shard_map(
                chunk_over_seeds(learner, local),
                mesh=sharding.mesh,
                in_specs=(spec, jax.sharding.PartitionSpec()),
                out_specs=(spec, spec),
                check_vma=False,
            ),
            donate_argnums=0,
            compiler_options=options,
        )
    return Compiled(learner, init, chunk, sharding, slots, placement=sharding, state_shardings=sharding)


def init_seeds(init: Callable, slots: int) -> Callable:
    """``init`` over a leading axis of keys, one seed after another (``lax.map``), not vmapped.

    A vmapped initialisation of three or more seeds with a GRU actor (the
    orthogonal initialisers' QR decompositions, batched) hung XLA:CPU
    (jax 0.10.2) on one device; seed by seed it does not, and it runs once.
    """
    if slots == 1:
        return over_seeds(init, 1)
    return lambda keys: jax.lax.map(init, keys)


def chunk_over_seeds(learner: Learner, slots: int) -> Callable:
    """``(state [slots, ...], active) -> (state, metrics [slots, U])``: the learner's chunk per seed."""

    def chunk(state: Any, active: jax.Array) -> Any:
        return over_seeds(lambda s: learner.update_chunk(s, active), slots)(state)

    return chunk


def over_seeds(fn: Callable, slots: int) -> Callable:
    """``fn`` mapped over a leading seed axis: ``vmap``, or for one slot a plain call on ``x[0]``
    whose outputs get the axis back (same values, and its ``cond``s stay real branches)."""
    if slots > 1:
        return jax.vmap(fn, axis_name=SEED_AXIS)

    def one(*args):
        out = fn(*jax.tree_util.tree_map(lambda x: x[0], args))
        return jax.tree_util.tree_map(lambda x: x[None], out)

    return one


def _data_parallel(
    config: cfg.Config, env: Any, placement: Placement, learner: Learner, slots: int
) -> Compiled:
    """``slots`` seeds, each with its environments split over ``placement.data_shards`` devices;
    everything else replicated. Which leaves hold environments is derived from the learner's state
    at two environment counts (:func:`~marlax.algos.base.env_axes`)."""
    from jax.sharding import PartitionSpec as P

    shards = placement.data_shards
    mesh = jax.sharding.Mesh(np.array(jax.devices()[:shards]), ("env",))
    # The state's shapes at two environment counts, traced outside the mesh (no data axis).
    probe = dataclasses.replace(placement, data_axis=None)
    wider = dataclasses.replace(
        config, algo=dataclasses.replace(config.algo, num_envs=2 * config.algo.num_envs)
    )
    key = jax.random.PRNGKey(0)
    shapes = [jax.eval_shape(build_learner(c, env, probe).init, key) for c in (config, wider)]
    spec = env_axes(*shapes, "env")
    # Replication is by construction (every update is averaged over shards), so the checker is off.
    init = jax.jit(
        jax.shard_map(
            init_seeds(learner.init, slots), mesh=mesh, in_specs=P(), out_specs=spec, check_vma=False
        ),
        compiler_options=run_once_options(),
    )
    chunk = jax.jit(
        jax.shard_map(
            chunk_over_seeds(learner, slots),
            mesh=mesh,
            in_specs=(spec, P()),
            out_specs=(spec, P()),
            check_vma=False,
        ),
        donate_argnums=0,
        compiler_options=chunk_options(config),
    )
    shardings = jax.tree_util.tree_map(lambda p: jax.sharding.NamedSharding(mesh, p), spec)
    return Compiled(
        learner, init, chunk, jax.sharding.NamedSharding(mesh, P()), slots, state_shardings=shardings
    )


def seed_keys(config: cfg.Config, offset: int = 0, slots: int | None = None) -> jax.Array:
    """``[slots, 2]`` keys (default: one per seed); slot ``s`` uses ``PRNGKey(seed + s + offset)``."""
    count = config.train.seeds if slots is None else slots
    return jax.vmap(jax.random.PRNGKey)(np.arange(count) + config.train.seed + offset)


def real_seeds(config: cfg.Config, tree: Any) -> Any:
    """The leading ``train.seeds`` entries of every leaf (drops padding slots)."""
    return jax.tree_util.tree_map(lambda x: x[: config.train.seeds], tree)


def metric_rows(
    config: cfg.Config, metrics: dict[str, np.ndarray], first_update: int
) -> list[dict[str, Any]]:
    """Rows per seed from chunk metrics ``{name: [S, U]}``: one per update, or with
    ``train.log_every=N`` one per block of updates that ends at a multiple of N or at the chunk's
    end (:func:`block_means`), so a resumed run writes the rows an uninterrupted one does."""
    every = config.train.log_every
    num_seeds, num_updates = metrics["env_steps"].shape
    ends = [u for u in range(num_updates) if (first_update + u + 1) % every == 0 or u == num_updates - 1]
    rows = []
    for s in range(num_seeds):
        start = 0
        for end in ends:
            block = {k: v[s, start : end + 1] for k, v in metrics.items()}
            row: dict[str, Any] = {"seed": config.train.seed + s, "update": first_update + end + 1}
            row.update(block_means(block) if every > 1 else {k: v[0].item() for k, v in block.items()})
            row["env_steps"] = int(row["env_steps"])
            rows.append(row)
            start = end + 1
    return rows


def block_means(block: dict[str, np.ndarray]) -> dict[str, float]:
    """One row for a block of updates ``{name: [B]}``: the last ``env_steps``, ``episodes`` summed,
    ``episode_return`` over the episodes that ended in the block (NaN if none), every other
    metric its mean over the block's updates."""
    row = {k: float(np.mean(v)) for k, v in block.items()}
    row["env_steps"] = block["env_steps"][-1].item()
    if "episodes" in block:
        episodes = block["episodes"].astype(np.float64)
        row["episodes"] = float(episodes.sum())
        if "episode_return" in block:
            returns = np.where(episodes > 0, block["episode_return"], 0.0)
            ended = episodes.sum()
            row["episode_return"] = float((returns * episodes).sum() / ended) if ended else math.nan
    return row


def check_finite(
    metrics: dict[str, np.ndarray], names: tuple[str, ...], first_update: int, kept: int | None
) -> None:
    """Raise :class:`TrainingDiverged` if one of the metrics ``names`` is not finite, saying what was kept."""
    for key in names:
        bad = ~np.isfinite(metrics[key])
        if bad.any():
            seed, update = map(int, np.argwhere(bad)[0])
            kept_text = (
                f"the last good checkpoint (update {kept}) is kept"
                if kept
                else "no checkpoint had been written yet, so none is kept"
            )
            raise TrainingDiverged(
                f"{key} became non-finite at update {first_update + update + 1} (seed index {seed}); "
                f"stopped, {kept_text}"
            )


class Progress:
    """A rich progress bar with env steps/s and the latest mean return (or nothing)."""

    def __init__(self, enabled: bool, total: int, done: int, title: str):
        self.bar = None
        if enabled:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            self.bar = Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("{task.fields[speed]}"),
                TextColumn("return {task.fields[ret]}"),
                TimeRemainingColumn(),
            )
            self.task = self.bar.add_task(title, total=total, completed=done, speed="compiling", ret="-")
            self.bar.start()

    def update(self, done: int, speed: float, ret: float) -> None:
        if self.bar is not None:
            self.bar.update(self.task, completed=done, speed=f"{speed:,.0f} steps/s", ret=f"{ret:.2f}")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()
            self.bar = None


def train(
    config: cfg.Config,
    run: RunDir,
    preset: str = "",
    *,
    progress: bool = True,
    log: Callable[[str], None] = print,
    stop_after_chunks: int | None = None,
    on_chunk: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Train (or resume) ``config`` in ``run``; returns the summary written to ``summary.json``.

    ``on_chunk`` is called after every chunk with ``{"update", "num_updates", "env_steps" (per
    seed), "steps_per_second", "return"}`` (studies draw their progress from it).
    ``stop_after_chunks`` ends the loop early, as an interruption would (tests).
    """
    if not run.is_run():
        if config.sharing.scheme != "seps":  # (seps's groups come from a stage that needs the run)
            # Errors that only building the learner finds (a team partition, a network refusing the
            # sharing) leave no run directory behind: building is Python only, nothing compiles.
            build_learner(config, make(config.env.id, **config.env.options))
        run.create({"preset": preset, **cfg.to_dict(config)})
    compiled = compile_learner(config, groups=sharing_stage(config, run, log))
    checkpoints = Checkpoints(run.checkpoints)
    try:
        return _train(config, run, preset, compiled, checkpoints, progress, log, stop_after_chunks, on_chunk)
    finally:
        checkpoints.close()


def sharing_stage(
    config: cfg.Config, run: RunDir, log: Callable[[str], None] = print
) -> tuple[int, ...] | None:
    """The groups of ``sharing.scheme=seps`` (None for every other scheme): from the run's
    ``seps.json`` when it has one (a resumed run does not pre-train again), else from the
    pre-training stage (:func:`marlax.experiment.seps.stage`, all seeds in one program), whose
    record is written atomically before the learner is built."""
    if config.sharing.scheme != "seps":
        return None
    from marlax.experiment.seps import stage
    from marlax.sharing import seps

    env = make(config.env.id, **config.env.options)
    record = run.read_json(seps.RESULT)
    if not record:
        record = stage(config, env, log)
        run.write_json(seps.RESULT, record)
    return seps.groups_of(record, env.spec.num_agents)


def prepare(config: cfg.Config, compiled: Compiled, keys: jax.Array, pool: ThreadPoolExecutor) -> Future:
    """Start compiling the chunk program (its executable is the returned future's result) and the
    evaluations on ``pool``'s threads.

    Tracing holds Python's lock but XLA's compilation does not, so one program's tracing overlaps
    another's compilation and the caller can build the initial state meanwhile (the LBF benchmark's
    initial state, chunk and evaluator: 12.4-13.3 s instead of 14.6-15.2 s one after another on 2
    cores). A compiled evaluator lands in ``jax.jit``'s own cache, where the later call finds it.
    """
    spec = compiled.state_spec(keys)
    chunk = pool.submit(compile_chunk, config, compiled, spec)
    if compiled.slots == config.train.seeds:  # padded slots are dropped before evaluating
        eval_keys = seed_keys(config, EVAL_SEED_OFFSET)
        for mode in final_modes(config):
            fn = evaluator(compiled.learner, config.train.eval_episodes, mode)
            pool.submit(lambda fn=fn: fn.lower(spec.params, eval_keys).compile())
    return chunk


def compile_chunk(config: cfg.Config, compiled: Compiled, spec: Any) -> Any:
    """The chunk program's executable for states like ``spec``; an option XLA does not know in
    ``train.xla_options`` is a one-line error."""
    try:
        return compiled.chunk.lower(spec, np.int32(compiled.learner.chunk_updates)).compile()
    except jax.errors.JaxRuntimeError as err:
        if config.train.xla_options and "compile option" in str(err):
            raise MarlaxError(f"train.xla_options: {str(err).splitlines()[0]}") from None
        raise


def final_modes(config: cfg.Config) -> tuple[str, str]:
    """The evaluations at the end of a run: the trained policy's (greedy or sampled), then random."""
    return ("greedy" if config.train.eval_greedy else "sample", "random")


def periodic_due(config: cfg.Config, before: int, after: int) -> bool:
    """Whether a chunk that took the run from ``before`` to ``after`` updates crossed a multiple of
    ``train.eval_every`` (periodic evaluations run at the first chunk end at or past each)."""
    every = config.train.eval_every
    return bool(every) and after < config.num_updates and after // every > before // every


def _train(config, run, preset, compiled, checkpoints, progress, log, stop_after_chunks, on_chunk):
    keys = seed_keys(config, slots=compiled.slots)
    done = checkpoints.latest() or 0
    learner = compiled.learner
    chunk_updates = learner.chunk_updates
    start = time.perf_counter()
    with ThreadPoolExecutor(max_workers=3) as pool:
        # The chunk and the final evaluations compile while the initial state is built.
        pending = prepare(config, compiled, keys, pool) if done < config.num_updates else None
        state = compiled.start(keys)
        chunk_fn = pending.result() if pending else None
    compile_seconds = time.perf_counter() - start
    rows: list[dict[str, Any]] = []
    evals: list[dict[str, Any]] = []
    if done:
        state = resumed(learner, checkpoints.restore(done, checkpointed(learner, state)), state)
        rows = [r for r in run.read_rows(METRICS) if int(r["update"]) <= done]
        evals = [r for r in run.read_rows(EVAL) if r.get("phase") == "train" and int(r["update"]) <= done]
        log(f"resuming {run.path} from update {done}/{config.num_updates}")
    batch = config.algo.batch_steps
    bar = Progress(progress, config.num_updates * batch, done * batch, f"{preset or config.env.id}")
    board = open_log(config.train.tensorboard, run.path, done * batch)
    run_seconds = 0.0
    chunks = 0
    trained = 0
    try:
        while done < config.num_updates:
            length = min(chunk_updates, config.num_updates - done)
            active = np.int32(length)
            start = time.perf_counter()
            state, metrics = chunk_fn(state, active)
            metrics = {k: v[:, :length] for k, v in jax.device_get(real_seeds(config, metrics)).items()}
            run_seconds += time.perf_counter() - start
            check_finite(metrics, learner.finite_metrics, done, checkpoints.latest())
            new_rows = metric_rows(config, metrics, done)
            rows.extend(new_rows)
            before, done = done, done + length
            new_evals = []
            if periodic_due(config, before, done):
                new_evals = evaluation_rows(config, learner, real_seeds(config, state).params, done)
                evals.extend(new_evals)
                run.write_rows(EVAL, evals)
            if board is not None:
                board.metrics(new_rows)
                board.evaluations(new_evals)
            run.write_rows(METRICS, rows)
            checkpoints.save(done, checkpointed(learner, state))
            chunks += 1
            returns = metrics["episode_return"][:, -1]
            trained += length * batch * config.train.seeds
            speed = trained / max(run_seconds, 1e-9)
            mean_return = float(np.nanmean(returns)) if np.isfinite(returns).any() else math.nan
            bar.update(done * batch, speed, mean_return)
            if on_chunk is not None:
                on_chunk(
                    {
                        "update": done,
                        "num_updates": config.num_updates,
                        "env_steps": done * batch,
                        "steps_per_second": speed,
                        "return": mean_return,
                    }
                )
            if stop_after_chunks is not None and chunks >= stop_after_chunks and done < config.num_updates:
                bar.close()
                log(f"stopped at update {done}/{config.num_updates}; `marlax train {run.path}` resumes")
                return {"finished": False, "update": done}
        bar.close()
        previous = run.read_json(SUMMARY)
        if previous.get("finished"):
            return previous
        summary = finish(config, run, preset, learner, real_seeds(config, state), rows, evals, log, board)
    finally:
        bar.close()
        if board is not None:
            board.close()
    summary.update(
        compile_seconds=round(compile_seconds, 3),
        train_seconds=round(run_seconds, 3),
        compile_cache=jax.config.jax_compilation_cache_dir,  # a warm cache shortens compile_seconds
    )
    if run_seconds > 0:
        summary["env_steps_per_second"] = round(trained / run_seconds, 1)
    run.write_json(SUMMARY, summary)
    return summary


# Compiled evaluators per policy (the learner's), episode count and mode; weakly keyed, so they go
# with the learner that built them.
_EVALUATORS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def evaluator(learner: Learner, num_episodes: int, mode: str) -> Callable:
    """The jitted, seed-vmapped ``(params [S, ...], keys [S, 2]) -> {name: [S, B]}`` of
    :func:`~marlax.experiment.evaluate.episodes`, built once per learner, episode count and
    mode (later calls reuse its compiled programs)."""
    return policy_evaluator(learner.env, learner.policy, num_episodes, mode)


def policy_evaluator(env: Any, policy: Any, num_episodes: int, mode: str) -> Callable:
    """:func:`evaluator` for a world and a policy (no learner needed)."""
    cache = _EVALUATORS.setdefault(policy, {})
    if (env, num_episodes, mode) not in cache:
        cache[env, num_episodes, mode] = jax.jit(
            jax.vmap(lambda p, k: episodes(env, policy, p, k, num_episodes, mode))
        )
    return cache[env, num_episodes, mode]


def evaluate(
    config: cfg.Config, learner: Learner, params: Any, num_episodes: int, mode: str
) -> dict[str, np.ndarray]:
    """Per-seed evaluation ``{name: [S, B]}`` of batched ``params`` (``[S, ...]``), in the training
    world or, with ``train.eval_options``, the world those options make of it."""
    return evaluate_policy(
        config, evaluation_world(config, learner.env), learner.policy, params, num_episodes, mode
    )


_EVAL_WORLDS: dict[tuple[int, str], Any] = {}


def evaluation_world(config: cfg.Config, env: Any) -> Any:
    """``env``, or with ``train.eval_options`` the world of ``env.options`` updated by them (built
    once per training world and options), which must have ``env``'s agents, observation and action
    sizes (the policy acts in it unchanged)."""
    options = config.train.eval_options
    if not options:
        return env
    key = (id(env), repr(sorted(options.items())))
    if key not in _EVAL_WORLDS:
        world = make(config.env.id, **{**config.env.options, **options})
        mine, theirs = env.spec, world.spec
        for what in ("num_agents", "obs_dim", "action_dim"):
            if getattr(mine, what) != getattr(theirs, what):
                raise MarlaxError(
                    f"train.eval_options change the world's {what} ({getattr(mine, what)} -> "
                    f"{getattr(theirs, what)}); the trained policy cannot act in it"
                )
        _EVAL_WORLDS[key] = (env, world)  # env kept alive so its id is not reused
    return _EVAL_WORLDS[key][1]


def evaluate_policy(
    config: cfg.Config, env: Any, policy: Any, params: Any, num_episodes: int, mode: str
) -> dict[str, np.ndarray]:
    """:func:`evaluate` for a world and a policy (no learner needed)."""
    keys = seed_keys(config, EVAL_SEED_OFFSET, slots=jax.tree_util.tree_leaves(params)[0].shape[0])
    return jax.device_get(policy_evaluator(env, policy, num_episodes, mode)(params, keys))


def evaluation_rows(config: cfg.Config, learner: Learner, params: Any, update: int) -> list[dict[str, Any]]:
    """The periodic evaluation after ``update`` updates: the trained policy's mode, as ``eval.csv`` rows."""
    mode = final_modes(config)[0]
    results = {mode: evaluate(config, learner, params, config.train.eval_episodes, mode)}
    return eval_rows(config, results, "train", update, learner.env)


def eval_rows(
    config: cfg.Config,
    results: dict[str, dict[str, np.ndarray]],
    phase: str,
    update: int,
    env: Any = None,
) -> list[dict[str, Any]]:
    """``eval.csv`` rows: one per mode and seed, with the phase (``train``: periodic, ``final``),
    the update count and env steps per seed, the return's mean and std over episodes, the mean
    of every metric the world reports, and the columns the learner adds from the per-agent
    returns (``algo.eval_columns(agent_return [B, N], env)``, e.g. each team's return)."""
    columns = getattr(config.algo, "eval_columns", None) if env is not None else None
    rows = []
    for mode, res in results.items():
        for s in range(config.train.seeds):
            row = {
                "seed": config.train.seed + s,
                "mode": mode,
                "phase": phase,
                "update": update,
                "env_steps": update * config.algo.batch_steps,
                "episodes": res["return"].shape[1],
                "return_mean": float(res["return"][s].mean()),
                "return_std": float(res["return"][s].std()),
            }
            row.update({k: float(v[s].mean()) for k, v in res.items() if k not in ("return", "agent_return")})
            if columns is not None:  # e.g. each team's return (algo.name=teams)
                row.update({k: float(v.mean()) for k, v in columns(res["agent_return"][s], env).items()})
            rows.append(row)
    return rows


def finish(config, run, preset, learner, state, rows, evals, log, board=None) -> dict[str, Any]:
    """Evaluate the trained policy against uniform random actions; write eval.csv, plot, summary
    (and the final evaluation to TensorBoard when ``board`` is given)."""
    from marlax.experiment.plots import learning_curve

    mode, _ = final_modes(config)
    results = {
        m: evaluate(config, learner, state.params, config.train.eval_episodes, m) for m in final_modes(config)
    }
    final_rows = eval_rows(config, results, "final", config.num_updates, learner.env)
    run.write_rows(EVAL, evals + final_rows)
    if board is not None:
        board.evaluations(final_rows)
    per_seed = results[mode]["return"].mean(axis=1)
    random_return = float(results["random"]["return"].mean())
    learning_curve(
        float_rows(rows),
        run.plots / "learning_curve.png",
        f"{preset or config.env.id}: {config.algo.name}, sharing {config.sharing.scheme}",
        random_return=random_return,
    )
    summary = {
        "finished": True,
        "preset": preset,
        "env": config.env.id,
        "algo": config.algo.name,
        "network": config.network.kind,
        "sharing": config.sharing.scheme,
        "seeds": config.train.seeds,
        "updates": config.num_updates,
        "env_steps_per_seed": config.num_updates * config.algo.batch_steps,
        "eval_mode": mode,
        "eval_return_mean": float(per_seed.mean()),
        "eval_return_std": float(per_seed.std()),
        "eval_return_per_seed": [float(x) for x in per_seed],
        "random_return_mean": random_return,
    }
    log(
        f"evaluation ({mode}, {config.train.eval_episodes} episodes x {config.train.seeds} seeds): "
        f"return {summary['eval_return_mean']:.2f} ± {summary['eval_return_std']:.2f}; "
        f"uniform random policy: {random_return:.2f}"
    )
    return summary


def read_config(run: RunDir) -> tuple[cfg.Config, str]:
    """The config and preset name a run directory was started with."""
    data = run.require_run().config()
    preset = data.pop("preset", "")
    return cfg.from_dict(data), preset
