"""Matplotlib drawing of a football state: a top-down pitch like GRF's mini-map."""

from __future__ import annotations

from typing import Any

import numpy as np

from marlax.envs.football import constants as C
from marlax.envs.football.types import FootballState, Teams

GRASS = (0.30, 0.58, 0.30)
TEAM_COLOURS = ((0.95, 0.85, 0.2), (0.2, 0.45, 0.95))  # left yellow, right blue (GRF's mini-map)


def draw(ax: Any, teams: Teams, state: FootballState, title: str | None = None) -> None:
    """Draw ``state`` on ``ax``: lines, goals, players (agents ringed, the carrier outlined in
    white, keepers as squares), the ball sized by its height, and the score and game mode."""
    from matplotlib.patches import Circle, Rectangle

    ax.clear()
    x, y = C.PITCH_X, C.PITCH_Y
    ax.add_patch(Rectangle((-x - 0.05, -y - 0.05), 2 * x + 0.1, 2 * y + 0.1, facecolor=GRASS, zorder=0))
    line = {"color": "white", "linewidth": 1.0, "zorder": 1}
    ax.plot([-x, x, x, -x, -x], [-y, -y, y, y, -y], **line)
    ax.plot([0, 0], [-y, y], **line)
    ax.add_patch(Circle((0, 0), 0.174, fill=False, edgecolor="white", linewidth=1.0, zorder=1))
    for s in (-1.0, 1.0):
        bx = s * C.BOX_X
        ax.plot([s * x, bx, bx, s * x], [-C.BOX_Y, -C.BOX_Y, C.BOX_Y, C.BOX_Y], **line)
        ax.plot([s * x, s * (x + 0.03)], [-C.GOAL_Y, -C.GOAL_Y], color="white", linewidth=2.5, zorder=1)
        ax.plot([s * x, s * (x + 0.03)], [C.GOAL_Y, C.GOAL_Y], color="white", linewidth=2.5, zorder=1)
        ax.plot([s * (x + 0.03)] * 2, [-C.GOAL_Y, C.GOAL_Y], color="white", linewidth=2.5, zorder=1)
    pos, owner = np.asarray(state.pos), int(state.owner)
    agents = set(np.asarray(teams.controlled).tolist())
    for i, (px, py) in enumerate(pos):
        colour = TEAM_COLOURS[int(teams.team[i])]
        edge = "white" if i == owner else "black"
        if teams.role[i] == C.GK:
            ax.add_patch(
                Rectangle((px - 0.017, py - 0.017), 0.034, 0.034, facecolor=colour, edgecolor=edge, zorder=3)
            )
        else:
            ax.add_patch(Circle((px, py), 0.018, facecolor=colour, edgecolor=edge, linewidth=1.2, zorder=3))
        if i in agents:
            ax.add_patch(Circle((px, py), 0.03, fill=False, edgecolor="red", linewidth=1.2, zorder=3))
    bx, by, bz = np.asarray(state.ball_pos)
    ax.add_patch(Circle((bx, by), 0.01 + 0.1 * float(bz), facecolor="white", edgecolor="black", zorder=4))
    ax.set_xlim(-x - 0.06, x + 0.06)
    ax.set_ylim(y + 0.06, -y - 0.06)  # GRF's mini-map: top is -y
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    score = np.asarray(state.score)
    mode = ("normal", "kick-off", "goal kick", "free kick", "corner", "throw-in", "penalty")[
        int(state.game_mode)
    ]
    head = f"{title}: " if title else ""
    ax.set_title(f"{head}{int(score[0])}-{int(score[1])}, {mode}, step {int(state.step)}", fontsize=8)
