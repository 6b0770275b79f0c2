"""The vehicle: parameters, hardpoint kinematics, the MJCF and MjModel, the linear equivalent."""
