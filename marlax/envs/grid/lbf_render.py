"""Matplotlib drawing of level-based foraging: the grid, food with levels, agents with levels."""

from __future__ import annotations

from typing import Any

import numpy as np

FOOD_GREEN = (0.2, 0.6, 0.25)
AGENT_COLOURS = ((0.25, 0.4, 0.85), (0.85, 0.45, 0.2), (0.55, 0.3, 0.75), (0.15, 0.65, 0.7))


def draw_lbf(
    ax: Any,
    shape: tuple[int, int],
    player_pos: np.ndarray,
    player_level: np.ndarray,
    food_pos: np.ndarray,
    food_level: np.ndarray,
    sight: int = 0,
    title: str | None = None,
) -> None:
    """Draw one frame on ``ax``: cell ``(row, col)`` spans ``[col, col+1] x [row, row+1]``, row 0 on top.

    Food ``[F]`` is a green disc labelled with its level (slots with level 0
    are skipped); agent ``i`` ``[N]`` is a square labelled ``i:level``. With
    ``sight > 0`` each agent's view window is outlined in its colour.
    """
    from matplotlib.patches import Circle, Rectangle

    rows, cols = shape
    ax.clear()
    for r in range(rows + 1):
        ax.plot([0, cols], [r, r], color="0.8", linewidth=0.8, zorder=0)
    for c in range(cols + 1):
        ax.plot([c, c], [0, rows], color="0.8", linewidth=0.8, zorder=0)
    for (r, c), level in zip(np.asarray(food_pos), np.asarray(food_level), strict=True):
        if level <= 0:
            continue
        ax.add_patch(Circle((c + 0.5, r + 0.5), 0.38, facecolor=FOOD_GREEN, edgecolor="black", zorder=2))
        ax.text(
            c + 0.5,
            r + 0.5,
            str(int(level)),
            ha="center",
            va="center",
            color="white",
            fontweight="bold",
            zorder=3,
        )
    for i, ((r, c), level) in enumerate(zip(np.asarray(player_pos), np.asarray(player_level), strict=True)):
        colour = AGENT_COLOURS[i % len(AGENT_COLOURS)]
        ax.add_patch(
            Rectangle(
                (c + 0.12, r + 0.12), 0.76, 0.76, facecolor=colour, edgecolor="black", alpha=0.9, zorder=4
            )
        )
        ax.text(
            c + 0.5,
            r + 0.5,
            f"{i}:{int(level)}",
            ha="center",
            va="center",
            color="white",
            fontsize=8,
            fontweight="bold",
            zorder=5,
        )
        if sight > 0:
            r0, c0 = max(r - sight, 0), max(c - sight, 0)
            r1, c1 = min(r + sight + 1, rows), min(c + sight + 1, cols)
            ax.add_patch(
                Rectangle(
                    (c0, r0),
                    c1 - c0,
                    r1 - r0,
                    fill=False,
                    edgecolor=colour,
                    linestyle="--",
                    linewidth=1.2,
                    zorder=1,
                )
            )
    ax.set_xlim(0, cols)
    ax.set_ylim(rows, 0)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title)
