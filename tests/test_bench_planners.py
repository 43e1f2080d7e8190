"""`ground-station bench planners`: a short study end to end (with the OMPL peers) and the penalized median."""

from __future__ import annotations

import json
import multiprocessing
import os
import threading
from pathlib import Path

import pytest
from conftest import MISSIONS

from ground_station.benchmark import study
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


# ------------------------------------------------------------------ the study's workers
def _study_in_thread(monkeypatch: pytest.MonkeyPatch, fake_seed, seeds: int) -> BaseException | None:
    """run_study over a fake seed body (the workers are forked, so they run it), at most 60 s; what it raised."""
    monkeypatch.setattr(study, "warm_up", lambda: None)
    monkeypatch.setattr(study, "run_seed", fake_seed)
    raised: list[BaseException] = []

    def body() -> None:
        try:
            study.run_study(study.StudySpec(MISSIONS / "quick_small.toml", seeds=seeds, workers=2))
        except BaseException as exc:  # handed to the test
            raised.append(exc)

    thread = threading.Thread(target=body, daemon=True)
    thread.start()
    thread.join(60)
    stuck = thread.is_alive()
    for child in multiprocessing.active_children():  # only if the study left one behind
        child.kill()
    assert not stuck, "the study did not return"
    assert not multiprocessing.active_children()
    return raised[0] if raised else None


def _block_seed_0_and_fail_seed_1(spec: study.StudySpec, seed: int) -> list:
    if seed == 1:
        raise ValueError("planted failure in seed 1")
    threading.Event().wait()  # seed 0 never ends: only a kill ends its worker
    return []


def test_a_failed_seed_stops_the_study_with_its_traceback_and_kills_the_other_worker(monkeypatch) -> None:
    exc = _study_in_thread(monkeypatch, _block_seed_0_and_fail_seed_1, seeds=4)
    assert isinstance(exc, RuntimeError) and "seed 1 failed" in str(exc)
    assert "ValueError: planted failure in seed 1" in str(exc) and "Traceback" in str(exc)


def _die_in_seed_2(spec: study.StudySpec, seed: int) -> list:
    if seed == 2:
        os._exit(3)
    return [{"planner": "enhanced", "seed": seed}]


def test_a_worker_that_dies_is_reported_with_its_exit_code(monkeypatch) -> None:
    exc = _study_in_thread(monkeypatch, _die_in_seed_2, seeds=5)
    assert isinstance(exc, RuntimeError) and str(exc) == "the worker of seed 2 ended (exit code 3) without a result"


def test_every_seed_runs_once_in_a_process_of_its_own(monkeypatch) -> None:
    advanced: list[int] = []
    monkeypatch.setattr(study, "warm_up", lambda: None)
    monkeypatch.setattr(study, "run_seed", lambda spec, seed: [{"planner": "enhanced", "seed": seed,
                                                                "pid": os.getpid()}])
    runs = study.run_study(study.StudySpec(MISSIONS / "quick_small.toml", seeds=7, workers=3),
                           progress=advanced.append)
    assert [r["seed"] for r in runs] == list(range(7)) and advanced == [1] * 7  # sorted by seed
    assert len({r["pid"] for r in runs} | {os.getpid()}) == 8
