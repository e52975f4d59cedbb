"""Every registered world passes the shared conformance check; the registry's errors are clear."""

import pytest

import marlax
from marlax.errors import MarlaxError
from tests.envs.conformance import check_env

# Small configurations keep compilation cheap; worlds not listed run with their defaults.
SMALL = {
    "simple_spread-v3": {"num_agents": 2, "max_cycles": 6},
    "simple_tag-v3": {"num_good": 1, "num_adversaries": 2, "num_obstacles": 1, "max_cycles": 6},
    # The v4 worlds run with the termination rule and partial observability (compact / masked) on.
    "simple_spread-v4": {
        "num_agents": 2,
        "max_cycles": 6,
        "terminate_on_success": True,
        "radius": 1.0,
        "num_agent_neighbors": 1,
    },
    "simple_tag-v4": {
        "num_good": 1,
        "num_adversaries": 2,
        "num_obstacles": 1,
        "max_cycles": 6,
        "terminate_on_success": True,
        "num_agent_neighbors": 1,
        "knn_mode": "masked",
    },
    "bps-v0": {"groups": [2, 1], "max_cycles": 6},
    "bps_h-v0": {"groups": [2, 1], "max_cycles": 6},
    "lbf-v0": {"size": 5, "num_agents": 2, "num_food": 2, "max_steps": 8},
    "rware-v0": {"layout": "tiny", "num_agents": 2, "max_steps": 8},
    "crware-v0": {"layout": "tiny", "num_agents": 4, "num_colours": 2, "max_steps": 8},
    "coverage-v0": {"height": 5, "width": 5, "num_agents": 2, "max_steps": 8},
    "base_goal-v0": {"max_steps": 8},
    "base_goal_continuous-v0": {"max_steps": 8},
    "football-v0": {"scenario": "academy_pass_and_shoot_with_keeper", "max_steps": 8},
}


# Adapted JaxMARL worlds pass the same check in tests/interop (their compilation is costly).
IDS = [i for i in marlax.registered() if not i.startswith("jaxmarl/")]


@pytest.mark.parametrize("env_id", sorted(IDS))
def test_registered_world_conforms(env_id):
    options = SMALL.get(env_id, {})
    check_env(marlax.make(env_id, **options))


def test_every_world_has_a_small_config():
    assert set(IDS) <= set(SMALL), "add the new world to SMALL"


def test_unknown_ids_and_options_are_clear_errors():
    with pytest.raises(MarlaxError, match="did you mean: simple_spread-v3"):
        marlax.make("simple_spred-v3")
    with pytest.raises(MarlaxError, match="did you mean: num_agents"):
        marlax.make("simple_spread-v3", num_agent=3)
    with pytest.raises(MarlaxError, match="expected an integer"):
        marlax.make("simple_spread-v3", num_agents="three")


def test_options_show_the_registered_defaults():
    from marlax.envs.core import env_options

    assert env_options("simple_spread-v4")["version"].default == 4
    assert env_options("simple_spread-v3")["version"].default == 3
    assert env_options("simple_tag-v4")["version"].default == 4
    assert env_options("crware-v0")["num_colours"].default == 2
    assert marlax.make("simple_tag-v4").spec.name == "simple_tag-v4"


def test_option_docs_come_from_the_worlds_docstrings():
    from marlax.envs.core import env_options, option_docs

    lbf = option_docs("lbf-v0")
    assert set(lbf) == set(env_options("lbf-v0"))  # every option of LBF is documented
    assert lbf["max_food_level"] == "highest food level; 0 means the sum of the three lowest agent levels"
    bps = option_docs("bps_h-v0")
    assert bps["permute_obs"].endswith("(BPS-h)") and set(bps) == set(env_options("bps_h-v0"))


def test_every_option_of_every_world_has_a_description():
    from marlax.envs.core import env_options, option_docs

    for env_id in marlax.registered():
        options, docs = set(env_options(env_id)), option_docs(env_id)
        assert {k for k in options if docs.get(k)} == options, env_id  # each option has a line
        assert set(docs) <= options, env_id  # and no entry names an option that does not exist


def test_option_docs_join_an_entry_that_starts_on_the_next_line():
    from marlax.envs.core import _arg_entries

    text = "Args:\n    a:\n        on the next line.\n    b (int): typed,\n        and continued.\n"
    assert _arg_entries(text) == {"a": "on the next line", "b": "typed, and continued"}


def test_optional_families_register_through_their_hook_when_first_needed():
    import subprocess
    import sys

    code = (
        "import sys, marlax\n"
        "marlax.make('lbf-v0')\n"
        "assert 'marlax.interop.jaxmarl' not in sys.modules\n"  # envs never imports interop itself
        "assert 'jaxmarl/SMAX-3m' in marlax.registered()\n"  # listing every id calls the hook
        "assert 'jaxmarl' not in sys.modules\n"  # which imports the adapter, not JaxMARL
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
