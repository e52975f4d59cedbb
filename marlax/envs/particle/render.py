"""Matplotlib drawing of particle worlds: one circle per entity, coloured by type."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

AGENT_BLUE = (0.35, 0.35, 0.85)
LANDMARK_GREY = (0.25, 0.25, 0.25)
ADVERSARY_RED = (0.85, 0.35, 0.35)
GOOD_GREEN = (0.35, 0.85, 0.35)


def palette(k: int) -> list[tuple[float, float, float]]:
    """``k`` distinct colours (tab10, then evenly spaced hues)."""
    import matplotlib

    if k <= 10:
        cmap = matplotlib.colormaps["tab10"]
        return [tuple(cmap(i)[:3]) for i in range(k)]
    cmap = matplotlib.colormaps["hsv"]
    return [tuple(cmap(i / k)[:3]) for i in range(k)]


def draw_particles(
    ax: Any,
    pos: Any,
    size: np.ndarray,
    colors: Sequence[tuple[float, float, float]],
    filled: Sequence[bool] | None = None,
    title: str | None = None,
) -> None:
    """Draw entities at ``pos [E, 2]`` with radii ``size [E]`` on ``ax``.

    ``filled[e] = False`` draws a ring instead of a disc (used for landmarks
    agents can pass through). The view is square and fits every entity.
    """
    from matplotlib.patches import Circle

    pos = np.asarray(pos, np.float64)
    ax.clear()
    for e in range(pos.shape[0]):
        fill = True if filled is None else bool(filled[e])
        ax.add_patch(
            Circle(
                (float(pos[e, 0]), float(pos[e, 1])),
                float(size[e]),
                facecolor=colors[e] if fill else "none",
                edgecolor="black" if fill else colors[e],
                linewidth=1.0 if fill else 2.0,
                alpha=0.9,
            )
        )
    reach = float(np.max(np.abs(pos) + np.asarray(size)[:, None])) if pos.size else 1.0
    reach = max(reach, 1.0) * 1.05
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach, reach)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title)
