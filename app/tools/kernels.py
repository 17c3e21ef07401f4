"""Compile the planner's kernels before the first plan needs them, two at a time.

numba compiles each kernel on its first call and keeps it in its on-disk cache
(``cache=True``); on a fresh install a first plan would wait for all of them, one after
the other. :func:`warm` compiles them in two processes at once (this one and a helper
it starts), by running the real code on a small scene, so that the kernels get the
exact types the planner later calls them with. Afterwards every process loads them
from the cache. A marker file beside the cache, named after the kernels' sources,
says they are there.
"""

from __future__ import annotations

import contextlib
import hashlib
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

# the sources whose compiled kernels the cache holds, relative to the package
_KERNEL_SOURCES = (
    "planning/search.py",
    "motion/kinematics.py",
    "motion/collision",
    "motion/topp.py",
    "motion/trajectory.py",
    "motion/certify.py",
)
_GROUPS = ("feasibility", "motion")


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


if __name__ == "__main__":
    group = sys.argv[1] if len(sys.argv) > 1 else ""
    if group not in _GROUPS:
        raise SystemExit(f"usage: python -m app.tools.kernels {{{','.join(_GROUPS)}}}")
    _compile(group)
