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
