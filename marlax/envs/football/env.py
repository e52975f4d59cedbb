"""``football-v0``: a pure-JAX football world shaped after Google Research Football (GRF).

GRF's pitch and coordinates (``x`` in ``[-1, 1]``, ``y`` in ``[-0.42, 0.42]``, goals at ``x = +-1``
with posts at ``y = +-0.044``; the left team attacks the right goal), its 19 default actions with
their ids, its game modes, its scenarios (``scenarios.py``), its built-in AI's difficulty
(``scripted.py``), its ``simple115v2`` observation (``observer.py``) and its ``scoring`` and
``checkpoints`` rewards. The physics (``physics.py``) is this world's own: no GRF engine code.

Agents: the first ``controlled`` left players (outfield players in the scenario's order, then the
keeper, as GRF's ``number_of_left_players_agent_controls``); every other player, the whole right
team included, plays by the built-in script. Actions ``[N]`` int32, GRF's ids (0 idle .. 18
release_dribble; ``constants.ACTION_NAMES``); all valid, an id outside ``0..18`` acts as idle.

One step: the script decides every player's action, the agents' replace their players'; the
physics moves players and ball and resolves possession; then, in full games, a restart when the
ball went dead:

* goal: the other team kicks off (mode 1) from the centre, every player back at its start
  position, opponents out of the restart circle;
* over a goal line elsewhere: a goal kick (mode 2) by the defending keeper when the attackers
  touched it last, else a corner (mode 4) from the nearer corner;
* over a side line: a throw-in (mode 5) by the other team where it went out.

The restart's taker is placed at the ball, holds it and cannot move; it plays by any kick (or a
short pass after ``RESTART_TIMEOUT`` steps), which returns the game to normal (mode 0).
Opponents stand ``RESTART_CLEARANCE`` away meanwhile. Academy scenarios instead end there: on a
goal, on the ball leaving play and on the right team winning the ball (GRF's academy ends).

Rewards ``[N]`` (``rewards=``): ``scoring``: +1 to every agent when the left team scores, -1 when
it concedes; ``scoring,checkpoints`` adds GRF's checkpoint reward: +0.1 for each of 10 zones of
distance to the opponent goal (thresholds ``0.99 - 0.8 k / 9``) an agent first reaches with its
own player on the ball, and the zones not collected yet when the team scores.

``info`` (scalars, float32 unless said): ``goals_scored``, ``goals_conceded`` (1 on the step of a
goal), ``goal_score`` (their difference: its episode total is the BMRL paper's goal score, +1 a
goal scored, -1 one conceded; evaluation's ``win_rate`` is the share of episodes it ends above 0,
a won match or a scored academy attack), ``out_of_play`` and ``possession_lost`` (1 on the step
the ball left play or the right team won it), ``checkpoint_reward`` (the step's checkpoint reward
summed over agents), ``end_cause`` int32 (0 running, 1 scored, 2 conceded, 3 out of play, 4
possession lost, 5 time limit; nonzero only on the last step, so its episode total is the cause),
``score_left``, ``score_right`` int32. With ``shaping`` (the BMRL paper's terms, ``football/shaping.py``) also
``shaping_<term>`` per named term and ``unshaped_reward`` (summed over agents).

Backward curricula (``marlax.curriculum``, ``docs/curriculum.md``): ``distance_to_goal`` is the
BMRL paper's dist2goal, the ball's distance (in the pitch plane) to the centre ``(1, 0)`` of the
opponent's goal, and 0 once the left team has scored in the episode (``score[0] > 0``), so a
scoring demonstration ends at distance 0 (after a goal a full game restarts at the centre, an
academy episode ends). ``goal_tolerance`` is 0: only a goal reaches it (no ball position short of
the line counts). ``start_from`` starts an episode in a given state with its step count and score
at 0 (so a start after a goal is not already at the goal and ``score_left`` counts the new
episode's goals); the checkpoints collected stay the recorded episode's. The demonstration script
is ``builtin`` (``marlax.envs.scripted``): the built-in AI, at skill 1, plays the agents' players.

Modelled: the ball's height, gravity, bounces, drag and rolling; possession by control,
interception of a passing ball, tackles, sliding tackles and kicks; sticky sprint, dribble and
direction; passes to the best-placed teammate, lofted long and high passes, shots with an error
growing with distance and pressure; the keeper's reach and catch; goals, goal kicks, corners,
throw-ins and kick-offs. Not modelled: offside, fouls and cards (so free kicks (3) and penalties
(6) never happen), body contact between players, fatigue, half time and side changes, GRF's
automatic switching of the controlled player, player skill differences.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from marlax.envs.core import Discrete, Entities, EnvSpec, MultiAgentEnv
from marlax.envs.football import constants as C
from marlax.envs.football import observer, physics, scenarios, scripted, viewer
from marlax.envs.football import shaping as shaping_terms
from marlax.envs.football.ops import argmin, planar_norm, uniform16
from marlax.envs.football.types import FootballState, Teams
from marlax.errors import MarlaxError

REWARDS = ("scoring", "scoring,checkpoints")
GOAL_KICK_X = 1.0 - 5.5 / 52.5  # the edge of the goal area
CORNER = (0.995, 0.415)
THROW_Y = 0.415


class Football(MultiAgentEnv):
    """GRF-like football (see the module docstring for rules, observations, rewards and info)."""

    metric_kinds = {
        "goals_scored": "total",
        "goals_conceded": "total",
        "goal_score": "total",
        "out_of_play": "rate",
        "possession_lost": "rate",
        "checkpoint_reward": "total",
        "end_cause": "total",
        "score_left": "mean",
        "score_right": "mean",
        **{f"shaping_{term}": "total" for term in shaping_terms.TERMS},
        "unshaped_reward": "total",
    }
    episode_rates = {"goal_rate": ("goals_scored", "any"), "win_rate": ("goal_score", "any")}
    goal_tolerance = 0.0  # curricula: only a goal reaches the goal (distance 0)
    demo_script = "builtin"  # envs.scripted: the built-in AI plays the agents' players

    def __init__(
        self,
        scenario: str = "academy_3_vs_1_with_keeper",
        controlled: int = 0,
        difficulty: float = -1.0,
        left_difficulty: float = -1.0,
        rewards: str = "scoring",
        max_steps: int = 0,
        shaping: tuple[str, ...] = (),
        possession_gain: float = 0.02,
        possession_loss: float = 0.01,
        score_for: float = 5.0,
        score_against: float = 1.0,
        out_penalty: float = 0.02,
        pass_forward: float = 0.2,
        pass_backward: float = 0.05,
        yellow_coef: float = 0.05,
        box_reward: float = 0.002,
        near_goal_reward: float = 0.001,
    ):
        """Build the world.

        Args:
            scenario: GRF scenario name (academy_*, 5_vs_5, 11_vs_11_easy_stochastic,
                11_vs_11_hard_stochastic; ``scenarios.SCENARIOS``).
            controlled: agents: the first K left players, outfield first; 0 means every left outfield player.
            difficulty: the right team's built-in AI skill in [0, 1]; -1 means the scenario's
                (GRF's right_team_difficulty).
            left_difficulty: skill in [0, 1] of the left players the agents do not control; -1 means
                the scenario's (GRF's left_team_difficulty).
            rewards: scoring (+1 goal, -1 conceded) or scoring,checkpoints (GRF's checkpoint reward added).
            max_steps: episode limit in steps; 0 means the scenario's (GRF's game_duration).
            shaping: BMRL reward shaping terms (possession, score, out, passes, yellow, position), or none.
            possession_gain: possession term: reward when the left team gains the ball.
            possession_loss: possession term: penalty when the left team loses the ball.
            score_for: score term: reward for a goal scored (replaces the +1).
            score_against: score term: penalty for a goal conceded (replaces the -1).
            out_penalty: out term: penalty per agent when the left team sends the ball out of play.
            pass_forward: passes term: reward for a completed forward pass between left players.
            pass_backward: passes term: reward for a completed backward pass between left players.
            yellow_coef: yellow term: times (opponent cards - ours); always 0 here (no cards modelled).
            box_reward: position term: +- this with the ball in the opponent's / our penalty box.
            near_goal_reward: position term: +- this with the ball near a goal outside the box.
        """
        self.scenario = scenarios.get(scenario)
        if difficulty != -1.0 and not 0.0 <= difficulty <= 1.0:
            raise MarlaxError(
                f"football: difficulty must be in [0, 1] (or -1: the scenario's), got {difficulty}"
            )
        if left_difficulty != -1.0 and not 0.0 <= left_difficulty <= 1.0:
            raise MarlaxError(
                f"football: left_difficulty must be in [0, 1] (or -1: the scenario's), got {left_difficulty}"
            )
        reward_kind = ",".join(part.strip() for part in str(rewards).split(","))
        if reward_kind not in REWARDS:
            raise MarlaxError(f"football: rewards must be one of {', '.join(REWARDS)}, got {rewards!r}")
        if max_steps < 0:
            raise MarlaxError(f"football: max_steps must be 0 (the scenario's) or positive, got {max_steps}")
        self.coefficients = {
            "possession_gain": float(possession_gain),
            "possession_loss": float(possession_loss),
            "score_for": float(score_for),
            "score_against": float(score_against),
            "out_penalty": float(out_penalty),
            "pass_forward": float(pass_forward),
            "pass_backward": float(pass_backward),
            "yellow_coef": float(yellow_coef),
            "box_reward": float(box_reward),
            "near_goal_reward": float(near_goal_reward),
        }
        self.shaping = shaping_terms.check(shaping, self.coefficients)
        skill = self.scenario.difficulty if difficulty == -1.0 else float(difficulty)
        left_skill = self.scenario.left_difficulty if left_difficulty == -1.0 else float(left_difficulty)
        self.teams: Teams = scenarios.build_teams(self.scenario, controlled, skill, left_skill)
        self.difficulty = skill
        self.checkpoints = reward_kind == "scoring,checkpoints"
        self.limit = int(max_steps) if max_steps else self.scenario.limit
        n = len(self.teams.controlled)
        self.controlled = self.teams.controlled
        self.spec = EnvSpec(
            name="football-v0",
            num_agents=n,
            obs_sizes=(observer.OBS_SIZE,) * n,
            action_spaces=(Discrete(C.NUM_ACTIONS),) * n,
            agent_types=tuple(int(self.teams.role[i]) for i in self.controlled),
            episode_limit=self.limit,
            shared_reward=not self.checkpoints,
            state_dim=observer.OBS_SIZE,
            terminates=self.scenario.academy,
        )

    def start_state(self) -> FootballState:
        """The scenario's start state (also what :meth:`reset` returns)."""
        return scenarios.start_state(self.scenario, self.teams)

    def reset(self, key: jax.Array) -> tuple[jax.Array, FootballState]:
        state = self.start_state()
        return self.observe(state), state

    def script(
        self,
        key: jax.Array | None,
        state: FootballState,
        difficulty: jax.Array | None = None,
        noise: jax.Array | None = None,
    ) -> jax.Array:
        """``[P]`` the built-in AI's actions for every player (``scripted.script_actions``)."""
        return scripted.script_actions(key, state, self.teams, difficulty, noise)

    def agent_script(self, key: jax.Array, state: FootballState, difficulty: float = 1.0) -> jax.Array:
        """``[N]`` the built-in AI's actions for the agents' players at skill ``difficulty``: the
        script playing the left team (demonstrations, baselines)."""
        skill = jnp.where(jnp.asarray(self.teams.team) == 0, difficulty, jnp.asarray(self.teams.difficulty))
        return self.script(key, state, skill)[jnp.asarray(self.controlled)]

    def distance_to_goal(self, state: FootballState) -> jax.Array:
        """``[]`` float32: the ball's distance to the opponent's goal centre ``(1, 0)`` (the BMRL
        paper's dist2goal), 0 once the left team has scored in the episode."""
        d = planar_norm(state.ball_pos[:2] - jnp.asarray([1.0, 0.0]))
        return jnp.where(state.score[0] > 0, 0.0, d).astype(jnp.float32)

    def start_from(self, state: FootballState) -> tuple[jax.Array, FootballState]:
        """An episode from ``state`` with its step count and score at 0 (module docstring)."""
        state = state.replace(step=jnp.zeros((), jnp.int32), score=jnp.zeros((2,), jnp.int32))
        return self.observe(state), state

    def step(self, key: jax.Array, state: FootballState, actions: jax.Array):
        p = self.teams.num_players
        noise = uniform16(key, 4 * p + physics.NOISE)  # the step's one draw
        actions = jnp.asarray(actions, jnp.int32)
        actions = jnp.where((actions >= 0) & (actions < C.NUM_ACTIONS), actions, C.IDLE)
        script = self.script(None, state, noise=noise[: 3 * p].reshape(3, p))
        everyone = script.at[jnp.asarray(self.controlled)].set(actions)
        new, events = physics.advance(noise[3 * p :], state, everyone, self.teams)
        goal, out = events["goal"], events["out"]
        scored, conceded = goal == 0, goal == 1
        score = state.score + jnp.stack([scored, conceded]).astype(jnp.int32)
        team = jnp.asarray(self.teams.team)
        # The pass in flight: set by a pass, kept while the ball is free, cleared by a taker or a dead ball.
        passed = events["kicked"] & (events["kind"] != C.SHOT)
        passer = jnp.where(passed, state.owner, state.passer)
        pass_x = jnp.where(passed, state.ball_pos[0], state.pass_x)
        taker = new.owner
        completed = (passer >= 0) & (taker >= 0) & (taker != passer)
        completed = completed & (team[jnp.maximum(passer, 0)] == 0) & (team[jnp.maximum(taker, 0)] == 0)
        forward = new.ball_pos[0] > pass_x
        ended = (taker >= 0) | (goal >= 0) | (out > 0) | (events["kicked"] & ~passed)
        new = new.replace(
            step=state.step + 1,
            score=score,
            passer=jnp.where(ended, -1, passer).astype(jnp.int32),
            pass_x=pass_x.astype(jnp.float32),
        )
        played = new
        owner_team = jnp.where(new.owner >= 0, team[jnp.maximum(new.owner, 0)], -1)
        before = jnp.where(state.owner >= 0, team[jnp.maximum(state.owner, 0)], -1)
        lost = (owner_team == 1) & (before != 1)  # the right team won the ball
        if self.scenario.academy:
            terminated = scored | conceded | (out > 0) | lost
        else:
            new = self._restart(new, goal, out)
            terminated = jnp.zeros((), jnp.bool_)
        truncated = (new.step >= self.limit) & ~terminated

        base = (scored.astype(jnp.float32) - conceded.astype(jnp.float32)) * jnp.ones((self.spec.num_agents,))
        bonus = jnp.zeros((self.spec.num_agents,), jnp.float32)
        if self.checkpoints:
            bonus, collected = self._checkpoint_reward(new, scored)
            new = new.replace(checkpoints=collected)
        cause = jnp.where(
            scored,
            C.SCORED,
            jnp.where(conceded, C.CONCEDED, jnp.where(out > 0, C.OUT_OF_PLAY, C.POSSESSION_LOST)),
        )
        end_cause = jnp.where(terminated, cause, jnp.where(truncated, C.TIME_LIMIT, C.RUNNING)).astype(
            jnp.int32
        )
        info = {
            "goals_scored": scored.astype(jnp.float32),
            "goals_conceded": conceded.astype(jnp.float32),
            "goal_score": scored.astype(jnp.float32) - conceded.astype(jnp.float32),
            "out_of_play": (out > 0).astype(jnp.float32),
            "possession_lost": lost.astype(jnp.float32),
            "checkpoint_reward": jnp.sum(bonus),
            "end_cause": end_cause,
            "score_left": score[0],
            "score_right": score[1],
        }
        reward = base + bonus
        if self.shaping:
            values = shaping_terms.terms(
                self.shaping, self.coefficients, team, state, played, new, goal, out, completed, forward
            )
            n = self.spec.num_agents
            info["unshaped_reward"] = jnp.sum(reward)
            if "score" in values:
                reward = reward - base  # the score term replaces the +1 / -1 scoring reward
            for term, value in values.items():
                reward = reward + value
                info[f"shaping_{term}"] = n * value
        return self.observe(new), new, reward, terminated, truncated, info

    def _checkpoint_reward(self, state: FootballState, scored: jax.Array) -> tuple[jax.Array, jax.Array]:
        """``([N] reward, [N] collected)``: GRF's checkpoint reward for this step."""
        d = planar_norm(state.ball_pos[:2] - jnp.asarray([1.0, 0.0]))
        step = 0.8 / (C.NUM_CHECKPOINTS - 1)
        reached = jnp.clip(jnp.floor((0.99 - d) / step) + 1, 0, C.NUM_CHECKPOINTS).astype(jnp.int32)
        own = state.owner == jnp.asarray(self.controlled)  # [N]
        gained = jnp.where(own, jnp.maximum(reached - state.checkpoints, 0), 0)
        collected = state.checkpoints + gained
        gained = jnp.where(scored, C.NUM_CHECKPOINTS - state.checkpoints, gained)
        collected = jnp.where(scored, C.NUM_CHECKPOINTS, collected)
        return C.CHECKPOINT_REWARD * gained.astype(jnp.float32), collected.astype(jnp.int32)

    def _restart(self, state: FootballState, goal: jax.Array, out: jax.Array) -> FootballState:
        """Set up the restart a dead ball calls for (module docstring); a live ball is left alone."""
        teams = self.teams
        team = jnp.asarray(teams.team)
        keeper = jnp.asarray(teams.keeper)
        bx, by = state.ball_pos[0], state.ball_pos[1]
        side = jnp.where(by >= 0, 1.0, -1.0)
        touch = jnp.maximum(state.last_touch, 0)
        right_line, left_line = out == 1, out == 2
        # Which team restarts, how and where.
        kicker = jnp.where(
            goal >= 0,
            1 - goal,
            jnp.where(
                right_line,
                jnp.where(touch == 0, 1, 0),
                jnp.where(left_line, jnp.where(touch == 1, 0, 1), 1 - touch),
            ),
        )
        goal_kick = (right_line & (touch == 0)) | (left_line & (touch == 1))
        corner = (right_line | left_line) & ~goal_kick
        mode = jnp.where(
            goal >= 0,
            C.KICK_OFF,
            jnp.where(goal_kick, C.GOAL_KICK, jnp.where(corner, C.CORNER, C.THROW_IN)),
        )
        line_x = jnp.where(right_line, 1.0, -1.0)
        spot = jnp.where(
            goal >= 0,
            jnp.zeros(2),
            jnp.where(
                goal_kick,
                jnp.stack([line_x * GOAL_KICK_X, 0.0]),
                jnp.where(
                    corner,
                    jnp.stack([line_x * CORNER[0], side * CORNER[1]]),
                    jnp.stack([jnp.clip(bx, -0.99, 0.99), side * THROW_Y]),
                ),
            ),
        )
        pos = jnp.where(goal >= 0, jnp.asarray(teams.home), state.pos)
        mine = team == kicker
        dist = planar_norm(pos - spot)
        taker = argmin(jnp.where(mine & jnp.where(goal_kick, keeper, ~keeper), dist, physics.BIG))
        taker = jnp.where(
            jnp.any(mine & ~keeper) | goal_kick, taker, argmin(jnp.where(mine, dist, physics.BIG))
        )
        away, size = physics._unit(pos - spot)
        attack = jnp.where(kicker == 0, 1.0, -1.0)
        away = jnp.where((size > 1e-6)[:, None], away, jnp.asarray([-1.0, 0.0]) * attack)
        crowd = ~mine & (dist < C.RESTART_CLEARANCE)
        bound = jnp.asarray([C.PLAYER_BOUND_X, C.PLAYER_BOUND_Y])
        pushed = jnp.clip(spot + away * C.RESTART_CLEARANCE, -bound, bound)
        pos = jnp.where(crowd[:, None], pushed, pos)
        pos = pos.at[taker].set(spot)
        vel = jnp.where(goal >= 0, 0.0, state.vel).at[taker].set(0.0)
        restarted = state.replace(
            pos=pos,
            vel=vel,
            direction=state.direction.at[taker].set(0),
            ball_pos=jnp.concatenate([spot, jnp.zeros((1,))]).astype(jnp.float32),
            ball_vel=jnp.zeros((3,), jnp.float32),
            owner=taker.astype(jnp.int32),
            last_touch=kicker.astype(jnp.int32),
            game_mode=mode.astype(jnp.int32),
            mode_timer=jnp.zeros((), jnp.int32),
        )
        dead = (goal >= 0) | (out > 0)
        return jax.tree_util.tree_map(lambda a, b: jnp.where(dead, a, b), restarted, state)

    def observe(self, state: FootballState) -> jax.Array:
        return observer.simple115v2(state, self.teams)

    def global_state(self, state: FootballState) -> jax.Array:
        return observer.global_state(state, self.teams)

    def action_mask(self, state: FootballState) -> jax.Array:
        return jnp.ones((self.spec.num_agents, C.NUM_ACTIONS), jnp.bool_)

    def entities(self, state: FootballState) -> Entities:
        return observer.entities(state, self.teams)

    def render(self, state: FootballState, ax) -> None:
        viewer.draw(ax, self.teams, jax.device_get(state), title=self.scenario.name)
