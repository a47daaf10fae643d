"""Device selection in one place: argument, then $PCHANDS_DEVICE, then CUDA when present, else CPU."""

import pytest

from pchands_warp.core.device import kernel_cache_dir, resolve_device


def test_argument_wins(monkeypatch):
    monkeypatch.setenv("PCHANDS_DEVICE", "cuda:5")
    assert resolve_device("cpu") == "cpu"


def test_environment_overrides_default(monkeypatch):
    monkeypatch.setenv("PCHANDS_DEVICE", "cpu")
    assert resolve_device() == "cpu"


def test_missing_device_is_named(monkeypatch):
    monkeypatch.setenv("PCHANDS_DEVICE", "cuda:9")
    with pytest.raises(ValueError, match=r"\$PCHANDS_DEVICE: device 'cuda:9' does not exist here; available: cpu"):
        resolve_device()
    with pytest.raises(ValueError, match="device: device 'tpu' does not exist here"):
        resolve_device("tpu")


def test_kernel_cache_dir(monkeypatch, tmp_path):
    monkeypatch.setenv("PCHANDS_KERNEL_CACHE", str(tmp_path))
    assert kernel_cache_dir() == tmp_path
    monkeypatch.delenv("PCHANDS_KERNEL_CACHE")
    assert kernel_cache_dir().name == "pchands_warp"
