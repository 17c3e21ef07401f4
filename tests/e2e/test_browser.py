"""The app in real headless Chromium: rendering, sliders, picking, export, two tabs."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
import yaml
from browser_helpers import aim_camera, gui_row, project, shot, wait_for

pytestmark = pytest.mark.e2e


def client_of(app, index: int = -1):
    return list(app.server.get_clients().values())[index]


def canvas_box(page) -> dict:
    return page.locator("canvas").first.bounding_box()


def pixel_of(app, client, page, cell: tuple[int, int]) -> tuple[float, float]:
    s = app.scene
    x, z = s.grid.centres_of(np.array([cell]))[0]
    box = canvas_box(page)
    u, v = project(
        np.array([x, s.plane_y_m, z]),
        np.asarray(client.camera.position, float),
        np.asarray(client.camera.look_at, float),
        np.array([0.0, 0.0, 1.0]),
        float(client.camera.fov),
        (box["width"], box["height"]),
    )
    # viser 1.1.1 places a click half a pixel off the pointer position.
    return box["x"] + u - 0.5, box["y"] + v - 0.5


def download(page, button: str) -> bytes:
    with page.expect_download(timeout=15_000) as info:
        page.get_by_role("button", name=button, exact=True).click()
    path = info.value.path()
    with open(path, "rb") as f:
        return f.read()


def test_page_loads_and_canvas_is_not_blank(app, page):
    """The page renders the scene: many colours, the black grid path and the magenta
    executed path are on screen. On a loaded machine the first frames after the scene
    is built can still be pale (every 3-D node seen through a white veil for a second
    or two, the panel unchanged), so the page gets up to 10 s to settle; what it must
    show then is checked as before."""
    from app.ui.palette import CUP_PATH_COLOUR, PATH_COLOUR

    def counts() -> tuple[int, int, int]:
        img = shot(page, "page_loads")
        box = canvas_box(page)
        region = img[int(box["y"]) : int(box["y"] + box["height"]), : int(box["width"] * 0.7)]
        colours = len(np.unique(region.reshape(-1, 3) // 8, axis=0))

        def near(rgb: tuple[int, int, int], tol: int) -> int:
            return int((np.abs(region.astype(int) - np.array(rgb)).max(axis=-1) <= tol).sum())

        return colours, near(PATH_COLOUR, 24), near(CUP_PATH_COLOUR, 40)

    time.sleep(1.5)
    deadline = time.monotonic() + 10.0
    colours, black, magenta = counts()
    while not (colours > 40 and black > 80 and magenta > 20) and time.monotonic() < deadline:
        time.sleep(0.5)
        colours, black, magenta = counts()
    assert colours > 40, "canvas looks blank"
    assert black > 80, "the grid path (black) is not drawn"
    assert magenta > 20, "the executed path (magenta) is not drawn"


def test_weight_slider_replans_and_export_changes(app, page):
    """Moving a weight slider in the browser replans; the downloaded JSON changes."""
    before = json.loads(download(page, "Export trajectory"))
    name = app.scene.obstacles[0].name
    slider = gui_row(page, name).get_by_role("slider")
    slider.focus()
    page.keyboard.press("End")
    wait_for(lambda: app.scene.obstacles[0].weight == 10.0, 10, "the slider value on the server")
    assert app.wait_idle(10)
    assert app.outcome.plan.scene.obstacles[0].weight == 10.0
    after = json.loads(download(page, "Export trajectory"))
    assert after["plan"]["weights"][name] == 10.0
    assert before["plan"]["weights"][name] != 10.0
    assert after != before


RESULT_TEXT = """() => {
  const t = [...document.querySelectorAll('table')].find(e => e.innerText.includes('plan time'));
  return t === undefined ? '' : t.innerText;
}"""


def test_result_panel_follows_each_key_press_and_the_path_stays_drawn(app, page):
    """Each key press on a weight slider reaches the page's Result table (the panel is
    sent before the 3-D drawing, in its own message): it shows the server's new cost;
    after a press that moves the path, the path is drawn where the new plan has it."""
    from app.ui.palette import PATH_COLOUR
    from app.ui.results import metrics

    slider = gui_row(page, app.scene.obstacles[0].name).get_by_role("slider")
    slider.focus()
    paths = {app.outcome.plan.path_cells.tobytes()}
    for key in ("ArrowRight", "Home", "End"):  # Home (0.1) moves the path, End moves it back
        before = app.scene.obstacles[0].weight
        page.keyboard.press(key)
        wait_for(lambda b=before: app.scene.obstacles[0].weight != b, 10, "the new weight")
        assert app.wait_idle(30)
        cost = metrics(app.outcome.plan)["cost"]
        page.wait_for_function(f"() => ({RESULT_TEXT})().includes('cost\\t{cost}')", timeout=15_000)
        paths.add(app.outcome.plan.path_cells.tobytes())
    assert len(paths) > 1, "no press moved the path"
    time.sleep(1.5)  # the 3-D frames after the last publish
    client = client_of(app)
    box = canvas_box(page)
    img = shot(page, "result_follows_key_press")
    cells = app.outcome.plan.path_cells
    hits = 0
    for cell in cells[:: max(1, len(cells) // 8)]:
        u, v = pixel_of(app, client, page, (int(cell[0]), int(cell[1])))
        if not (box["x"] < u < box["x"] + box["width"] and box["y"] < v < box["y"] + box["height"]):
            continue
        patch = img[int(v) - 3 : int(v) + 4, int(u) - 3 : int(u) + 4].astype(int)
        hits += bool((np.abs(patch - np.array(PATH_COLOUR)).max(axis=-1) <= 40).any())
    assert hits >= 3, f"the new path is drawn at only {hits} of its sampled cells"


def test_export_downloads_valid_json_and_scene_yaml(app, page):
    """Export trajectory is valid JSON of the current plan; Export scene is its YAML."""
    doc = json.loads(download(page, "Export trajectory"))
    assert doc["plan"]["path_cells"] == app.outcome.plan.path_cells.tolist()
    scene = yaml.safe_load(download(page, "Export scene"))
    assert [o["weight"] for o in scene["obstacles"]] == [o.weight for o in app.scene.obstacles]


def _free_cell_far_from_start(app) -> tuple[int, int]:
    p = app.outcome.plan
    free = np.argwhere(~p.blocked)
    d = np.abs(free - np.array(p.start_cell)).sum(axis=1)
    ok = free[(d >= 3) & (d <= 6)]
    c = ok[len(ok) // 2]
    return int(c[0]), int(c[1])


def test_pick_start_then_click_sets_that_cell(app, page):
    """Pick start + a click on a known cell (camera set by the test) sets that cell."""
    client = client_of(app)
    cell = _free_cell_far_from_start(app)
    s = app.scene
    x, z = s.grid.centres_of(np.array([cell]))[0]
    # Look near (not at) the cell, so it lands off-centre but clear of the toasts
    # (top left) and the control panel (right).
    aim_camera(
        app, client, np.array([x + 0.06, s.plane_y_m, z - 0.04]), np.array([0.3, -1.9, 0.35])
    )
    page.get_by_role("button", name="Pick start", exact=True).click()
    wait_for(lambda: app.picking.kind == "start", 10, "pick mode on the server")
    time.sleep(0.3)  # the click-enable message reaches the browser
    u, v = pixel_of(app, client, page, cell)
    page.mouse.click(u, v)
    wait_for(lambda: app.scene.start.cell_in(app.scene.grid) == cell, 10, f"start = {cell}")
    assert app.wait_idle(10)
    assert app.outcome.plan.start_cell == cell
    assert app.picking.kind is None
    shot(page, "pick_start")


def test_click_on_an_obstacle_is_refused(app, page):
    """Pick goal + a click on an obstacle cell: a notification says why; goal unchanged."""
    client = client_of(app)
    p = app.outcome.plan
    cells = np.argwhere(p.geometry.masks[1])
    cell = tuple(int(v) for v in cells[len(cells) // 2])
    goal_before = p.goal_cell
    x, z = app.scene.grid.centres_of(np.array([cell]))[0]
    aim_camera(
        app,
        client,
        np.array([x - 0.05, app.scene.plane_y_m, z + 0.05]),
        np.array([-0.2, -2.0, 0.1]),
    )
    page.get_by_role("button", name="Pick goal", exact=True).click()
    wait_for(lambda: app.picking.kind == "goal", 10, "pick mode on the server")
    time.sleep(0.3)
    u, v = pixel_of(app, client, page, cell)
    page.mouse.click(u, v)
    page.get_by_text("Goal not set").wait_for(timeout=10_000)
    assert app.scene.obstacles[1].name in app.notifications[-1][1]
    assert app.wait_idle(10)
    assert app.scene.goal.cell_in(app.scene.grid) == goal_before
    shot(page, "obstacle_refused")


def test_camera_orbits_when_not_picking(app, page):
    """A drag on the canvas moves the camera (no scene click callback is registered)."""
    client = client_of(app)
    before = np.asarray(client.camera.position, float).copy()
    box = canvas_box(page)
    x, y = box["x"] + box["width"] * 0.35, box["y"] + box["height"] * 0.6
    page.mouse.move(x, y)
    page.mouse.down()
    for k in range(1, 11):
        page.mouse.move(x + 15 * k, y + 4 * k)
    page.mouse.up()
    wait_for(lambda: not np.allclose(client.camera.position, before, atol=1e-3), 10, "the camera")


def test_two_tabs_stay_in_sync(app, page, open_page):
    """A slider moved in one tab shows in the other tab, with the same result text."""
    first = page
    second = open_page()
    name = app.scene.obstacles[2].name
    slider = gui_row(first, name).get_by_role("slider")
    slider.focus()
    page_value = app.scene.obstacles[2].weight
    first.keyboard.press("End")
    wait_for(lambda: app.scene.obstacles[2].weight == 10.0, 10, "the server value")
    assert page_value != 10.0
    assert app.wait_idle(10)
    number = gui_row(second, name).locator("input[type=text]").first
    wait_for(lambda: number.input_value() == "10", 10, "the second tab's slider")
    expansions = f"{app.outcome.plan.expansions}"
    for page in (first, second):
        page.get_by_role("cell", name=expansions, exact=True).first.wait_for(timeout=10_000)
