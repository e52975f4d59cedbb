"""The obsdesign and mast studies: their runs under both budgets, the overrides each run resolves to,
every run's network built on its world, claims naming runs the study has, and quick-budget estimates
that fit the promised minutes."""

import pytest

import marlax.policy
from marlax.experiment.config import to_dict
from marlax.studies import plan, spec
from marlax.studies.estimate import run_seconds

SPREAD_MLP = [f"spread-mlp-{c}-{f}" for c in ("dec", "cen") for f in ("abs", "rel")]
KINDS = ("mlp", "gnn", "egnn", "e2gn2")
SPREAD_NETS = [f"spread-nets-{k}-{c}-rel" for k in KINDS for c in ("dec", "cen")]
MAST_KINDS = ["mast", "mast-i", "mast-e", "mast-n", "mast-g"]
MAST_TASKS = ["bpsh1", "crware9", "lbf"]


@pytest.fixture(scope="module")
def plans():
    """Both studies planned under both budgets: {(study, budget): {label: Planned}}."""
    out = {}
    for name in ("obsdesign", "mast"):
        study = spec.load(name)
        for budget in ("quick", "full"):
            out[name, budget] = {p.job.label: p for p in plan.plan(study, budget)}
    return out


def test_every_run_resolves_and_builds_its_network(plans):
    for (name, budget), planned in plans.items():
        bad = {label: p.error for label, p in planned.items() if p.config is None}
        assert not bad, (name, budget, bad)
    # The network of every run builds on its world (a field of the wrong kind, or a kind the world
    # refuses, fails here); the full budget holds every run of both studies.
    for name in ("obsdesign", "mast"):
        for planned in plans[name, "full"].values():
            config = planned.config
            policy, env = marlax.policy.from_config(config)
            graph = config.network.kind in ("gnn", "egnn", "e2gn2")
            assert policy.needs_entities == graph, planned.job.label
            agents = {"bps_h-v0": 15, "crware-v0": 9, "lbf-v0": 4, "jaxmarl/SMAX-2s3z": 5}
            assert env.spec.num_agents == agents.get(config.env.id, 3)


def test_obsdesign_runs_the_papers_grid_with_table1_ppo(plans):
    full, quick = plans["obsdesign", "full"], plans["obsdesign", "quick"]
    assert set(full) == {
        *SPREAD_MLP,
        "spread-mlp-ctde-abs",
        "spread-mlp-ctde-rel",
        *SPREAD_NETS,
        "coverage-ppo-mlp-raw",
        "coverage-12x12-ppo-mlp-raw",
        "coverage-random-ppo-mlp-raw",
        "coverage-random-ppo-egocentric-embedding",
    }
    # Quick: no CTDE arm, the network kinds under decentralised control only, no randomised maps.
    quick_nets = [label for label in SPREAD_NETS if "-dec-" in label]
    assert set(quick) == {*SPREAD_MLP, *quick_nets, "coverage-ppo-mlp-raw"}
    for label in [*SPREAD_MLP, *SPREAD_NETS]:
        short = 150 if label in SPREAD_MLP else 10
        for budget, updates, seeds in (("full", 500, 5), ("quick", short, 3)):
            if label not in plans["obsdesign", budget]:
                continue
            config = plans["obsdesign", budget][label].config
            algo = config.algo
            # Table 1: batch 2000 = 20 x 100, minibatch 1000 = 2 minibatches, 10 epochs, lr 3e-5.
            assert algo.name == "ppo" and algo.num_envs * algo.num_steps == 2000, label
            assert (algo.num_minibatches, algo.update_epochs, algo.lr) == (2, 10, 3e-5)
            assert (algo.clip_eps, algo.gamma, algo.gae_lambda, algo.anneal_lr) == (0.2, 0.99, 0.95, False)
            assert config.num_updates == updates and config.train.seeds == seeds
            assert algo.critic == "independent" and not config.train.eval_greedy
    options = {label: full[label].config.env.options for label in full}
    assert options["spread-mlp-dec-abs"] == {"control": "decentralised", "obs_frame": "absolute"}
    assert options["spread-mlp-cen-rel"] == {"control": "centralised", "obs_frame": "relative"}
    assert options["spread-nets-egnn-cen-rel"]["control"] == "centralised"
    assert full["spread-mlp-ctde-rel"].config.algo.critic == "centralised"
    assert "control" not in options["spread-mlp-ctde-abs"]
    kinds = {label: full[label].config.network.kind for label in full}
    assert [kinds[f"spread-nets-{k}-dec-rel"] for k in KINDS] == list(KINDS)
    # The network-kind task's MLP repeats the frames-and-control task's relative run exactly.
    assert to_dict(full["spread-nets-mlp-cen-rel"].config) == to_dict(full["spread-mlp-cen-rel"].config)
    # Area coverage: 5x5, 3 agents, fixed map, 2x64, 500-step rollouts in 10 environments, greedy.
    coverage = full["coverage-ppo-mlp-raw"].config
    assert coverage.env.options["random_map"] is False and coverage.env.options["num_agents"] == 3
    assert (coverage.env.options["height"], coverage.env.options["width"]) == (5, 5)
    assert (coverage.algo.num_envs, coverage.algo.num_steps) == (10, 500)
    assert coverage.network.actor_hidden == (64, 64) and coverage.network.critic_hidden == (64, 64)
    assert coverage.num_updates == 1000 and coverage.train.eval_greedy
    assert quick["coverage-ppo-mlp-raw"].config.num_updates == 60
    egocentric = full["coverage-random-ppo-egocentric-embedding"].config
    assert egocentric.env.options["obs_frame"] == "egocentric" and egocentric.network.kind == "tile-mlp"
    assert egocentric.env.options["random_map"] is True and not egocentric.train.eval_greedy


def test_mast_runs_mappo_and_every_ablation_with_ppo(plans):
    full, quick = plans["mast", "full"], plans["mast", "quick"]
    expected = {f"{t}-{k}" for t in MAST_TASKS for k in ["mappo-mlp", *MAST_KINDS]}
    smax = {f"{t}-{k}" for t in ("smax3m", "smax2s3z") for k in ["mappo-mlp", *MAST_KINDS]}
    assert set(full) == expected | smax and set(quick) == expected
    for label in smax:  # SMAX, full budget only: the MAPPO preset's PPO, 2,000 updates
        config = full[label].config
        assert config.env.id == ("jaxmarl/SMAX-3m" if "3m" in label else "jaxmarl/SMAX-2s3z")
        assert config.num_updates == 2000 and config.algo.num_envs == 32
        mappo = label.endswith("mappo-mlp")
        assert config.algo.critic == ("centralised" if mappo else "independent")
    for label, planned in full.items():
        if label in smax:
            continue
        config, small = planned.config, quick[label].config
        assert config.algo.name == "ppo" and config.algo.agent_loss == "mean"
        assert (config.algo.num_envs, config.algo.num_steps, config.algo.update_epochs) == (8, 25, 5)
        assert config.algo.normalize_values and config.sharing.scheme == "full"
        assert config.num_updates == 25_000 and config.train.seeds == 5
        assert small.num_updates == 80 and small.train.seeds == 3
        mappo = label.endswith("mappo-mlp")
        assert config.network.kind == ("mlp" if mappo else label.split("-", 1)[1])
        assert config.algo.critic == ("centralised" if mappo else "independent")
    assert full["bpsh1-mast"].config.env.options["groups"] == [5, 5, 5]
    assert full["crware9-mast-g"].config.env.options["num_colours"] == 3
    assert full["lbf-mast-e"].config.env.options["fixed_levels"] == [1, 1, 2, 2]


@pytest.mark.parametrize("name", ["obsdesign", "mast"])
def test_claims_name_runs_of_the_study(name):
    study = spec.load(name)
    pairs = {(r.task, r.method) for r in study.runs}
    methods = set(study.methods())
    for claim in study.report.claims:
        for check in claim.checks:
            for point in (check.a, check.b):
                assert point is None or tuple(point) in pairs, (claim.claim, point)
            assert not check.method or check.method in methods, (claim.claim, check.method)
            assert set(check.among) <= methods


@pytest.mark.parametrize("name", ["obsdesign", "mast"])
def test_quick_budget_fits_its_minutes_on_the_reference_machine(plans, name):
    study = spec.load(name)
    planned = list(plans[name, "quick"].values())
    assert study.quick_minutes <= 40
    assert study.reference.steps_per_second, "the reference block holds measured rates"
    total = sum(run_seconds(p, study.reference, planned) for p in planned)
    assert 0 < total <= study.quick_minutes * 60
    changes = plan.budget_changes(study)
    assert any(line.startswith("train.seeds: 5 -> 3") for line in changes), changes
