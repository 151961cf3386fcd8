"""Fixtures of the RTDE tests: a fake robot wired into the CLI's backend factory."""

from __future__ import annotations

import pytest
from fake_rtde import FakeRobot, fake_backend

from cocarry.robot import rtde_cli


@pytest.fixture
def fake_robot(monkeypatch) -> FakeRobot:
    """A :class:`FakeRobot` that ``cocarry record/run --robot IP`` connect to."""
    robot = FakeRobot()

    def factory(host, limits, servo=None, *, connect_timeout=2.0, watchdog_hz=10.0):
        rtde_cli.validate_host(host)
        return fake_backend(robot, limits, servo, watchdog_hz=watchdog_hz)

    monkeypatch.setattr(rtde_cli, "make_rtde_backend", factory)
    return robot
