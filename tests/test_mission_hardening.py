"""Issue 11, hostile mission files: non-regular files, sizes without a ceiling, rules checked late, messages.

Every case is refused at load with one MissionError (key, rule) and `ground-station check` exits 2 with
one paragraph and no traceback. The in-process cases run `main(["check", ...])`; one case per class also
runs the real module in a subprocess (all of them at once, so the file stays fast).
"""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from conftest import MISSIONS, REPO

from cable_lift_common.mission import (
    MAX_MISSION_BYTES,
    MAX_REFERENCE_SAMPLES,
    MAX_SMOOTHER_SAMPLES,
    load_mission,
    straight_line_time,
    whole_ratio,
)
from cable_lift_common.schema import MissionError
from cable_lift_common.system_model import system_radius
from cable_lift_common.world import Box, World
from ground_station.cli import main
from sim_bridge.plant import nested_ratio

BASE = """\
name = "hardening"
start = [3.0, 3.0, 5.0]
goal = [17.0, 17.0, 5.0]

[workspace]
lower = [0.0, 0.0, 0.0]
upper = [20.0, 20.0, 10.0]
"""


def mission(tmp_path: Path, name: str, extra: str = "", base: str = BASE) -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(base + extra)
    return path


def refused(path: Path) -> MissionError:
    with pytest.raises(MissionError) as info:
        load_mission(path)
    return info.value


def check_in_process(path: Path, capsys) -> str:
    code = main(["check", str(path)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, "one paragraph"
    assert "Hint:" in err
    return err


def run_cli(paths: list[str], timeout: float = 20.0, parallel: int = 3) -> list[subprocess.CompletedProcess]:
    """`python -m ground_station.cli check PATH` for every path, a few at a time; a hang fails by the timeout."""
    out: list[subprocess.CompletedProcess] = []
    for i in range(0, len(paths), parallel):
        batch = paths[i:i + parallel]
        procs = [subprocess.Popen([sys.executable, "-m", "ground_station.cli", "check", p], cwd=REPO,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for p in batch]
        try:
            for p, proc in zip(batch, procs):
                try:
                    stdout, stderr = proc.communicate(timeout=timeout)
                except subprocess.TimeoutExpired:
                    pytest.fail(f"`ground-station check {p}` did not finish within {timeout} s")
                out.append(subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr))
        finally:
            for proc in procs:
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()
    return out


# ------------------------------------------------------------ files that are not regular files
def test_fifo_directory_and_device_are_refused_without_reading(tmp_path, capsys):
    fifo = tmp_path / "mission.toml"
    os.mkfifo(fifo)
    for path, kind in ((fifo, "FIFO"), (tmp_path, "directory"), (Path("/dev/zero"), "character device")):
        err = refused(path)
        assert "not a regular file" in err.rule and kind in err.rule and err.key == ""
    assert "not a regular file" in check_in_process(tmp_path, capsys)


def test_every_kind_of_file_that_is_not_regular_is_named() -> None:
    """The refusal says what the path is: each kind stat knows, and the type bits of any other."""
    from cable_lift_common.mission import _file_kind

    names = {stat.S_IFDIR: "a directory", stat.S_IFIFO: "a FIFO (named pipe)", stat.S_IFCHR: "a character device",
             stat.S_IFBLK: "a block device", stat.S_IFSOCK: "a socket", 0o130000: "a file of type 0o130000"}
    assert {kind: _file_kind(kind | 0o644) for kind in names} == names


def test_a_toml_error_without_a_position_keeps_its_message() -> None:
    """tomllib puts the line and column in the message; one without them is passed on whole, with no line."""
    from cable_lift_common.mission import _syntax_position

    assert _syntax_position(tomllib.TOMLDecodeError("Invalid value"), "a =\n") == ("Invalid value", None, None)
    assert _syntax_position(tomllib.TOMLDecodeError("Invalid value (at line 2, column 5)"), "") == (
        "Invalid value", 2, 5)


CLOSED_STDIN_THEN_REFUSED = """
import os, sys
from cable_lift_common.mission import read_mission_text
from cable_lift_common.schema import MissionError
os.close(0)  # a daemon's case: the next open() returns descriptor 0
try:
    read_mission_text(sys.argv[1])
except MissionError:
    pass
try:
    os.fstat(0)
except OSError:
    print("closed")
else:
    print("leaked")
"""


def test_a_refused_file_is_closed_even_as_descriptor_0(tmp_path):
    """A file refused after its open (here a directory) is closed, also when the open returned descriptor 0."""
    out = subprocess.run([sys.executable, "-c", CLOSED_STDIN_THEN_REFUSED, str(tmp_path)], cwd=REPO,
                         capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == "closed", out.stdout + out.stderr


def test_a_mission_of_exactly_the_size_limit_loads_whole(tmp_path):
    """MAX_MISSION_BYTES is allowed: all of it is read (its last byte closes the workspace's upper corner). It is
    the 1 MiB the refusal's hint names."""
    assert MAX_MISSION_BYTES == 1_048_576
    head, workspace = BASE.split("[workspace]")
    text = head + "#" * (MAX_MISSION_BYTES - len(BASE)) + "\n[workspace]" + workspace.rstrip("\n")
    path = tmp_path / "exact.toml"
    path.write_text(text)
    assert path.stat().st_size == MAX_MISSION_BYTES and text.endswith("10.0]")
    assert load_mission(path).world.upper.tolist() == [20.0, 20.0, 10.0]


def test_a_forest_placed_whole_loads_without_a_warning(paper_mission):
    """The paper's 60-cube forest fits: no "placed N of M cubes" warning (it is for a forest cut short)."""
    assert len(paper_mission.world.boxes) >= paper_mission.spec.obstacles.forest.count
    assert not [w for w in paper_mission.warnings if "obstacles.forest" in w]


def test_oversized_file_is_refused_before_it_is_read(tmp_path):
    path = mission(tmp_path, "big", "# padding\n" * (MAX_MISSION_BYTES // 10 + 1))
    assert path.stat().st_size > MAX_MISSION_BYTES
    err = refused(path)
    assert str(MAX_MISSION_BYTES) in err.rule and "bytes" in err.rule


def test_utf8_byte_order_mark_loads(tmp_path, capsys):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + BASE.encode())
    assert load_mission(path).name == "hardening"
    assert main(["check", str(path)]) == 0, capsys.readouterr().err


def test_non_utf8_bytes_are_a_clear_error(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(BASE.encode() + b'description = "caf\xe9"\n')
    assert "not UTF-8" in refused(path).rule


# ------------------------------------------------------------------------ sizes without a ceiling
CEILINGS = [
    ("planner_regions_axis", "[planner]\nregions = [1000, 10, 3]\n", "planner.regions", "[1, 100]"),
    ("planner_regions_total", "[planner]\nregions = [100, 100, 100]\n", "planner.regions", "100000 regions"),
    ("density_samples", "[planner]\ndensity_samples = 1000000\n", "planner.density_samples", "must lie in"),
    ("certify_depth", "[planner]\ncertify_depth = 60\n", "planner.certify_depth", "must lie in"),
    ("pullback_tries", "[planner]\npullback_tries = 100000\n", "planner.pullback_tries", "must lie in"),
    ("max_iterations", "[planner]\nmax_iterations = 1000000000\n", "planner.max_iterations", "must lie in"),
    ("poly_degree", "[smoother]\npoly_degree = 1000\n", "smoother.poly_degree", "must lie in"),
    ("derivative_order", "[smoother]\nderivative_order = 50\n", "smoother.derivative_order", "must lie in"),
    ("samples_per_segment", "[smoother]\nsamples_per_segment = 1000000\n", "smoother.samples_per_segment",
     "must lie in"),
    ("dense_factor", "[smoother]\ndense_factor = 1000000\n", "smoother.dense_factor", "must lie in"),
    ("output_rate", "[smoother]\noutput_rate_hz = 1e8\n", "smoother.output_rate_hz", "must lie in"),
    ("time_iterations", "[smoother]\ntime_iterations = 1000000\n", "smoother.time_iterations", "must lie in"),
    ("sample_interval", "[smoother]\nsample_interval_s = 1e-9\n", "smoother.sample_interval_s", "must lie in"),
    ("time_stretch", "[smoother]\ntime_stretch = 1e6\n", "smoother.time_stretch", "must lie in"),
    ("tiny_v_max", "[limits]\nv_max = 1e-9\n", "limits.v_max", "must lie in"),
    ("settle_time", "[simulation]\nsettle_time_s = 1e8\n", "simulation.settle_time_s", "must lie in"),
    ("attitude_rate", "[simulation]\nattitude_rate_hz = 1e9\n", "simulation.attitude_rate_hz", "must lie in"),
    ("controller_rate", "[controller]\nrate_hz = 1e-9\n", "controller.rate_hz", "must lie in"),
    ("too_many_uavs", "".join("[[system.uav]]\nmass = 1.0\n" for _ in range(100)), "system.uav",
     "at most 16 elements"),
    ("too_many_boxes", "".join("[[obstacles.box]]\ncenter = [1, 1, 1]\nsize = [0.1, 0.1, 0.1]\n"
                               for _ in range(10_001)), "obstacles.box", "at most 10000 elements"),
    ("boxes_plus_forest", "[[obstacles.box]]\ncenter = [1, 1, 1]\nsize = [0.1, 0.1, 0.1]\n"
                          "[obstacles.forest]\ncount = 10000\n", "obstacles.forest.count", "more than 10000"),
]
# The same limits, through the flight they imply (a long straight line): each check names the key to change.
LONG = BASE.replace("upper = [20.0, 20.0, 10.0]", "upper = [1000000.0, 20.0, 10.0]").replace(
    "goal = [17.0, 17.0, 5.0]", "goal = [{goal}, 3.0, 5.0]")
FLIGHTS = [
    ("flight_too_long", LONG.format(goal=900000.0), "", "limits.v_max", "3600 s a mission may fly"),
    ("reference_too_big", LONG.format(goal=1000.0), "[smoother]\noutput_rate_hz = 10000\n",
     "smoother.output_rate_hz", "samples, more than"),
    ("physics_too_long", LONG.format(goal=6000.0), "[simulation]\nphysics_dt = 1e-5\nattitude_rate_hz = 1000\n",
     "simulation.physics_dt", "physics steps"),
    ("smoother_too_many_samples", LONG.format(goal=1000.0), "[smoother]\nsample_spacing = 0.01\n",
     "smoother.sample_spacing", "Stage II would need"),
]


def test_the_reference_size_limit_is_inclusive(tmp_path):
    """Exactly MAX_REFERENCE_SAMPLES load: 196 m straight at v_max 2 m/s and a_max 1 m/s^2 takes 98 + 2 = 100 s,
    1e6 samples at 10 kHz. A centimetre more is refused."""
    rate = "[smoother]\noutput_rate_hz = 10000\n"
    assert MAX_REFERENCE_SAMPLES == 1_000_000
    load_mission(mission(tmp_path, "at_the_limit", rate, LONG.format(goal=199.0)))
    assert refused(mission(tmp_path, "over_the_limit", rate, LONG.format(goal=199.01))).key == "smoother.output_rate_hz"


def test_the_smoother_sample_limit_is_inclusive(tmp_path):
    """Exactly MAX_SMOOTHER_SAMPLES load: 156.25 m at a spacing of 2^-6 m is 10 000 samples (binary fractions, so
    the quotient is exact). A millimetre more is refused."""
    spacing = "[smoother]\nsample_spacing = 0.015625\n"
    assert MAX_SMOOTHER_SAMPLES == 10_000
    load_mission(mission(tmp_path, "at_the_limit", spacing, LONG.format(goal=159.25)))
    assert refused(mission(tmp_path, "over_the_limit", spacing, LONG.format(goal=159.251))).key == \
        "smoother.sample_spacing"


def test_the_flight_size_limits_count_the_smoothers_time_scale(tmp_path):
    """smoother.time_scale stretches every duration, so it stretches the lower bound the size checks use: the
    reference exactly at its limit at time_scale 1 (above) is over it at 1.001."""
    slower = "[smoother]\noutput_rate_hz = 10000\ntime_scale = 1.001\n"
    assert refused(mission(tmp_path, "slower", slower, LONG.format(goal=199.0))).key == "smoother.output_rate_hz"


@pytest.mark.parametrize("name,extra,key,words", CEILINGS, ids=[c[0] for c in CEILINGS])
def test_sizes_have_a_ceiling(tmp_path, capsys, name, extra, key, words):
    path = mission(tmp_path, name, extra)
    err = refused(path)
    assert err.key == key and words in err.rule, str(err)
    assert key in check_in_process(path, capsys)


@pytest.mark.parametrize("name,base,extra,key,words", FLIGHTS, ids=[c[0] for c in FLIGHTS])
def test_flight_sizes_have_a_ceiling(tmp_path, name, base, extra, key, words):
    err = refused(mission(tmp_path, name, extra, base))
    assert err.key == key and words in err.rule, str(err)


def test_rates_that_are_equal_nest(tmp_path):
    """A controller as fast as the attitude loop is one attitude period per control tick: valid (ratio 1)."""
    m = load_mission(mission(tmp_path, "equal", "[simulation]\nattitude_rate_hz = 500.0\n[controller]\n"
                                            "rate_hz = 500.0\n"))
    assert m.spec.controller.rate_hz == m.spec.simulation.attitude_rate_hz == 500.0


def test_a_forest_nothing_can_place_is_refused_after_twenty_cubes(tmp_path, monkeypatch):
    """keep_out wider than the workspace: the forest stops after 20 cubes of 200 tries each found no place (not
    10 000 x 200 tries) and the mission is refused naming keep_out; a partly placed forest is a warning."""
    import cable_lift_common.mission as mission_module

    calls = []
    real = mission_module.box_clearance
    monkeypatch.setattr(mission_module, "box_clearance", lambda p, b: calls.append(1) or real(p, b))
    err = refused(mission(tmp_path, "sealed", "[obstacles.forest]\ncount = 10000\nkeep_out = 100.0\n"))
    assert err.key == "obstacles.forest.keep_out" and "no cube fits" in err.rule, str(err)
    assert len(calls) == 20 * 200
    crowded = load_mission(mission(tmp_path, "crowded", "[obstacles.forest]\ncount = 400\nsize_min = 2.0\n"
                                   "size_max = 3.0\nkeep_out = 13.0\n"))
    placed = crowded.world.num_obstacles
    assert 0 < placed < 400 and any(f"placed {placed} of 400 cubes" in w for w in crowded.warnings)


# ---------------------------------------------------------------- rules checked late or not at all
RULES = [
    ("attitude_not_nested", "[simulation]\nphysics_dt = 0.0003\n", "simulation.attitude_rate_hz",
     "whole number of physics steps"),
    ("controller_not_nested", "[controller]\nrate_hz = 300\n", "controller.rate_hz",
     "whole number of attitude periods"),
    ("gcs_rate_not_dividing", "[runtime]\ngcs_rate_hz = 7\n", "runtime.gcs_rate_hz", "does not divide"),
    ("poly_degree_below_2r", "[smoother]\nderivative_order = 6\npoly_degree = 10\n", "smoother.poly_degree",
     "below 2 r - 1 = 11"),
    ("cable_too_short", "[system.cables]\nlengths = [0.75, 0.1, 0.75]\n", "system.cables.lengths",
     "cable 2 is 0.1 m, shorter than"),
]


@pytest.mark.parametrize("name,extra,key,words", RULES, ids=[r[0] for r in RULES])
def test_rules_are_checked_at_load(tmp_path, capsys, name, extra, key, words):
    path = mission(tmp_path, name, extra)
    err = refused(path)
    assert err.key == key and words in err.rule, str(err)
    assert err.line is not None
    assert f"line {err.line}" in check_in_process(path, capsys)


def test_periods_nest_within_a_billionth_of_the_longer_one_for_the_loader_and_the_plant():
    """whole_ratio is the loader's rule and, through nested_ratio, the SITL plant's: four physics steps that miss
    the attitude period by 0.9e-9 of it nest, by 1.1e-9 they do not; a period under half a step is no multiple."""
    step = 0.0025
    assert whole_ratio(4 * step * (1 + 0.9e-9), step) == 4 == nested_ratio(4 * step * (1 + 0.9e-9), step, "p")
    assert whole_ratio(4 * step * (1 + 1.1e-9), step) is None and whole_ratio(0.4 * step, step) is None
    with pytest.raises(ValueError, match=r"^attitude / step: 0\.01000000001\d* is not an integer multiple of 0\.0025$"):
        nested_ratio(4 * step * (1 + 1.1e-9), step, "attitude / step")


def test_a_start_on_a_box_face_lies_inside_the_box(tmp_path):
    """Touching counts as inside: a start exactly on a box's face (signed distance 0.0) is refused as in the
    obstacle, not only for its clearance."""
    box = "[[obstacles.box]]\ncenter = [6.0, 3.0, 5.0]\nsize = [6.0, 2.0, 2.0]\n"  # its x = 3 face holds the start
    err = refused(mission(tmp_path, "on_face", box))
    assert err.key == "start" and "lies inside obstacle 0" in err.rule, str(err)


def test_start_equal_to_goal_is_refused(tmp_path):
    err = refused(mission(tmp_path, "same", base=BASE.replace("[17.0, 17.0, 5.0]", "[3.0, 3.0, 5.0]")))
    assert err.key == "goal" and "is the start" in err.rule and err.line == 3


def test_a_goal_within_a_millimetre_of_the_start_is_refused_and_beyond_it_loads(tmp_path):
    """MIN_GOAL_DISTANCE is the 1 mm the message names: 0.9 mm away is the start, 1.1 mm is a mission."""
    near = refused(mission(tmp_path, "near", base=BASE.replace("[17.0, 17.0, 5.0]", "[3.0009, 3.0, 5.0]")))
    assert near.key == "goal" and "closer than 0.001 m" in near.rule
    assert load_mission(mission(tmp_path, "far", base=BASE.replace("[17.0, 17.0, 5.0]", "[3.0011, 3.0, 5.0]")))


def test_shipped_rates_and_cables_still_load():
    for path in sorted(MISSIONS.glob("*.toml")):
        load_mission(path)


# --------------------------------------------------------------------------------------- messages
def test_long_values_are_cut_in_the_message(tmp_path, capsys):
    big = ", ".join(["1.0"] * 100_000)  # 0.5 MB: under the file size limit
    path = mission(tmp_path, "long_list", f"[limits]\nv_max = [{big}]\n")
    err = refused(path)
    assert err.key == "limits.v_max" and "must be a number" in err.rule
    assert len(str(err)) < 400 and "100000 elements" in err.rule
    path = mission(tmp_path, "long_string", f'[limits]\nv_max = "{"x" * 500_000}"\n')
    assert len(str(refused(path))) < 400


N = BASE.count("\n")
LINES = [  # (TOML before BASE, TOML after BASE, key, line of the offending key)
    ("limits.v_max = 0.0\n", "", "limits.v_max", 1),
    ("", "[system]\npayload.mass = -1.0\n", "system.payload.mass", N + 2),
    ("", "[system]\ncables = { lengths = [-1.0, 1.0, 1.0] }\n", "system.cables.lengths", N + 2),
    ("", '[limits]\n"v_max" = 0.0\n', "limits.v_max", N + 2),
    ("", "[limits]\n'a_max' = 0.0\n", "limits.a_max", N + 2),
    ("", "[[obstacles.box]]\ncenter = [1, 1, 1]\nsize = [1, 1, 1]\n[[obstacles.box]]\ncenter = [9, 9, 9]\n"
     "size = [1, -1, 1]\n", "obstacles.box[1].size", N + 6),
    ('description = """\n[limits]\nv_max = 1\n"""\n', "[limits]\nv_max = 0.0\n", "limits.v_max", N + 6),
    ("", "[[system.uav]]\n[[system.uav]]\nmass = 1.0\n[[system.uav]]\nmass = -1.0\n", "system.uav[2].mass", N + 5),
]


@pytest.mark.parametrize("top,extra,key,line", LINES, ids=[f"{i}-{c[2]}" for i, c in enumerate(LINES)])
def test_line_numbers_for_dotted_inline_quoted_and_array_keys(tmp_path, top, extra, key, line):
    err = refused(mission(tmp_path, "lines", extra, base=top + BASE))
    assert err.key == key and err.line == line, str(err)


# --------------------------------------------------------- through the real console entry point
def test_cli_refuses_each_class_with_exit_2_and_no_traceback(tmp_path):
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    cases = {  # the file classes, and one rule; the rest run in-process above (a subprocess costs seconds)
        str(fifo): "not a regular file",
        "/dev/zero": "not a regular file",
        str(mission(tmp_path, "big", "#" * (MAX_MISSION_BYTES + 1) + "\n")): "bytes",
        str(mission(tmp_path, "rates", "[controller]\nrate_hz = 300\n")): "controller.rate_hz",
    }
    results = run_cli(list(cases), timeout=30.0, parallel=4)
    for (path, words), proc in zip(cases.items(), results):
        assert proc.returncode == 2, (path, proc.stderr)
        assert "Traceback" not in proc.stderr and words in proc.stderr, proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_a_box_quaternion_that_is_not_unit_is_normalized_with_a_warning(tmp_path):
    box = "\n[[obstacles.box]]\ncenter = [10.0, 10.0, 5.0]\nsize = [1.0, 1.0, 1.0]\nquat_wxyz = [2.0, 0.0, 0.0, 0.0]\n"
    m = load_mission(mission(tmp_path, "quat", box))
    assert any("obstacles.box[0].quat_wxyz" in w and "normalized" in w for w in m.warnings)
    unit = load_mission(mission(tmp_path, "unit", box.replace("[2.0, 0.0, 0.0, 0.0]", "[1.0, 0.0, 0.0, 0.0]")))
    assert not any("quat_wxyz" in w for w in unit.warnings)


@pytest.mark.parametrize("extra, key", [
    ("[system.payload]\nmass = 500.0\n", "system.payload.mass"),  # the mass moved, T_u left at its default
    ("[limits]\ntension_max = 5.0\n", "limits.tension_max"),  # the bound moved
    ("[system.payload]\nmass = 0.01\n", "system.payload.mass"),  # hover below T_l's default
])
def test_a_tension_rule_names_the_key_the_mission_moved(tmp_path, extra, key):
    err = refused(mission(tmp_path, "tension", extra))
    assert err.key == key and "hover tension" in err.rule


@pytest.mark.parametrize("error", ["LinAlgError", "FloatingPointError"])
def test_a_numerical_failure_while_building_the_model_is_one_clear_error(tmp_path, monkeypatch, error):
    """numpy's LinAlgError or FloatingPointError from the model's equations becomes the mission's "degenerate
    model" error, naming the file, not a traceback."""
    import numpy as np

    import cable_lift_common.mission as mission_module

    kind = {"LinAlgError": np.linalg.LinAlgError, "FloatingPointError": FloatingPointError}[error]

    def failing(_system):  # noqa: ANN001, ANN202 - hover_equilibrium's own signature
        raise kind("Singular matrix")

    monkeypatch.setattr(mission_module, "hover_equilibrium", failing)
    err = refused(mission(tmp_path, "singular"))
    assert "degenerate model (Singular matrix)" in err.rule and "singular" in str(err)


def test_a_flat_plate_inertia_is_no_warning_and_one_past_the_triangle_inequality_is(tmp_path):
    """A lamina's moments meet the triangle inequality with equality (J_z = J_x + J_y, here exactly in floats): a
    real body, loaded without a warning; moments past it load with the warning that names the key."""
    plate = "\n[system.payload]\ninertia = [0.25, 0.5, 0.75]\nsize = [1.0, 1.0, 0.2]\n"
    flat = load_mission(mission(tmp_path, "plate", plate))
    assert not any("system.payload.inertia" in w for w in flat.warnings), flat.warnings
    past = load_mission(mission(tmp_path, "past", plate.replace("0.75]", "0.76]")))
    assert any("system.payload.inertia" in w and "triangle inequality" in w for w in past.warnings), past.warnings


def test_a_syntax_error_at_the_end_of_a_one_line_file_is_on_line_1(tmp_path):
    """tomllib says "at end of document" without a line: the message points at the file's last line, line 1 here."""
    path = tmp_path / "one_line.toml"
    path.write_text("name = [")
    err = refused(path)
    assert err.line == 1 and "at the end of the file" in err.rule, str(err)


def _cable_mission(tmp_path: Path, name: str, length: float, attach: np.ndarray) -> Path:
    """BASE with cable 1 of `length` (the others the default 0.75 m) and these attach points (3, 3)."""
    points = ", ".join(f"[{float(x)!r}, {float(y)!r}, {float(z)!r}]" for x, y, z in attach)
    return mission(tmp_path, name, f"[system.payload]\nattach_points = [{points}]\n"
                                   f"[system.cables]\nlengths = [{float(length)!r}, 0.75, 0.75]\n")


def _shortest_cable(size: np.ndarray, rho: np.ndarray, radius: float) -> float:
    """The cable length that puts the UAV's bounding sphere, straight above rho, just outside the payload box: the
    box's own distance function (cable_lift_common.world) solved for `radius` by bisection."""
    box = World([-9.0] * 3, [9.0] * 3, [Box(np.zeros(3), size)])
    lo, hi = 0.0, 5.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if box.obstacle_distances((rho + mid * np.array([0.0, 0.0, 1.0]))[None])[0, 0] < radius \
            else (lo, mid)
    return hi


@pytest.mark.parametrize("beside", [0.0, 0.5])
def test_a_cable_exactly_long_enough_loads_and_a_micrometre_less_is_refused(tmp_path, beside):
    """The UAV hovering on its vertical cable must clear the payload box by its bounding radius b: on the top face
    (beside = 0) the shortest cable is b, with the attach point beside the box by e = beside * b it is
    sqrt(b^2 - e^2) (the sphere reaches over the edge); both from the box's distance function here."""
    m = load_mission(mission(tmp_path, "default"))
    size, rho, b = m.system.payload_size, m.system.attach_points.copy(), m.system.uavs[0].bounding_radius
    if beside:
        rho[0, 1] = size[1] / 2 + beside * b
    need = _shortest_cable(size, rho[0], b)
    assert need == pytest.approx(np.sqrt(b * b - (beside * b) ** 2), abs=1e-9)
    exact = b if not beside else need + 1e-12  # on the top face b itself; beside, the bisection's bound (rounding)
    ok = load_mission(_cable_mission(tmp_path, "enough", exact, rho))
    assert ok.system.cable_lengths[0] == pytest.approx(need, abs=1e-9)
    err = refused(_cable_mission(tmp_path, "short", need - 1e-6, rho))
    assert err.key == "system.cables.lengths" and "cable 1" in err.rule, str(err)


def test_an_attach_point_beside_the_box_by_more_than_b_takes_any_cable(tmp_path):
    """Beside the box by more than the UAV's bounding radius, the UAV above it clears the box whatever the cable: a
    5 cm cable loads (with the warning that the point lies outside the box), and no arithmetic goes invalid."""
    m = load_mission(mission(tmp_path, "default"))
    rho, b = m.system.attach_points.copy(), m.system.uavs[0].bounding_radius
    rho[0, 1] = m.system.payload_size[1] / 2 + 1.5 * b
    far = load_mission(_cable_mission(tmp_path, "far", 0.05, rho))
    assert far.system.cable_lengths[0] == 0.05
    assert any("attach_points lie outside the payload box" in w for w in far.warnings)


def test_r_min_is_the_system_radius_plus_the_clearance_margin(tmp_path):
    """r_min = system radius at the tilt bounds + limits.clearance_margin (0 by default, so 0.3 m here)."""
    plain = load_mission(mission(tmp_path, "plain"))
    margin = load_mission(mission(tmp_path, "margin", "[limits]\nclearance_margin = 0.3\n"))
    assert margin.r_min == pytest.approx(plain.r_min + 0.3, rel=1e-12)
    assert plain.r_min == system_radius(plain.system, np.deg2rad(plain.limits.tilt_max_deg),
                                        np.deg2rad(plain.limits.payload_tilt_max_deg))


@pytest.mark.parametrize("distance, expected", [(4.0, 2.0 * np.sqrt(4.0 / 0.8)),  # triangle: 4 m < v^2 / a = 5 m
                                                (12.0, 12.0 / 2.0 + 2.0 / 0.8)])  # trapezoid: L / v + v / a
def test_the_straight_line_time_is_the_rest_to_rest_closed_form(distance, expected):
    """The flight-size bound's time over the straight line, at v_max = 2 m/s and a_max = 0.8 m/s^2; 4 m is a
    triangle though above v^2 a = 3.2 m (a ramp length mixed up with v^2 a would make it a trapezoid)."""
    assert straight_line_time(distance, 2.0, 0.8) == pytest.approx(expected, rel=1e-12)
