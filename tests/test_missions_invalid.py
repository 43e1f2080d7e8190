"""Malformed missions are refused with one clear message, exit code 2 and no traceback.

Each file in tests/data/bad_missions/ states on its first lines what the message must say
(`# expect: ...`, and optionally `# hint: ...`).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO
from ground_station.cli import main

BAD = sorted((Path(__file__).parent / "data" / "bad_missions").glob("*.toml"))


def expectations(path: Path) -> list[str]:
    """Fragments the message must contain: `# expect:`, `# hint:` and `# line: N` header lines."""
    out = []
    for line in path.read_text().splitlines():
        if line.startswith("# expect:") or line.startswith("# hint:"):
            out.append(line.split(":", 1)[1].strip())
        elif line.startswith("# line:"):
            out.append(f"line {line.split(':', 1)[1].strip()}:")
    return out


def test_there_are_at_least_twenty_malformed_missions():
    assert len(BAD) >= 20


@pytest.mark.parametrize("path", BAD, ids=lambda p: p.stem)
def test_malformed_mission_is_refused(path, capsys):
    code = main(["check", str(path)])
    err = capsys.readouterr().err
    assert code == 2
    assert "Traceback" not in err
    assert str(path) in err, "message must name the file"
    assert "Hint:" in err
    assert len(err.strip().splitlines()) == 1, "one paragraph"
    for fragment in expectations(path):
        assert fragment in err, f"expected {fragment!r} in {err!r}"


CONSOLE_SCRIPT = Path(sys.executable).with_name("ground-station")


@pytest.mark.parametrize("name", ["syntax_error", "negative_mass", "start_in_obstacle"])
def test_refusal_through_the_console_script_has_no_traceback(name, tmp_path):
    path = Path(__file__).parent / "data" / "bad_missions" / f"{name}.toml"
    json_out = tmp_path / "out.json"
    assert CONSOLE_SCRIPT.exists(), "the project must be installed (make test does it)"
    proc = subprocess.run([str(CONSOLE_SCRIPT), "check", str(path), "--json", str(json_out)],
                          cwd=REPO, capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stdout == ""
    assert not json_out.exists(), "nothing is written for a refused mission"


def test_missing_file_is_a_clear_error(capsys):
    assert main(["check", "missions/does_not_exist.toml"]) == 2
    assert "file not found" in capsys.readouterr().err


def test_line_numbers_point_at_the_offending_key(capsys):
    path = Path(__file__).parent / "data" / "bad_missions" / "negative_mass.toml"
    main(["check", str(path)])
    err = capsys.readouterr().err
    line = next(i for i, l in enumerate(path.read_text().splitlines(), 1) if l.startswith("mass"))
    assert f"line {line}" in err


def test_unwritable_json_path_is_refused_before_any_output(tmp_path, capsys):
    code = main(["check", str(REPO / "missions" / "quick_small.toml"), "--json", str(tmp_path)])
    captured = capsys.readouterr()
    assert code == 2
    assert "is a directory" in captured.err and "Traceback" not in captured.err
    assert captured.out == "", "no summary is printed when the output cannot be written"


def test_fly_refuses_an_out_path_that_is_a_file(tmp_path, capsys):
    f = tmp_path / "taken"
    f.write_text("keep me")
    code = main(["fly", str(REPO / "missions" / "quick_small.toml"), "--out", str(f)])
    assert code == 2
    assert "is a file" in capsys.readouterr().err
    assert f.read_text() == "keep me", "nothing already written is lost"


def test_output_helpers_create_nothing_on_refusal_and_unique_run_dirs(tmp_path):
    from cable_lift_common.run_output import check_writable, default_run_dir, write_json

    target = tmp_path / "a" / "b" / "out.json"
    check_writable(target)
    assert not (tmp_path / "a").exists(), "checking creates nothing"
    write_json(target, {"x": 1})
    assert target.read_text().strip().startswith("{")
    runs = {default_run_dir("same/../name", root=tmp_path / "logs") for _ in range(3)}
    assert len(runs) == 3 and all(r.parent == tmp_path / "logs" and r.is_dir() for r in runs)
