"""MASAC's training throughput beside BenchMARL's MASAC at matched settings, in one run, and where
marlax's gradient step spends its time.

The task: simple_spread with 3 agents and continuous actions, 100-step episodes; MASAC with
64x64 networks (actor and critic), one shared parameter set, 128-transition batches and 6 env steps
per gradient step, BenchMARL 1.5.2's off-policy defaults otherwise (every iteration collects 6,000
frames from 10 worlds, then takes 1,000 gradient steps; a 1M-frame buffer). A frame is one step of
one world, as BenchMARL counts it.

* ``marlax``: the ``masac_spread`` preset (the same numbers), one seed on one XLA device, the
  ``marlax train`` flags (``marlax.hostflags``); timed per update (collect, add, 1,000 gradient
  steps) after one warm update.
* ``benchmarl``: BenchMARL's ``Experiment`` with ``MasacConfig`` on VMAS's own ``simple_spread``
  task (its physics and 2-D force actions), CPU torch with ``--torch-threads`` threads, no
  evaluation, no rendering, a csv logger (its video logging and its default wandb logger fail
  here); run in a child process so its torch threads and JAX's do not share one process. An
  iteration is timed between two ``on_batch_collected`` callbacks (train, then collect the next
  batch); the first is dropped.

The two are timed one after the other in the same run, not alternated round by round as the
other scripts do: a BenchMARL iteration takes about 30 s here, in a process of its own; the load
averages before and after go into the JSON.

Then the breakdown: marlax's gradient step cut into its parts, each compiled on its own in a
``lax.scan`` of ``--breakdown-steps`` steps and timed per step (a part includes the ones before
it, so the differences are what each adds): replay sampling, the soft targets (the actor on the
next observations and the twin target critics), the critics' loss and gradient, their Adam step,
the actor's loss, gradient and Adam step, the temperature, the Polyak update (the whole gradient
step); and collection per env step.

    python benchmarks/offpolicy_throughput.py
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402

PRESET = "masac_spread"
HIDDEN = [64, 64]
COLLECT_STEPS = 6  # steps per world in one timed piece of the collection breakdown


def stamp_callback(base: type) -> type:
    """A BenchMARL callback recording when each batch was collected, as a module-level class
    (BenchMARL pickles its callbacks)."""

    class IterationStamps(base):
        def __init__(self):
            super().__init__()
            self.times: list[float] = []

        def on_batch_collected(self, batch):
            self.times.append(time.perf_counter())

    IterationStamps.__qualname__ = IterationStamps.__name__
    globals()[IterationStamps.__name__] = IterationStamps
    return IterationStamps


def benchmarl_child(iters: int, threads: int) -> None:
    """Run BenchMARL's MASAC for ``iters`` iterations; print the iteration times as JSON."""
    import torch

    torch.set_num_threads(threads)
    from benchmarl.algorithms import MasacConfig
    from benchmarl.environments import VmasTask
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.experiment.callback import Callback
    from benchmarl.models.mlp import MlpConfig

    exp = ExperimentConfig.get_from_yaml()
    exp.sampling_device = exp.train_device = exp.buffer_device = "cpu"
    exp.evaluation = False
    exp.render = False
    exp.loggers = ["csv"]
    exp.create_json = False
    exp.checkpoint_interval = 0
    exp.checkpoint_at_end = False
    exp.max_n_iters = iters
    exp.max_n_frames = None
    exp.save_folder = tempfile.mkdtemp(prefix="benchmarl-")
    task = VmasTask.SIMPLE_SPREAD.get_from_yaml()
    algorithm = MasacConfig.get_from_yaml()
    actor, critic = MlpConfig.get_from_yaml(), MlpConfig.get_from_yaml()
    actor.num_cells, critic.num_cells = list(HIDDEN), list(HIDDEN)
    stamps = stamp_callback(Callback)()
    start = time.perf_counter()
    experiment = Experiment(
        task=task,
        algorithm_config=algorithm,
        model_config=actor,
        critic_model_config=critic,
        seed=0,
        config=exp,
        callbacks=[stamps],
    )
    setup_s = time.perf_counter() - start
    experiment.run()
    times = stamps.times
    iteration_s = [b - a for a, b in zip(times, times[1:], strict=False)][1:]
    facts = {
        "frames_per_batch": exp.off_policy_collected_frames_per_batch,
        "n_envs": exp.off_policy_n_envs_per_worker,
        "optimizer_steps": exp.off_policy_n_optimizer_steps,
        "train_batch_size": exp.off_policy_train_batch_size,
        "memory_size": exp.off_policy_memory_size,
        "lr": exp.lr,
        "gamma": exp.gamma,
        "torch_threads": torch.get_num_threads(),
        "setup_s": round(setup_s, 3),
        "iteration_s": [round(s, 4) for s in iteration_s],
    }
    print("BENCHMARL_RESULT " + json.dumps(facts))


def benchmarl(iters: int, threads: int) -> dict:
    """BenchMARL's figures from :func:`benchmarl_child` in a fresh process."""
    script = os.path.abspath(__file__)
    args = [sys.executable, script, "--benchmarl-child", str(iters), "--torch-threads", str(threads)]
    done = subprocess.run(args, capture_output=True, text=True, timeout=3600)
    for line in done.stdout.splitlines():
        if line.startswith("BENCHMARL_RESULT "):
            facts = json.loads(line.split(" ", 1)[1])
            median = common.median(facts["iteration_s"])
            facts["frames_per_second"] = round(facts["frames_per_batch"] / median, 1)
            facts["ms_per_gradient_step_incl_collection"] = round(1e3 * median / facts["optimizer_steps"], 3)
            return facts
    raise RuntimeError(f"BenchMARL's run failed:\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}")


def marlax_learner():
    """The preset's config for one seed and its compiled learner."""
    from marlax.experiment import config as cfg
    from marlax.experiment import presets, runner

    config = cfg.from_dict(cfg.merge(presets.load(PRESET), {"train": {"seeds": 1}}))  # BenchMARL: one
    return config, runner.build_compiled(config)


def marlax_run(config, compiled, repeats: int) -> dict:
    """Seconds per update of the seed-vmapped chunk program ``marlax train`` runs."""
    import jax
    import numpy as np

    from marlax.experiment import runner

    keys = runner.seed_keys(config)
    start = time.perf_counter()
    state = compiled.start(keys)
    chunk = compiled.chunk.lower(compiled.state_spec(keys), np.int32(1)).compile()
    compile_s = time.perf_counter() - start
    active = np.int32(1)
    state, _ = chunk(state, active)  # fills the buffer past learning_starts and trains once
    jax.block_until_ready(state)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        state, metrics = chunk(state, active)
        jax.block_until_ready(metrics)
        times.append(time.perf_counter() - start)
    median = common.median(times)
    return {
        "compile_s": round(compile_s, 3),
        "update_s": [round(s, 4) for s in times],
        "frames_per_second": round(config.algo.batch_steps / median, 1),
        "ms_per_gradient_step_incl_collection": round(1e3 * median / config.algo.gradient_steps, 3),
    }


def breakdown(config, compiled, steps: int, repeats: int) -> dict:
    """Microseconds per gradient step of each cumulative part (see the module docstring), each
    compiled with the options of the learner's chunk."""
    import jax
    import jax.numpy as jnp
    import optax

    from marlax.algos.replay import collect
    from marlax.experiment import runner

    learner = compiled.learner
    state = jax.jit(learner.init)(jax.random.PRNGKey(0))
    state, _ = jax.jit(learner.update)(state)
    carry = (state.params, state.target, state.log_alpha, state.opt_state)
    buffer = state.buffer
    keys = jax.random.split(jax.random.PRNGKey(1), steps)
    groups = jnp.asarray(learner.policy.assignment.groups)
    options = runner.chunk_options(config)
    actor_tx, critic_tx, alpha_tx = learner.optimisers
    total = lambda tree: jax.tree_util.tree_reduce(lambda a, x: a + x.sum(), tree, 0.0)  # noqa: E731

    def upto(part: str):
        def body(c, buffer, key):
            params, target, log_alpha, opt_state = c
            sample_key, target_key, actor_key = jax.random.split(key, 3)
            batch = learner.buffer.sample(buffer, sample_key).experience
            if part == "sample":
                return c, total(batch)
            alpha = jnp.exp(log_alpha)[groups]
            y = learner._targets(params, target, alpha, batch, target_key)
            if part == "targets":
                return c, y.sum()
            (_, _), grads = jax.value_and_grad(learner.critic_loss, has_aux=True)(params["critic"], batch, y)
            if part == "critic_grad":
                return c, total(grads)
            updates, critic_opt = critic_tx.update(grads, opt_state[1], params["critic"])
            critic = optax.apply_updates(params["critic"], updates)
            if part == "critic_adam":
                return (
                    params | {"critic": critic},
                    target,
                    log_alpha,
                    (opt_state[0], critic_opt, opt_state[2]),
                ), 0.0
            (_, entropy), grads = jax.value_and_grad(learner.actor_loss, has_aux=True)(
                params["actor"], critic, alpha, batch, actor_key
            )
            updates, actor_opt = actor_tx.update(grads, opt_state[0], params["actor"])
            actor = optax.apply_updates(params["actor"], updates)
            new = (
                {"actor": actor, "critic": critic},
                target,
                log_alpha,
                (actor_opt, critic_opt, opt_state[2]),
            )
            if part == "actor":
                return new, entropy.sum()
            raise ValueError(part)

        return body

    parts: dict[str, object] = {
        p: upto(p) for p in ("sample", "targets", "critic_grad", "critic_adam", "actor")
    }

    def whole(c, buffer, key):
        (*c, _), info = learner.gradient_step((*c, buffer), key)
        return tuple(c), info

    parts["gradient_step"] = whole
    out = {}
    # The buffer is an argument, not part of the scan's carry: a carried 1M-transition buffer would
    # be copied into the loop once per call.
    for name, body in parts.items():
        fn = jax.jit(
            lambda c, b, k, body=body: jax.lax.scan(lambda c, k: body(c, b, k), c, k),
            compiler_options=options,
        )
        jax.block_until_ready(fn(carry, buffer, keys))
        times = [
            common.timed(lambda fn=fn: jax.block_until_ready(fn(carry, buffer, keys))) for _ in range(repeats)
        ]
        out[name] = round(1e6 * common.median(times) / steps, 1)
    env_steps = COLLECT_STEPS * learner.algo.num_envs

    def collect_body(c, key):
        act = lambda k, o, m: learner._act(state.params["actor"], k, o, m)  # noqa: E731
        obs, env_state, _, stats = collect(learner.vec, act, *c, key, COLLECT_STEPS, True)
        return (obs, env_state), stats.reward

    fn = jax.jit(lambda c, k: jax.lax.scan(collect_body, c, k), compiler_options=options)
    start = (state.obs, state.env_state)
    jax.block_until_ready(fn(start, keys))
    times = [common.timed(lambda: jax.block_until_ready(fn(start, keys))) for _ in range(repeats)]
    out["collection_per_env_step"] = round(1e6 * common.median(times) / (steps * env_steps), 2)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--repeats", type=int, default=3, help="timed iterations per contender (medians)")
    parser.add_argument("--torch-threads", type=int, default=2, help="torch threads for BenchMARL")
    parser.add_argument("--breakdown-steps", type=int, default=1000, help="gradient steps per timed part")
    parser.add_argument("--no-benchmarl", action="store_true", help="marlax only (no reference)")
    parser.add_argument("--benchmarl-child", type=int, default=0, help=argparse.SUPPRESS)
    common.add_output_arg(parser)
    args = parser.parse_args()
    if args.benchmarl_child:
        benchmarl_child(args.benchmarl_child, args.torch_threads)
        return
    common.force_host_devices(1, marlax_flags=True)
    path = common.result_path("offpolicy_throughput", parser, args)
    config, compiled = marlax_learner()
    load = common.load_average()
    mine = marlax_run(config, compiled, args.repeats)
    parts = breakdown(config, compiled, args.breakdown_steps, 3)
    theirs = None if args.no_benchmarl else benchmarl(args.repeats + 2, args.torch_threads)
    result = {
        "benchmark": "offpolicy_throughput",
        "task": "MASAC, simple_spread 3 agents, continuous actions, 64x64 networks, batch 128, "
        "6 env steps per gradient step (BenchMARL's off-policy defaults otherwise)",
        "unit": "frames (env steps of one world) per second, training included",
        "preset": PRESET,
        "settings": {"repeats": args.repeats, "torch_threads": args.torch_threads},
        "results": {"marlax": mine, "benchmarl": theirs},
        "marlax_over_benchmarl": common.ratio(
            mine["frames_per_second"], theirs["frames_per_second"] if theirs else None
        ),
        "breakdown_us_per_gradient_step": parts,
        "load_average_before": load,
        "load_average_after": common.load_average(),
        "machine": common.machine(),
    }
    common.emit(result, path)


if __name__ == "__main__":
    main()
