"""Test setup: a persistent compilation cache keeps the suite within its time budget, and the
reference packages the test extra installs cannot be skipped (see ``tests/reference_packages.py``)."""

import os
import pathlib

# The tests compile with the runner's run-once options (LLVM level 0, the elemental emitters: their
# programs are compile-bound) and the marlax command's kernel choice, set before JAX starts its
# backend; subprocesses of the tests get the same flags (tests/xla_flags.py).
from tests.xla_flags import COMPILE_FLAGS

if "xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {COMPILE_FLAGS}".strip()

import jax  # noqa: E402
import pytest  # noqa: E402

_CACHE = pathlib.Path(
    os.environ.get("MARLAX_TEST_CACHE", pathlib.Path(__file__).parent.parent / ".jax_cache")
)
jax.config.update("jax_compilation_cache_dir", str(_CACHE))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
# Start the backend now, with the environment's flags: otherwise whichever test first calls
# `marlax.cli.main` in-process would fix this process's device count and LLVM level for every later
# test (hostflags.configure sets XLA_FLAGS before JAX starts), and results would depend on test order.
jax.devices()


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


@pytest.fixture(autouse=True)
def _restore_xla_flags():
    """``marlax.cli.main`` sets ``XLA_FLAGS`` for its process (``hostflags.configure``); tests that call
    it in-process must not hand those flags to the subprocesses of later tests (another LLVM level
    rounds floats differently, and runs compared across processes must compile alike)."""
    before = os.environ.get("XLA_FLAGS")
    yield
    if before is None:
        os.environ.pop("XLA_FLAGS", None)
    else:
        os.environ["XLA_FLAGS"] = before
