"""A tiny study (a 2x2 grid of one fast-compiling config) shared by the study tests.

Its grid varies only values that do not change the compiled programs (the first seed and the
number of updates), so its four runs compile once and then load from the compilation cache.
"""

from marlax.studies import spec
from tests.experiment.tiny import TINY

GRID = {"train.seed": [0, 3], "train.total_steps": [256, 384]}
LABELS = [
    "spread-seed-0-steps-256",
    "spread-seed-0-steps-384",
    "spread-seed-3-steps-256",
    "spread-seed-3-steps-384",
]


def tiny_study(runs: list | None = None, budgets: dict | None = None) -> spec.Study:
    """The tiny study: IPPO on simple_spread, 2 seeds per run, 2 periodic evaluations; ``budgets``
    (name -> budget: a quick and a full one) in place of the study's own one."""
    data = {
        "seeds": 2,
        "tasks": {"spread": {"title": "simple_spread (tiny)"}},
        "runs": runs
        or [
            {
                "task": "spread",
                "preset": "ippo_spread",
                "overrides": list(TINY),
                "grid": GRID,
                "names": {
                    "train.seed": {0: "seed 0", 3: "seed 3"},
                    "train.total_steps": {256: "steps 256", 384: "steps 384"},
                },
            }
        ],
        "evaluation": {"periodic": 2},
    }
    if budgets:
        data["budgets"] = budgets
    return spec.from_dict(data, "tiny", "a tiny study")
