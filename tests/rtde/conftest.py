"""Fixtures of the RTDE tests: a fake robot wired into the CLI's backend factory."""

from __future__ import annotations

import pytest
from fake_rtde import FakeRobot, make_modules

from cocarry.robot import rtde_cli
from cocarry.robot.rtde_backend import RtdeBackend


def fake_backend(robot: FakeRobot, limits=None, servo=None, **kw) -> RtdeBackend:
    """An :class:`RtdeBackend` talking to ``robot`` (virtual clock, no network probe)."""
    kw.pop("connect_timeout", None)
    return RtdeBackend("192.0.2.1", limits=limits, servo=servo, modules=make_modules(robot),
                       probe=False, clock=robot.clock, **kw)


@pytest.fixture
def fake_robot(monkeypatch) -> FakeRobot:
    """A :class:`FakeRobot` that ``cocarry record/run --robot IP`` connect to."""
    robot = FakeRobot()

    def factory(host, limits, servo=None, *, connect_timeout=2.0, watchdog_hz=10.0):
        rtde_cli.validate_host(host)
        return fake_backend(robot, limits, servo, watchdog_hz=watchdog_hz)

    monkeypatch.setattr(rtde_cli, "make_rtde_backend", factory)
    return robot
