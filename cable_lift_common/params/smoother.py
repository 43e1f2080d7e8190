"""[smoother] section: Stage II, tension-aware SOCP (paper Table "param_cn" weights)."""

from __future__ import annotations

from dataclasses import dataclass

from ..schema import at_least, in_range, non_negative, param, positive


@dataclass(frozen=True)
class SmootherParams:
    """Stage II parameters: polynomial order, samples, the cost weights of Table III, margins and retries."""

    derivative_order: int = param(5, doc="r, order of the minimized derivative (paper: r >= 5)",
                                  check=at_least(5), hint="use 5 or more")
    poly_degree: int = param(9, doc="n, polynomial degree per segment (>= 2r - 1)", check=at_least(9),
                             hint="use 2r - 1 or more, e.g. 9")
    samples_per_segment: int = param(4, doc="fewest force/limit samples per segment (more on long segments, "
                                     "see sample_spacing); N_s = their sum + 1", check=at_least(2), hint="e.g. 4")
    dense_factor: int = param(10, doc="dense check samples per optimization sample", check=at_least(10),
                              hint="at least 10")
    sample_interval_s: float = param(1.0, doc="at most this much time between samples (more on slow segments), s",
                                     check=positive, hint="e.g. 1.0")
    output_rate_hz: float = param(100.0, doc="rate of the sampled reference written for the controller",
                                  check=positive, hint="e.g. 100")
    lambda_f: float = param(10.0, doc="weight on force-rate variation (Table III)", check=positive, hint="e.g. 10")
    lambda_t: float = param(1.0, doc="weight on force magnitude (Table III)", check=positive, hint="e.g. 1")
    lambda_share: float = param(1.0, doc="weight on force sharing (Table III)", check=positive, hint="e.g. 1")
    lambda_m: float = param(0.1, doc="weight on the moment term (Table III)", check=positive, hint="e.g. 0.1")
    reference_yaw_deg: float = param(0.0, doc="constant yaw of the level reference attitude R_ref, deg",
                                     hint="e.g. 0")
    limit_margin: float = param(0.03, doc="fraction by which speed and acceleration bounds shrink, and T_u "
                                "and T_l move towards the hover tension, at the samples (first attempt)",
                                check=in_range(0.0, 0.5),
                                hint="e.g. 0.03")
    tilt_margin_deg: float = param(0.5, doc="tilt bound tightening at the samples, first attempt, deg",
                                   check=non_negative, hint="e.g. 0.5")
    corridor_margin: float = param(0.05, doc="corridor balls shrunk by this much at the samples, m",
                                   check=non_negative, hint="e.g. 0.05")
    merge_waypoints: bool = param(True, doc="merge tube waypoints into longer polynomial segments where the "
                                  "straight chord keeps clearance r_min + knot_slack", hint="true or false")
    knot_slack: float = param(0.3, doc="clearance above r_min a merged chord must keep, m", check=non_negative,
                              hint="e.g. 0.3")
    sample_spacing: float = param(0.75, doc="at most this much chord length per sample (more samples on long "
                                  "segments), m", check=positive, hint="e.g. 0.75")
    time_iterations: int = param(4, doc="damped per-segment time rescalings before the global scale (0: uniform "
                                 "stretch of the trapezoid only)", check=at_least(0), hint="e.g. 4")
    max_duration_ratio: float = param(10.0, doc="largest ratio between neighbouring segment durations (short "
                                      "ones are lengthened)", check=at_least(1.0), hint="e.g. 10")
    time_scale: float = param(1.0, doc="extra factor on the durations found by time allocation (>= 1 is slower)",
                              check=positive, hint="e.g. 1.0")
    time_stretch: float = param(1.25, doc="duration factor applied when the program is infeasible",
                                check=at_least(1.01), hint="e.g. 1.25")
    max_attempts: int = param(6, doc="solve + dense-check attempts before giving up", check=at_least(1),
                              hint="e.g. 6")
    fcl_max_checks: int = param(100, doc="fcl configurations per dense check beyond those the sphere bound "
                                "cannot certify (the reported minimum clearance is then a certified lower bound "
                                "unless the search finished); 0: no budget, search until it is exact",
                                check=at_least(0), hint="e.g. 100, or 0 for the exact minimum")
