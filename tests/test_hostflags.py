"""marlax's CPU flags: added when absent, never over the user's own."""

from __future__ import annotations

from marlax import hostflags


def test_configure_adds_devices_and_opt_level(monkeypatch):
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_enable_fast_math=false")
    flags = hostflags.configure(devices=3).split()
    assert flags == [
        "--xla_cpu_enable_fast_math=false",
        "--xla_force_host_platform_device_count=3",
        "--xla_backend_optimization_level=1",
        "--xla_cpu_experimental_ynn_fusion_type=individual_dot",
    ]


def test_user_flags_win(monkeypatch):
    user = (
        "--xla_force_host_platform_device_count=1 --xla_backend_optimization_level=3"
        " --xla_cpu_experimental_ynn_fusion_type=dot"
    )
    monkeypatch.setenv("XLA_FLAGS", user)
    assert hostflags.configure(devices=4).split() == user.split()


def test_default_devices_is_one_per_core_and_level_and_kernels_can_be_left(monkeypatch):
    monkeypatch.delenv("XLA_FLAGS", raising=False)
    flags = hostflags.configure(opt_level=None, library_fusions=None).split()
    assert flags == [f"--xla_force_host_platform_device_count={hostflags.usable_cores()}"]


def test_compile_cache_dir_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.delenv(hostflags.CACHE_ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert hostflags.compile_cache_dir() == str(tmp_path / "marlax" / "xla")
    monkeypatch.setenv(hostflags.CACHE_ENV, str(tmp_path / "mine"))
    assert hostflags.compile_cache_dir() == str(tmp_path / "mine")
    monkeypatch.setenv(hostflags.CACHE_ENV, "off")
    assert hostflags.compile_cache_dir() is None


def test_use_compile_cache_keeps_a_configured_folder_and_sets_one_otherwise(monkeypatch, tmp_path):
    import jax

    configured = jax.config.jax_compilation_cache_dir  # the test suite's own cache (conftest)
    assert configured
    monkeypatch.setenv(hostflags.CACHE_ENV, str(tmp_path / "other"))
    assert hostflags.use_compile_cache() == configured
    assert not (tmp_path / "other").exists()
    try:
        jax.config.update("jax_compilation_cache_dir", None)
        assert hostflags.use_compile_cache() == str(tmp_path / "other")
        assert jax.config.jax_compilation_cache_dir == str(tmp_path / "other")
        assert (tmp_path / "other").is_dir()
        jax.config.update("jax_compilation_cache_dir", None)
        monkeypatch.setenv(hostflags.CACHE_ENV, "off")
        assert hostflags.use_compile_cache() is None
        assert jax.config.jax_compilation_cache_dir is None
    finally:
        jax.config.update("jax_compilation_cache_dir", configured)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


KERNELS = """
import sys
from marlax import hostflags
if sys.argv[1] == "marlax":
    hostflags.configure(1)
import jax, jax.numpy as jnp
hlo = jax.jit(lambda x: jnp.sum(x * x, -1)).lower(jnp.ones((4096, 6, 6, 2))).compile().as_text()
print("__ynn_fusion" in hlo)
"""


def test_the_marlax_flags_keep_small_reductions_out_of_ynnpack():
    """XLA:CPU's default hands a sum over a 2-wide trailing axis to YNNPACK; marlax's flags do not
    (hostflags: those kernels cost football-v0 a third of its step)."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    seen = {}
    for setting in ("xla_default", "marlax"):
        done = subprocess.run(
            [sys.executable, "-c", KERNELS, setting], env=env, capture_output=True, text=True, timeout=120
        )
        assert done.returncode == 0, done.stderr
        seen[setting] = done.stdout.split()[-1]
    assert seen == {"xla_default": "True", "marlax": "False"}
