"""Every rule the mission loader enforces has a fixture that breaks it (issue 15, validation rules).

The rules are the `src.error(...)` calls in cable_lift_common/mission.py, found by reading its syntax
tree, so a new rule is enumerated without anyone listing it. The fixtures are the files of
tests/data/bad_missions/ and the in-code cases of tests/test_mission_hardening.py. Loading each with
Source.error recorded shows which call raised; a rule no fixture reaches fails the test, by line.
The per-key rules (type, range, length) are one generic path in schema.py, tested there.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import test_mission_hardening as hardening
from conftest import REPO

import cable_lift_common.mission as mission_module
from cable_lift_common.schema import MissionError, Source

BAD = REPO / "tests" / "data" / "bad_missions"
MODULE = Path(mission_module.__file__)


def rule_lines() -> set[int]:
    """Lines of the loader's `src.error(...)` calls."""
    tree = ast.parse(MODULE.read_text())
    return {node.lineno for node in ast.walk(tree)
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "error"
            and isinstance(node.func.value, ast.Name) and node.func.value.id == "src"}


def fixtures(tmp_path: Path) -> list[Path]:
    """Every bad mission: the files, and the hardening test's cases written out."""
    paths = sorted(BAD.glob("*.toml"))
    for name, extra, *_ in hardening.CEILINGS + hardening.RULES:
        paths.append(hardening.mission(tmp_path, name, extra))
    for name, base, extra, *_ in hardening.FLIGHTS:
        paths.append(hardening.mission(tmp_path, name, extra, base))
    paths.append(hardening.mission(tmp_path, "same", base=hardening.BASE.replace("[17.0, 17.0, 5.0]",
                                                                                   "[3.0, 3.0, 5.0]")))
    return paths


def uncovered(paths: list[Path], monkeypatch) -> list[str]:  # noqa: ANN001 - pytest's monkeypatch
    """`mission.py:LINE: text` of every `src.error` call that loading `paths` never raised."""
    reached: set[int] = set()
    real = Source.error

    def recording(self, key, rule, hint):  # noqa: ANN001, ANN202 - Source.error's own signature
        caller = sys._getframe(1)
        if Path(caller.f_code.co_filename) == MODULE:
            reached.add(caller.f_lineno)
        return real(self, key, rule, hint)

    with monkeypatch.context() as patch:
        patch.setattr(Source, "error", recording)
        for path in paths:
            try:
                mission_module.load_mission(path)
            except MissionError:
                pass
    lines = MODULE.read_text().splitlines()
    # a call spanning lines reports the line its frame is on: each reached line belongs to the last call above it
    calls = sorted(rule_lines())
    covered = {max(c for c in calls if c <= line) for line in reached if any(c <= line for c in calls)}
    return [f"mission.py:{c}: {lines[c - 1].strip()[:90]}" for c in calls if c not in covered]


def test_every_loader_rule_has_a_fixture_that_breaks_it(tmp_path, monkeypatch):
    """Each `src.error` of mission.py is raised by some fixture; the uncovered ones are named by line and text."""
    assert len(rule_lines()) >= 30  # the enumeration finds the rules (35 when this test was written)
    missing = uncovered(fixtures(tmp_path), monkeypatch)
    assert not missing, "rules no fixture breaks:\n" + "\n".join(missing)


def test_the_enumeration_reports_the_rules_a_fixture_set_misses(tmp_path, monkeypatch):
    """With one fixture only, every rule but the one it breaks is reported missing."""
    one = [BAD / "tension_bounds_swapped.toml"]
    assert len(uncovered(one, monkeypatch)) == len(rule_lines()) - 1
