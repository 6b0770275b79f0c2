"""Drivers: the test rig's speed and steering (not suspension controllers)."""

from pals_mj.drivers.straight import Driver, DriverParams, StraightLineDriver

__all__ = ["Driver", "DriverParams", "StraightLineDriver"]
