"""Physical pre-checks before solving: refuse limits no trajectory can meet, with a plain message (exit 3).

The mission loader refuses T_u below the hover tension already (exit 2, bad mission file); this
check guards the smoother's own entry, which can be called with limits changed in code or by the
`smooth` command, and words the message the same way.
"""

from __future__ import annotations

from cable_lift_common.errors import NoSolutionError
from cable_lift_common.mission import LimitsSpec
from cable_lift_common.system_model import SystemParams, hover_equilibrium


def check_physics(limits: LimitsSpec, system: SystemParams) -> None:
    """Raise NoSolutionError naming the bound when the limits cannot carry the payload at all."""
    if limits.v_max <= 0.0 or limits.a_max <= 0.0:
        raise NoSolutionError(f"v_max = {limits.v_max} m/s and a_max = {limits.a_max} m/s^2 must both be positive: "
                              "the payload cannot move otherwise; raise v_max and a_max above zero")
    hover = hover_equilibrium(system)
    worst, least = float(hover.tensions.max()), float(hover.tensions.min())
    if limits.tension_max < worst:
        raise NoSolutionError(f"T_u = {limits.tension_max} N is below the hover tension per cable ({worst:.2f} N "
                              f"for m0 = {system.payload_mass} kg): no trajectory exists; raise tension_max above "
                              f"{worst:.2f} N or lighten the payload")
    if limits.tension_min > least:
        raise NoSolutionError(f"T_l = {limits.tension_min} N exceeds the hover tension per cable ({least:.2f} N): "
                              "the cables cannot all stay that taut while carrying only the weight; lower "
                              f"tension_min below {least:.2f} N")
    if not 0.0 < limits.tilt_max_deg < 90.0:
        raise NoSolutionError(f"alpha_u = {limits.tilt_max_deg} deg: a cable tilted 90 deg or more carries none of "
                              "the weight, and at 0 deg the cables cannot push the payload sideways; use a tilt "
                              "bound between 0 and 90 deg (e.g. 22)")
