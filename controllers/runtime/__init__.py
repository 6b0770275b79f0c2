"""Controllers that run in the car: passive, PID, LTI (H-inf, mu), blends, the registry."""
