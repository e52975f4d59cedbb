"""Sharing schemes resolved to an assignment of agents to parameter sets.

Every scheme becomes an :class:`Assignment`: ``groups`` (length N, values in
``0..K-1``) and ``agent_id`` (whether a one-hot agent id is appended to each
observation). Parameters carry a leading ``K`` axis and each agent uses the set
its group names, so NoPS is ``K = N``, FuPS ``K = 1``, FuPS+id ``K = 1`` with
ids, "types" the oracle grouping by ``EnvSpec.agent_types``, and SePS
(``marlax.sharing.seps``) produces ``groups`` in a pre-training stage, so
``"seps"`` alone does not resolve: its groups come from that stage.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from marlax.envs.core import EnvSpec
from marlax.errors import MarlaxError, suggest

SCHEMES = ("none", "full", "full+id", "types", "seps")


@dataclasses.dataclass(frozen=True)
class Assignment:
    """Which parameter set each agent uses.

    Attributes:
        groups: ``[N]`` parameter-set index of each agent, values ``0..K-1``.
        agent_id: append a one-hot agent id to observations.
    """

    groups: tuple[int, ...]
    agent_id: bool = False

    @property
    def num_sets(self) -> int:
        """K, the number of parameter sets."""
        return max(self.groups) + 1

    @property
    def is_identity(self) -> bool:
        """Each agent has its own set, in agent order (no gather needed)."""
        return self.groups == tuple(range(len(self.groups)))


def resolve(scheme: str | Sequence[int], spec: EnvSpec) -> Assignment:
    """Turn a scheme name or an explicit list of groups into an :class:`Assignment`."""
    n = spec.num_agents
    if isinstance(scheme, str):
        if scheme == "none":
            return Assignment(tuple(range(n)))
        if scheme == "full":
            return Assignment((0,) * n)
        if scheme == "full+id":
            return Assignment((0,) * n, agent_id=True)
        if scheme == "types":
            return Assignment(_compact(spec.agent_types))
        if scheme == "seps":
            raise MarlaxError(
                "sharing.scheme=seps takes its groups from the pre-training stage: train a run "
                "(its seps.json), call marlax.experiment.seps.pretrain_and_cluster, or pass the groups"
            )
        raise MarlaxError(
            f"unknown sharing scheme {scheme!r}{suggest(scheme, SCHEMES)}; "
            f"allowed: {', '.join(SCHEMES)} or a list of {n} group indices"
        )
    groups = tuple(int(g) for g in scheme)
    if len(groups) != n:
        raise MarlaxError(f"sharing list has {len(groups)} entries but the environment has {n} agents")
    if min(groups) < 0:
        raise MarlaxError("sharing list entries must be non-negative group indices")
    return Assignment(_compact(groups))


def _compact(labels: Sequence[int]) -> tuple[int, ...]:
    """Relabel arbitrary labels to ``0..K-1`` in order of first appearance."""
    order: dict[int, int] = {}
    return tuple(order.setdefault(int(x), len(order)) for x in labels)
