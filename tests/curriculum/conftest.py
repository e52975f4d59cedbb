"""A tiny LBF world and its scripted demonstrations, recorded once for the curriculum tests."""

import pytest

import marlax
from marlax.cli import main

TINY_ID = "lbf-v0"
TINY_OPTIONS = {"size": 5, "num_food": 1, "max_steps": 10}
OPTION_ARGS = [f"--option={k}={v}" for k, v in TINY_OPTIONS.items()]


@pytest.fixture(scope="session")
def tiny_env():
    return marlax.make(TINY_ID, **TINY_OPTIONS)


@pytest.fixture(scope="session")
def demos_file(tmp_path_factory):
    """8 episodes of the ``collect`` script, recorded through the command line."""
    path = tmp_path_factory.mktemp("demos") / "lbf.npz"
    args = ["demos", "record", TINY_ID, "--by", "script", "--episodes", "8", "--out", str(path)]
    assert main([*args, *OPTION_ARGS]) == 0
    return path
