"""The ``curriculum`` config section: the backward curriculum from demonstrations (off by default)."""

from __future__ import annotations

import dataclasses
from typing import Literal

from marlax.fields import check, doc


@dataclasses.dataclass(frozen=True)
class CurriculumConfig:
    """Backward curriculum learning from demonstrations (BMRL paper, section 4.2).

    The paper fixes the draws (a trajectory by ``softmax(-d)`` of its final distance to the goal,
    an offset back from its end by a truncated geometric) but gives neither ``q`` nor the rule that
    raises the level ``t_i``; both are options here, with the defaults chosen in
    ``docs/curriculum.md``.
    """

    demos: str = doc(
        "",
        "demonstrations file (`marlax demos record`), or `script` / `script:NAME`: the run records "
        "`episodes` of them by the world's script when it starts; empty: no curriculum (forward only)",
    )
    episodes: int = doc(32, "with demos=script: episodes the run records (the same for every seed)")
    demo_seed: int = doc(0, "with demos=script: seed of the recorded episodes")
    q: float = doc(0.1, "truncated geometric offset p(k) = q (1 - q)^k for k < t_i, the rest at t_i")
    threshold: float = doc(0.8, "success rate of episodes started at the current level that raises it")
    min_episodes: int = doc(64, "episodes started at a level (per seed) before its success rate is judged")
    level_step: int = doc(1, "steps the level t_i grows by each time it is raised")
    start_level: int = doc(0, "t_0: the first level (0: every start one step before a demo's end)")
    max_level: int = doc(0, "the highest level (0: the longest demonstration's length less one)")
    forward_reference: Literal["reset", "trajectory"] = doc(
        "reset",
        "a start farther from the goal than this switches to a normal reset: a fresh reset drawn "
        "with it, or the demonstration's own first state",
    )
    success_distance: float | None = doc(
        None, "an episode succeeds when it ends at most this far from the goal (null: the world's tolerance)"
    )

    def __post_init__(self) -> None:
        check(self.episodes >= 1, f"curriculum.episodes must be >= 1, got {self.episodes}")
        check(self.demo_seed >= 0, f"curriculum.demo_seed must be >= 0, got {self.demo_seed}")
        check(0.0 < self.q <= 1.0, f"curriculum.q must be in (0, 1], got {self.q}")
        check(0.0 <= self.threshold <= 1.0, f"curriculum.threshold must be in [0, 1], got {self.threshold}")
        check(self.min_episodes >= 1, f"curriculum.min_episodes must be >= 1, got {self.min_episodes}")
        check(self.level_step >= 1, f"curriculum.level_step must be >= 1, got {self.level_step}")
        check(self.start_level >= 0, f"curriculum.start_level must be >= 0, got {self.start_level}")
        check(self.max_level >= 0, f"curriculum.max_level must be >= 0, got {self.max_level}")
        check(
            self.success_distance is None or self.success_distance >= 0,
            f"curriculum.success_distance must be null or >= 0, got {self.success_distance}",
        )

    @property
    def enabled(self) -> bool:
        """Whether training starts episodes from the demonstrations."""
        return bool(self.demos)

    @property
    def script(self) -> str | None:
        """The script that records the run's demonstrations (``""``: the world's own), or ``None``
        when they come from a file."""
        kind, _, name = self.demos.partition(":")
        return name if kind == "script" else None
