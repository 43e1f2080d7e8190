"""[smoother] section: Stage II, tension-aware SOCP (paper Table "param_cn" weights)."""

from __future__ import annotations

from dataclasses import dataclass

from ..schema import at_least, param, positive


@dataclass(frozen=True)
class SmootherParams:
    """Stage II parameters: polynomial order, samples and the cost weights of Table III."""

    derivative_order: int = param(5, doc="r, order of the minimized derivative (paper: r >= 5)",
                                  check=at_least(5), hint="use 5 or more")
    poly_degree: int = param(9, doc="n, polynomial degree per segment (>= 2r - 1)", check=at_least(9),
                             hint="use 2r - 1 or more, e.g. 9")
    samples_per_segment: int = param(12, doc="force/limit samples per segment (N_s = S x this)",
                                     check=at_least(2), hint="e.g. 12")
    dense_factor: int = param(10, doc="dense check samples per optimization sample", check=at_least(10),
                              hint="at least 10")
    output_rate_hz: float = param(100.0, doc="rate of the sampled reference written for the controller",
                                  check=positive, hint="e.g. 100")
    lambda_f: float = param(10.0, doc="weight on force-rate variation (Table III)", check=positive, hint="e.g. 10")
    lambda_t: float = param(1.0, doc="weight on force magnitude (Table III)", check=positive, hint="e.g. 1")
    lambda_share: float = param(1.0, doc="weight on force sharing (Table III)", check=positive, hint="e.g. 1")
    lambda_m: float = param(0.1, doc="weight on the moment term (Table III)", check=positive, hint="e.g. 0.1")
