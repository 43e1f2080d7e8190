"""[smoother] section: Stage II, tension-aware SOCP (paper Table "param_cn" weights)."""

from __future__ import annotations

from dataclasses import dataclass

from ..schema import at_least, in_range, non_negative, param, positive

# Ceilings on the sizes that set Stage II's work and memory, checked when the mission loads:
MAX_DERIVATIVE_ORDER = 8  # r: the program's basis has 2r - 1 <= n <= MAX_POLY_DEGREE
MAX_POLY_DEGREE = 19  # 3 (n + 1) unknowns per segment; t^n over a segment loses double precision beyond ~20
MAX_SAMPLES_PER_SEGMENT = 200  # each sample adds force cones per cable to the SOCP
MAX_DENSE_FACTOR = 1000  # dense checks (fcl) per optimization sample
MAX_OUTPUT_RATE_HZ = 10_000.0  # samples of the reference per second (the physics runs at most at 1e5 Hz)
MAX_TIME_ITERATIONS = 100  # each rescaling is a pass over every segment
MAX_ATTEMPTS = 100  # each attempt is a full SOCP solve and a dense check
MAX_TIME_STRETCH = 4.0  # durations grow by up to stretch^(attempts - 1) over the retries
MAX_TIME_SCALE = 100.0  # a flight this much slower than the allocation is no longer a test of it
MIN_SAMPLE_INTERVAL_S = 0.01  # the controller's own tick: denser samples only grow the SOCP
MIN_SAMPLE_SPACING = 0.01  # m: a sample per cm is far denser than any corridor ball
ALLOCATIONS = ("limits", "paper")


@dataclass(frozen=True)
class SmootherParams:
    """Stage II parameters: polynomial order, samples, the cost weights of Table III, margins and retries."""

    derivative_order: int = param(5, doc="r, order of the minimized derivative (paper: r >= 5)",
                                  check=in_range(5, MAX_DERIVATIVE_ORDER), hint="use 5 to 8")
    poly_degree: int = param(9, doc="n, polynomial degree per segment (>= 2r - 1)", check=in_range(9, MAX_POLY_DEGREE),
                             hint="use 2r - 1 or more (at most 19), e.g. 9")
    samples_per_segment: int = param(4, doc="fewest force/limit samples per segment (more on long segments, "
                                     "see sample_spacing); N_s = their sum + 1",
                                     check=in_range(2, MAX_SAMPLES_PER_SEGMENT), hint="e.g. 4")
    dense_factor: int = param(10, doc="dense check samples per optimization sample",
                              check=in_range(10, MAX_DENSE_FACTOR),
                              hint="at least 10, at most 1000")
    sample_interval_s: float = param(1.0, doc="at most this much time between samples (more on slow segments), s",
                                     check=in_range(MIN_SAMPLE_INTERVAL_S, 3600.0), hint="e.g. 1.0")
    output_rate_hz: float = param(100.0, doc="rate of the sampled reference written for the controller, Hz",
                                  check=in_range(0.0, MAX_OUTPUT_RATE_HZ, open_lo=True), hint="e.g. 100")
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
                                  "segments), m", check=in_range(MIN_SAMPLE_SPACING, 1e6), hint="e.g. 0.75")
    time_allocation: str = param("limits", doc="how segment durations are chosen: \"limits\" flies each block "
                                 "between stops near the speed, acceleration and force limits (stopping only where "
                                 "the tube is too tight to turn at speed); \"paper\" flies every chord at v_ref, "
                                 "the paper's constant reference speed", choices=ALLOCATIONS,
                                 hint="\"limits\" (the default) or \"paper\"")
    v_ref: float = param(1.0, doc="reference speed of the \"paper\" allocation, m/s (Table I)",
                         check=in_range(0.0, 100.0, open_lo=True), hint="e.g. 1.0")
    max_segment_length: float = param(4.0, doc="longest polynomial segment, m: longer merged chords are cut into "
                                      "equal pieces so a free stretch can cruise (about v_max^2 / a_max, the "
                                      "distance to reach v_max and stop again)",
                                      check=in_range(0.5, 1e6),
                                      hint="e.g. 4.0 (at least 0.5: each segment adds unknowns)")
    time_iterations: int = param(4, doc="damped per-segment time rescalings before each block's scale (0: uniform "
                                 "stretch of the trapezoid only)", check=in_range(0, MAX_TIME_ITERATIONS),
                                 hint="e.g. 4")
    max_duration_ratio: float = param(10.0, doc="largest ratio between neighbouring segment durations (short "
                                      "ones are lengthened)", check=at_least(1.0), hint="e.g. 10")
    time_scale: float = param(1.0, doc="extra factor on the durations found by time allocation (>= 1 is slower)",
                              check=in_range(0.0, MAX_TIME_SCALE, open_lo=True), hint="e.g. 1.0")
    time_stretch: float = param(1.25, doc="duration factor applied when the program is infeasible",
                                check=in_range(1.01, MAX_TIME_STRETCH), hint="e.g. 1.25")
    max_attempts: int = param(6, doc="solve + dense-check attempts before giving up", check=in_range(1, MAX_ATTEMPTS),
                              hint="e.g. 6")
    fcl_max_checks: int = param(100, doc="fcl configurations per dense check beyond those the sphere bound "
                                "cannot certify (the reported minimum clearance is then a certified lower bound "
                                "unless the search finished); 0: no budget, search until it is exact",
                                check=at_least(0), hint="e.g. 100, or 0 for the exact minimum")
