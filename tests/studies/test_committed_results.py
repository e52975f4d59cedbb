"""The study reports committed in ``docs/results/`` are what ``marlax report`` makes of their files.

Each folder holds a study directory without checkpoints; regenerating its report from those
files gives the committed ``report.md`` and ``claims.json`` byte for byte (figures are redrawn,
their bytes may differ), and the folder stays small."""

import pathlib
import shutil

import matplotlib.figure
import pytest

from marlax.analysis import report

RESULTS = pathlib.Path(__file__).resolve().parents[2] / "docs" / "results"
COMMITTED = sorted(p.parent for p in RESULTS.glob("*/report.md"))
MAX_BYTES = 30 * 2**20


def test_some_report_is_committed_and_the_folder_stays_small():
    assert COMMITTED, "docs/results/ holds no study report"
    size = sum(p.stat().st_size for p in RESULTS.rglob("*") if p.is_file())
    assert size < MAX_BYTES, f"docs/results/ holds {size / 2**20:.1f} MB (at most 30)"
    assert not list(RESULTS.rglob("checkpoints")), "committed studies keep no checkpoints"


@pytest.mark.parametrize("folder", COMMITTED, ids=[p.name for p in COMMITTED])
def test_marlax_report_regenerates_the_committed_report(folder, tmp_path, monkeypatch):
    # The text is what is compared; figures are laid out but not rasterised (half the time).
    touch = lambda self, path, *a, **k: pathlib.Path(path).touch()  # noqa: E731
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", touch)
    monkeypatch.setattr(matplotlib.figure.Figure, "tight_layout", lambda self, *a, **k: None)
    copy = tmp_path / folder.name
    shutil.copytree(folder, copy)
    report.write(copy)
    for name in ("report.md", report.CLAIMS):
        if (folder / name).is_file():
            assert (copy / name).read_text() == (folder / name).read_text(), f"{folder.name}/{name}"
