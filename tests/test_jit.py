"""A first run plans with the kernels' Python source while numba compiles them: the
same source must give the same plan, bit for bit."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from app import jit
from app.errors import NoPathError
from app.planning import search
from app.planning.planner import Planner
from app.scene import builtin_scene_path, load_scene


@st.composite
def grids(draw: st.DrawFn) -> tuple[np.ndarray, tuple[int, int], tuple[int, int], int]:
    nx, nz = draw(st.integers(2, 9)), draw(st.integers(2, 9))
    cells = nx * nz
    vals = draw(
        st.lists(
            st.sampled_from([0.0, 1.0, 1.5, 2.0, 7.25, np.inf]), min_size=cells, max_size=cells
        )
    )
    costs = np.array(vals).reshape(nx, nz)
    s = (draw(st.integers(0, nx - 1)), draw(st.integers(0, nz - 1)))
    t = (draw(st.integers(0, nx - 1)), draw(st.integers(0, nz - 1)))
    costs[s] = costs[t] = 1.0
    return costs, s, t, draw(st.sampled_from([4, 8]))


def _run(costs: np.ndarray, s: tuple[int, int], t: tuple[int, int], conn: int) -> object:
    try:
        r = search.astar(costs, s, t, conn)
    except NoPathError:
        return "no path"
    return (r.path.tolist(), r.cost, r.expansions, r.expanded.tolist())


@given(grids())
def test_astar_as_python_is_the_compiled_astar(
    g: tuple[np.ndarray, tuple[int, int], tuple[int, int], int],
) -> None:
    """The A* kernel run as Python (numba's bit intrinsics and uint64 wraparound
    included) finds the same path, cost and expansions as the compiled one."""
    compiled = _run(*g)
    with pytest.MonkeyPatch.context() as m:
        m.setattr(search, "_solve", jit.python_of(search._solve))
        with np.errstate(over="ignore", invalid="ignore"):
            assert _run(*g) == compiled


_PLAN_AS_PYTHON = """
import json, sys
from app import jit
jit.run_as_python(True)
from app.planning.planner import Planner
from app.scene import load_scene
p = Planner().plan(load_scene(sys.argv[1]), certify=False)
assert not any(d.overloads for d in jit.kernels()), "a kernel was compiled"
t = p.trajectory
print(json.dumps({"path": p.path_cells.tolist(), "cost": p.path_cost,
  "feasible": p.feasible.tolist(), "q": t.positions.tolist(), "t": t.times_s.tolist(),
  "clearance": t.min_clearance_m}))
"""


@pytest.mark.parametrize("name", ["product_box", "cad_box"])
def test_a_first_plan_with_the_kernels_as_python_is_the_compiled_plan(name: str) -> None:
    """A fresh process with nothing compiled plans a shipped scene with the kernels'
    Python source (no kernel compiled on the way) and gets this process's compiled plan
    exactly: cells, cost, feasibility map, joint trajectory and its clearance."""
    path = builtin_scene_path(name)
    want = Planner().plan(load_scene(path), certify=False)
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    out = subprocess.run(
        [sys.executable, "-c", _PLAN_AS_PYTHON, str(path)],
        capture_output=True, text=True, timeout=300, env=env, check=True,
    )  # fmt: skip
    got = json.loads(out.stdout)
    assert want.trajectory is not None and want.feasible is not None
    assert got["path"] == want.path_cells.tolist()
    assert got["cost"] == want.path_cost
    assert got["feasible"] == want.feasible.tolist()
    assert np.array_equal(np.array(got["q"]), want.trajectory.positions)
    assert np.array_equal(np.array(got["t"]), want.trajectory.times_s)
    assert got["clearance"] == want.trajectory.min_clearance_m


def test_no_kernel_calls_blas() -> None:
    """app.jit loads numba's array implementations without their BLAS probe (it would
    import all of scipy.linalg): no kernel may then need BLAS."""
    import inspect
    import re

    import app.motion.certify  # noqa: F401  (every module with kernels)
    import app.motion.topp  # noqa: F401
    import app.motion.trajectory  # noqa: F401

    blas = re.compile(r"np\.(dot|vdot|inner|outer|matmul|linalg|cov|corrcoef)\b|\s@\s")
    for d in jit.kernels():
        src = inspect.getsource(d.py_func)
        assert not blas.search(src), f"{d.py_func.__qualname__} calls BLAS"


def test_numba_loads_without_scipy_linalg() -> None:
    """A warm plan's kernel loads do not import scipy.linalg (numba's BLAS probe)."""
    code = (
        "import sys\n"
        "from app.planning import cost\n"
        "import numpy as np\n"
        "cost.taxicab_distance(np.eye(3, dtype=bool))\n"
        "print('scipy.linalg' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
