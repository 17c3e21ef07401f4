"""Drawing the scene in viser: robot, obstacles, working plane, heat map, paths.

(Colours: :mod:`app.ui.palette`; the heat map's image: :mod:`app.ui.heat`; the camera:
:mod:`app.ui.camera`.)

World frame = the robot's base frame, +z up; the carry arm works in the x-z plane at
y = ``scene.plane_y_m``. The camera looks at that plane from -y, so +x is to the right.
Every function here only draws; nothing plans.
"""

from __future__ import annotations

import contextlib
import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import viser

from app.scene import Obstacle, Scene
from app.scene.shapes import Footprint, Shape
from app.ui.heat import PLANE_ALPHA, block_any, display_step, heat_image, png_bytes, with_alpha
from app.ui.kinds import look_of
from app.ui.palette import (
    CLOSEST_COLOUR,
    EXPANDED_COLOUR,
    GOAL_COLOUR,
    MARK_COLOUR,
    SLAB_COLOUR,
    START_COLOUR,
    obstacle_colour,
)
from app.ui.solids import box_edges

if TYPE_CHECKING:
    import yourdfpy
    from viser.extras import ViserUrdf

    from app.planning.planner import Plan

logger = logging.getLogger(__name__)

# The plane's overlays sit a few millimetres in front of it (towards the camera at -y)
# so they do not z-fight with each other.
LIFT_HEAT_M = 0.001
LIFT_GRID_M = 0.002
LIFT_OUTLINE_M = 0.004
"""The obstacles' footprint outlines: above the grid, under the paths."""
LIFT_PATH_M = 0.006
CLOSEST_THICKNESS_M = 0.012
"""The closest pair's segment (world units: about 3 px at the default zoom)."""
CLOSEST_BEAD_M = 0.014
"""Radius of the beads on the closest pair's two points."""


def _plane_wxyz() -> tuple[float, float, float, float]:
    """Rotation taking an image's local (x right, y up) to world (x, z): +90 deg about x."""
    s = math.sqrt(0.5)
    return (s, s, 0.0, 0.0)


def _polyline_segments(xz: np.ndarray, y: float) -> np.ndarray:
    """(k, 2) points in the plane -> (k-1, 2, 3) segments at height y along the rail."""
    pts = np.stack([xz[:, 0], np.full(len(xz), y), xz[:, 1]], axis=-1)
    if len(pts) < 2:
        pts = np.concatenate([pts, pts])
    return np.stack([pts[:-1], pts[1:]], axis=1).astype(np.float32)


def dash_segments(xz: np.ndarray, y: float, dash_m: float) -> np.ndarray:
    """(k, 2) polyline in the plane -> (m, 2, 3) dashes at height y: ``dash_m`` drawn,
    ``dash_m`` left out, along the whole length (corners do not restart the pattern)."""
    xz = np.asarray(xz, dtype=np.float64)
    if len(xz) < 2:
        return _polyline_segments(xz, y)
    seg = np.linalg.norm(np.diff(xz, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    total = float(s[-1])
    if total <= 0:
        return _polyline_segments(xz[:1], y)
    starts = np.arange(0.0, total, 2 * dash_m)
    pieces = []
    for a in starts:
        b = min(a + dash_m, total)
        # the dash [a, b] with every polyline corner inside it, so it bends with the path
        inner = s[(s > a) & (s < b)]
        at = np.concatenate([[a], inner, [b]])
        pts = np.stack([np.interp(at, s, xz[:, 0]), np.interp(at, s, xz[:, 1])], axis=-1)
        pieces.append(_polyline_segments(pts, y))
    return np.concatenate(pieces).astype(np.float32)


def grid_segments(scene: Scene) -> np.ndarray:
    """(nx+1 + nz+1, 2, 3) cell boundary lines of the working plane."""
    g = scene.grid
    (x0, x1), (z0, z1) = g.x_range, g.z_range
    y = scene.plane_y_m - LIFT_GRID_M
    xs = np.linspace(x0, x1, g.shape[0] + 1)
    zs = np.linspace(z0, z1, g.shape[1] + 1)
    vert = [[[x, y, z0], [x, y, z1]] for x in xs]
    horiz = [[[x0, y, z], [x1, y, z]] for z in zs]
    return np.array(vert + horiz, dtype=np.float32)


def add_robot(server: viser.ViserServer, urdf: yourdfpy.URDF) -> ViserUrdf:
    """Draw a URDF (visual and, hidden, collision geometry) under /robot."""
    from viser.extras import ViserUrdf

    has_collision = urdf.collision_scene is not None
    vis = ViserUrdf(server, urdf, root_node_name="/robot", load_collision_meshes=has_collision)
    # Joint origins are applied only after the first update_cfg (viser 1.1.1).
    vis.update_cfg(np.zeros(len(vis.get_actuated_joint_names())))
    if has_collision:
        vis.show_collision = False
    return vis


@dataclass
class SceneView:
    """The 3D content of one scene; rebuilt on a scene switch."""

    server: viser.ViserServer
    scene: Scene
    urdf_vis: ViserUrdf | None = None
    """The robot's drawing (made once by :func:`add_robot` and kept across scene
    switches), or None when no robot model is available."""
    has_collision: bool = False
    """The robot drawing includes collision geometry (for the toggle)."""
    robot_cfg: np.ndarray | None = None
    """The whole-robot configuration last drawn (URDF joint order), None before any."""
    nodes: dict[str, Any] = field(default_factory=dict)
    """Scene handles by role ("heat" an image, "path" line segments, "start" a sphere,
    ...): one dict for removal on a scene switch, so the value type stays loose."""
    footprints: tuple[Footprint, ...] = ()
    """Each obstacle's section over the carry arm's slab (outlined in the plane); empty
    when the planner could not say (no robot model)."""
    on_obstacle_click: Callable[[int, viser.ClientHandle], None] | None = None
    """Called with (obstacle index, tab) when an obstacle's solid is clicked."""
    _drawn: list[tuple[Shape, tuple[bytes, ...] | None]] = field(default_factory=list)
    """What each obstacle's drawing shows, by index: only changed ones are sent again."""
    _generation: int = 0
    """Numbers the obstacles' scene nodes (see _draw_obstacle)."""
    _heat_rgba: np.ndarray | None = None
    """The heat map's image as last sent (an unchanged one is not encoded or sent)."""
    _heat_key: tuple[Any, ...] | None = None
    """The arrays and options the heat map was last drawn from."""
    _path_xz: dict[str, np.ndarray] = field(default_factory=dict)
    """Each path polyline's points as last drawn, by name (the same path is not sent)."""

    # ------------------------------------------------------------------ static content

    def build(self) -> None:
        """Draw what depends on the scene only (boxes, plane outline, grid, robot)."""
        sc = self.server.scene
        s = self.scene
        g = s.grid
        (x0, x1), (z0, z1) = g.x_range, g.z_range
        self.show_obstacles(s.obstacles, self.footprints)
        # Everything of the plane hangs from this frame, so a job's step in another plane
        # moves it along the rail as a whole (set_plane_y).
        self.nodes["plane"] = sc.add_frame("/plane", show_axes=False)
        outline = np.array([[x0, z0], [x1, z0], [x1, z1], [x0, z1], [x0, z0]], dtype=np.float64)
        self.nodes["outline"] = sc.add_line_segments(
            "/plane/outline",
            _polyline_segments(outline, s.plane_y_m - LIFT_GRID_M),
            colors=(60, 60, 60),
            thickness=0.003,
        )
        self.nodes["grid"] = sc.add_line_segments(
            "/plane/grid",
            grid_segments(s),
            colors=(150, 150, 150),
            thickness=min(g.dx, g.dz) * 0.04,
            visible=max(g.shape) <= 100,
        )
        self.nodes["heat"] = sc.add_image(
            "/plane/heat",
            with_alpha(np.full((2, 2, 3), 250, dtype=np.uint8)),
            render_width=x1 - x0,
            render_height=z1 - z0,
            format="png",
            wxyz=_plane_wxyz(),
            position=((x0 + x1) / 2, s.plane_y_m - LIFT_HEAT_M, (z0 + z1) / 2),
            cast_shadow=False,
            receive_shadow=False,
        )
        r_marker = 0.25 * min(g.dx, g.dz) + 0.008
        self.nodes["start"] = sc.add_icosphere(
            "/plane/start", radius=r_marker, color=START_COLOUR, visible=False
        )
        self.nodes["goal"] = sc.add_icosphere(
            "/plane/goal", radius=r_marker, color=GOAL_COLOUR, visible=False
        )

    def show_obstacles(
        self, obstacles: Sequence[Obstacle], footprints: Sequence[Footprint] = ()
    ) -> None:
        """Draw each obstacle as what it is (:mod:`app.ui.kinds`) under its own frame
        ``/obstacles/<r>`` (moved as a whole by :meth:`preview_move`), with its footprint
        outlined in the plane; an obstacle drawn the same way already is not sent again."""
        for r, o in enumerate(obstacles):
            fp = footprints[r] if r < len(footprints) else None
            key = (o.shape, None if fp is None else tuple(p.tobytes() for p in fp.pieces))
            if r < len(self._drawn) and self._drawn[r] == key:
                continue
            self._draw_obstacle(r, o, fp)
            if r < len(self._drawn):
                self._drawn[r] = key
            else:
                self._drawn.append(key)
        for r in range(len(obstacles), len(self._drawn)):
            node = self.nodes.pop(f"obstacle{r}", None)
            if node is not None:
                node.remove()
        del self._drawn[len(obstacles) :]

    def _draw_obstacle(self, r: int, o: Obstacle, fp: Footprint | None) -> None:
        sc = self.server.scene
        y = self.scene.plane_y_m
        old = self.nodes.pop(f"obstacle{r}", None)
        if old is not None:
            old.remove()
        look = look_of(o.shape, fp, y, y + LIFT_HEAT_M, y - LIFT_OUTLINE_M)
        col = obstacle_colour(r)
        dark = (int(col[0] * 0.7), int(col[1] * 0.7), int(col[2] * 0.7))
        # A new name for every drawing: viser 1.1.1 keeps pose messages sent to a node
        # name (the frame moved by preview_move) and applies them to a later node of the
        # same name, which then showed the redrawn obstacle moved twice.
        self._generation += 1
        root = f"/obstacles/{r}-{self._generation}"
        self.nodes[f"obstacle{r}"] = sc.add_frame(root, show_axes=False)
        solid: Any = None
        if look.box is not None:
            lo, hi = np.array(look.box[0]), np.array(look.box[1])
            solid = sc.add_box(
                f"{root}/solid", color=col, dimensions=tuple(hi - lo), position=tuple((lo + hi) / 2)
            )
        elif look.solid is not None:
            solid = sc.add_mesh_simple(
                f"{root}/solid",
                look.solid.vertices,
                look.solid.faces,
                color=col,
                flat_shading=True,
                side="double",
            )
        if solid is not None and self.on_obstacle_click is not None:
            on_click = self.on_obstacle_click
            solid.on_click(lambda e, r=r: on_click(r, e.client))
        if len(look.edges):
            sc.add_line_segments(f"{root}/edges", look.edges, colors=dark, thickness=0.003)
        if len(look.outline):
            sc.add_line_segments(
                f"{root}/footprint",
                look.outline,
                colors=(int(col[0] * 0.45), int(col[1] * 0.45), int(col[2] * 0.45)),
                thickness=0.004,
            )

    def preview_move(self, r: int, dxz: tuple[float, float] | None) -> None:
        """Show obstacle r moved by (dx, dz) metres in the plane while a handle is
        dragged (None: back where it is); nothing is redrawn, its frame moves."""
        node = self.nodes.get(f"obstacle{r}")
        if node is not None:
            node.position = (0.0, 0.0, 0.0) if dxz is None else (float(dxz[0]), 0.0, float(dxz[1]))

    def remove(self) -> None:
        self._drawn.clear()
        self._heat_rgba = self._heat_key = None
        self._path_xz.clear()
        # The plane's frame last: removing it removes its children with it.
        plane = self.nodes.pop("plane", None)
        for node in (*self.nodes.values(), *(() if plane is None else (plane,))):
            with contextlib.suppress(Exception):  # already gone with its parent
                node.remove()
        self.nodes.clear()

    # ---------------------------------------------------------------- per-plan content

    def set_grid_shape(self, scene: Scene, visible: bool) -> None:
        """Redraw the grid lines after a resolution change (same plane, new cells)."""
        if scene.shape == self.scene.shape:
            return
        self.scene = scene
        g = scene.grid
        mark = self.nodes.pop("mark", None)
        if mark is not None:  # its size follows the cells; made again when next shown
            mark.remove()
        self.nodes["grid"].remove()
        self.nodes["grid"] = self.server.scene.add_line_segments(
            "/plane/grid",
            grid_segments(scene),
            colors=(150, 150, 150),
            thickness=min(g.dx, g.dz) * 0.04,
            visible=visible and max(g.shape) <= 100,
        )

    def set_plane_y(self, y_m: float) -> None:
        """Draw the plane (grid, heat map, paths, markers) at world y = ``y_m`` along
        the rail: the plane of the job's step being played; the scene's by default."""
        node = self.nodes.get("plane")
        if node is not None:
            dy = float(y_m) - self.scene.plane_y_m
            if abs(float(node.position[1]) - dy) > 1e-9:
                node.position = (0.0, dy, 0.0)

    def set_grid_visible(self, visible: bool) -> None:
        self.nodes["grid"].visible = visible and max(self.scene.shape) <= 100

    def show_endpoints(self, scene: Scene) -> None:
        g = scene.grid
        for key, ep in (("start", scene.start), ("goal", scene.goal)):
            try:
                cell = ep.cell_in(g)
            except ValueError:
                self.nodes[key].visible = False
                continue
            xz = g.centres_of(np.array([cell]))[0]
            self.nodes[key].position = (xz[0], scene.plane_y_m - LIFT_PATH_M, xz[1])
            self.nodes[key].visible = True

    def show_heat(
        self,
        G: np.ndarray,
        masks: np.ndarray,
        feasible: np.ndarray | None,
        *,
        show_cost: bool,
        show_infeasible: bool,
    ) -> None:
        """Redraw the heat map: G (nx, nz), masks (q, nx, nz), feasible (nx, nz) | None.

        One texture update of the image node made in :meth:`build`, and none when the
        image is the one the page has (a replan that keeps the cost field)."""
        key = (G, masks, feasible, show_cost, show_infeasible)
        last = self._heat_key
        if last is not None and all(a is b for a, b in zip(last, key, strict=True)):
            return  # the same arrays (the planner's caches): the same image
        self._heat_key = key
        rgba = heat_image(
            G,
            masks,
            feasible,
            show_cost=show_cost,
            show_infeasible=show_infeasible,
            alpha=PLANE_ALPHA,
        )
        old = self._heat_rgba
        if old is not None and old.shape == rgba.shape and np.array_equal(old, rgba):
            return
        node = self.nodes["heat"]
        # What viser 1.1.1's ImageHandle.image setter does, with our PNG encoder
        # (app.ui.heat.png_bytes: ~4 ms at 480 x 480 where viser's took ~35 ms).
        node._image = rgba
        node._format = "png"
        node._data = png_bytes(rgba)
        self._heat_rgba = rgba

    def show_path(self, name: str, xz: np.ndarray | None, colour: tuple[int, int, int]) -> None:
        """Draw (or hide, with ``xz=None``) a path polyline in the working plane.

        The same polyline again is not sent (a weight change that keeps the path keeps
        its node); a new one replaces the node's points, not the node."""
        node = self.nodes.get(name)
        if xz is None or len(xz) == 0:
            if node is not None:
                node.visible = False
            return
        g = self.scene.grid
        xz = np.asarray(xz, dtype=np.float64)
        drawn = self._path_xz.get(name)
        if node is not None and drawn is not None and np.array_equal(drawn, xz):
            node.visible = True
            return
        # Front to back: the thin executed path, the pinned path, the grid path; each one
        # stays visible where it lies on another.
        lift = LIFT_PATH_M * {"cup": 1.3, "pinned": 1.15}.get(name, 1.0)
        if name == "pinned":
            # Dashed: told apart from the current path by its pattern as well as its colour.
            segs = dash_segments(xz, self.scene.plane_y_m - lift, 0.4 * g.dx)
        else:
            segs = _polyline_segments(xz, self.scene.plane_y_m - lift)
        thickness = max(0.006, 0.2 * min(g.dx, g.dz))
        if name == "pinned":
            thickness *= 0.8
        elif name == "cup":
            thickness *= 0.45
        self._path_xz[name] = xz.copy()
        if node is not None and node.thickness == thickness:
            # the same kind of line: new points (one colour for any count), no new
            # node, so the page builds no new line object
            node.points = segs
            node.colors = np.asarray(colour, dtype=np.uint8)
            node.visible = True
            return
        if node is not None:
            node.remove()
        self.nodes[name] = self.server.scene.add_line_segments(
            f"/plane/{name}", segs, colors=colour, thickness=thickness
        )

    def show_mark(self, xz: np.ndarray | None) -> None:
        """Mark one point of the plane (the picked path cell), or hide the mark."""
        node = self.nodes.get("mark")
        if xz is None:
            if node is not None:
                node.visible = False
            return
        g = self.scene.grid
        position = (float(xz[0]), self.scene.plane_y_m - LIFT_PATH_M * 1.5, float(xz[1]))
        if node is None:
            node = self.nodes["mark"] = self.server.scene.add_icosphere(
                "/plane/mark", radius=0.3 * min(g.dx, g.dz) + 0.004, color=MARK_COLOUR
            )
        node.position = position
        node.visible = True

    def show_expanded(self, plan: Plan | None, visible: bool) -> None:
        node = self.nodes.pop("expanded", None)
        if node is not None:
            node.remove()
        if plan is None or not visible:
            return
        expanded = plan.search.expanded
        g = plan.grid
        # Fine grids: one point per display block with any expanded cell (at 1000 x 1000
        # A* expands ~8e5 cells; the browser gets at most MAX_DISPLAY_CELLS^2 points).
        step = display_step(expanded.shape)
        blocks = np.argwhere(block_any(expanded, step))
        if len(blocks) == 0:
            return
        (x0, _), (z0, _) = g.x_range, g.z_range
        bx, bz = g.dx * step, g.dz * step
        x = x0 + (blocks[:, 0] + 0.5) * bx
        z = z0 + (blocks[:, 1] + 0.5) * bz
        if step > 1:
            # Partial blocks at the far edges: keep the point inside the plane.
            x = np.minimum(x, g.x_range[1] - 0.5 * g.dx)
            z = np.minimum(z, g.z_range[1] - 0.5 * g.dz)
        y = self.scene.plane_y_m - LIFT_GRID_M * 1.5
        pts = np.stack([x, np.full(len(x), y), z], axis=-1).astype(np.float32)
        self.nodes["expanded"] = self.server.scene.add_point_cloud(
            "/plane/expanded",
            pts,
            colors=EXPANDED_COLOUR,
            point_size=0.22 * min(bx, bz),
            point_shape="circle",
        )

    def set_robot_cfg(self, cfg: np.ndarray) -> None:
        if self.urdf_vis is not None:
            self.urdf_vis.update_cfg(cfg)
            self.robot_cfg = np.array(cfg, dtype=np.float64)

    def set_collision_visible(self, visible: bool) -> None:
        if self.urdf_vis is not None and self.has_collision:
            self.urdf_vis.show_collision = visible

    # ------------------------------------------------------------ the 3-D check drawn

    def show_closest(self, points: np.ndarray | None, text: str = "") -> None:
        """The 3-D check's closest pair at the shown time: a segment between its two
        closest points (world, (2, 3)) and its distance beside it; None hides both."""
        names = ("closest", "closest_label", "closest_a", "closest_b")
        nodes = [self.nodes.get(n) for n in names]
        if points is None or not np.isfinite(points).all():
            for node in nodes:
                if node is not None:
                    node.visible = False
            return
        p = np.asarray(points, dtype=np.float64).reshape(2, 3)
        sc = self.server.scene
        if any(node is None for node in nodes):
            made = (
                sc.add_line_segments(
                    "/check/closest", p[None], colors=CLOSEST_COLOUR, thickness=CLOSEST_THICKNESS_M
                ),
                # viser 1.1.1 has depth_test only for labels: the distance is drawn over
                # everything, and the segment and beads are seen through the translucent
                # plane (PLANE_ALPHA in app.ui.heat)
                sc.add_label(
                    "/check/closest_label",
                    text,
                    font_size_mode="screen",
                    font_screen_scale=0.8,
                    depth_test=False,
                ),
                # Beads on both ends: the segment alone is lost when the pair nearly touch.
                sc.add_icosphere("/check/closest_a", radius=CLOSEST_BEAD_M, color=CLOSEST_COLOUR),
                sc.add_icosphere("/check/closest_b", radius=CLOSEST_BEAD_M, color=CLOSEST_COLOUR),
            )
            for n, node in zip(names, made, strict=True):
                self.nodes[n] = node
        seg, label, bead_a, bead_b = (self.nodes[n] for n in names)
        seg.points = p[None].astype(np.float32)
        label.text = text
        bead_a.position = tuple(float(v) for v in p[0])
        bead_b.position = tuple(float(v) for v in p[1])
        label.position = tuple(float(v) for v in p.mean(axis=0))
        for node in (seg, bead_a, bead_b):
            node.visible = True
        label.visible = bool(text)

    def show_slab(self, slab_m: tuple[float, float] | None) -> None:
        """The y range the carry arm's collision geometry sweeps (a wire box around the
        working plane): what a mesh obstacle is sectioned over; None hides it."""
        node = self.nodes.pop("slab", None)
        if node is not None:
            node.remove()
        if slab_m is None:
            return
        (x0, x1), (z0, z1) = self.scene.grid.x_range, self.scene.grid.z_range
        self.nodes["slab"] = self.server.scene.add_line_segments(
            "/plane/slab",
            box_edges((x0, slab_m[0], z0), (x1, slab_m[1], z1)),
            colors=SLAB_COLOUR,
            thickness=0.002,
        )
