"""Area coverage: conformance, rules on hand-built states, and invariants over random play."""

from __future__ import annotations

import collections
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import marlax
from marlax.envs.grid import coverage as cov
from marlax.errors import MarlaxError
from tests.envs.conformance import check_env

H = W = 5
N = 3
T = 16
STEP_R = -0.05
PROPERTY = settings(max_examples=12, deadline=None, derandomize=True, database=None)


@functools.cache
def env() -> cov.AreaCoverage:
    """The environment most tests share: random 5x5 maps, 3 agents, egocentric tokens."""
    return marlax.make("coverage-v0", random_map=True, observation="egocentric", max_steps=T)


@functools.cache
def jitted():
    e = env()
    return jax.jit(e.reset), jax.jit(e.step), jax.jit(e.observe), jax.jit(e.tile_codes)


@functools.cache
def play():
    """``play(key, actions [T, N]) -> (states [T+1], rewards [T, N], terminated [T], ...)``, no resets."""
    e = env()

    def run(key, actions):
        _, state = e.reset(key)

        def body(state, act):
            _, new, reward, terminated, truncated, info = e.step(key, state, act)
            return new, (new, reward, terminated, truncated, info)

        _, (states, rewards, terminated, truncated, info) = jax.lax.scan(body, state, actions)
        states = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a[None], b]), state, states)
        return states, rewards, terminated, truncated, info

    return jax.jit(run)


def build(walls, pos, heading):
    return env().init_state(np.asarray(walls, bool), np.asarray(pos), np.asarray(heading))


def step(state, actions):
    return jitted()[1](jax.random.PRNGKey(0), state, jnp.asarray(actions, jnp.int32))


EMPTY = np.zeros((H, W), bool)


def test_conformance():
    check_env(
        marlax.make(
            "coverage-v0",
            random_map=True,
            observation="egocentric",
            shared_map=True,
            height=4,
            width=6,
            max_steps=8,
        )
    )


def test_spec_and_observation_sizes():
    e = env()
    assert e.spec.obs_dim == 9 * 9 and e.spec.action_dim == 4 and e.spec.agent_types == (0, 0, 0)
    assert e.spec.state_dim == 2 * H * W + 6 * N and not e.spec.shared_reward
    cone = cov.AreaCoverage(height=4, width=6, num_agents=2)
    assert cone.spec.obs_sizes == (4 * 6 + 4,) * 2
    assert cov.AreaCoverage(observation="egocentric", crop_radius=2).spec.obs_dim == 25


# One impossible option combination per rule, with what the one-line error must say.
BAD_OPTIONS = {
    "empty_grid": (dict(height=0), "height and width must be at least 1, got 0x5"),
    "no_agents": (dict(num_agents=0), "num_agents must be at least 1, got 0"),
    "all_walls": (dict(wall_density=1.0), r"wall_density must be in \[0, 1\), got 1.0"),
    "negative_walls": (dict(wall_density=-0.1), r"wall_density must be in \[0, 1\), got -0.1"),
    "more_agents_than_free_tiles": (
        dict(height=2, width=2, num_agents=4),
        "4 agents do not fit on 2x2 with 1 walls; lower num_agents or wall_density",
    ),
    "unknown_observation": (
        dict(observation="topdown"),
        "observation 'topdown' is not one of cone, egocentric",
    ),
    "negative_view_depth": (dict(view_depth=-1), "view_depth must be at least 0, got -1"),
    "even_view_width": (dict(view_width=2), "view_width must be a positive odd number, got 2"),
    "negative_crop": (dict(crop_radius=-1), r"crop_radius must be at least 0 \(0: whole grid\), got -1"),
    "no_steps": (dict(max_steps=0), "max_steps must be at least 1, got 0"),
    "negative_map_seed": (dict(map_seed=-1), "map_seed must be at least 0, got -1"),
}


@pytest.mark.parametrize("options, match", list(BAD_OPTIONS.values()), ids=list(BAD_OPTIONS))
def test_bad_options(options, match):
    with pytest.raises(MarlaxError, match=match) as err:
        marlax.make("coverage-v0", **options)
    assert "\n" not in str(err.value)


def test_forward_turns_and_new_tile_reward():
    state = build(EMPTY, [[2, 2], [0, 0], [4, 4]], [0, 1, 2])
    # Agent 0 moves up onto a new tile, agent 1 turns right (to face down), agent 2 stops.
    _, new, reward, terminated, truncated, info = step(state, [cov.FORWARD, cov.TURN_RIGHT, cov.STOP])
    np.testing.assert_array_equal(new.pos, [[1, 2], [0, 0], [4, 4]])
    np.testing.assert_array_equal(new.heading, [0, 2, 2])
    np.testing.assert_allclose(reward, [5 + STEP_R, STEP_R, STEP_R], rtol=1e-6)
    assert not terminated and not truncated
    assert bool(new.covered[1, 2]) and int(info["agent_collisions"]) == 0
    # Back down onto the covered start tile: the revisit penalty. Turning left from up faces left.
    state = new.replace(heading=jnp.array([2, 2, 2]))
    _, new, reward, *_ = step(state, [cov.FORWARD, cov.TURN_LEFT, cov.STOP])
    np.testing.assert_allclose(reward, [-0.01 + STEP_R, STEP_R, STEP_R], rtol=1e-6)
    assert int(new.heading[1]) == 1


def test_wall_and_edge_collisions():
    walls = EMPTY.copy()
    walls[1, 2] = True
    state = build(walls, [[2, 2], [0, 0], [4, 4]], [0, 3, 1])
    _, new, reward, *_, info = step(state, [cov.FORWARD] * 3)
    np.testing.assert_array_equal(new.pos, state.pos)
    np.testing.assert_allclose(reward, [-1 + STEP_R] * 3, rtol=1e-6)
    assert int(info["wall_collisions"]) == 3 and int(info["agent_collisions"]) == 0


def test_agent_collisions():
    # Two agents into one cell: both stay. The third walks into a cell whose agent stays.
    state = build(EMPTY, [[2, 1], [2, 3], [3, 1]], [1, 3, 0])
    _, new, reward, *_, info = step(state, [cov.FORWARD, cov.FORWARD, cov.FORWARD])
    np.testing.assert_array_equal(new.pos, state.pos)
    np.testing.assert_allclose(reward, [-2 + STEP_R] * 3, rtol=1e-6)
    assert int(info["agent_collisions"]) == 3 and not bool(new.covered[2, 2])
    # Head-on swap fails for both; the stopped agent is not penalised.
    state = build(EMPTY, [[2, 1], [2, 2], [4, 4]], [1, 3, 0])
    _, new, reward, *_ = step(state, [cov.FORWARD, cov.FORWARD, cov.STOP])
    np.testing.assert_array_equal(new.pos, state.pos)
    np.testing.assert_allclose(reward, [-2 + STEP_R, -2 + STEP_R, STEP_R], rtol=1e-6)
    # Following: an agent may enter the cell its agent leaves in the same step.
    state = build(EMPTY, [[2, 1], [2, 2], [4, 4]], [1, 1, 0])
    _, new, reward, *_ = step(state, [cov.FORWARD, cov.FORWARD, cov.STOP])
    np.testing.assert_array_equal(new.pos, [[2, 2], [2, 3], [4, 4]])
    np.testing.assert_allclose(reward, [-0.01 + STEP_R, 5 + STEP_R, STEP_R], rtol=1e-6)


def test_completion_terminates_with_team_reward():
    walls = np.ones((H, W), bool)
    walls[0, :4] = False  # a corridor of four free tiles
    state = build(walls, [[0, 0], [0, 1], [0, 2]], [1, 3, 0])
    _, new, reward, terminated, truncated, info = step(state, [cov.STOP, cov.STOP, cov.TURN_RIGHT])
    assert not terminated and float(info["coverage"]) == pytest.approx(0.75)
    state = new
    _, new, reward, terminated, truncated, info = step(state, [cov.STOP, cov.STOP, cov.FORWARD])
    assert bool(terminated) and not bool(truncated) and bool(info["success"])
    np.testing.assert_allclose(reward, [100 + STEP_R, 100 + STEP_R, 105 + STEP_R], rtol=1e-6)
    assert float(info["coverage"]) == 1.0


def test_truncation_at_time_limit():
    state = build(EMPTY, [[0, 0], [0, 1], [0, 2]], [0, 0, 0]).replace(step=jnp.array(T - 1))
    _, new, _, terminated, truncated, _ = step(state, [cov.STOP] * 3)
    assert bool(truncated) and not bool(terminated) and int(new.step) == T


def test_tile_codes():
    walls = EMPTY.copy()
    walls[1, 1] = True
    # Agent 0 at (2, 2) faces up: it sees (1, 1) wall, (1, 2) agent 1, (1, 3) free.
    state = build(walls, [[2, 2], [1, 2], [4, 0]], [0, 1, 3])
    codes = np.asarray(jitted()[3](state))
    expected = np.full((H, W), cov.UNKNOWN)
    expected[2, 2] = cov.SELF
    expected[1, 1] = cov.WALL
    expected[1, 2] = cov.AGENT_RIGHT  # agent 1 faces right of agent 0's heading
    expected[1, 3] = cov.SEEN
    np.testing.assert_array_equal(codes[0], expected)
    # Agent 1 faces right: (0, 3), (1, 3), (2, 3). Agent 0 is beside it, out of view.
    assert codes[1, 2, 2] == cov.UNKNOWN and codes[1, 1, 3] == cov.SEEN and codes[1, 1, 2] == cov.SELF
    # Agent 2 in the left column faces left: its view is off the grid.
    assert np.sum(codes[2] != cov.UNKNOWN) == 1
    # Relative headings of agents in view: same, right, back, left.
    codes_by_heading = (cov.AGENT_SAME, cov.AGENT_RIGHT, cov.AGENT_BACK, cov.AGENT_LEFT)
    for other_heading, code in enumerate(codes_by_heading):
        s = build(EMPTY, [[2, 2], [1, 2], [4, 4]], [0, other_heading, 0])
        assert int(jitted()[3](s)[0, 1, 2]) == code
    # A start tile seen by another agent is covered.
    s = build(EMPTY, [[2, 2], [4, 4], [3, 2]], [0, 0, 0])
    assert int(jitted()[3](s)[2, 2, 2]) == cov.AGENT_SAME
    s = step(s, [cov.FORWARD, cov.STOP, cov.STOP])[1]
    assert int(jitted()[3](s)[2, 2, 2]) == cov.COVERED


def test_egocentric_crop_faces_up():
    walls = EMPTY.copy()
    walls[2, 1] = True
    # Agent 0 at (2, 2) faces left: the wall is straight ahead, i.e. above the crop centre.
    state = build(walls, [[2, 2], [0, 0], [4, 4]], [3, 0, 0])
    obs = np.asarray(jitted()[2](state)).reshape(N, 9, 9)
    assert obs[0, 4, 4] == cov.SELF and obs[0, 3, 4] == cov.WALL
    assert obs[0, 3, 3] == cov.SEEN and obs[0, 3, 5] == cov.SEEN  # (3, 1) and (1, 1)
    # Agent 1 in the top-left corner facing up: above and left of it lies outside the grid.
    assert np.all(obs[1, :4] == cov.OUTSIDE) and np.all(obs[1, :, :4] == cov.OUTSIDE)
    assert np.all(obs[1, 4:, 4:] > cov.OUTSIDE)


def test_cone_observation_layout():
    e = cov.AreaCoverage()
    _, state = e.reset(jax.random.PRNGKey(0))
    obs = np.asarray(e.observe(state))
    codes = np.asarray(e.tile_codes(state)).reshape(N, -1)
    np.testing.assert_array_equal(obs[:, : H * W], codes)
    np.testing.assert_array_equal(obs[:, H * W :].argmax(-1), state.heading)


def test_fixed_and_random_maps():
    fixed = cov.AreaCoverage(map_seed=3)
    a = fixed.reset(jax.random.PRNGKey(0))[1]
    b = fixed.reset(jax.random.PRNGKey(1))[1]
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b), strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(cov.AreaCoverage(map_seed=4).fixed_walls, fixed.fixed_walls)
    moving = cov.AreaCoverage(map_seed=3, random_start=True)
    reset = jax.jit(jax.vmap(moving.reset))
    starts = reset(jax.random.split(jax.random.PRNGKey(0), 8))[1]
    assert (np.asarray(starts.walls) == fixed.fixed_walls).all()
    assert len({np.asarray(p).tobytes() for p in starts.pos}) > 1
    c = jitted()[0](jax.random.PRNGKey(0))[1]
    d = jitted()[0](jax.random.PRNGKey(1))[1]
    assert not np.array_equal(c.walls, d.walls)


def test_map_pools_hold_out_maps_training_never_sees():
    keys = jax.random.split(jax.random.PRNGKey(0), 400)

    def maps(**options):
        env = cov.AreaCoverage(random_map=True, map_seed=5, **options)
        walls = np.asarray(jax.jit(jax.vmap(lambda k: env.reset(k)[1].walls))(keys))
        return {w.tobytes() for w in walls}

    pool, heldout = maps(map_pool=4), maps(map_pool=4, heldout_maps=True)
    assert len(pool) == 4 and len(heldout) == 4 and not pool & heldout
    assert len(maps()) > 100  # without a pool, every reset draws a fresh map
    with pytest.raises(MarlaxError, match="set random_map=true"):
        cov.AreaCoverage(map_pool=4)
    with pytest.raises(MarlaxError, match="needs map_pool"):
        cov.AreaCoverage(random_map=True, heldout_maps=True)


def test_evaluation_can_play_a_world_of_its_own(tmp_path):
    """``train.eval_options`` evaluate in the world they make: here the held-out maps."""
    from marlax.experiment import config as cfg
    from marlax.experiment import runner

    options = {"random_map": True, "map_pool": 3, "max_steps": 5}
    config = cfg.from_dict(
        {"env": {"id": "coverage-v0", "options": options}, "train": {"eval_options": {"heldout_maps": True}}}
    )
    train_world = marlax.make("coverage-v0", **options)
    world = runner.evaluation_world(config, train_world)
    assert world.heldout_maps and not train_world.heldout_maps
    assert runner.evaluation_world(config, train_world) is world  # built once
    bad = cfg.apply(config, {"train": {"eval_options": {"num_agents": 2}}})
    with pytest.raises(MarlaxError, match="num_agents"):
        runner.evaluation_world(bad, train_world)


def _reachable(walls: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """Breadth-first search over free tiles from ``start``."""
    seen = np.zeros_like(walls)
    seen[start] = True
    queue = collections.deque([start])
    while queue:
        r, c = queue.popleft()
        for dr, dc in cov.DIRS:
            rr, cc = r + dr, c + dc
            inside = 0 <= rr < walls.shape[0] and 0 <= cc < walls.shape[1]
            if inside and not walls[rr, cc] and not seen[rr, cc]:
                seen[rr, cc] = True
                queue.append((rr, cc))
    return seen


def test_fixed_maps_are_connected():
    for seed in range(40):
        for density in (0.2, 0.5):
            e = cov.AreaCoverage(height=6, width=7, wall_density=density, map_seed=seed)
            walls, pos = e.fixed_walls, e.fixed_pos
            assert len({tuple(x) for x in pos}) == N and not walls[pos[:, 0], pos[:, 1]].any()
            np.testing.assert_array_equal(_reachable(walls, tuple(pos[0])), ~walls)
            assert walls.sum() >= e.num_walls


@pytest.mark.parametrize("density", [0.2, 0.6])
def test_random_maps_are_connected(density):
    e = cov.AreaCoverage(height=6, width=7, num_agents=3, wall_density=density, random_map=True)
    states = jax.jit(jax.vmap(e.reset))(jax.random.split(jax.random.PRNGKey(7), 200))[1]
    walls, pos = np.asarray(states.walls), np.asarray(states.pos)
    sizes = []
    for w, p in zip(walls, pos, strict=True):
        assert not w[p[:, 0], p[:, 1]].any()
        assert len({tuple(x) for x in p}) == N
        np.testing.assert_array_equal(_reachable(w, tuple(p[0])), ~w)
        assert w.sum() >= e.num_walls or w.sum() == 0
        sizes.append(w.sum())
    assert len(set(sizes)) > 1


@PROPERTY
@given(seed=st.integers(0, 2**31 - 1), actions=st.lists(st.integers(0, 3), min_size=T * N, max_size=T * N))
def test_invariants_under_random_play(seed, actions):
    actions = np.asarray(actions, np.int32).reshape(T, N)
    states, rewards, terminated, truncated, info = jax.device_get(
        play()(jax.random.PRNGKey(seed), jnp.asarray(actions))
    )
    walls = states.walls[0]
    free = ~walls
    assert (states.walls == walls).all()
    live = ~np.concatenate([[False], np.cumsum(terminated)[:-1] > 0])  # steps before the episode ended
    for t in range(T):
        before, after = (jax.tree_util.tree_map(lambda x, i=i: x[i], states) for i in (t, t + 1))
        pos = after.pos
        assert ((pos >= 0) & (pos < [H, W])).all()
        assert not walls[pos[:, 0], pos[:, 1]].any(), "an agent entered a wall"
        assert len({tuple(x) for x in pos}) == N, "two agents share a cell"
        assert (after.covered >= before.covered).all(), "coverage is monotone"
        assert after.covered[pos[:, 0], pos[:, 1]].all() and not (after.covered & walls).any()
        assert ((after.memory != cov.UNKNOWN) >= (before.memory != cov.UNKNOWN)).all()
        if not live[t]:
            continue
        moved = (pos != before.pos).any(-1)
        # Only a forward move changes position, by one step along the heading.
        assert (actions[t][moved] == cov.FORWARD).all()
        np.testing.assert_array_equal(pos[moved], (before.pos + cov.DIRS[before.heading])[moved])
        new_tiles = int(after.covered.sum() - before.covered.sum())
        r = rewards[t] - STEP_R - 100.0 * terminated[t]
        assert np.isclose(r, 5.0).sum() == new_tiles, "+5 exactly for each newly covered tile"
        for i in range(N):
            if moved[i]:
                assert np.isclose(r[i], 5.0) or np.isclose(r[i], -0.01)
            elif actions[t, i] == cov.FORWARD:
                assert np.isclose(r[i], -1.0) or np.isclose(r[i], -2.0)
            else:
                assert np.isclose(r[i], 0.0), "stop and turns earn only the time penalty"
        collisions = int(np.isclose(r, -1.0).sum()), int(np.isclose(r, -2.0).sum())
        assert collisions == (info["wall_collisions"][t], info["agent_collisions"][t])
        assert terminated[t] == (after.covered | walls).all()
        assert np.isclose(info["coverage"][t], after.covered[free].mean())


@PROPERTY
@given(seed=st.integers(0, 2**31 - 1), actions=st.lists(st.integers(0, 3), min_size=N, max_size=N))
def test_rotating_the_world_rotates_nothing_egocentric(seed, actions):
    _, state = jitted()[0](jax.random.PRNGKey(seed))
    state = step(state, [cov.FORWARD, cov.TURN_LEFT, cov.FORWARD])[1]

    def turn(s):
        # Clockwise quarter turn of the square grid: (r, c) -> (c, H - 1 - r), headings + 1.
        r, c = s.pos[:, 0], s.pos[:, 1]
        return s.replace(
            walls=jnp.rot90(s.walls, -1),
            covered=jnp.rot90(s.covered, -1),
            memory=jnp.rot90(s.memory, -1, axes=(1, 2)),
            pos=jnp.stack([c, H - 1 - r], -1),
            heading=(s.heading + 1) % 4,
        )

    observe = jitted()[2]
    np.testing.assert_array_equal(observe(turn(state)), observe(state))
    a = step(state, actions)
    b = step(turn(state), actions)
    np.testing.assert_array_equal(b[0], a[0])
    np.testing.assert_allclose(b[2], a[2])
    for x, y in zip(jax.tree_util.tree_leaves(b[1]), jax.tree_util.tree_leaves(turn(a[1])), strict=True):
        np.testing.assert_array_equal(x, y)


def test_render():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    env().render(jitted()[0](jax.random.PRNGKey(0))[1], ax)
    assert ax.get_title().startswith("step 0")
    plt.close(fig)


class Corridor(cov.AreaCoverage):
    """A 1x5 corridor, one agent at its left end facing up (into the edge), every episode."""

    def __init__(self, max_steps):
        super().__init__(height=1, width=5, num_agents=1, wall_density=0.0, max_steps=max_steps)

    def reset(self, key):
        state = self.init_state(np.zeros((1, 5), bool), np.array([[0, 0]]), np.array([0]))
        return self.observe(state), state


class ScriptedPolicy:
    """Plays the script ``params["actor"] [T]`` in order (the carry counts steps), its last action
    once it runs out; the script is data, so one compiled evaluation plays any script."""

    needs_entities = False

    def initial_carry(self):
        return jnp.zeros((), jnp.int32)

    def act(self, script, key, obs, mask, carry, first, greedy=False, entities=None):
        action = script[jnp.minimum(carry, script.shape[0] - 1)]
        return jnp.full((obs.shape[0],), action), carry + 1


def test_steps_to_cover_is_what_evaluation_reports():
    from marlax.experiment.evaluate import episodes

    limit = 8
    world, policy = Corridor(limit), ScriptedPolicy()
    evaluate = jax.jit(
        lambda script: episodes(world, policy, {"actor": script}, jax.random.PRNGKey(0), 2, "greedy")
    )
    # Hand count: bump into the edge (1), turn right (2), four moves along the corridor (3-6): the
    # fourth move covers the last tile at step 6.
    out = evaluate(
        jnp.array([cov.FORWARD, cov.TURN_RIGHT, cov.FORWARD, cov.FORWARD, cov.FORWARD, cov.FORWARD])
    )
    np.testing.assert_array_equal(out["steps_to_cover"], [6.0, 6.0])
    np.testing.assert_array_equal(out["length"], [6.0, 6.0])
    assert float(out["success"][0]) == 1.0  # an event: the episode covered the map (a rate per episode)
    # Standing still never covers the corridor: the episode limit.
    out = evaluate(jnp.full((6,), cov.STOP))
    np.testing.assert_array_equal(out["steps_to_cover"], [limit, limit])
    assert float(out["success"][0]) == 0.0


def test_steps_to_cover_is_zero_once_the_map_was_covered():
    walls = np.ones((H, W), bool)
    walls[0, :3] = False  # three free tiles, all under the three agents
    _, _, _, terminated, _, info = step(build(walls, [[0, 0], [0, 1], [0, 2]], [0, 0, 0]), [cov.STOP] * 3)
    assert bool(terminated) and float(info["steps_to_cover"]) == 0.0


def scripted_episode(walls, pos, heading, actions):
    """The states of a scripted episode, the built start first."""
    states = [build(walls, pos, heading)]
    for act in actions:
        states.append(step(states[-1], act)[1])
    return states


def test_trajectory_drawing_shades_covered_tiles_and_draws_each_path():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import to_rgb

    from marlax.envs.grid import coverage_render as draw

    walls = EMPTY.copy()
    walls[1, 0] = walls[2, 4] = True
    F, L = cov.FORWARD, cov.TURN_LEFT
    # Agent 0 goes right along row 0, agent 1 left along row 4, agent 2 down then right.
    states = scripted_episode(walls, [[0, 0], [4, 4], [2, 2]], [1, 3, 2], [[F, F, F], [F, F, L], [F, F, F]])
    fig, (ax, by_agent) = plt.subplots(1, 2)
    env().render_trajectory(states, ax)
    env().render_trajectory(states, by_agent, by_agent=True)
    fig.canvas.draw()
    for axes in (ax, by_agent):
        paths = [line for line in axes.get_lines() if line.get_gid() == draw.PATH_GID]
        assert len(paths) == N and sum(line.get_gid() == draw.START_GID for line in axes.get_lines()) == N
        cells = [np.round(np.stack([p.get_ydata(), p.get_xdata()], -1)).astype(int) for p in paths]
        assert cells[0].tolist() == [[0, 0], [0, 1], [0, 2], [0, 3]]
        assert cells[2].tolist() == [[2, 2], [3, 2], [3, 2], [3, 3]]
        patches = collections.Counter(p.get_gid() for p in axes.patches)
        # 3 start tiles + 3 + 3 + 2 tiles entered; the two walls.
        assert patches[draw.COVERED_GID] == 11 and patches[draw.WALL_GID] == 2
    shade = [p.get_facecolor()[:3] for p in ax.patches if p.get_gid() == draw.COVERED_GID]
    assert {tuple(np.round(c, 3)) for c in shade} == {draw.COVERED_SHADE}
    # Division of labour: each covered tile tinted by the agent first on it (4, 4 and 3 tiles).
    tints = collections.Counter(
        tuple(np.round(p.get_facecolor()[:3], 3)) for p in by_agent.patches if p.get_gid() == draw.COVERED_GID
    )
    expected = {
        tuple(np.round(0.5 * np.array(to_rgb(draw.agent_colour(i))) + 0.5, 3)): n
        for i, n in enumerate((4, 4, 3))
    }
    assert tints == expected
    assert [t.get_text() for t in by_agent.get_legend().get_texts()][:N] == [
        "agent 0: first on 4 tiles",
        "agent 1: first on 4 tiles",
        "agent 2: first on 3 tiles",
    ]
    plt.close(fig)
