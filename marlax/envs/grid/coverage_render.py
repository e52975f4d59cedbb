"""Trajectory drawings of one area-coverage episode (the observation-and-policy-design paper's
Figure 5): the grid and its walls, the tiles covered during the episode, each agent's path.

The drawing reads only the per-step states of an episode (``CoverageState``; wrapper states are
unwrapped), so it serves any episode source: a trained policy's
(:func:`marlax.analysis.render.episode_states`), a scripted one, a recorded one.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

COVERED_GID = "covered"
WALL_GID = "wall"
PATH_GID = "path"
START_GID = "start"
COVERED_SHADE = (0.80, 0.80, 0.80)


def agent_colour(index: int) -> str:
    """The colour of agent ``index`` (matplotlib's cycle, as the world's frame renderer uses)."""
    return f"C{index % 10}"


def positions(states: Sequence[Any]) -> np.ndarray:
    """``[T + 1, N, 2]`` (row, col) of each agent in each state."""
    from marlax.envs.wrappers import base_state

    return np.stack([np.asarray(base_state(s).pos) for s in states])


def first_cover(walls: np.ndarray, path: np.ndarray) -> np.ndarray:
    """``[H, W]`` int: the agent that first stood on each tile (start tiles: the agent starting
    there), -1 for tiles no agent reached. ``path`` is ``[T + 1, N, 2]``; agents never share a
    tile, so a step names at most one agent per tile."""
    owner = np.full(walls.shape, -1, int)
    for step in path:
        for agent, (r, c) in enumerate(step):
            if owner[r, c] < 0:
                owner[r, c] = agent
    return owner


def draw_trajectory(states: Sequence[Any], ax: Any, by_agent: bool = False) -> None:
    """Draw the episode ``states`` (reset state first) on ``ax``.

    Walls are black squares (gid ``wall``), tiles covered by the last state light grey squares
    (gid ``covered``), or with ``by_agent`` tinted in the colour of the agent that covered each
    first (the paper's division of labour), each agent's path a line through the cell centres of
    its positions (gid ``path``, one per agent), its start a circle (gid ``start``) and its last
    cell a cross. Row 0 is drawn at the top, as :meth:`AreaCoverage.render` draws it.
    """
    from matplotlib.colors import to_rgb
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch, Rectangle

    from marlax.envs.wrappers import base_state

    last = base_state(states[-1])
    walls, covered = np.asarray(last.walls), np.asarray(last.covered)
    height, width = walls.shape
    path = positions(states)  # [T+1, N, 2]
    owner = first_cover(walls, path)
    for r, c in zip(*np.nonzero(walls), strict=True):
        ax.add_patch(Rectangle((c - 0.5, r - 0.5), 1, 1, color="black", lw=0, gid=WALL_GID))
    for r, c in zip(*np.nonzero(covered & ~walls), strict=True):
        if by_agent and owner[r, c] >= 0:
            # The agent's colour blended halfway to white, so its darker path stays visible on it.
            colour = tuple(0.5 * np.array(to_rgb(agent_colour(int(owner[r, c])))) + 0.5)
        else:
            colour = COVERED_SHADE
        ax.add_patch(Rectangle((c - 0.5, r - 0.5), 1, 1, color=colour, lw=0, gid=COVERED_GID))
    handles = []
    num_agents = path.shape[1]
    for i in range(num_agents):
        rows, cols = path[:, i, 0], path[:, i, 1]
        # A small per-agent offset keeps paths that share a corridor apart.
        shift = (i - (num_agents - 1) / 2) * 0.08
        colour = agent_colour(i)
        (line,) = ax.plot(cols + shift, rows + shift, color=colour, lw=2.0, alpha=0.9, gid=PATH_GID)
        ax.plot(cols[0] + shift, rows[0] + shift, "o", color=colour, ms=9, mec="black", gid=START_GID)
        ax.plot(cols[-1] + shift, rows[-1] + shift, "x", color=colour, ms=8, mew=2)
        tiles = int(np.sum(owner == i)) if by_agent else None
        label = f"agent {i}" + (f": first on {tiles} tiles" if tiles is not None else "")
        handles.append(Line2D([], [], color=colour, lw=2.0, marker="o", mec="black", label=label))
    shade = "tiles tinted by the agent first on them" if by_agent else "covered during the episode"
    handles += [
        Patch(color=COVERED_SHADE, label=shade),
        Patch(color="black", label="wall"),
        Line2D([], [], color="0.3", marker="x", ls="none", label="last cell (circle: start)"),
    ]
    ax.set_xlim(-0.5, width - 0.5)
    ax.set_ylim(height - 0.5, -0.5)
    ax.set_aspect("equal")
    ax.set_xticks(np.arange(-0.5, width, 1), minor=True)
    ax.set_yticks(np.arange(-0.5, height, 1), minor=True)
    ax.grid(which="minor", color="0.7", lw=0.5)
    ax.tick_params(which="both", bottom=False, left=False, labelbottom=False, labelleft=False)
    free = ~walls
    share = float(covered[free].mean()) if free.any() else 1.0
    steps = len(states) - 1
    what = "division of labour" if by_agent else "trajectories"
    ax.set_title(f"{what}: {steps} steps, coverage {share:.0%}", fontsize=9)
    ax.legend(
        handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.01), ncol=2, fontsize=7, frameon=False
    )
