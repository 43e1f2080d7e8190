"""`ground-station bench planners`: a short study end to end (with the OMPL peers) and the penalized median."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from conftest import MISSIONS
from ground_station.benchmark.report import penalized_median, summarize
from ground_station.cli import main


def test_penalized_median_uses_1_1_times_the_best_worst_success() -> None:
    assert penalized_median([1.0, 2.0, None, 4.0]) == pytest.approx(3.0)  # [1, 2, 4, 4.4]
    assert penalized_median([5.0, None, None]) == pytest.approx(5.5)
    assert penalized_median([None, None]) is None


def test_summary_counts_failures() -> None:
    runs = [{"planner": "x", "seed": s, "success": s != 1, "t_first_s": None if s == 1 else 0.1 * (s + 1),
             "path_length_m": None if s == 1 else 10.0 + s, "turning_angle_sum_rad": None if s == 1 else 1.0,
             "collision_checks": 100 * (s + 1), "effective_sampling_ratio": 0.5, "iterations_per_s": 1000.0}
            for s in range(3)]
    s = summarize(runs)["x"]
    assert s["success_rate"] == pytest.approx(2 / 3)
    assert s["t_first_median_s"] == pytest.approx(0.2)  # successes 0.1, 0.3
    assert s["path_length_m_mean"] == pytest.approx(11.0)
    assert s["path_length_m_penalized_median"] == pytest.approx(12.0)  # [10, 13.2, 12]
    assert s["collision_checks_median"] == 200


def test_short_bench_run_end_to_end(tmp_path: Path) -> None:
    out = tmp_path / "bench"
    code = main(["bench", "planners", str(MISSIONS / "quick_small.toml"), "--seeds", "2", "--budget", "1500",
                 "--time-limit", "5", "--out", str(out), "--json", str(tmp_path / "s.json")])
    assert code == 0
    doc = json.loads((tmp_path / "s.json").read_text())
    assert doc["seeds"] == 2 and doc["budget"] == 1500
    names = ["enhanced", "stube", "aetube", "tube", "RRTstar", "InformedRRTstar", "BITstar", "RRTConnect"]
    assert list(doc["planners"]) == names
    for name in names:
        s = doc["planners"][name]
        for key in ("success_rate", "t_first_median_s", "effective_sampling_ratio", "path_length_m_mean",
                    "turning_angle_sum_mean", "collision_checks_median"):
            assert key in s
        assert s["collision_checks_median"] > 0
    assert doc["planners"]["RRTConnect"]["success_rate"] == 1.0
    runs = json.loads((out / "runs.json").read_text())
    assert sorted((r["planner"], r["seed"]) for r in runs) == sorted((n, s) for n in names for s in range(2))
    table = (out / "table.md").read_text()
    assert all(f"| {n} |" in table for n in names)
    rrt = doc["planners"]["RRTstar"]["t_first_median_s"]
    ratio = doc["planners"]["enhanced"]["t_first_median_vs_RRTstar"]
    assert ratio == pytest.approx(doc["planners"]["enhanced"]["t_first_median_s"] / rrt)
    assert f"enhanced {ratio:.2f} x" in table
    assert (out / "box_plots.png").stat().st_size > 10_000 and (out / "top_views.png").stat().st_size > 10_000
