"""The 1000 x 1000 paths work end to end once (no timing asserts: the
benchmarks in benchmarks/bench_replan.py measure them)."""

from __future__ import annotations

import numpy as np
import pytest

from app.planning.planner import Planner
from app.scene import load_scene

N = 1000


def _scene(*extra: str):
    return load_scene(None, [f"grid=[{N},{N}]", *extra])


@pytest.fixture(scope="module")
def planner():
    return Planner()


@pytest.fixture(scope="module")
def fine_plan(planner):
    return planner.plan(_scene())


def test_fine_grid_plan_has_a_clear_timed_trajectory(planner, fine_plan):
    """1000 x 1000: A* path, smoothed trajectory with positive swept clearance, limits
    kept at every sample, at rest at both ends, ending at the requested goal."""
    p = fine_plan
    arm = planner.robot
    traj = p.trajectory
    assert len(p.path_cells) > 1000 and traj is not None
    assert traj.min_clearance_m > 0 and traj.smoothed
    assert len(traj.waypoints_xz_m) < len(p.path_cells)
    assert np.all(np.abs(traj.velocities) <= arm.velocity)
    assert np.all(np.abs(traj.accelerations) <= 2.0)
    np.testing.assert_allclose(traj.velocities[[0, -1]], 0, atol=1e-12)
    # the motion ends at the requested goal itself (it is reachable and clear)
    np.testing.assert_allclose(traj.cup_xyz_m[-1, [0, 2]], p.scene.goal.xz_m, atol=1e-9)
    assert p.endpoint_offsets_m == (0.0, 0.0)


def test_fine_grid_weight_change_and_start_only_change(planner, fine_plan):
    """A weight change replans from the cached feasibility map; two start-only
    changes for one field follow the goal-rooted cost-to-go (same cost as A*)."""
    w0 = fine_plan.scene.obstacles[0].weight
    p = planner.plan(_scene(f"obstacles[0].weight={w0 * 1.5}"))
    assert p.trajectory is not None and p.trajectory.min_clearance_m > 0
    s2 = fine_plan.path_xz_m[len(fine_plan.path_cells) // 3]
    moved = [_scene(f"start=[{s2[0]}, {s2[1]}]"), _scene()]
    for sc in moved:
        planner.plan(sc, reuse=True)
    q = planner.plan(moved[0], reuse=True)
    assert q.expansions_pending and q.trajectory is not None
    full = planner.complete(q)
    assert full.expansions > 0 and not full.expansions_pending
    astar_cost = planner.plan(moved[0]).path_cost
    assert q.path_cost == pytest.approx(astar_cost, rel=1e-9)


def test_fine_grid_drawing_is_downsampled(fine_plan, free_port):
    """The heat map and the expanded cells of a 1000 x 1000 plan reach the browser at
    no more than MAX_DISPLAY_CELLS per side; the grid control goes up to 1000."""
    import viser

    from app.ui.heat import MAX_DISPLAY_CELLS, heat_image
    from app.ui.scene_view import SceneView
    from app.ui.settings import build_settings

    p = fine_plan
    img = heat_image(p.cost_field, p.geometry.masks, p.feasible)
    cells_per_side = MAX_DISPLAY_CELLS
    assert img.dtype == np.uint8 and max(img.shape[:2]) <= 2 * cells_per_side + 100
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        view = SceneView(server, p.scene)
        view.build()
        view.show_heat(
            p.cost_field, p.geometry.masks, p.feasible, show_cost=True, show_infeasible=True
        )
        view.show_path("path", p.path_xz_m, (200, 0, 0))
        view.show_expanded(p, True)
        pts = view.nodes["expanded"].points
        assert 0 < len(pts) <= cells_per_side**2
        x0, x1 = p.grid.x_range
        assert np.all((pts[:, 0] > x0) & (pts[:, 0] < x1))
        h = build_settings(server.gui, p.scene)
        assert h.grid_n.max == 1000 and h.grid_n.value == N
    finally:
        server.stop()
