"""The README's performance section is what benchmarks/readme_tables.py makes of the committed results.

Only JSON is read: neither the bench extra nor JAX is needed by the script.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
BENCHMARKS = ROOT / "benchmarks"


def load(name: str):
    spec = importlib.util.spec_from_file_location(f"_bench_{name}", BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_readme_section_is_generated_from_committed_results():
    tables = load("readme_tables")
    expected = tables.render(tables.load_results(BENCHMARKS / "results"))
    _, current, _ = tables.split_readme((ROOT / "README.md").read_text())
    assert current == expected, "README.md is out of date: run python benchmarks/readme_tables.py --write"


def test_results_record_machine_and_load():
    tables = load("readme_tables")
    for name, data in tables.load_results(BENCHMARKS / "results").items():
        machine = data["machine"]
        assert machine["cpu"] and machine["usable_cores"] >= 1, name
        assert machine["versions"]["jax"], name
        assert tables.loads(data), f"{name}: no load averages recorded"


def test_check_passes_and_imports_nothing_heavy():
    code = (
        "import sys\n"
        f"sys.path.insert(0, {str(BENCHMARKS)!r})\n"
        "import readme_tables\n"
        "rc = readme_tables.main(['--check'])\n"
        "names = ('jax', 'numpy', 'jaxmarl', 'torch', 'vmas', 'marlax')\n"
        "heavy = sorted(m for m in names if m in sys.modules)\n"
        "assert not heavy, heavy\n"
        "sys.exit(rc)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr


def test_write_replaces_only_the_marked_section(tmp_path):
    tables = load("readme_tables")
    readme = tmp_path / "README.md"
    readme.write_text(f"# title\n\nbefore\n\n{tables.START}\nold figures\n{tables.END}\n\nafter\n")
    assert tables.main(["--check", "--readme", str(readme)]) == 1
    assert tables.main(["--write", "--readme", str(readme)]) == 0
    text = readme.read_text()
    assert text.startswith("# title\n\nbefore\n\n") and text.endswith(f"{tables.END}\n\nafter\n")
    assert "old figures" not in text
    assert tables.main(["--check", "--readme", str(readme)]) == 0


def test_default_settings_write_the_canonical_result_file():
    common = load("common")
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--batches", default="1,64")
    parser.add_argument("--load", action="store_true")
    common.add_output_arg(parser)
    results = pathlib.Path(common.RESULTS_DIR)
    assert results == BENCHMARKS / "results"
    assert pathlib.Path(common.result_path("bench", parser, parser.parse_args([]))) == results / "bench.json"
    changed = common.result_path("bench", parser, parser.parse_args(["--repeats", "1", "--load"]))
    assert pathlib.Path(changed) == results / "bench--repeats=1--load.json"
    assert common.result_path("bench", parser, parser.parse_args(["--json-out", "-"])) is None
    assert common.result_path("bench", parser, parser.parse_args(["--json-out", "x.json"])) == "x.json"


def committed(name: str) -> dict:
    return json.loads((BENCHMARKS / "results" / f"{name}.json").read_text())


def test_every_result_file_has_its_section():
    tables = load("readme_tables")
    section = tables.render(tables.load_results(BENCHMARKS / "results"))
    for name in tables.SOURCES:
        assert f"`benchmarks/{name}.py`" in section, name


def test_small_ratios_keep_two_significant_digits():
    tables = load("readme_tables")
    assert [tables.times(x) for x in (0.0781, 0.551, 3.44, 12.4)] == ["0.078x", "0.55x", "3.4x", "12x"]
    assert tables.spread([1.29, 2.12, 1.73]) == "1.3x-2.1x" and tables.spread([2.5]) == "2.5x"


def test_reference_eval_rows_and_verdict_follow_the_figures():
    tables = load("readme_tables")
    data = committed("reference_eval")
    entry = data["results"][0]
    lines = tables.reference_section(data)
    mean, std = entry["marlax"]["return_mean"], entry["marlax"]["return_std"]
    assert any(f"{mean:.1f} ± {std:.1f}" in line and entry["mode"] in line for line in lines)
    assert "below 3" in lines[-2]
    entry["z"] = -4.25
    flagged = tables.reference_section(data)[-2]
    assert (
        "beyond 3 standard errors" in flagged and f"`{entry['preset']}` {entry['mode']} (z -4.25)" in flagged
    )


def test_network_growth_sentence_is_computed_from_the_costs():
    tables = load("readme_tables")
    data = committed("networks")
    small, large = (str(n) for n in (data["settings"]["agents"][0], data["settings"]["agents"][-1]))
    for kind, factor in (("mlp", 2.0), ("mast", 1.5), ("gnn", 30.0)):
        data["results"][kind][large]["us_per_agent_step"] = (
            factor * data["results"][kind][small]["us_per_agent_step"]
        )
    sentence = tables.networks_section(data)[-2]
    assert "against 2.0x for the MLP" in sentence
    mast = [data["results"][k] for k in data["results"] if k.split("-")[0] == "mast"]
    low = min(v[large]["us_per_agent_step"] / v[small]["us_per_agent_step"] for v in mast)
    assert tables.spread([low, 1.5]).split("-")[0] == tables.times(low)
    assert "for the graph networks" in sentence and "`gnn`" in sentence and "`mlp`" not in sentence


def test_throughput_sentences_are_ratios_of_the_rates():
    tables = load("readme_tables")
    smax = committed("smax_ippo")
    smax["results"]["marlax_ippo"]["env_steps_per_s"] = 2 * smax["results"]["jaxmarl_loop"]["env_steps_per_s"]
    assert "collects 2.0x the env steps per second" in tables.smax_section(smax)[-2]
    sac = committed("sac_throughput")
    sac["results"]["sac"]["env_steps_per_second"] = sac["results"]["ippo"]["env_steps_per_second"] / 4
    text = tables.sac_section(sac)[-2]
    assert text.startswith("SAC collects 0.25x IPPO's env steps per second")


def test_seps_pretraining_table_is_generated_from_committed_results():
    table = load("seps_table")
    expected = table.with_table(table.PAGE.read_text(), table.render(table.merged(BENCHMARKS / "results")))
    assert table.PAGE.read_text() == expected, (
        "docs/seps.md is out of date: run python benchmarks/seps_table.py --write"
    )


def test_docs_sections_are_generated_from_committed_results():
    docs = load("doc_tables")
    for name, (page, _, _) in docs.SECTIONS.items():
        text = (ROOT / page).read_text()
        expected = docs.with_section(text, name, docs.render(name, BENCHMARKS / "results"))
        assert text == expected, f"{page} is out of date: run python benchmarks/doc_tables.py --write"


def test_results_page_is_generated_from_the_committed_reports():
    page = load("results_page")
    assert (ROOT / "docs" / "results" / "README.md").read_text() == page.render(), (
        "docs/results/README.md is out of date: run python benchmarks/results_page.py --write"
    )


def test_results_page_lists_each_claim_with_its_basis(tmp_path):
    page = load("results_page")
    study = tmp_path / "simreal-methods-quick"
    study.mkdir()
    claim = {
        "claim": "MAAC learns",
        "verdict": "disagrees",
        "partly": False,
        "basis": "quick budget, 300k steps per seed, 3 seeds",
        "checks": [{"held": False, "text": "MAAC 1.0 ± 0.1 is not below | random 2.0 ± 0.2"}],
    }
    (study / "claims.json").write_text(
        json.dumps({"study": "simreal-methods", "budget": "quick", "claims": [claim]})
    )
    text = page.render(tmp_path)
    row = (
        "| [simreal-methods-quick](simreal-methods-quick/report.md) | MAAC learns | disagree | "
        "quick budget, 300k steps per seed, 3 seeds | "
        "fails: MAAC 1.0 ± 0.1 is not below \\| random 2.0 ± 0.2 |"
    )
    assert row in text.splitlines()
    assert "No report committed yet: `marlax reproduce seps --quick`" in text


def test_packed_csvs_keep_float32_values_and_everything_else(tmp_path):
    import gzip

    import numpy as np

    page = load("results_page")
    single = float(np.float32(6.0182981))
    rows = f"seed,env_steps,reward,mean,label\n0,40,{single!r},0.1,nan\n1,1000000,-1.25,{single!r},a b\n"
    packed = page.float32_text(rows).splitlines()
    assert packed[1] == "0,40,6.018298,0.1,nan"  # 0.1 is not a float32 value: kept as it is
    assert packed[2] == "1,1000000,-1.25,6.018298,a b"
    assert np.float32(float(packed[1].split(",")[2])) == np.float32(single)
    (tmp_path / "metrics.csv").write_text(rows * 2000)
    assert page.pack(tmp_path) == 1 and not (tmp_path / "metrics.csv").exists()
    written = gzip.decompress((tmp_path / "metrics.csv.gz").read_bytes()).decode()
    assert written == page.float32_text(rows * 2000)
    assert page.pack(tmp_path) == 0  # packing again changes nothing
