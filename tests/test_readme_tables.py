"""The README's performance section is what benchmarks/readme_tables.py makes of the committed results.

Only JSON is read: neither the bench extra nor JAX is needed by the script.
"""

from __future__ import annotations

import argparse
import importlib.util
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
