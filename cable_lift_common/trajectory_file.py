"""The Stage II trajectory file: piecewise polynomials plus a sampled reference, and its reader.

Format (version 1), one `.npz` archive (numpy, no pickles) holding:

- `header`: a 0-d string array with a JSON object: `format` ("cable-lift-trajectory"), `version`
  (1), `frame` ("ENU world, FLU payload body"), `units` ("SI: m, s, N, rad"), `basis`
  ("normalized-monomial"), `degree` n, `derivative_order` r, `segments` S, `rate_hz`, `duration_s`,
  `cables` n_C, and free-form producer metadata (mission, status, verified ...).
- `durations` (S,): segment durations T_s, s.
- `coefficients` (S, n+1, 3): segment s is xi_s(t) = sum_j coefficients[s, j] tau^j with
  tau = (t - t_{s-1}) / T_s in [0, 1] (the paper's eq:ps_poly_cn with c_{s,j} =
  coefficients[s, j] / T_s^j); the k-th time derivative is T_s^-k d^k/dtau^k.
- the sampled reference at `rate_hz` (N samples, t = 0 .. duration, last sample at the end):
  `t` (N,), `position`, `velocity`, `acceleration`, `jerk`, `snap` (N, 3), `rotation` (N, 3, 3)
  R_ref body -> world, `angular_velocity`, `angular_acceleration` (N, 3) Omega_ref, dOmega_ref in
  the body frame, `cable_forces` (N, n_C, 3) planned tension vectors on the payload, world frame.

`Trajectory.sample(t)` (`Trajectory.load(path)` reads a file) evaluates the polynomials exactly for
position .. snap and interpolates
the sampled attitude (geodesic), body rates and forces (linear). Only numpy and this package are
imported, so the onboard controller can read the file.
"""

from __future__ import annotations

import json
import zipfile
from bisect import bisect_right
from dataclasses import dataclass
from functools import cached_property
from math import factorial
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .errors import UserError
from .reference import PayloadSetpoint
from .so3 import Array, exp_so3, log_so3

if TYPE_CHECKING:
    from .mission import Mission

FORMAT = "cable-lift-trajectory"
VERSION = 1
SAMPLED_KEYS = ("t", "position", "velocity", "acceleration", "jerk", "snap", "rotation", "angular_velocity",
                "angular_acceleration", "cable_forces")


def derivative_factors(degree: int, order: int) -> tuple[Array, Array]:
    """j!/(j-order)! (0 for j < order) and max(j - order, 0) for j = 0..degree: d^order/dtau^order of tau^j."""
    j = np.arange(degree + 1)
    coef = np.array([factorial(k) / factorial(k - order) if k >= order else 0.0 for k in j])
    return coef, np.clip(j - order, 0, None)


def derivative_rows(tau: ArrayLike, degree: int, order: int) -> Array:
    """(M, degree+1) rows with d^order/dtau^order of tau^j: j!/(j-order)! tau^(j-order), 0 for j < order."""
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    coef, powers = derivative_factors(degree, order)
    return coef[None, :] * tau[:, None] ** powers[None, :]


@dataclass(frozen=True)
class PiecewisePolynomial:
    """S polynomial segments in normalized time (eq:ps_poly_cn): coefficients (S, n+1, 3), durations (S,)."""

    coefficients: Array
    durations: Array

    @property
    def degree(self) -> int:
        """Polynomial degree n."""
        return int(self.coefficients.shape[1] - 1)

    @cached_property
    def knots(self) -> Array:
        """(S+1,) segment boundary times t_0 = 0 .. t_S, s."""
        return np.concatenate([[0.0], np.cumsum(self.durations)])

    @cached_property
    def duration(self) -> float:
        """Total duration t_S, s."""
        return float(np.sum(self.durations))

    @cached_property
    def _derivative_table(self) -> tuple[Array, Array]:
        """`derivative_factors` for orders 0..4 stacked (rows), for derivatives_at."""
        factors = [derivative_factors(self.degree, order) for order in range(5)]
        return np.stack([c for c, _ in factors]), np.stack([p for _, p in factors])

    def derivatives_at(self, t: float) -> Array:
        """(5, 3): position, velocity, acceleration, jerk and snap at one time t (clamped to [0, duration] by the
        segment and tau clamps); the fast path."""
        seg = min(max(bisect_right(self.knots, t) - 1, 0), len(self.durations) - 1)
        T = float(self.durations[seg])
        tau = min(max((t - float(self.knots[seg])) / T, 0.0), 1.0)
        coef, power = self._derivative_table
        rows = coef * tau ** power  # (5, n+1)
        return (rows @ self.coefficients[seg]) / (T ** np.arange(5))[:, None]

    def locate(self, t: ArrayLike) -> tuple[Array, Array]:
        """Segment index and normalized time tau for each t (clamped to [0, duration])."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        knots = self.knots
        seg = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(self.durations) - 1)
        tau = np.clip((t - knots[seg]) / self.durations[seg], 0.0, 1.0)
        return seg, tau

    def evaluate(self, t: ArrayLike, order: int = 0) -> Array:
        """(M, 3) order-th time derivative at times t."""
        seg, tau = self.locate(t)
        rows = derivative_rows(tau, self.degree, order)
        return np.einsum("mj,mjd->md", rows, self.coefficients[seg]) / self.durations[seg, None] ** order


def _header(poly: PiecewisePolynomial, cables: int, extra: dict[str, Any]) -> dict[str, Any]:
    """The producer's metadata plus the fields every file carries (computed from the data, so they win)."""
    return {**extra, "format": FORMAT, "version": VERSION, "frame": "ENU world, FLU payload body",
            "units": "SI: m, s, N, rad", "basis": "normalized-monomial", "degree": poly.degree,
            "segments": int(len(poly.durations)), "duration_s": poly.duration, "cables": cables}


def _check_shapes(poly: PiecewisePolynomial, samples: dict[str, Array]) -> None:
    """Refuse (ValueError) arrays that do not form one trajectory: shapes, positive durations, finite values."""
    c, d = poly.coefficients, poly.durations
    if c.ndim != 3 or c.shape[2] != 3 or c.shape[1] < 2 or d.shape != (c.shape[0],) or c.shape[0] < 1:
        raise ValueError(f"coefficients {c.shape} and durations {d.shape} do not form (S, n+1, 3) and (S,)")
    if not np.all(np.isfinite(c)) or not np.all(np.isfinite(d)) or np.any(d <= 0.0):
        raise ValueError("coefficients must be finite and durations positive")
    n = samples["t"].shape
    if len(n) != 1 or n[0] < 1:
        raise ValueError(f"sample times have shape {n}, not (N,)")
    expected = {"position": (3,), "velocity": (3,), "acceleration": (3,), "jerk": (3,), "snap": (3,),
                "rotation": (3, 3), "angular_velocity": (3,), "angular_acceleration": (3,)}
    for key, tail in expected.items():
        if samples[key].shape != n + tail:
            raise ValueError(f"sampled {key} has shape {samples[key].shape}, not {n + tail}")
    forces = samples["cable_forces"]
    if forces.ndim != 3 or forces.shape[0] != n[0] or forces.shape[2] != 3:
        raise ValueError(f"sampled cable_forces has shape {forces.shape}, not (N, n_C, 3)")


class Trajectory:
    """Polynomials plus the sampled reference (attitude, rates, forces); a `PayloadReference`."""

    def __init__(self, poly: PiecewisePolynomial, samples: dict[str, Array], header: dict[str, Any]) -> None:
        missing = [k for k in SAMPLED_KEYS if k not in samples]
        if missing:
            raise ValueError(f"sampled reference lacks {missing}")
        self.poly = poly
        self.samples = {k: np.asarray(samples[k], dtype=float) for k in SAMPLED_KEYS}
        _check_shapes(poly, self.samples)
        self.header = _header(poly, int(self.samples["cable_forces"].shape[1]), header)

    @classmethod
    def load(cls, path: str | Path) -> "Trajectory":
        """Read a file written by `save` (refuses other formats and versions)."""
        data = np.load(Path(path), allow_pickle=False)
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise ValueError(f"{path}: a single array, not a {FORMAT} archive")
        with data:
            header = json.loads(str(data["header"]))
            if not isinstance(header, dict) or header.get("format") != FORMAT or header.get("version") != VERSION:
                raise ValueError(f"{path}: not a {FORMAT} version {VERSION} file")
            poly = PiecewisePolynomial(np.array(data["coefficients"]), np.array(data["durations"]))
            return cls(poly, {k: np.array(data[k]) for k in SAMPLED_KEYS}, header)

    def save(self, path: str | Path) -> Path:
        """Write the archive (temp file, then atomic rename)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.tmp.npz")
        np.savez_compressed(tmp, header=np.array(json.dumps(self.header)), durations=self.poly.durations,
                            coefficients=self.poly.coefficients, **self.samples)
        tmp.replace(path)
        return path

    @property
    def duration(self) -> float:
        """Length of the reference, s."""
        return self.poly.duration

    def sample(self, t: float) -> PayloadSetpoint:
        """Setpoint at t (clamped): exact polynomial derivatives, interpolated attitude, rates and forces."""
        t = float(np.clip(t, 0.0, self.duration))
        ts = self.samples["t"]
        k = int(np.clip(np.searchsorted(ts, t, side="right") - 1, 0, max(len(ts) - 2, 0)))
        k1 = min(k + 1, len(ts) - 1)
        h = float(np.clip((t - ts[k]) / (ts[k1] - ts[k]), 0.0, 1.0)) if k1 > k else 0.0

        def lerp(key: str) -> Array:
            return (1.0 - h) * self.samples[key][k] + h * self.samples[key][k1]

        r_a, r_b = self.samples["rotation"][k], self.samples["rotation"][k1]
        rotation = r_a if np.array_equal(r_a, r_b) else r_a @ exp_so3(h * log_so3(r_a.T @ r_b))
        d = self.poly.derivatives_at(t)
        return PayloadSetpoint(t=t, position=d[0], velocity=d[1], acceleration=d[2], jerk=d[3], snap=d[4],
                               rotation=rotation, angular_velocity=lerp("angular_velocity"),
                               angular_acceleration=lerp("angular_acceleration"), cable_forces=lerp("cable_forces"))


def load_for_mission(path: str | Path, mission: "Mission", what: str = "reference file") -> Trajectory:
    """A trajectory file to fly on `mission`, or a UserError naming the file (`what` it was given as) and the fix."""
    path = Path(path)
    if path.is_dir():
        raise UserError(f"{what} {path} is a directory; give the trajectory.npz inside a run directory")
    if not path.is_file():
        raise UserError(f"{what} {path} not found; write one with `ground-station plan MISSION` "
                        "(trajectory.npz in its run directory)")
    try:
        trajectory = Trajectory.load(path)
    except (ValueError, KeyError, TypeError, OSError, zipfile.BadZipFile) as exc:
        raise UserError(f"{what} {path} is not a Stage II trajectory file ({exc}); give the trajectory.npz that "
                        "`ground-station plan` wrote") from None
    cables = int(trajectory.header.get("cables", 0))
    if cables != mission.system.n:
        raise UserError(f"{what} {path} plans {cables} cables but mission {mission.name} has {mission.system.n} "
                        "UAVs; plan it again for this mission")
    planned_for = trajectory.header.get("mission")
    if planned_for not in (None, mission.name):
        raise UserError(f"{what} {path} was planned for mission {planned_for!r}, not {mission.name!r}; plan it "
                        "again for this mission")
    return trajectory
