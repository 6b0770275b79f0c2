"""The nonlinear (digressive) damper law, in the one form every user shares.

:class:`pals_mj.vehicle.params.DamperCurve` holds the curve's parameters and
evaluates it through :func:`damper_force`; the force kernel compiles the same
function. The curve and its reading of the paper's +-30 % are in
docs/parameters.md.
"""

from __future__ import annotations

__all__ = ["damper_force"]


def damper_force(v, c_low, c_high, v_knee):
    """Digressive damper force (N, + resists extension), as DamperCurve.force."""
    a = abs(v)
    f = c_low * a if a <= v_knee else c_low * v_knee + c_high * (a - v_knee)
    return f if v >= 0.0 else -f
