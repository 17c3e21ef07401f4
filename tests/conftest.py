"""Shared fixtures. Hypothesis runs a bounded number of examples so CI stays fast."""

from __future__ import annotations

import os
import socket
from collections.abc import Callable, Iterator
from typing import Any

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci", max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile("dev", max_examples=30, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="session")
def free_port() -> Callable[[], int]:
    """A function returning a free TCP port on the loopback interface."""
    return _free_port


@pytest.fixture
def problems(monkeypatch: pytest.MonkeyPatch) -> Iterator[Any]:
    """WARNING+ log records and exceptions off the test's thread while the test runs
    (tests/scripted_client.py: Problems)."""
    from scripted_client import watch_problems

    with watch_problems(monkeypatch) as p:
        yield p


@pytest.fixture(scope="module")
def served_app(free_port: Callable[[], int]) -> Iterator[Any]:
    """One browser app (the product box, 127.0.0.1) per test module that asks for it,
    its first plan done; stopped after the module."""
    from app.ui.app import NarrowspaceApp

    a = NarrowspaceApp(None, "127.0.0.1", free_port(), autoplay=False).start()
    try:
        assert a.wait_idle(60), "the first plan did not finish"
        yield a
    finally:
        a.stop()


@pytest.fixture
def box_app(served_app: Any) -> Any:
    """The module's app with the product box as in its file again (no history, no
    notifications)."""
    assert served_app.switch_scene("product_box")
    assert served_app.wait_idle(30)
    served_app.notifications.clear()
    return served_app


@pytest.fixture(scope="session")
def arm():
    """The built-in robot's carry arm (read once for the whole run)."""
    from app.motion.kinematics import load_robot

    return load_robot()
