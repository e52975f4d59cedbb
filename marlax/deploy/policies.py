"""The deployed policies: train the outbound and return models of a family and export them, once.

A family is a pair of presets, one per model of the sim-to-real paper (outbound: bases to
landmarks; return: landmarks to bases). :func:`exported` trains each preset (all its seeds),
exports the seed whose final greedy evaluation returned most, and keeps the export in a cache keyed
by the preset's resolved config and the marlax version, so a demo run again takes the exports
without training (``retrain=True`` trains anew).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

from marlax.errors import MarlaxError

FAMILIES: dict[str, dict[str, str]] = {
    "maac": {"outbound": "maac_outbound", "return": "maac_return"},
    "ppo": {"outbound": "ppo_outbound", "return": "ppo_return"},
}
MODELS = ("outbound", "return")


def cache_root() -> Path:
    """``$MARLAX_DEPLOY_CACHE``, else ``~/.cache/marlax/deploy``."""
    root = os.environ.get("MARLAX_DEPLOY_CACHE") or os.path.join(
        os.path.expanduser("~"), ".cache", "marlax", "deploy"
    )
    return Path(root)


def presets_of(family: str) -> dict[str, str]:
    """``{model: preset}`` of a family, or a one-line error naming the families."""
    if family not in FAMILIES:
        raise MarlaxError(f"unknown policy family {family!r}; allowed: {', '.join(FAMILIES)}")
    return FAMILIES[family]


def config_key(preset: str) -> str:
    """A digest of the preset's resolved config and the marlax version: what the cache is keyed by."""
    import dataclasses

    import marlax
    from marlax.experiment import runner

    config, _ = runner.resolve(preset)
    text = json.dumps({"config": dataclasses.asdict(config), "version": marlax.__version__}, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def best_seed(run_dir: Path) -> int:
    """The seed (its index in the run) with the highest mean return in the final greedy evaluation."""
    import csv

    with open(run_dir / "eval.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["mode"] == "greedy" and r["phase"] == "final"]
    if not rows:
        raise MarlaxError(f"{str(run_dir)!r} has no final greedy evaluation to choose a seed by")
    first = min(int(r["seed"]) for r in rows)  # the csv names seeds train.seed, train.seed + 1, ...
    return int(max(rows, key=lambda r: float(r["return_mean"]))["seed"]) - first


def exported(
    family: str, retrain: bool = False, log: Callable[[str], None] = print, root: Path | None = None
) -> dict[str, Path]:
    """``{model: export folder}`` for the family's two models, trained and exported when the cache
    has no export of the same config."""
    from marlax.deploy.export import export_run
    from marlax.experiment import runner
    from marlax.experiment.rundir import RunDir

    root = root or cache_root()
    out = {}
    for model, preset in presets_of(family).items():
        folder = root / f"{preset}-{config_key(preset)}"
        export = folder / "export"
        if retrain and folder.exists():
            shutil.rmtree(folder)
        if not (export / "policy.json").exists():
            folder.mkdir(parents=True, exist_ok=True)
            config, name = runner.resolve(preset)
            run_path = Path(tempfile.mkdtemp(prefix="run-", dir=folder))
            steps, seeds = config.train.total_steps, config.train.seeds
            log(f"training {preset} ({steps} steps, {seeds} seeds): {run_path}")
            runner.train(config, RunDir(run_path), name, progress=False, log=lambda _: None)
            seed = best_seed(run_path)
            log(f"{model}: exporting seed {seed}, the best of the final greedy evaluation")
            export_run(run_path, export, seed=seed)
            (folder / "run").unlink(missing_ok=True)
            (folder / "run").symlink_to(run_path.name)
        else:
            log(f"{model}: cached export {export}")
        out[model] = export
    return out
