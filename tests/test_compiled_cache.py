"""The numba cache directory changes whenever any module that uses njit changes (cable_lift_common/compiled.py)."""

from __future__ import annotations

from pathlib import Path

from cable_lift_common.compiled import sources_digest


def test_digest_follows_compiled_sources_only(tmp_path: Path) -> None:
    pkg = tmp_path / "ground_station" / "planning"
    pkg.mkdir(parents=True)
    kernel, plain = pkg / "cost.py", pkg / "plot.py"
    kernel.write_text("from cable_lift_common.compiled import njit\n@njit\ndef f(x):\n    return x\n")
    plain.write_text("def g():\n    return 1\n")
    before = sources_digest(tmp_path)
    plain.write_text("def g():\n    return 2\n")
    assert sources_digest(tmp_path) == before  # a module without njit does not invalidate the cache
    kernel.write_text(kernel.read_text().replace("return x", "return 2 * x"))
    assert sources_digest(tmp_path) != before  # a callee inlined elsewhere changed: new cache
