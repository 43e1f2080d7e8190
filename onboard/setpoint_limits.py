"""The mission's limits applied to an uploaded setpoint chunk: a chunk that breaks one is refused, never flown.

decode_chunk (cable_lift_common.wire.setpoint_stream) already refuses what is malformed, foreign to
the wire (checksum, shapes) or non-finite; this adds what only the mission knows: the payload
inside the workspace, speed and acceleration within v_max and a_max, cable forces within
[T_l, T_u], attitudes that are rotations. Stage II keeps its trajectories inside these with its own
tolerances, so the margins below only refuse what no verified plan produces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cable_lift_common.mission import Mission
from cable_lift_common.wire.setpoint_stream import SetpointSamples

KINEMATIC_MARGIN = 1.1  # speed and acceleration may exceed the mission's bounds by 10 % (sampling, verification)
TENSION_MARGIN = 0.1  # cable forces may leave [T_l, T_u] by 10 % of T_u
ROTATION_TOLERANCE = 1e-6  # |R^T R - I| of an attitude sample


@dataclass(frozen=True)
class SetpointLimits:
    """What an uploaded setpoint may be, from the mission."""

    lower: np.ndarray
    upper: np.ndarray
    v_max: float
    a_max: float
    tension_min: float
    tension_max: float

    @classmethod
    def of(cls, mission: Mission) -> "SetpointLimits":
        """The limits of `mission`."""
        lim = mission.limits
        return cls(mission.world.lower, mission.world.upper, lim.v_max, lim.a_max, lim.tension_min,
                   lim.tension_max)

    def violation(self, samples: SetpointSamples) -> str | None:
        """The first limit the samples break, in words, or None."""
        c = samples.columns
        outside = np.any((c["position"] < self.lower) | (c["position"] > self.upper), axis=1)
        if outside.any():
            j = int(np.argmax(outside))
            return (f"setpoint at t = {c['t'][j]:.2f} s is outside the workspace "
                    f"({', '.join(f'{v:.2f}' for v in c['position'][j])})")
        for key, bound, what in (("velocity", self.v_max, "speed"), ("acceleration", self.a_max, "acceleration")):
            norms = np.linalg.norm(c[key], axis=1)
            j = int(np.argmax(norms))
            if norms[j] > KINEMATIC_MARGIN * bound:
                return f"{what} {norms[j]:.2f} at t = {c['t'][j]:.2f} s exceeds the mission's {bound:g}"
        tensions = np.linalg.norm(c["cable_forces"], axis=2)
        margin = TENSION_MARGIN * self.tension_max
        low, high = tensions.min(), tensions.max()
        if low < self.tension_min - margin or high > self.tension_max + margin:
            return (f"cable forces {low:.2f} .. {high:.2f} N leave [T_l, T_u] = [{self.tension_min:g}, "
                    f"{self.tension_max:g}] N")
        r = c["rotation"]
        error = np.abs(np.einsum("nji,njk->nik", r, r) - np.eye(3)).max()
        if error > ROTATION_TOLERANCE:
            return f"an attitude is not a rotation (|R^T R - I| = {error:.2g})"
        if np.any(np.linalg.det(r) < 0.0):  # orthogonal, yet a reflection: R^T R = I holds for it too
            return "an attitude is a reflection (det R = -1), not a rotation"
        return None
