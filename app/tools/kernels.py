"""Compile the planner's kernels before the plans need them, two at a time.

numba compiles each kernel on its first call and keeps it in its on-disk cache
(``cache=True``); on a fresh install a first plan would wait for all of them, one after
the other (15-40 s on two cores). :func:`warm` compiles them in two processes at once
(this one and a helper it starts), by running the real code on a small scene, so that
the kernels get the exact types the planner later calls them with. Afterwards every
process loads them from the cache. A marker file beside the cache, named after the
kernels' sources, says they are there.

A first run need not wait: :func:`before_plan` starts :func:`warm` in a detached,
low-priority process and, for a small grid, runs the kernels as Python meanwhile
(:func:`app.jit.run_as_python`: the same source, the same plan, ~3 s for the built-in
20 x 20 box).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from app import jit

# the sources whose compiled kernels the cache holds, relative to the package
_KERNEL_SOURCES = (
    "planning/search.py",
    "planning/cost.py",
    "motion/kinematics.py",
    "motion/collision",
    "motion/topp.py",
    "motion/trajectory.py",
    "motion/certify.py",
)
_GROUPS = ("feasibility", "motion")

PYTHON_MAX_CELLS = 48 * 48
"""Grids of up to this many cells are planned with the kernels' Python source while
the cache fills (a plan there: ~3 s for 20 x 20, ~10 s for 48 x 48); a larger grid
waits for the compile."""
COMPILE_WAIT_S = 600.0
"""How long a plan waits for the background compile before compiling itself."""


@functools.cache
def _marker() -> Path:
    import numba

    from app.planning import search

    h = hashlib.sha256(numba.__version__.encode())
    here = Path(__file__).resolve().parents[1]
    for name in _KERNEL_SOURCES:
        src = here / name
        for f in sorted(src.glob("*.py")) if src.is_dir() else [src]:
            h.update(f.read_bytes())
    # numba 0.68's dispatcher keeps its cache locator here (no public accessor).
    cache = Path(search._solve._cache.cache_path)  # type: ignore[attr-defined]
    return cache / f"narrowspace-kernels-{h.hexdigest()[:16]}.ok"


def cache_is_warm() -> bool:
    """True when the kernels of this version of the sources are in numba's cache."""
    try:
        return _marker().is_file()
    except OSError:
        return False


def before_plan(cells: int) -> bool:
    """Make the kernels ready for a plan of a grid of ``cells`` cells. On a warm cache
    that is nothing (False). On a cold one the compile starts in the background; a
    grid of up to PYTHON_MAX_CELLS then runs the kernels as Python until the cache is
    full (True), a larger one waits for the compile (False)."""
    if cache_is_warm():
        jit.run_as_python(False)
        return False
    compile_in_background()
    if cells <= PYTHON_MAX_CELLS:
        jit.run_as_python(True, until=cache_is_warm)
        return True
    jit.run_as_python(False)
    deadline = time.monotonic() + COMPILE_WAIT_S
    while not cache_is_warm() and _compiler_alive() and time.monotonic() < deadline:
        time.sleep(0.1)
    if not cache_is_warm():
        warm()  # no helper (it failed or was killed): compile here
    return False


def _lock() -> Path:
    return _marker().with_suffix(".lock")


def _compiler_alive() -> bool:
    """A background compile (of this version of the kernels) is running."""
    try:
        pid = int(_lock().read_text())
        os.kill(pid, 0)
    except (OSError, ValueError):
        return False
    return True


def compile_in_background() -> None:
    """Start :func:`warm` in a detached low-priority process, unless one is running
    (a lock file beside the marker holds its pid). Returns at once."""
    if cache_is_warm() or _compiler_alive():
        return
    with contextlib.suppress(OSError):
        _lock().unlink()
    try:
        fd = os.open(_lock(), os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600)
    except OSError:
        return  # another process won the race (or the cache is read-only)
    try:
        proc = subprocess.Popen(
            [sys.executable, "-m", "app.tools.kernels", "background"],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,  # outlives a CLI run, and its Ctrl-C
        )
        os.write(fd, str(proc.pid).encode())
    except OSError:
        with contextlib.suppress(OSError):
            _lock().unlink()
    finally:
        os.close(fd)


def warm() -> float:
    """Compile every kernel a plan and its certificate use (about half the time of
    compiling them one by one); returns the seconds it took. Safe to call when warm."""
    t0 = time.perf_counter()
    helper = None
    try:
        helper = subprocess.Popen(
            [sys.executable, "-m", "app.tools.kernels", "motion"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    except OSError:
        helper = None  # no second process: this one compiles both groups
    _compile("feasibility")
    if helper is not None:
        helper.wait()
    _compile("motion")  # loads what the helper compiled, compiles what it did not
    with contextlib.suppress(OSError):  # a read-only cache: numba's own lookup works
        _marker().write_text("compiled\n")
    return time.perf_counter() - t0


def _compile(group: str) -> None:
    """Run the real code of one group of kernels on a small scene of the built-in box."""
    from app.planning.planner import Planner
    from app.scene import load_scene

    planner = Planner()
    scene = load_scene(None, ["grid=[8,8]"])
    if group == "feasibility":
        planner.feasibility(scene)
        from app.planning.search import warm_up

        warm_up()
        return
    from app.motion.trajectory import build_trajectory

    model = planner.collision_model(scene)
    path = np.array([[0.175, 0.4], [0.25, 0.5], [0.3, 0.72], [0.45, 0.72]])
    traj = build_trajectory(model, path)
    planner.certifier(scene).certify(traj.positions, traj.times_s, 0.0)


def _background() -> None:
    """The detached compile: at low priority, so that a plan running the kernels as
    Python meanwhile keeps the CPU; the lock goes once the marker is written."""
    with contextlib.suppress(OSError, AttributeError):
        os.nice(10)
    try:
        warm()
    finally:
        with contextlib.suppress(OSError, ValueError):
            if int(_lock().read_text()) == os.getpid():
                _lock().unlink()


if __name__ == "__main__":
    group = sys.argv[1] if len(sys.argv) > 1 else ""
    if group == "background":
        _background()
    elif group in _GROUPS:
        _compile(group)
    else:
        raise SystemExit(
            f"usage: python -m app.tools.kernels {{{','.join((*_GROUPS, 'background'))}}}"
        )
