"""Test setup: a persistent compilation cache keeps the suite within its time budget, and the
reference packages the test extra installs cannot be skipped (see ``tests/reference_packages.py``)."""

import os
import pathlib

import jax
import pytest

_CACHE = pathlib.Path(
    os.environ.get("MARLAX_TEST_CACHE", pathlib.Path(__file__).parent.parent / ".jax_cache")
)
jax.config.update("jax_compilation_cache_dir", str(_CACHE))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


def _fail_reference_skips(report) -> None:
    """A skip because a reference package the extras install did not import becomes a failure."""
    from tests.reference_packages import skipped_reference

    if not report.skipped or hasattr(report, "wasxfail"):
        return
    longrepr = report.longrepr
    reason = longrepr[2] if isinstance(longrepr, tuple) and len(longrepr) == 3 else str(longrepr)
    module = skipped_reference(reason)
    if module is not None:
        report.outcome = "failed"
        report.longrepr = (
            f"{reason}\n{module.split('.')[0]!r} is a reference package the test extra installs "
            '(pip install -e ".[test]"): a test that needs it fails instead of skipping'
        )


@pytest.hookimpl(wrapper=True)
def pytest_make_collect_report(collector):
    report = yield
    _fail_reference_skips(report)
    return report


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item, call):
    report = yield
    _fail_reference_skips(report)
    return report
