"""Test rules (DESIGN §8): any message on the ``wgpu`` logger fails the test; GPU tests get a
shared device (lavapipe on CPU-only machines) and are skipped, with the fix, where none exists."""

from __future__ import annotations

import logging
import os
from pathlib import Path

import pytest
import wgpu  # noqa: F401  (creates wgpu's own logger class before we attach to it)

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"


class _Collect(logging.Handler):
    def __init__(self):
        super().__init__(logging.DEBUG)
        self.records: list[logging.LogRecord] = []

    def emit(self, record):
        self.records.append(record)


_handler = _Collect()
_wgpu_logger = logging.getLogger("wgpu")
_wgpu_logger.addHandler(_handler)
# WARNING is wgpu's default; lowering it would make wgpu-native chatty on purpose
_wgpu_logger.setLevel(logging.WARNING)


@pytest.fixture(autouse=True)
def _fail_on_wgpu_log():
    _handler.records.clear()
    yield
    msgs = [f"{r.levelname}: {r.getMessage()}" for r in _handler.records if r.levelno >= logging.WARNING]
    _handler.records.clear()
    if msgs:
        pytest.fail("messages on the wgpu logger:\n" + "\n".join(msgs))


@pytest.fixture(scope="session")
def gpu():
    from prepass.errors import NoAdapterError
    from prepass.gpu import get_gpu

    try:
        return get_gpu(os.environ.get("PREPASS_TEST_ADAPTER", "auto"))
    except NoAdapterError as exc:
        pytest.skip(str(exc))


@pytest.fixture(scope="session")
def shared_assets():
    path = SHARED / "assets"
    if not path.is_dir():
        pytest.skip("../shared/assets is absent (only a developer checkout has it)")
    return path
