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
    ]


def test_user_flags_win(monkeypatch):
    user = "--xla_force_host_platform_device_count=1 --xla_backend_optimization_level=3"
    monkeypatch.setenv("XLA_FLAGS", user)
    assert hostflags.configure(devices=4).split() == [
        "--xla_force_host_platform_device_count=1",
        "--xla_backend_optimization_level=3",
    ]


def test_default_devices_is_one_per_core_and_level_can_be_left(monkeypatch):
    monkeypatch.delenv("XLA_FLAGS", raising=False)
    flags = hostflags.configure(opt_level=None).split()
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
