"""Steering input: hand-wheel angle -> rack target, through the vehicle's steering ratio.

The steering ratio (``VehicleParams.steering_ratio``, hand-wheel angle over the
mean road-wheel angle at small angles) and the tie-rod lever about the kingpin
(the tie-rod outer point's x offset from the axle, ``Hardpoints.tierod_outer``:
the steering arm *as built*) give the rack travel::

    delta_road = delta_sw / ratio,     rack = -delta_road * arm

(positive rack travel steers right, positive angles steer left, ISO 8855). The
road-wheel angles of the two front wheels then follow from the tie-rod
geometry; their difference (Ackermann) is measured in docs/handling.md.
"""

from __future__ import annotations

from pals_mj.vehicle.params import VehicleParams

__all__ = ["steering_arm_m", "rack_of_steering_wheel", "steering_wheel_of_rack"]


def steering_arm_m(vp: VehicleParams) -> float:
    """Rack travel per radian of road-wheel angle (m/rad): the tie-rod lever as built."""
    return abs(vp.front.hardpoints.tierod_outer[0] - vp.front.hardpoints.wheel_center[0])


def rack_of_steering_wheel(vp: VehicleParams, steering_wheel_angle_rad: float) -> float:
    """Rack target (m) for a hand-wheel angle (rad), clipped to the rack's travel."""
    rack = -(steering_wheel_angle_rad / vp.steering_ratio) * steering_arm_m(vp)
    lim = vp.steering.rack_travel_m
    return max(-lim, min(lim, rack))


def steering_wheel_of_rack(vp: VehicleParams, rack_m: float) -> float:
    """The hand-wheel angle (rad) that :func:`rack_of_steering_wheel` maps to ``rack_m``."""
    return -rack_m / steering_arm_m(vp) * vp.steering_ratio
