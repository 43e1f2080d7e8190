"""[planner] section: Stage I, Enhanced Tube-RRT* (paper Table "param_setting" defaults).

Fields marked "Table I" carry the paper's values; every other constant is one the
paper leaves open, with the default chosen in docs/design.md, "## Stage I".
"""

from __future__ import annotations

from dataclasses import dataclass

from ..schema import at_least, in_range, param, positive, probability

VARIANTS = ("enhanced", "stube", "aetube", "tube")

# Ceilings on the sizes that set the planner's work and memory, checked when the mission loads:
MAX_REGIONS_PER_AXIS = 100  # lattice generators per axis (the study uses 10 x 10 x 3)
MAX_REGIONS = 100_000  # K = n_x n_y n_z: the sampler keeps Beta state per region (K x a few floats)
MAX_DENSITY_SAMPLES = 1000  # Monte Carlo clearance queries per region, K x samples in all
MAX_DENSITY_QUERIES = 2_000_000  # K x density_samples clearance queries at load of the planner: about 1-2 s
MAX_PULLBACK_TRIES = 30  # each try halves the step: after 30 it is 1e-9 of epsilon_0, below any clearance
MAX_CERTIFY_DEPTH = 16  # 2^depth balls per edge: 65 536 centres and clearances (about 2 MB of scratch)
MAX_ITERATIONS = 10_000_000  # a tree node per iteration (~100 B): at most about 1 GB


@dataclass(frozen=True)
class PlannerParams:
    """Stage I parameters. Paper values: Table I; the rest: docs/design.md, '## Stage I'."""

    variant: str = param("enhanced", doc="planner variant", choices=VARIANTS,
                         hint="use enhanced, stube, aetube or tube")
    seed: int = param(0, doc="random seed; same mission + seed gives the same path bit for bit",
                      check=at_least(0), hint="use a non-negative integer")
    max_iterations: int = param(20000, doc="iteration budget (the 50-seed study's, docs/benchmarks.md)",
                                check=in_range(1, MAX_ITERATIONS), hint="e.g. 20000")
    time_limit_s: float = param(30.0, doc="wall-time cap, s", check=positive, hint="e.g. 30")
    stop_at_first: bool = param(True, doc="stop at the first solution; false: anytime, refine to the budget",
                                hint="true or false")
    epsilon_u: float = param(0.2, doc="uniform mixture coefficient (Table I)", check=probability, hint="e.g. 0.2")
    p_goal: float = param(0.2, doc="goal-bias probability (Table I)", check=probability, hint="e.g. 0.2")
    kappa_p: float = param(10.0, doc="Beta prior strength (Table I)", check=positive, hint="e.g. 10")
    step: float = param(3.0, doc="epsilon_0, extension step size, m (Table I)", check=positive, hint="e.g. 3")
    turn_beta: float = param(2.5, doc="beta, turning-angle factor of epsilon_1 (Table I)", check=positive,
                             hint="e.g. 2.5")
    turn_tau: float = param(0.5, doc="tau in (0, 1] of epsilon_1 (not in the paper)",
                            check=in_range(0.0, 1.0, open_lo=True), hint="e.g. 0.5")
    softmin_alpha: float = param(8.0, doc="alpha of the soft-min step (Table I)", check=positive, hint="e.g. 8")
    d0: float = param(3.0, doc="potential-field influence distance, m (Table I)", check=positive, hint="e.g. 3")
    p_e: float = param(0.2, doc="random-direction fallback probability (Table I)", check=probability,
                       hint="e.g. 0.2")
    v_ref: float = param(1.0, doc="reference speed of the turning cost, m/s (Table I)", check=positive,
                         hint="e.g. 1.0")
    dt: float = param(0.01, doc="time interval of the turning cost, s (Table I)", check=positive, hint="e.g. 0.01")
    w_a: float = param(1.0, doc="turning-acceleration cost weight (Table I)", check=positive, hint="e.g. 1")
    w_l: float = param(1.0, doc="length cost weight (Table I)", check=positive, hint="e.g. 1")
    d_ref: float = param(2.3, doc="length normalization, m (Table I)", check=positive, hint="e.g. 2.3")
    regions: tuple[int, int, int] = param(
        (10, 10, 3), doc="Voronoi generators: a regular n_x x n_y x n_z lattice, K = product (not in the paper)",
        check=lambda v: positive(v) or in_range(1, MAX_REGIONS_PER_AXIS)(max(v)) or (
            None if v[0] * v[1] * v[2] <= MAX_REGIONS else f"must have at most {MAX_REGIONS} regions in all"),
        hint=f"three positive integers of at most {MAX_REGIONS_PER_AXIS} each and product at most {MAX_REGIONS}, "
             "e.g. [10, 10, 3]")
    density_samples: int = param(16, doc="Monte Carlo samples per subregion for rho_k^obs (not in the paper)",
                                 check=in_range(1, MAX_DENSITY_SAMPLES), hint="e.g. 16")
    r_max: float = param(5.0, doc="cap on a node's tube radius, m (not in the paper)", check=positive,
                         hint="e.g. 5")
    gamma: float = param(1.0, doc="gamma of the near radius r_n (Appendix A; not given)", check=positive,
                         hint="e.g. 1.0")
    p_l: float = param(0.5, doc="p_l, assumed minimum expansion success probability in rho (Appendix A)",
                       check=in_range(0.0, 1.0, open_lo=True), hint="e.g. 0.5")
    min_step_fraction: float = param(0.1, doc="shortest pulled-back step, as a fraction of epsilon_0 (not in "
                                     "the paper)", check=in_range(0.0, 1.0, open_lo=True), hint="e.g. 0.1")
    pullback_tries: int = param(3, doc="how often the tube core halves a step whose new centre is blocked "
                                "(not in the paper)", check=in_range(0, MAX_PULLBACK_TRIES), hint="e.g. 3")
    certify_depth: int = param(3, doc="bisection levels of the ball chain that certifies an edge: up to "
                               "2^depth - 1 intermediate balls (not in the paper)",
                               check=in_range(0, MAX_CERTIFY_DEPTH), hint="e.g. 3")
    shortcut: bool = param(True, doc="before Stage II, shortcut the path to the farthest waypoints whose ball chain "
                           "certifies with certify_depth levels (not in the paper; the study keeps raw paths)",
                           hint="true or false")
    sq_a: float = param(1.0, doc="superquadric potential amplitude A (not in the paper)", check=positive,
                        hint="e.g. 1")
    sq_eta: float = param(1.0, doc="superquadric potential decay eta (not in the paper)", check=positive,
                          hint="e.g. 1")
    sq_shape_a: float = param(2.0, doc="superquadric shape exponent a (not in the paper)", check=positive,
                              hint="e.g. 2")
    sq_shape_b: float = param(2.0, doc="superquadric shape exponent b (not in the paper)", check=positive,
                              hint="e.g. 2")
    sq_c_floor: float = param(1e-3, doc="lower bound on C in the potential, so U stays finite (not in the paper)",
                              check=positive, hint="e.g. 0.001")
    k_rep: float = param(2.0, doc="repulsion gain K_rep (not in the paper)", check=positive, hint="e.g. 2")
    k_att: float = param(0.02, doc="attraction gain K_att, 1/s (not in the paper)", check=positive,
                         hint="e.g. 0.02")
    k_line: float = param(0.3, doc="line-term gain K_line (not in the paper)", check=positive, hint="e.g. 0.3")
    f0: float = param(1.0, doc="F_0 of the adaptive weight alpha (not in the paper)", check=positive,
                      hint="e.g. 1")
    k_lambda: float = param(1.0, doc="k_lambda, density step coefficient (not in the paper)", check=positive,
                            hint="e.g. 1")
    s_lambda_max: float = param(0.5, doc="S_lambda,max, density step saturation (not in the paper)",
                                check=positive, hint="e.g. 0.5")
