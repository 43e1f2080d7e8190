"""cable_lift_common/compiled.py: the numba cache follows every compiled source, warm_up leaves nothing to compile,
and functions without reference counting call only their own kind."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from conftest import MISSIONS, REPO
from sitl_helpers import free_port_base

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


OVERLOADS = """
import sys
from numba.core.dispatcher import Dispatcher
from cable_lift_common.mission import load_mission

def overloads():
    return {(name, f): len(obj.overloads) for name, mod in list(sys.modules.items())
            if name.startswith(("ground_station", "cable_lift_common", "onboard", "sim_bridge", "closed_loop"))
            for f, obj in vars(mod).items() if isinstance(obj, Dispatcher)}
"""

WARM_THEN_PLAN = OVERLOADS + """
from ground_station.planning import make_planner, warm_up

mission = load_mission(sys.argv[1])
mission.world.prepare_queries()
warm_up()
before = overloads()
result = make_planner(mission, mission.spec.planner, seed=1).run()  # seed 1: a tree of 2445 nodes
assert result.tree.positions.shape[0] > 1024, "the tree must outgrow its first capacity"
after = overloads()
print(sorted(k for k in after if after[k] != before.get(k, 0)))
"""

TICK_KERNELS_THEN_FLY = OVERLOADS + """
import numpy as np
from cable_lift_common.reference import PayloadSetpoint
from cable_lift_common.system_model import hover_equilibrium
from onboard.runtime import load_tick_kernels as onboard_tick_kernels
from sim_bridge.initial_state import initial_state
from sim_bridge.plant import Plant
from sim_bridge.runtime import load_tick_kernels as bridge_tick_kernels

mission = load_mission(sys.argv[1])
onboard_tick_kernels(mission)
hover = PayloadSetpoint.hover(np.zeros(3), hover_equilibrium(mission.system).tensions)
bridge_tick_kernels(mission, Plant(mission, initial_state(mission, hover)))
before = overloads()
from closed_loop.bench_tick import main  # the runtime's own objects, through the pre-flight sequence and tracking
assert main([sys.argv[1], "--ticks", "100", "--port-base", sys.argv[2]]) == 0
after = overloads()
print(sorted(k for k in after if after[k] != before.get(k, 0)))
"""


def test_warm_up_leaves_nothing_to_compile_inside_the_clock() -> None:
    """After warm_up, a whole planning run (tree growth included) compiles or loads no compiled function:
    a load inside the clock cost ~6 ms of T_first in every fresh study worker (found in the 50-seed study)."""
    out = subprocess.run([sys.executable, "-c", WARM_THEN_PLAN, str(MISSIONS / "paper_dense_cubes.toml")],
                         capture_output=True, text=True, check=True, cwd=REPO)
    assert out.stdout.strip() == "[]", out.stdout


def test_the_tick_kernels_loaded_at_a_process_start_are_all_a_flight_calls() -> None:
    """onboard's and sim_bridge's `load_tick_kernels`, which the processes call before the clock starts, compile or
    load every kernel their ticks call: a lockstep flight of the runtime objects after them compiles nothing (a
    compile inside a real-time flight would stall its ticks for seconds)."""
    out = subprocess.run([sys.executable, "-c", TICK_KERNELS_THEN_FLY, str(MISSIONS / "quick_small.toml"),
                          str(free_port_base())], capture_output=True, text=True, check=True, cwd=REPO, timeout=300)
    assert out.stdout.strip().splitlines()[-1] == "[]", out.stdout[-2000:]


BLAS_AFTER_A_MISSION = """
import sys
import numpy as np
from numba import njit
from cable_lift_common.mission import load_mission
load_mission(sys.argv[1])  # its check loads a compiled kernel: numba's target, BLAS check included, is set up
print("scipy.linalg" in sys.modules)
product = njit(lambda a, b: a @ b)  # numba's matrix product calls BLAS through cython_blas
a = np.arange(9.0).reshape(3, 3)
print(bool(np.array_equal(product(a, a.T), a @ a.T)))
from scipy.linalg import cython_blas, inv
print(cython_blas is sys.modules["scipy.linalg.cython_blas"], bool(np.allclose(inv(a + np.eye(3)) @ (a + np.eye(3)),
                                                                                  np.eye(3))))
"""


def test_numbas_blas_check_does_not_import_all_of_scipy_linalg() -> None:
    """compiled.py loads scipy's cython_blas by itself, so a process whose first kernel loads does not import
    scipy.linalg (0.3 s of every process start); BLAS still works in a kernel, and scipy.linalg imported later
    works and holds the same cython_blas."""
    out = subprocess.run([sys.executable, "-c", BLAS_AFTER_A_MISSION, str(MISSIONS / "quick_small.toml")],
                         capture_output=True, text=True, check=True, cwd=REPO, timeout=120)
    assert out.stdout.split() == ["False", "True", "True", "True"], out.stdout + out.stderr


def _compiled_functions() -> list[tuple[str, object]]:
    """(module.name, dispatcher) of every compiled function defined in the packages that use njit."""
    import importlib
    import pkgutil

    from numba.core.dispatcher import Dispatcher

    import cable_lift_common
    import ground_station.planning

    found = []
    for pkg in (cable_lift_common, ground_station.planning):
        for info in pkgutil.iter_modules(pkg.__path__, pkg.__name__ + "."):
            module = importlib.import_module(info.name)
            for name, obj in vars(module).items():
                if isinstance(obj, Dispatcher) and obj.py_func.__module__ == module.__name__:
                    found.append((f"{module.__name__}.{name}", obj))
    return found


def test_functions_without_reference_counting_call_only_their_kind() -> None:
    """numba compiles a plain-njit callee in its caller's setting, so a callee of an njit_no_arrays function that
    is itself plain njit would lose its reference counting (or fail to compile if it allocates) depending on
    who called it first: such functions may call only njit_no_arrays or inline="always" functions."""
    from numba.core.dispatcher import Dispatcher

    functions = _compiled_functions()
    no_nrt = [(name, f) for name, f in functions if f.targetoptions.get("_nrt") is False]
    assert len(no_nrt) > 30  # the hot path: clearance, node grid, tree, cost, extension, sampling, search steps
    wrong = []
    for name, f in no_nrt:
        for ref in f.py_func.__code__.co_names:
            callee = f.py_func.__globals__.get(ref)
            if (isinstance(callee, Dispatcher) and callee.targetoptions.get("_nrt") is not False
                    and callee.targetoptions.get("inline") != "always"):
                wrong.append(f"{name} calls {ref}")
    assert not wrong, wrong
