"""``docs/results/README.md``: each paper's claims against marlax's measurements, from the
committed study reports.

Every folder ``docs/results/STUDY-BUDGET/`` is a study directory as ``marlax reproduce`` leaves it
(its ``report.md``, figures and the small files they are computed from, no checkpoints), and its
``claims.json`` (written by ``marlax report``) holds the claims as checked. This script turns them
into one table per paper: each claim, its verdict, what the verdict rests on (budget, steps per
seed, seeds) and the checks' numbers, linking the report. Studies with no committed report are
listed with the command that makes one. Under each paper, a table of the study's budgets gives
what each takes, as ``marlax reproduce --list`` estimates it, with the per-run costs measured on
the study's reference machine that make the estimates; they are read from
``docs/results/estimates.json``, which ``--estimates`` writes from the bundled study files
(planning every budget takes about half a minute, so the suite reads the file). Rendering uses
only the standard library, so the suite checks the page without the bench extra
(``tests/test_readme_tables.py``).

    python benchmarks/results_page.py               # print the page
    python benchmarks/results_page.py --check       # exit 1 if the page is not what the files give
    python benchmarks/results_page.py --write       # write it
    python benchmarks/results_page.py --estimates   # write estimates.json from the studies, then the page
    python benchmarks/results_page.py --add DIR     # commit a finished study's report, then the page
    python benchmarks/results_page.py --pack        # gzip the committed reports' large CSVs

``--add`` copies a study directory to ``docs/results/NAME-BUDGET/`` without its checkpoints and
per-run plots, gzips every CSV over 64 KiB (``metrics.csv.gz``, which the report reads in its
place) with its float32 values at float32's shortest digits (exact once read back as float32,
half the bytes), writes the report again from the copy and refuses the copy unless it comes out as the
study's own ``report.md``. Episodes the report animates come from the markdown the study's report
stored beside their figures (:mod:`marlax.analysis.episodes`), so run ``marlax report DIR`` on
the study, checkpoints and all, once before adding it.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
from typing import Any

ROOT = pathlib.Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
PAGE = RESULTS / "README.md"
ESTIMATES = RESULTS / "estimates.json"

PAPERS = {
    "seps": "Selective parameter sharing (SePS): NoPS, FuPS, FuPS+id and SePS with A2C",
    "mast": "BMRL: set-transformer actors and critics (MAST) and their ablations",
    "bmrl": "BMRL: backward curriculum from demonstrations, MAST, MAT and MAPPO on football",
    "obsdesign": "Observation and policy design: MLP, GNN, EGNN, E2GN2; relative and absolute views",
    "simreal-methods": "Sim-to-real: centralised and hysteretic Q-learning, MAAC with linear features",
    "tracking": "UAV swarm tracking: SAC and PPO, shared and independent policies, shaping",
    "baselines": "Baselines (no paper): IPPO and MAPPO with and without sharing",
}
"""Study name -> the paper (or purpose) whose claims it checks, in the page's order."""

VERDICTS = {"agrees": "agree", "disagrees": "disagree"}


def reports(folder: pathlib.Path = RESULTS) -> dict[str, list[tuple[str, dict[str, Any]]]]:
    """Study name -> ``[(folder name, claims.json)]`` of the committed reports, by folder name."""
    found: dict[str, list[tuple[str, dict[str, Any]]]] = {}
    for path in sorted(folder.glob("*/claims.json")):
        record = json.loads(path.read_text())
        found.setdefault(record["study"], []).append((path.parent.name, record))
    return found


def report_folders(folder: pathlib.Path = RESULTS) -> dict[str, list[str]]:
    """Study name -> the folder names of its committed reports (claims or not), from ``study.json``."""
    found: dict[str, list[str]] = {}
    for path in sorted(folder.glob("*/report.md")):
        study = json.loads((path.parent / "study.json").read_text())["name"]
        found.setdefault(study, []).append(path.parent.name)
    return found


def estimates() -> dict[str, Any]:
    """Per bundled study: its reference machine's costs and each budget's size and estimate, as
    ``marlax reproduce --list`` computes them (imports marlax and plans every budget)."""
    from marlax.studies import spec as specs
    from marlax.studies.estimate import run_seconds
    from marlax.studies.plan import plan, total_steps
    from marlax.studies.progress import duration

    out: dict[str, Any] = {}
    for name in specs.available():
        study = specs.load(name)
        ref = study.reference
        budgets = {}
        for budget in study.budgets or (name,):
            planned = plan(study, budget)
            times = [run_seconds(p, ref, planned) for p in planned]
            spec = study.budgets.get(budget)
            budgets[budget] = {
                "runs": len(planned),
                "seeds": sorted({p.job.seeds for p in planned}),
                "env_steps": total_steps(planned),
                "estimated": duration(sum(times)) if times and all(times) else None,
                "description": spec.description
                if spec is not None and budget not in ("quick", "full")
                else "",
            }
        out[name] = {
            "reference": {
                "machine": ref.machine,
                "compile_seconds": ref.compile_seconds,
                "steps_per_second": dict(ref.steps_per_second),
            },
            "quick_minutes": study.quick_minutes,
            "budgets": budgets,
        }
    return out


def budget_lines(study: str, record: dict[str, Any] | None, folders: list[str]) -> list[str]:
    """The study's budgets table and the per-run costs behind its estimates."""
    if record is None:
        return []
    rows = ["| budget | runs x seeds | env steps | estimated | report here |", "|---|---:|---:|---:|---|"]
    for budget, b in record["budgets"].items():
        seeds = "/".join(map(str, b["seeds"]))
        when = b["estimated"] or "no estimate (costs not measured)"
        folder = f"{study}-{budget}"
        here = f"[{folder}]({folder}/report.md)" if folder in folders else "not committed"
        what = f" ({_cell(b['description'])})" if b["description"] else ""
        rows.append(f"| {budget}{what} | {b['runs']} x {seeds} | {b['env_steps']:,} | {when} | {here} |")
    ref = record["reference"]
    rates = ", ".join(f"{label} {rate:,.0f}" for label, rate in ref["steps_per_second"].items())
    lines = [
        "",
        "Budgets, as `marlax reproduce --list` estimates them on the study's reference machine, "
        f"{ref['machine']}:",
        "",
        *rows,
        "",
        f"The estimates are steps over these measured rates (env steps per second, all seeds of a run "
        f"together, evaluation included) plus {ref['compile_seconds']:g} s of compilation per run"
        + (f": {rates}." if rates else ": none measured."),
    ]
    return lines


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def render(folder: pathlib.Path = RESULTS) -> str:
    """The page from the reports and ``estimates.json`` in ``folder``."""
    committed = reports(folder)
    folders = report_folders(folder)
    path = folder / ESTIMATES.name
    costs = json.loads(path.read_text()) if path.is_file() else {}
    lines = [
        "<!-- generated by benchmarks/results_page.py from docs/results/ (claims.json, estimates.json): "
        "do not edit -->",
        "# What marlax reproduces",
        "",
        "Each table lists a paper's claims as the bundled studies check them, against the runs of a",
        "report committed here (its budget, steps per seed and seeds in the verdict). A verdict at a",
        "reduced budget or on few seeds is a measurement at that budget, not the paper's claim",
        "settled; disagreements stay as measured. `marlax report docs/results/FOLDER` regenerates",
        "a report from its files.",
    ]
    for study, paper in PAPERS.items():
        lines += ["", f"## {paper}", ""]
        entries = committed.get(study, [])
        if not entries:
            if folders.get(study):
                links = ", ".join(f"[{name}]({name}/report.md)" for name in folders[study])
                lines.append(f"Reports committed: {links}; this study checks no claims.")
            else:
                lines.append(f"No report committed yet: `marlax reproduce {study} --quick` makes one.")
            lines += budget_lines(study, costs.get(study), folders.get(study, []))
            continue
        lines += ["| report | claim | verdict | rests on | checks |", "|---|---|---|---|---|"]
        for name, record in entries:
            for claim in record["claims"]:
                verdict = VERDICTS.get(claim["verdict"], claim["verdict"])
                if claim.get("partly"):
                    verdict += " (some checks not computed)"
                checks = "; ".join(
                    f"{ {True: 'holds', False: 'fails', None: 'not computed'}[c['held']] }: {c['text']}"
                    for c in claim["checks"]
                )
                lines.append(
                    f"| [{name}]({name}/report.md) | {_cell(claim['claim'])} | {verdict} | "
                    f"{_cell(claim['basis']) or '-'} | {_cell(checks)} |"
                )
        lines += budget_lines(study, costs.get(study), folders.get(study, []))
    return "\n".join(lines) + "\n"


PACK_BYTES = 2**16  # CSVs above this are kept gzipped (a study's metrics.csv files add up to megabytes)


def float32_text(text: str) -> str:
    """The CSV ``text`` with every number that is exactly a float32 (what training computes in)
    written as float32's shortest round-trip digits, e.g. ``6.018298`` for ``6.018298149108887``:
    read back as float32 it is the same number, so nothing is lost at the precision the values
    have, in half the digits (a report checks its tables against the copy: :func:`add`). Integers
    and any other cell are kept."""
    import csv
    import io

    import numpy as np

    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    for row in csv.reader(io.StringIO(text)):
        cells = []
        for cell in row:
            try:
                int(cell)
            except ValueError:
                pass
            else:  # an integer (seed, update, env steps) stays one
                cells.append(cell)
                continue
            try:
                value = float(cell)
            except ValueError:
                cells.append(cell)
                continue
            single = np.float32(value)
            short = str(single)
            exact = np.isfinite(value) and float(single) == value
            if exact and np.float32(short) == single and len(short) < len(cell):
                cell = short
            cells.append(cell)
        writer.writerow(cells)
    return out.getvalue()


def pack(folder: pathlib.Path) -> int:
    """Gzip every CSV under ``folder`` over :data:`PACK_BYTES` in place (``NAME.csv.gz``, which
    reports read in its place), its float32 values at float32's digits (:func:`float32_text`);
    a ``NAME.csv.gz`` already there is rewritten the same way. Returns how many it packed."""
    import gzip

    packed = 0
    for path in sorted([*folder.rglob("*.csv"), *folder.rglob("*.csv.gz")]):
        if path.suffix == ".gz":
            text = gzip.decompress(path.read_bytes()).decode()
        elif path.stat().st_size > PACK_BYTES:
            text = path.read_text()
        else:
            continue
        target = path if path.suffix == ".gz" else path.with_name(path.name + ".gz")
        data = gzip.compress(float32_text(text).encode(), compresslevel=9, mtime=0)
        if not target.is_file() or target.read_bytes() != data:
            target.write_bytes(data)
            packed += 1
        if path != target:
            path.unlink()
    return packed


def add(source: pathlib.Path) -> pathlib.Path:
    """Copy the finished study at ``source`` into ``docs/results/NAME-BUDGET/`` (module docstring)."""
    import shutil

    from marlax.analysis import report

    record = json.loads((source / "study.json").read_text())
    dest = RESULTS / f"{record['name']}-{record['budget']}"
    if dest.exists():
        shutil.rmtree(dest)
    shutil.copytree(source, dest, ignore=shutil.ignore_patterns("checkpoints", "plots"))
    pack(dest)
    report.write(dest)
    if (dest / "report.md").read_text() != (source / "report.md").read_text():
        shutil.rmtree(dest)
        raise SystemExit(f"the copy's report differs from {source}/report.md; run: marlax report {source}")
    return dest


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--check", action="store_true", help="exit 1 if the page differs from the reports")
    group.add_argument("--write", action="store_true", help="write docs/results/README.md")
    group.add_argument(
        "--estimates",
        action="store_true",
        help="write estimates.json from the bundled studies, then the page",
    )
    group.add_argument("--add", nargs="+", type=pathlib.Path, metavar="DIR", help="commit study reports")
    group.add_argument("--pack", action="store_true", help="gzip the committed reports' large CSVs")
    args = parser.parse_args(argv)
    if args.pack:
        print(f"packed {sum(pack(folder) for folder in sorted(RESULTS.glob('*/')))} CSV files")
        return 0
    for source in args.add or []:
        print(f"added {add(source)}")
        args.write = True
    if args.estimates:
        ESTIMATES.write_text(json.dumps(estimates(), indent=2) + "\n")
        print(f"wrote {ESTIMATES}")
        args.write = True
    text = render()
    if args.write:
        PAGE.parent.mkdir(parents=True, exist_ok=True)
        PAGE.write_text(text)
        print(f"wrote {PAGE}")
    elif args.check:
        if not PAGE.is_file() or PAGE.read_text() != text:
            print(f"{PAGE} is not what the committed reports give: python benchmarks/results_page.py --write")
            return 1
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
