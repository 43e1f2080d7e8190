"""Hostile flags, output paths, markup in user text and Ctrl-C, through the real `ground-station` process.

Each case runs `python -m ground_station.cli ...` in a fresh temporary directory and checks the exit code,
that the one message names the flag or path and its rule, that no traceback is printed and that nothing
was written (or overwritten) when the input was refused.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import MISSIONS, REPO

QUICK = MISSIONS / "quick_small.toml"
TIMEOUT_S = 120


def gs(*args: str | Path, cwd: Path, timeout: float = TIMEOUT_S) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(REPO), "COLUMNS": "200"}
    return subprocess.run([sys.executable, "-m", "ground_station.cli", *map(str, args)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


def refused(proc: subprocess.CompletedProcess[str], *words: str) -> str:
    """Exit 2, no traceback, and the message says every one of `words`."""
    err = proc.stderr
    assert proc.returncode == 2, (proc.returncode, err[-2000:])
    assert "Traceback" not in err + proc.stdout, err[-2000:]
    for w in words:
        assert w in err, (w, err)
    return err


def mission_named(tmp_path: Path, file_name: str, name: str) -> Path:
    """quick_small.toml with another `name`, saved as tmp_path/file_name."""
    lines = QUICK.read_text(encoding="utf-8").splitlines(keepends=True)
    k = next(i for i, line in enumerate(lines) if line.startswith("name ="))
    lines[k] = f'name = "{name}"\n'
    path = tmp_path / file_name
    path.write_text("".join(lines), encoding="utf-8")
    return path


# ------------------------------------------------------------------ flags
@pytest.mark.parametrize(("args", "flag", "rule"), [
    (("plan", QUICK, "--seed", "-1"), "--seed", "at least 0"),
    (("plan", QUICK, "--budget", "0", "--stage1-only"), "--budget", "(got 0)"),
    (("bench", "planners", QUICK, "--workers", "0", "--seeds", "1", "--budget", "100"), "--workers", "[1, "),
    (("bench", "planners", QUICK, "--variants", ",", "--seeds", "1", "--budget", "100"), "--variants",
     "at least one of"),
    (("bench", "planners", QUICK, "--time-limit", "nan", "--seeds", "1", "--budget", "100", "--peers", "none"),
     "--time-limit", "finite"),
    (("fly", QUICK, "--port-base", "5"), "--port-base", "[1024, "),
], ids=["seed-negative", "budget-zero", "workers-zero", "variants-empty", "time-limit-nan",
        "port-base-low"])
def test_bad_flag_is_refused_before_any_work(tmp_path: Path, args: tuple, flag: str, rule: str) -> None:
    err = refused(gs(*args, cwd=tmp_path), f"argument {flag}", rule)
    assert "hint" in err.lower() or "e.g." in err or "give" in err or "use" in err  # says what to do instead
    assert not (tmp_path / "logs").exists()


# ------------------------------------------------------------------ output paths
def test_check_never_writes_json_over_its_mission(tmp_path: Path) -> None:
    mission = tmp_path / "m.toml"
    mission.write_bytes(QUICK.read_bytes())
    (tmp_path / "sub").mkdir()
    refused(gs("check", "m.toml", "--json", "./sub/../m.toml", cwd=tmp_path), "--json", "input", "overwrite")
    assert mission.read_bytes() == QUICK.read_bytes()
    os.link(mission, tmp_path / "hard.toml")  # the same file under another name
    refused(gs("check", "m.toml", "--json", "hard.toml", cwd=tmp_path), "--json", "input")
    assert mission.read_bytes() == QUICK.read_bytes()


def test_simulate_never_writes_json_over_its_reference(tmp_path: Path) -> None:
    reference = tmp_path / "trajectory.npz"
    reference.write_bytes(b"a reference file")  # refused before it is read
    refused(gs("simulate", QUICK, "--reference", "trajectory.npz", "--json", "trajectory.npz", cwd=tmp_path),
            "--json", "input")
    assert reference.read_bytes() == b"a reference file" and not (tmp_path / "logs").exists()


@pytest.mark.parametrize(("args", "words"), [
    (("check", QUICK, "--json", "/proc/self/summary.json"), ("--json", "/proc", "virtual")),
    (("plan", QUICK, "--out", "/proc/run", "--stage1-only"), ("--out", "/proc", "virtual")),
    (("plan", QUICK, "--out", "a_file", "--stage1-only"), ("--out a_file", "not a directory")),
    (("plan", QUICK, "--json", "a_file/x.json", "--stage1-only"), ("--json", "a_file is a file")),
], ids=["json-in-proc", "out-in-proc", "out-is-a-file", "json-under-a-file"])
def test_bad_output_path_is_refused_before_any_work(tmp_path: Path, args: tuple, words: tuple) -> None:
    (tmp_path / "a_file").write_text("keep", encoding="utf-8")
    refused(gs(*args, cwd=tmp_path), *words)
    assert not (tmp_path / "logs").exists()
    assert (tmp_path / "a_file").read_text(encoding="utf-8") == "keep"


def test_bench_checks_json_before_the_study(tmp_path: Path) -> None:
    (tmp_path / "taken").mkdir()
    start = time.monotonic()
    refused(gs("bench", "planners", QUICK, "--seeds", "50", "--peers", "none", "--json", "taken", cwd=tmp_path),
            "--json", "is a directory")
    assert not (tmp_path / "logs").exists()  # no run directory, no study
    assert time.monotonic() - start < 60


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories anyway")
def test_unwritable_directory_is_refused(tmp_path: Path) -> None:
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o555)
    refused(gs("plan", QUICK, "--out", ro / "run", "--stage1-only", cwd=tmp_path), "--out", "not writable")
    refused(gs("check", QUICK, "--json", ro / "x.json", cwd=tmp_path), "--json", "not writable")


def test_long_mission_name_gets_a_short_run_directory(tmp_path: Path) -> None:
    name = "a_very_long_mission_name_" * 12  # 300 characters: more than a file name may have
    mission = mission_named(tmp_path, "long.toml", name)
    proc = gs("plan", mission, "--stage1-only", "--budget", "2000", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    (run,) = (tmp_path / "logs").iterdir()
    assert len(run.name) <= 100 and "a_very_long_mission_name" in run.name  # readable, cut, hashed
    assert (run / "path.json").is_file()


# ------------------------------------------------------------------ markup in user text
def test_markup_in_mission_name_and_path_is_printed_as_text(tmp_path: Path) -> None:
    mission = mission_named(tmp_path, "[red]x.toml", "[/red]")
    proc = gs("check", mission.name, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    assert "mission [/red] ([red]x.toml): valid" in proc.stdout


def test_markup_in_plan_output_is_printed_as_text(tmp_path: Path) -> None:
    mission = mission_named(tmp_path, "[bold]m.toml", "[/bold]y")
    proc = gs("plan", mission.name, "--stage1-only", "--budget", "2000", "--out", "[red]run", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    assert "on [/bold]y (seed" in proc.stdout and "[red]run" in proc.stdout
    assert (tmp_path / "[red]run" / "path.json").is_file()


def test_mathtext_in_a_mission_name_is_drawn_as_text(tmp_path: Path) -> None:
    """A name that matplotlib would read as malformed mathtext: the whole plan runs and every plot is written."""
    mission = mission_named(tmp_path, "m.toml", "a$\\\\frac{$b")
    proc = gs("plan", mission.name, "--out", "run", cwd=tmp_path)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert "a$\\frac{$b" in proc.stdout
    assert {p.name for p in (tmp_path / "run").glob("*.png")} == {"top_view.png", "stage2_kinematics.png",
                                                                   "stage2_tension.png", "stage2_tilt.png",
                                                                   "stage2_tube.png"}


# ------------------------------------------------------------------ Ctrl-C
def _children(pid: int) -> list[int]:
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def test_ctrl_c_in_bench_prints_one_line(tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen([sys.executable, "-m", "ground_station.cli", "bench", "planners", str(QUICK),
                             "--seeds", "40", "--anytime", "--time-limit", "5", "--peers", "none"],
                            cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # its own process group, as a terminal's job
    try:
        deadline = time.monotonic() + 90
        while not _children(proc.pid) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert _children(proc.pid), "the study started no workers"
        time.sleep(1.5)  # the workers are inside their planners
        os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C does: the whole group
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130
    assert err.strip() == "interrupted", err[-3000:]
    time.sleep(0.5)
    with pytest.raises(ProcessLookupError):  # no worker is left behind
        os.killpg(proc.pid, 0)


@pytest.mark.parametrize("program, args, rule", [
    ("sim_bridge", ["--realtime", "--speed", "nan"], "argument --speed: must be a finite number"),
    ("sim_bridge", ["--realtime", "--speed", "0"], "argument --speed: must lie in (0, 1000]"),
    ("sim_bridge", ["--port-base", "5"], "argument --port-base: must lie in [1024, "),
    ("onboard", ["--port-base", "5"], "argument --port-base: must lie in [1024, "),
    ("onboard", ["--drop-chunk", "-1"], "argument --drop-chunk: must be at least 0"),
    ("onboard", ["--drop-chunk", "x"], "argument --drop-chunk: must be an integer")],
    ids=["speed-nan", "speed-zero", "bridge-port", "onboard-port", "chunk-negative", "chunk-text"])
def test_the_runtime_processes_refuse_bad_flags_before_they_start(tmp_path: Path, program: str, args: list[str],
                                                                  rule: str) -> None:
    """The children check their flags with the ground station's flag types (issue 11), before any socket opens."""
    proc = subprocess.run([sys.executable, "-m", program, str(QUICK), "--no-signing", "--no-zenoh-tls", *args],
                          cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert rule in proc.stderr, proc.stderr
    assert ("--speed" if program == "sim_bridge" else "--port-base") in proc.stderr


def test_each_process_console_script_ends_without_the_interpreters_teardown() -> None:
    """`ground-station`, `onboard` and `sim-bridge` (pyproject.toml's scripts) are their package's entry_point, which
    ends the process through exit_without_teardown as `python -m` does (the teardown costs ~0.8 s once numba's
    kernels are loaded)."""
    from importlib.metadata import entry_points

    import ground_station.cli
    import onboard.cli
    import sim_bridge.cli

    scripts = {ep.name: ep for ep in entry_points(group="console_scripts")}
    for name, module in (("ground-station", ground_station.cli), ("onboard", onboard.cli),
                         ("sim-bridge", sim_bridge.cli)):
        assert scripts[name].load() is module.entry_point, name
        assert "exit_without_teardown" in module.entry_point.__code__.co_names


def test_a_command_imports_only_its_own_module_and_the_help_lists_all(monkeypatch: pytest.MonkeyPatch) -> None:
    """`ground-station check M` imports the check command alone (a command's imports cost up to a second); the help
    and a misspelt command import all, so argparse can list every command."""
    import importlib

    from ground_station import cli

    asked: list[str] = []
    real_import = importlib.import_module

    def recording_import(name: str, package: str | None = None):
        if name.startswith("ground_station.commands."):
            asked.append(name.rsplit(".", 1)[1])
        return real_import(name, package)

    def imported(argv: list[str]) -> list[str]:
        asked.clear()
        cli.build_parser(argv)
        return list(asked)

    monkeypatch.setattr(cli.importlib, "import_module", recording_import)
    names = cli.command_names()
    assert imported(["check", "missions/quick_small.toml"]) == ["check"] and imported(["fly", "-h"]) == ["fly"]
    assert imported([]) == imported(["--help", "fly"]) == imported(["flyy"]) == names and len(names) == 9
    proc = subprocess.run([sys.executable, "-m", "ground_station.cli", "flyy"], cwd=REPO, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2 and all(f"'{name}'" in proc.stderr for name in names)


def test_the_parser_of_every_command_imports_none_of_the_work() -> None:
    """`--help`, a refused flag and a misspelt command build the parser only: every command's module is imported
    (the full help lists them all) and none of numba, cvxpy, zenoh, rerun, matplotlib or the runtime comes with
    it, so they answer at once (a command's `run` imports its work)."""
    heavy = ("numba", "cvxpy", "zenoh", "rerun", "matplotlib", "pymavlink", "fcl", "ground_station.pipeline",
             "ground_station.runtime", "cable_lift_common.mission")
    probe = ("import sys; from ground_station import cli; cli.build_parser([]); "
             f"print(' '.join(m for m in {heavy!r} if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", probe], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == []
