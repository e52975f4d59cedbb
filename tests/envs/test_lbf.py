"""Level-based foraging: contract, reference parity with lbforaging 2.0.0, rules and invariants."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import marlax
from marlax.envs.grid.lbf import EAST, LOAD, MOVES, NONE, NORTH, SOUTH, WEST, LBFState, LevelBasedForaging
from marlax.errors import MarlaxError
from marlax.interop.lbf_reference import lbforaging_state, write_lbforaging_state
from tests.envs.conformance import check_env
from tests.reference_packages import require

gym = require("gymnasium")
lbforaging = require("lbforaging")
from lbforaging.foraging.environment import ForagingEnv  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


def reference(grid_observation: bool = False, **kwargs) -> ForagingEnv:
    """A reference env; ``grid_observation`` is switched on after construction (2.0.0 cannot build it)."""
    ref = ForagingEnv(**{"min_player_level": 1, "min_food_level": 1, "max_food_level": None, **kwargs})
    if grid_observation:
        width = 2 * ref.sight + 1
        space = gym.spaces.Box(0.0, np.inf, (3, width, width), np.float32)
        ref._grid_observation = True
        ref.observation_space = gym.spaces.Tuple((space,) * len(ref.players))
    return ref


def test_conformance_partial_sight():
    check_env(marlax.make("lbf-v0", size=5, num_agents=3, num_food=2, sight=2, max_steps=10))


def test_conformance_fixed_levels_grid_observation():
    env = marlax.make(
        "lbf-v0",
        size=6,
        num_agents=3,
        num_food=2,
        fixed_levels=[1, 2, 3],
        grid_observation=True,
        sight=1,
        observe_agent_levels=False,
        max_steps=10,
    )
    assert env.spec.agent_types == (1, 2, 3) and env.spec.num_types == 3
    assert env.spec.obs_dim == 3 * 3 * 3
    check_env(env)


def test_registered_defaults_mirror_foraging_8x8_2p_3f():
    env = marlax.make("lbf-v0")
    assert (env.rows, env.cols, env.n, env.f, env.sight, env.max_steps) == (8, 8, 2, 3, 8, 50)
    assert env.spec.obs_dim == 3 * 3 + 3 * 2 and env.spec.state_dim == 15
    assert env.spec.agent_types == (0, 0) and env.spec.episode_limit == 50
    ref_env, _ = lbforaging_state(_reset(gym.make("Foraging-8x8-2p-3f-v3"), 0))
    for key in (
        "rows",
        "cols",
        "n",
        "f",
        "sight",
        "max_steps",
        "min_player_level",
        "max_player_level",
        "min_food_level",
        "max_food_level",
        "force_coop",
        "penalty",
        "normalize_reward",
    ):
        assert getattr(ref_env, key) == getattr(env, key), key


@pytest.mark.parametrize(
    "options",
    [
        {"size": 2},
        {"num_agents": 0},
        {"num_food": 0},
        {"sight": -1},
        {"fixed_levels": [1]},
        {"fixed_levels": [0, 1]},
        {"max_food_level": -1},
        {"min_player_level": 3},
        {"sizes": 5},
        {"penalty": -0.1},
        {"max_steps": -1},
    ],
)
def test_bad_options_raise(options):
    with pytest.raises(MarlaxError):
        marlax.make("lbf-v0", **options)


def _reset(env, seed):
    env.reset(seed=seed)
    return env


def _snapshot(ref: ForagingEnv) -> tuple:
    """Positions, levels, the food as a set and the step of a reference env."""
    rows, cols = np.nonzero(ref.field)
    food = frozenset(zip(rows.tolist(), cols.tolist(), ref.field[rows, cols].tolist(), strict=True))
    pos = np.asarray([p.position for p in ref.players])
    return pos, np.asarray([p.level for p in ref.players]), food, ref.current_step


def _marlax_snapshot(state: LBFState, i: int) -> tuple:
    level = np.asarray(state.food_level[i])
    fpos = np.asarray(state.food_pos[i])
    food = frozenset((int(r), int(c), int(v)) for (r, c), v in zip(fpos, level, strict=True) if v > 0)
    return np.asarray(state.player_pos[i]), np.asarray(state.player_level[i]), food, int(state.step[i])


def _choose(ref: ForagingEnv, rng: np.random.Generator) -> list[int]:
    """Random actions biased to loading and to walking towards food; a few invalid ones (run as NONE)."""
    food = np.argwhere(ref.field > 0)
    actions = []
    for p in ref.players:
        valid = [a.value for a in ref._valid_actions[p]]
        u = rng.random()
        if u < 0.05:
            actions.append(int(rng.integers(6)))
        elif LOAD in valid and u < 0.8:
            actions.append(LOAD)
        elif u < 0.55 and len(food):
            moves = [a for a in valid if a in (NORTH, SOUTH, WEST, EAST)] or [NONE]
            dist = [np.abs(food - (np.asarray(p.position) + MOVES[a])).sum(-1).min() for a in moves]
            actions.append(int(moves[int(np.argmin(dist))]))
        else:
            actions.append(int(rng.choice(valid)))
    return actions


def _loader_next_to_two_food(ref: ForagingEnv, actions: list[int]) -> bool:
    """Whether an effective LOAD has two food neighbours: the reference's order-dependent case."""
    for p, a in zip(ref.players, actions, strict=True):
        if a == LOAD and any(v.value == LOAD for v in ref._valid_actions[p]):
            r, c = p.position
            near = [(r + dr, c + dc) for dr, dc in MOVES[1:5]]
            inside = [(y, x) for y, x in near if 0 <= y < ref.rows and 0 <= x < ref.cols]
            if sum(ref.field[y, x] > 0 for y, x in inside) > 1:
                return True
    return False


@functools.cache
def _batched(env: LevelBasedForaging):
    """One compiled call: pre-state observation and mask, then the step, over a batch of states."""

    def one(state, actions):
        out = env.step(jax.random.PRNGKey(0), state, actions)
        return env.observe(state), env.action_mask(state), out

    return jax.jit(jax.vmap(one))


PARITY = {
    # Foraging-8x8-2p-3f-v3 through gym.make (wrapped): full sight, normalised rewards.
    "8x8-2p-3f": dict(gym_id="Foraging-8x8-2p-3f-v3", options={}, seeds=24, max_excluded=0.0, min_loads=40),
    # Crowded, partial sight, per-agent penalties, unnormalised, forced cooperation.
    "6x6-4p-3f-coop-pen": dict(
        kwargs=dict(
            players=4,
            max_player_level=3,
            field_size=(6, 6),
            max_num_food=3,
            sight=2,
            max_episode_steps=40,
            force_coop=True,
            penalty=0.1,
            normalize_reward=False,
        ),
        options={},
        seeds=24,
        max_excluded=0.06,
        min_loads=10,
    ),
    # Very crowded, sight 1, no levels in view, the reference's own collision pass (cells may be shared).
    "5x5-5p-2f-nolevels-refcoll": dict(
        kwargs=dict(
            players=5,
            max_player_level=2,
            field_size=(5, 5),
            max_num_food=2,
            sight=1,
            max_episode_steps=30,
            force_coop=False,
            observe_agent_levels=False,
            penalty=0.05,
        ),
        options={"reference_collisions": True},
        seeds=60,
        max_excluded=0.0,
        min_loads=40,
    ),
    # Rectangular grid, grid observation layers, fixed food level range.
    "7x9-3p-3f-grid": dict(
        kwargs=dict(
            players=3,
            max_player_level=2,
            field_size=(7, 9),
            max_num_food=3,
            sight=2,
            max_episode_steps=30,
            force_coop=False,
            max_food_level=2,
            grid_observation=True,
        ),
        options={"reference_collisions": True},
        seeds=24,
        max_excluded=0.0,
        min_loads=40,
    ),
}


def _collect(case: dict, steps_per_seed: int = 60):
    """Reference transitions: marlax pre-states (by the converter), actions and the reference's outcome."""
    rng = np.random.default_rng(7)
    ref = gym.make(case["gym_id"]) if "gym_id" in case else reference(**case["kwargs"])
    base = ref.unwrapped
    env = None
    rows = []
    counts = {"chain_collisions": 0, "order_dependent": 0, "border_food": 0, "from_shared_cells": 0}
    for seed in range(case["seeds"]):
        obs, _ = ref.reset(seed=seed)
        for _ in range(steps_per_seed):
            marlax_env, state = lbforaging_state(ref, **case["options"])
            env = env or marlax_env
            assert marlax_env.spec == env.spec
            pre_obs = np.stack(obs).reshape(len(base.players), -1)
            pre_mask = np.zeros((len(base.players), 6), bool)
            for i, p in enumerate(base.players):
                pre_mask[i, [a.value for a in base._valid_actions[p]]] = True
            counts["border_food"] += int(base.field[[0, -1]].any() or base.field[:, [0, -1]].any())
            start = [tuple(p.position) for p in base.players]
            counts["from_shared_cells"] += int(len(set(start)) < len(start))
            actions = _choose(base, rng)
            order_dependent = _loader_next_to_two_food(base, actions)
            obs, reward, done, _, _ = ref.step(actions)
            pos = [tuple(p.position) for p in base.players]
            shared = len(set(pos)) < len(pos)
            chain = shared and not case["options"].get("reference_collisions", False)
            counts["chain_collisions"] += int(chain)
            counts["order_dependent"] += int(order_dependent)
            rows.append(
                dict(
                    state=state,
                    actions=np.asarray(actions, np.int32),
                    pre_obs=pre_obs,
                    pre_mask=pre_mask,
                    obs=np.stack(obs).reshape(len(pos), -1),
                    reward=np.asarray(reward, np.float64),
                    done=bool(done),
                    all_food=bool(base.field.sum() == 0),
                    after=_snapshot(base),
                    excluded=chain or order_dependent,
                )
            )
            if done or chain:
                break
    return env, rows, counts


@pytest.mark.parametrize("name", list(PARITY))
def test_parity_with_lbforaging(name):
    case = PARITY[name]
    env, rows, counts = _collect(case)
    states = jax.tree_util.tree_map(
        lambda *xs: np.stack([np.asarray(x) for x in xs]), *[r["state"] for r in rows]
    )
    actions = np.stack([r["actions"] for r in rows])
    pre_obs, pre_mask, (obs, new, reward, terminated, truncated, _) = _batched(env)(states, actions)
    pre_obs, pre_mask, obs, reward = map(np.asarray, (pre_obs, pre_mask, obs, reward))
    terminated, truncated = np.asarray(terminated), np.asarray(truncated)

    checked = loads = failed_loads = 0
    for i, r in enumerate(rows):
        np.testing.assert_array_equal(pre_obs[i], r["pre_obs"], err_msg=f"{name} pre-obs {i}")
        np.testing.assert_array_equal(pre_mask[i], r["pre_mask"], err_msg=f"{name} mask {i}")
        if r["excluded"]:
            continue
        checked += 1
        np.testing.assert_array_equal(obs[i], r["obs"], err_msg=f"{name} obs {i}")
        np.testing.assert_allclose(reward[i], r["reward"], rtol=1e-6, atol=1e-7, err_msg=f"{name} reward {i}")
        assert bool(terminated[i] | truncated[i]) == r["done"], (name, i)
        assert bool(terminated[i]) == r["all_food"], (name, i)
        assert not (terminated[i] and truncated[i])
        mine = _marlax_snapshot(new, i)
        np.testing.assert_array_equal(mine[0], r["after"][0])
        np.testing.assert_array_equal(mine[1], r["after"][1])
        assert mine[2:] == r["after"][2:], (name, i)
        loads += int(np.any(r["reward"] > 0))
        failed_loads += int(np.any(r["reward"] < 0))
    total = len(rows)
    excluded = counts["chain_collisions"] + counts["order_dependent"]
    print(
        f"\n{name}: {total} transitions, {checked} compared, counts {counts}, "
        f"{loads} with a successful load, {failed_loads} with a failed one"
    )
    assert counts["order_dependent"] == 0 and counts["border_food"] == 0, counts
    assert excluded / total <= case["max_excluded"], (name, counts, total)
    assert checked >= 0.9 * total and loads >= case["min_loads"], (checked, loads)
    if case["options"].get("reference_collisions") and case["kwargs"]["players"] >= 5:
        assert counts["from_shared_cells"] >= 10, "steps from states where agents share cells"
    if case.get("kwargs", {}).get("penalty", 0) > 0:
        assert failed_loads >= 20


def test_converter_round_trip_and_errors():
    ref = _reset(
        reference(
            players=3,
            max_player_level=3,
            field_size=(6, 6),
            max_num_food=2,
            sight=3,
            max_episode_steps=20,
            force_coop=False,
        ),
        3,
    )
    env, state = lbforaging_state(ref)
    ref.step([NONE, NONE, NONE])
    write_lbforaging_state(ref, state)
    _, again = lbforaging_state(ref)
    for a, b in zip(jax.tree_util.tree_leaves(state), jax.tree_util.tree_leaves(again), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    per_player = reference(
        players=2,
        max_player_level=[1, 3],
        field_size=(5, 5),
        max_num_food=1,
        sight=5,
        max_episode_steps=20,
        force_coop=False,
    )
    with pytest.raises(MarlaxError, match="max_player_level"):
        lbforaging_state(_reset(per_player, 0))
    with pytest.raises(MarlaxError, match="reset"):
        lbforaging_state(
            reference(
                players=2,
                max_player_level=2,
                field_size=(5, 5),
                max_num_food=1,
                sight=5,
                max_episode_steps=20,
                force_coop=False,
            )
        )


def _state(players, levels, food, food_levels, step=0, total=None) -> LBFState:
    return LBFState(
        step=jnp.asarray(step, jnp.int32),
        player_pos=jnp.asarray(players, jnp.int32),
        player_level=jnp.asarray(levels, jnp.int32),
        food_pos=jnp.asarray(food, jnp.int32),
        food_level=jnp.asarray(food_levels, jnp.int32),
        food_total=jnp.asarray(sum(food_levels) if total is None else total, jnp.int32),
    )


COLLISIONS = [
    # Agent 0 moves onto agent 1 while 1 and 2 both target (1, 3): the reference puts 0 on 1's cell.
    (
        "chain",
        [(1, 1), (1, 2), (1, 4), (5, 5)],
        [EAST, EAST, WEST, NONE],
        [(1, 1), (1, 2), (1, 4), (5, 5)],
        True,
    ),
    # A two-link chain ending at an agent that loads (stays): nobody moves.
    (
        "chain2",
        [(4, 0), (4, 1), (4, 2), (0, 0)],
        [EAST, EAST, LOAD, NONE],
        [(4, 0), (4, 1), (4, 2), (0, 0)],
        True,
    ),
    # A train following its leader into a free cell: all move.
    (
        "train",
        [(3, 0), (3, 1), (3, 2), (0, 0)],
        [EAST, EAST, EAST, NONE],
        [(3, 1), (3, 2), (3, 3), (0, 0)],
        False,
    ),
    # Two agents swap cells: both move.
    (
        "swap",
        [(2, 2), (2, 3), (5, 5), (0, 0)],
        [EAST, WEST, NONE, NONE],
        [(2, 3), (2, 2), (5, 5), (0, 0)],
        False,
    ),
    # Four agents rotate around a 2x2 block: all move.
    (
        "rotate",
        [(2, 2), (2, 3), (3, 3), (3, 2)],
        [EAST, SOUTH, WEST, NORTH],
        [(2, 3), (3, 3), (3, 2), (2, 2)],
        False,
    ),
    # Moving onto an agent that stays fails, and so does the stayer's no-op.
    (
        "onto_stayer",
        [(2, 2), (2, 3), (0, 0), (0, 5)],
        [EAST, NONE, NONE, NONE],
        [(2, 2), (2, 3), (0, 0), (0, 5)],
        False,
    ),
]


@functools.cache
def _jit_step(**options):
    """The compiled step of ``LevelBasedForaging(**options)``, built once per set of options."""
    return jax.jit(LevelBasedForaging(**options).step)


@pytest.mark.parametrize("name,players,actions,expected,shares", COLLISIONS)
def test_collision_rules_against_reference(name, players, actions, expected, shares):
    state = _state(players, [1, 1, 1, 1], [(4, 4)], [1])
    ref = reference(
        players=4,
        max_player_level=1,
        field_size=(6, 6),
        max_num_food=1,
        sight=6,
        max_episode_steps=50,
        force_coop=False,
    )
    _reset(ref, 0)
    write_lbforaging_state(ref, state)
    ref.step(actions)
    ref_pos = np.asarray([p.position for p in ref.players])
    key, acts = jax.random.PRNGKey(0), jnp.asarray(actions)
    mine = np.asarray(_jit_step(size=6, num_agents=4, num_food=1)(key, state, acts)[1].player_pos)
    step_ref = _jit_step(size=6, num_agents=4, num_food=1, reference_collisions=True)
    theirs = np.asarray(step_ref(key, state, acts)[1].player_pos)
    np.testing.assert_array_equal(theirs, ref_pos)
    np.testing.assert_array_equal(mine, expected)
    assert shares == (len({tuple(p) for p in ref_pos.tolist()}) < 4)
    assert shares == (not np.array_equal(mine, ref_pos))


LOADING = dict(size=6, num_agents=3, num_food=2, penalty=0.5)


def test_loading_next_to_two_food_is_deterministic():
    """Agent 0 neighbours food north (level 1) and east (level 2); agent 1 neighbours only the east one.

    The reference's result depends on which loading agent its set yields first; marlax's rule
    sends each agent to its first neighbour in north, south, west, east order.
    """
    state = _state([(2, 2), (3, 3), (5, 0)], [1, 1, 1], [(1, 2), (2, 3)], [1, 2])
    _, new, reward, terminated, _, info = _jit_step(**LOADING)(
        jax.random.PRNGKey(0), state, jnp.asarray([LOAD, LOAD, NONE])
    )
    np.testing.assert_array_equal(np.asarray(new.food_level), [0, 2])
    np.testing.assert_allclose(np.asarray(reward), [1 * 1 / (1 * 3), -0.5, 0.0], rtol=1e-6)
    np.testing.assert_array_equal(np.asarray(info["food_loaded"]), [True, False])
    assert not bool(terminated)


def test_cooperative_load_rewards_by_level():
    # Food level 3 at (2, 2): agents of levels 1 and 2 load it together; agent 2 stands next to it idle.
    state = _state([(1, 2), (2, 1), (2, 3)], [1, 2, 3], [(2, 2), (4, 4)], [3, 1], total=4)
    _, new, reward, terminated, _, info = _jit_step(**LOADING)(
        jax.random.PRNGKey(0), state, jnp.asarray([LOAD, LOAD, NONE])
    )
    np.testing.assert_allclose(np.asarray(reward), [1 * 3 / (3 * 4), 2 * 3 / (3 * 4), 0.0], rtol=1e-6)
    np.testing.assert_array_equal(np.asarray(new.food_level), [0, 1])
    np.testing.assert_allclose(float(info["collected_fraction"]), 0.75)
    # Alone, agent 0 (level 1) fails to load the level-3 food: a penalty.
    state = _state([(1, 2), (0, 0), (5, 5)], [1, 2, 3], [(2, 2), (4, 4)], [3, 1], total=4)
    _, new, reward, _, _, _ = _jit_step(**LOADING)(
        jax.random.PRNGKey(0), state, jnp.asarray([LOAD, LOAD, LOAD])
    )
    np.testing.assert_allclose(np.asarray(reward), [-0.5, 0.0, 0.0])  # LOAD without food runs as NONE
    np.testing.assert_array_equal(np.asarray(new.food_level), [3, 1])


def check_spawn(state: LBFState, env: LevelBasedForaging) -> None:
    """The reference's spawn rules on one reset state (numpy arrays)."""
    pos, lvl = state.player_pos, state.player_level
    present = state.food_level > 0  # a slot stays empty when no allowed cell is left
    fpos, flvl = state.food_pos[present], state.food_level[present]
    assert present[0] and np.all(present[:-1] | ~present[1:]), "slots fill in order"
    assert len({tuple(p) for p in pos}) == env.n and np.all((pos >= 0) & (pos < [env.rows, env.cols]))
    assert np.all((fpos >= 1) & (fpos <= [env.rows - 2, env.cols - 2])), "food on the border"
    assert not {tuple(p) for p in pos} & {tuple(f) for f in fpos}, "food under an agent"
    apart = np.abs(fpos[:, None] - fpos[None]).sum(-1) + 99 * np.eye(len(fpos), dtype=int)
    assert apart.min(initial=99) >= 3, "food within the 3x3 block or two cells in line of other food"
    cap = env.max_food_level or np.sort(lvl)[:3].sum()
    assert np.all((flvl >= (cap if env.force_coop else env.min_food_level)) & (flvl <= cap))
    if not env.fixed_levels:
        assert np.all((lvl >= env.min_player_level) & (lvl <= env.max_player_level))
    assert state.food_total == flvl.sum() and state.step == 0


def test_reset_fixed_levels_and_forced_cooperation():
    env = LevelBasedForaging(size=7, num_agents=3, num_food=3, fixed_levels=(2, 1, 3), force_coop=True)
    assert env.spec.agent_types == (2, 1, 3)
    reset = jax.jit(env.reset)
    for seed in range(48):
        state = jax.tree_util.tree_map(np.asarray, reset(jax.random.PRNGKey(seed))[1])
        check_spawn(state, env)
        np.testing.assert_array_equal(state.player_level, [2, 1, 3])
        np.testing.assert_array_equal(state.food_level, [6, 6, 6])  # the cap: 1 + 2 + 3


def test_reset_spawns_uniformly_over_the_allowed_cells():
    """Agents land on every cell and food on every allowed cell equally often (5-sigma bounds)."""
    env = LevelBasedForaging(size=5, num_agents=2, num_food=1)
    draws = 20_000
    states = jax.jit(jax.vmap(lambda k: env.reset(k)[1]))(jax.random.split(jax.random.PRNGKey(7), draws))
    pos, food = np.asarray(states.player_pos), np.asarray(states.food_pos[:, 0])
    agent_cells = (pos[..., 0] * 5 + pos[..., 1]).reshape(-1)
    expected = 2 * draws / 25
    counts = np.bincount(agent_cells, minlength=25)
    assert np.all(np.abs(counts - expected) < 5 * np.sqrt(expected)), counts
    # With both agents off the 3x3 interior, the food is uniform over those 9 cells.
    off = ~((pos >= 1) & (pos <= 3)).all(-1).any(-1)
    food_cells = food[off, 0] * 5 + food[off, 1]
    expected = off.sum() / 9
    counts = np.bincount(food_cells, minlength=25)[[6, 7, 8, 11, 12, 13, 16, 17, 18]]
    assert counts.sum() == off.sum() and np.all(np.abs(counts - expected) < 5 * np.sqrt(expected)), counts


PROPERTY_ENV = LevelBasedForaging(size=6, num_agents=4, num_food=3, max_player_level=2, max_steps=40, sight=2)


@functools.cache
def _property_rollout():
    env = PROPERTY_ENV

    def run(key, load_bias):
        reset_key, key = jax.random.split(key)
        _, state = env.reset(reset_key)

        def body(state, step_key):
            mask = env.action_mask(state)
            logits = jnp.where(mask, 0.0, -jnp.inf).at[:, LOAD].add(load_bias)
            actions = jax.random.categorical(step_key, logits).astype(jnp.int32)
            _, new, reward, terminated, truncated, info = env.step(step_key, state, actions)
            return new, (state, actions, mask, reward, terminated, truncated, info)

        return jax.lax.scan(body, state, jax.random.split(key, env.max_steps))

    return jax.jit(run)


@settings(max_examples=25, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31 - 1), load_bias=st.floats(0.0, 4.0))
def test_invariants(seed, load_bias):
    env = PROPERTY_ENV
    final, traj = jax.tree_util.tree_map(
        np.asarray, _property_rollout()(jax.random.PRNGKey(seed), jnp.float32(load_bias))
    )
    states, actions, masks, reward, terminated, truncated, info = traj
    pos, levels = states.player_pos, states.player_level  # [T, N, 2], [T, N] before each step
    check_spawn(jax.tree_util.tree_map(lambda x: x[0], states), env)
    nxt = np.concatenate([pos[1:], final.player_pos[None]], 0)  # [T, N, 2] after each step
    assert np.all((nxt >= 0) & (nxt < np.asarray([env.rows, env.cols]))), "agents stay on the grid"
    assert all(len({tuple(p) for p in nxt[t]}) == env.n for t in range(len(nxt))), "no shared cells"
    food = states.food_level  # [T, F] level before each step
    after = np.concatenate([food[1:], final.food_level[None]], 0)
    gone = (food > 0) & (after == 0)
    np.testing.assert_array_equal(gone, info["food_loaded"])
    assert np.all((after == food) | gone), "food changes only by being loaded"
    collected = np.cumsum((food * info["food_loaded"]).sum(-1))
    np.testing.assert_array_equal(after.sum(-1) + collected, states.food_total)
    np.testing.assert_allclose(info["collected_fraction"], collected / states.food_total[0], rtol=1e-6)
    loading = (actions == LOAD) & masks[..., LOAD]
    assert np.all((reward == 0) | loading), "rewards only go to agents that load"
    assert np.all((reward > 0).any(-1) == info["food_loaded"].any(-1))
    for t, f in zip(*np.nonzero(info["food_loaded"]), strict=True):
        near = np.abs(pos[t] - states.food_pos[t, f]).sum(-1) == 1
        assert levels[t][near & loading[t]].sum() >= food[t, f]
    assert reward.sum() <= 1.0 + 1e-5 and reward.min() >= 0.0
    if terminated.any():
        end = int(np.argmax(terminated))
        np.testing.assert_allclose(reward[: end + 1].sum(), 1.0, rtol=1e-5)
    assert not np.any(terminated & truncated) and not truncated[:-1].any()
    assert truncated[-1] == (not terminated[-1])
    # Agents move only by their own valid move; a valid move fails only when its cell was
    # contested or ends up held by another agent.
    valid = np.take_along_axis(masks, actions[..., None], -1)[..., 0]
    effective = np.where(valid, actions, NONE)  # [T, N]
    targets = pos + MOVES[effective]
    moved = (nxt != pos).any(-1)
    np.testing.assert_array_equal(nxt[moved], targets[moved])
    contested = (targets[:, :, None] == targets[:, None, :]).all(-1).sum(-1) > 1  # [T, N]
    held = (targets[:, :, None] == nxt[:, None, :]).all(-1).any(-1)
    failed = (effective >= NORTH) & (effective <= EAST) & ~moved
    assert np.all(~failed | contested | held)
    assert np.all(~contested | ~moved)


def test_render_draws_grid_food_and_agents():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    env = LevelBasedForaging(size=6, num_agents=3, num_food=2, sight=2)
    state = _state([(0, 0), (3, 3), (5, 1)], [1, 2, 3], [(2, 2), (4, 4)], [2, 0])
    fig, ax = plt.subplots()
    env.render(state, ax)
    assert sorted(t.get_text() for t in ax.texts) == ["0:1", "1:2", "2", "2:3"]  # empty food slot skipped
    assert len(ax.patches) == 1 + 3 + 3  # food, agents, sight windows
    assert ax.get_ylim() == (6.0, 0.0)
    plt.close(fig)


def test_entities_hold_agents_then_food_with_levels():
    env = marlax.make("lbf-v0")
    state = _state([(0, 0), (3, 4)], [1, 2], [(1, 1), (5, 5), (7, 2)], [2, 0, 3])
    ent = env.entities(state)
    np.testing.assert_array_equal(ent.pos, [(0, 0), (3, 4), (1, 1), (5, 5), (7, 2)])
    np.testing.assert_array_equal(ent.kind, [0, 0, 1, 1, 1])
    np.testing.assert_array_equal(ent.feat[:, 0], [1, 2, 2, 0, 3])
    np.testing.assert_array_equal(ent.present, [True, True, True, False, True])  # the eaten slot is absent


# Bad input that still trains: more food than fits, and episodes with no food at all.
def test_agents_must_leave_a_cell_for_food():
    """Agents on every cell leave no cell food could ever spawn on: a one-line error at make."""
    with pytest.raises(MarlaxError, match=r"num_agents must be in 1\.\.8 for a 3x3 grid .*got 9"):
        marlax.make("lbf-v0", size=3, num_agents=9)
    with pytest.raises(MarlaxError, match=r"num_agents must be in 1\.\.19 for a 4x5 grid"):
        marlax.make("lbf-v0", size=4, cols=5, num_agents=20)
    assert marlax.make("lbf-v0", size=3, num_agents=8).n == 8  # food spawns when the free cell is the centre


def test_more_food_than_fits_is_absent_food():
    """``num_food=100`` on the default 8x8 grid builds, resets and steps: the items that find no cell
    are empty slots (at most 9 fit), seen as ``(-1, -1, 0)``, and the episode runs as usual."""
    env = marlax.make("lbf-v0", num_food=100)
    assert env.spec.obs_dim == 3 * 100 + 3 * 2 and env.max_placed == 9
    keys = jax.random.split(jax.random.PRNGKey(0), 64)
    obs, states = jax.jit(jax.vmap(env.reset))(keys)
    states = jax.tree_util.tree_map(np.asarray, states)
    placed = (states.food_level > 0).sum(-1)
    assert placed.min() >= 1 and placed.max() <= 9, placed
    assert np.all(states.food_level[:, 9:] == 0)
    for i in range(len(keys)):
        check_spawn(jax.tree_util.tree_map(lambda x, i=i: x[i], states), env)
    food_obs = np.asarray(obs)[:, :, : 3 * 100].reshape(64, 2, 100, 3)
    # Full sight: each agent sees every item, in the first slots; the others are empty.
    seen = np.broadcast_to(np.arange(100) < placed[:, None, None], food_obs.shape[:-1])
    assert np.all(food_obs[~seen] == [-1.0, -1.0, 0.0]) and np.all(food_obs[seen][:, 2] >= 1)
    actions = jnp.zeros((64, 2), jnp.int32)
    _, new, reward, terminated, truncated, info = jax.jit(jax.vmap(env.step))(keys, states, actions)
    assert not np.any(terminated) and not np.any(truncated)
    np.testing.assert_array_equal(np.asarray(reward), 0.0)
    np.testing.assert_array_equal(np.asarray(info["collected_fraction"]), 0.0)


def test_the_placement_bound_changes_no_reset():
    """Placing at most ``max_placed`` items gives the resets that trying every slot gives."""
    capped = LevelBasedForaging(size=5, num_agents=2, num_food=12)
    uncapped = LevelBasedForaging(size=5, num_agents=2, num_food=12)
    uncapped.max_placed = uncapped.f
    assert capped.max_placed == 4  # a 3x3 interior: four 2x2 blocks
    keys = jax.random.split(jax.random.PRNGKey(1), 256)
    ours = jax.jit(jax.vmap(capped.reset))(keys)
    every = jax.jit(jax.vmap(uncapped.reset))(keys)
    for a, b in zip(jax.tree_util.tree_leaves(ours), jax.tree_util.tree_leaves(every), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert (np.asarray(ours[1].food_level) > 0).sum(-1).max() >= 2


def test_an_episode_without_food_ends_at_its_first_step():
    """With one free cell (3x3, 8 agents) food spawns only when that cell is the centre; every other
    reset has no food, and its episode terminates at the first step with no reward. Batched
    auto-reset keeps stepping such episodes (nothing hangs)."""
    env = marlax.make("lbf-v0", size=3, num_agents=8, num_food=5)
    keys = jax.random.split(jax.random.PRNGKey(2), 64)
    _, states = jax.jit(jax.vmap(env.reset))(keys)
    level = np.asarray(states.food_level)
    none = (level == 0).all(-1)
    assert 0 < none.sum() < 64 and np.all((level > 0).sum(-1) <= 1)
    assert np.all(np.asarray(states.food_total)[none] == 0)
    actions = jnp.zeros((64, 8), jnp.int32)
    obs, _, reward, terminated, truncated, info = jax.jit(jax.vmap(env.step))(keys, states, actions)
    np.testing.assert_array_equal(np.asarray(terminated), none)
    assert not np.any(truncated) and np.all(np.isfinite(np.asarray(obs)))
    np.testing.assert_array_equal(np.asarray(reward), 0.0)
    assert np.all(np.isfinite(np.asarray(info["collected_fraction"])))

    from marlax.envs.wrappers import VecEnv

    vec = VecEnv(env, 8, reset_slots=2)

    def run(key):
        obs, state = vec.reset(key)

        def body(state, k):
            _, state, _, terminated, _, _ = vec.step(k, state, jnp.zeros((8, 8), jnp.int32))
            return state, terminated

        return jax.lax.scan(body, state, jax.random.split(key, 6))

    final, terminated = jax.jit(run)(jax.random.PRNGKey(3))
    assert np.asarray(terminated).mean() > 0.5  # most steps end an episode, and each is reset
    assert np.all(np.asarray(final.step) <= 6)
