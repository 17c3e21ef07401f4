"""Bring your own box: CAD meshes and polygons in scenes, the CAD box, `narrowspace import`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml

from app import cli
from app.errors import SceneError
from app.planning.planner import Planner
from app.scene import builtin_scenes, load_scene, parse_scene, read_scene_document
from app.scene.shapes import MeshShape, PolygonShape

SCENES = Path(__file__).resolve().parent.parent / "scenes"


def _box_stl(path: Path, lo_mm, hi_mm) -> None:
    lo, hi = np.asarray(lo_mm, float), np.asarray(hi_mm, float)
    m = trimesh.creation.box(extents=hi - lo)
    m.apply_translation((lo + hi) / 2)
    m.export(path)


def _meshed_product_box(tmp_path: Path) -> Path:
    """The product box with every wall an STL box in millimetres (faces on the rects)."""
    doc = read_scene_document(builtin_scenes()["product_box"])
    for o in doc["obstacles"]:
        xmin, zmin, xmax, zmax = (1000 * v for v in o.pop("rect"))
        ymin, ymax = (1000 * v for v in o.pop("depth"))
        name = o["name"].replace(" ", "_") + ".stl"
        _box_stl(tmp_path / name, (xmin, ymin, zmin), (xmax, ymax, zmax))
        o["mesh"], o["scale"] = name, 0.001
    path = tmp_path / "meshed.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


@pytest.mark.parametrize("arm", [False, True], ids=["end effector", "with the arm"])
def test_the_product_box_as_millimetre_meshes_plans_exactly_like_its_rectangles(tmp_path, arm):
    """Blocked cells, cost field and path are identical for the box given as walls in
    millimetres whose faces lie on the rectangles (and on cell boundaries)."""
    over = [f"search.arm_constraints={str(arm).lower()}"]
    rect = load_scene(builtin_scenes()["product_box"], over)
    mesh = load_scene(_meshed_product_box(tmp_path), over)
    assert all(isinstance(o.shape, MeshShape) for o in mesh.obstacles)
    planner = Planner()
    a = planner.plan(rect, with_trajectory=arm)
    b = planner.plan(mesh, with_trajectory=arm)
    np.testing.assert_array_equal(a.geometry.masks, b.geometry.masks)
    np.testing.assert_array_equal(a.blocked, b.blocked)
    np.testing.assert_array_equal(a.cost_field, b.cost_field)
    np.testing.assert_array_equal(a.path_cells, b.path_cells)
    assert a.expansions == b.expansions


def test_the_cad_box_is_in_the_scene_list_and_has_shapes_a_rectangle_cannot_express():
    scene = load_scene(builtin_scenes()["cad_box"])
    geom = Planner().geometry(scene)
    lid = next(
        fp for o, fp in zip(scene.obstacles, geom.footprints, strict=True) if o.name == "lid"
    )
    wall = next(
        fp
        for o, fp in zip(scene.obstacles, geom.footprints, strict=True)
        if o.name == "inner front side"
    )
    for fp in (lid, wall):
        assert not any(fp.axis_aligned)
        pts = np.concatenate(fp.pieces)
        # a chamfer / a lean: some vertex is off the bounding box's corners
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
        assert any(np.min(np.linalg.norm(corners - p, axis=1)) > 0.02 for p in pts)


def test_a_polygon_obstacle_plans_and_round_trips(tmp_path):
    doc = read_scene_document(builtin_scenes()["product_box"])
    doc["obstacles"][3] = {
        "name": "slanted lid",
        "polygon": [[0.30, 0.85], [1.05, 0.90], [1.05, 1.00], [0.30, 1.00]],
        "depth": [-0.35, 0.35],
        "weight": 2.0,
    }
    doc["search"]["arm_constraints"] = False
    scene = parse_scene(doc)
    assert isinstance(scene.obstacles[3].shape, PolygonShape)
    p = Planner().plan(scene, with_trajectory=False)
    assert p.geometry.masks[3].any()
    from app.scene import scene_to_dict

    assert parse_scene(scene_to_dict(scene)) == scene


@pytest.mark.parametrize(
    ("change", "key", "words"),
    [
        ({"mesh": "nope.stl"}, "obstacles[0].mesh", "does not exist"),
        ({"mesh": "empty.stl"}, "obstacles[0].mesh", "has no triangles"),
        ({"mesh": "junk.stl"}, "obstacles[0].mesh", "has no triangles"),
        ({"mesh": "notes.txt"}, "obstacles[0].mesh", "cannot be read as a mesh"),
        (
            {"mesh": "far.stl", "scale": 0.001},
            "obstacles[0].mesh",
            "lies entirely outside the plane",
        ),
        ({"mesh": "wall_mm.stl"}, "obstacles[0].scale", "did you mean scale: 0.001?"),
        ({"mesh": "wall_mm.stl", "depth": [0, 1]}, "obstacles[0].depth", "comes from the mesh"),
        (
            {"polygon": [[0.4, 0.2], [0.6, 0.6], [0.6, 0.2], [0.4, 0.6]]},
            "obstacles[0].polygon",
            "intersects itself",
        ),
        ({"polygon": [[0.4, 0.2], [0.5, 0.3], [0.6, 0.4]]}, "obstacles[0].polygon", "degenerate"),
        (
            {"rect": [0.35, 0.19, 0.4, 0.62], "polygon": [[0, 0], [1, 0], [1, 1]]},
            "obstacles[0]",
            "exactly one shape",
        ),
        ({"rect": [0.35, 0.19, 0.4, 0.62], "scale": 2}, "obstacles[0].scale", "only a mesh"),
    ],
)
def test_bad_shapes_are_one_line_naming_the_key(tmp_path, change, key, words):
    (tmp_path / "empty.stl").write_bytes(b"")
    (tmp_path / "junk.stl").write_bytes(b"solid x\nfacet nonsense\n")
    (tmp_path / "notes.txt").write_text("not a mesh")
    _box_stl(tmp_path / "far.stl", (5000, -300, 5000), (5100, 300, 5100))
    _box_stl(tmp_path / "wall_mm.stl", (350, -300, 190), (400, 300, 620))
    doc = read_scene_document(builtin_scenes()["product_box"])
    o = doc["obstacles"][0]
    for k in ("rect", "depth"):
        o.pop(k)
    o.update(change)
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(SceneError) as err:
        load_scene(path)
    msg = str(err.value)
    assert msg.startswith(f"{key}:") and words in msg and "\n" not in msg, msg


def _box_with_mesh_wall(mesh: str) -> dict:
    """The product box's document with its first wall given as ``mesh`` (millimetres)."""
    doc = read_scene_document(builtin_scenes()["product_box"])
    o = doc["obstacles"][0]
    o.pop("rect"), o.pop("depth")
    o.update({"mesh": mesh, "scale": 0.001})
    return doc


def test_a_mesh_beside_the_arms_slab_is_refused_when_planning(tmp_path):
    _box_stl(tmp_path / "beside.stl", (350, 400, 190), (400, 700, 620))
    doc = _box_with_mesh_wall("beside.stl")
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(doc))
    scene = load_scene(path)
    with pytest.raises(SceneError, match=r"^obstacles\[0\]\.mesh: misses the carry arm's slab"):
        Planner().check(scene)


def test_meshes_outside_the_scene_folder_are_refused_where_confined(tmp_path):
    inner = tmp_path / "scene"
    inner.mkdir()
    _box_stl(tmp_path / "outside.stl", (350, -300, 190), (400, 300, 620))
    doc = _box_with_mesh_wall("../outside.stl")
    src = inner / "s.yaml"
    src.write_text(yaml.safe_dump(doc))
    assert load_scene(src)  # from the command line: the user's own file tree
    with pytest.raises(SceneError, match="outside the scene's folder"):
        parse_scene(doc, source=str(src), mesh_roots=[inner])


def test_import_turns_a_multi_part_glb_into_a_scene_that_plans(tmp_path, capsys):
    out = tmp_path / "box.yaml"
    code = cli.main(["import", str(SCENES / "cad_box" / "cad_box.glb"), "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    doc = yaml.safe_load(out.read_text())
    names = {o["name"] for o in doc["obstacles"]}
    assert names == {"outer_front_side", "inner_front_side", "back_side", "lid", "bottom"}
    assert all(o["scale"] == 0.001 and o["weight"] == 1.0 for o in doc["obstacles"])
    assert "millimetres" in capsys.readouterr().out
    scene = load_scene(out)
    p = Planner().plan(scene)
    assert p.trajectory is not None or not scene.search.arm_constraints
    x0 = min(fp.bounds_m[0] for fp in p.geometry.footprints)
    assert scene.start.xz_m[0] < x0  # the start in front of the box


def test_import_of_a_single_mesh_splits_it_into_parts(tmp_path):
    a = trimesh.creation.box(extents=[0.05, 0.6, 0.4])
    a.apply_translation([0.4, 0, 0.4])
    b = trimesh.creation.box(extents=[0.5, 0.6, 0.05])
    b.apply_translation([0.7, 0, 0.9])
    path = tmp_path / "two.stl"
    trimesh.util.concatenate([a, b]).export(path)
    out = tmp_path / "two.yaml"
    assert cli.main(["import", str(path), "--out", str(out), "--scale", "1"]) == 0
    doc = yaml.safe_load(out.read_text())
    assert [o["name"] for o in doc["obstacles"]] == ["part 1", "part 2"]


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["nope.glb"], "no such mesh file"),
        (["--scale", "-1"], "--scale: must be a finite number > 0"),
    ],
)
def test_import_errors_are_one_line_exit_2(tmp_path, capsys, args, words):
    mesh = str(SCENES / "cad_box" / "cad_box.glb")
    argv = [
        "import",
        *(args if args[0] != "--scale" else [mesh, *args]),
        "--out",
        str(tmp_path / "o.yaml"),
    ]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err


def _enclosure_stl(path: Path) -> Path:
    """A 100 x 52 x 25 mm enclosure at its CAD origin, one watertight body."""
    _box_stl(path, (0, 0, 0), (100, 52, 25))
    return path


def _bracket_stl(path: Path) -> Path:
    """An 11 x 19 x 14 mm bracket of 4 bodies at its CAD origin."""
    bodies = []
    for x, y, z in [(0, 0, 0), (0, 15, 0), (7, 0, 10), (7, 15, 10)]:
        b = trimesh.creation.box(extents=[4, 4, 4])
        b.apply_translation([x + 2, y + 2, z + 2])
        bodies.append(b)
    trimesh.util.concatenate(bodies).export(path)
    return path


def _imported(tmp_path: Path, mesh: Path, *flags: str, capsys=None) -> tuple[dict, str]:
    out = tmp_path / f"{mesh.stem}.yaml"
    code = cli.main(["import", str(mesh), "--out", str(out), *flags])
    text = capsys.readouterr().out if capsys is not None else ""
    assert code == 0
    return yaml.safe_load(out.read_text()), text


def test_a_part_at_its_cad_origin_is_placed_where_the_arm_works_and_plans(tmp_path, capsys):
    """The enclosure at the CAD origin (behind the shoulder) is moved in front of the arm,
    with a note saying by how much, and the scene plans with the whole arm checked."""
    doc, out = _imported(tmp_path, _enclosure_stl(tmp_path / "enclosure.stl"), capsys=capsys)
    assert "placed in front of the arm: moved" in out and "mm" in out
    assert "read as millimetres: the parts span 100 mm" in out and "--scale 1" in out
    (o,) = doc["obstacles"]
    assert o["name"] == "enclosure" and o["scale"] == 0.001 and "xyz" in o["pose"]
    scene = load_scene(tmp_path / "enclosure.yaml")
    assert scene.search.arm_constraints
    p = Planner().plan(scene)
    assert p.trajectory is not None and p.path_length_m < 1.5
    shape = scene.obstacles[0].shape
    assert isinstance(shape, MeshShape)
    lo = shape.vertices_m.min(axis=0)
    arm = Planner().robot
    assert lo[0] > arm.shoulder_xz_m[0] + 0.2  # in front of the shoulder


def test_small_millimetre_parts_are_read_as_millimetres_with_a_note(tmp_path, capsys):
    """An 11 x 19 x 14 mm bracket (4 bodies) is under 20 units across but read as metres
    it would be 19 m, ten reaches of the arm: millimetres, and the path stays short."""
    doc, out = _imported(tmp_path, _bracket_stl(tmp_path / "bracket.stl"), capsys=capsys)
    assert "read as millimetres: the parts span 19 mm" in out
    assert len(doc["obstacles"]) == 4 and all(o["scale"] == 0.001 for o in doc["obstacles"])
    p = Planner().plan(load_scene(tmp_path / "bracket.yaml"))
    assert p.path_length_m < 1.0


def test_parts_in_metres_say_so_and_how_to_read_millimetres(tmp_path, capsys):
    _box_stl(tmp_path / "wall.stl", (0.35, -0.3, 0.19), (0.40, 0.3, 0.62))
    doc, out = _imported(tmp_path, tmp_path / "wall.stl", capsys=capsys)
    assert "read as metres: the parts span 600 mm (to read millimetres: --scale 0.001)" in out
    assert "placed" not in out and "pose" not in doc["obstacles"][0]  # already in reach


def test_import_at_puts_the_file_origin_there_after_rpy(tmp_path):
    """--at is in the file's units (mm here) and --rpy in degrees; the scene's pose holds
    them in metres and radians, and the part lands exactly there."""
    mesh = _enclosure_stl(tmp_path / "enclosure.stl")
    doc, _ = _imported(tmp_path, mesh, "--at", "500", "0", "300", "--rpy", "0", "0", "90")
    pose = doc["obstacles"][0]["pose"]
    assert pose["xyz"] == [0.5, 0.0, 0.3]
    np.testing.assert_allclose(pose["rpy"], [0, 0, np.pi / 2])
    shape = load_scene(tmp_path / "enclosure.yaml").obstacles[0].shape
    lo, hi = shape.vertices_m.min(axis=0), shape.vertices_m.max(axis=0)
    # yaw 90 deg turns x (100 mm) onto y and y (52 mm) onto -x
    np.testing.assert_allclose(lo, [0.5 - 0.052, 0.0, 0.3], atol=1e-9)
    np.testing.assert_allclose(hi, [0.5, 0.1, 0.325], atol=1e-9)


def test_import_place_file_keeps_the_cad_frame_and_at_with_front_is_refused(tmp_path, capsys):
    mesh = _enclosure_stl(tmp_path / "enclosure.stl")
    assert cli.main(["import", str(mesh), "--out", str(tmp_path / "a.yaml"),
                     "--at", "0", "0", "0", "--place", "front"]) == 2  # fmt: skip
    assert "--at: gives the placement itself" in capsys.readouterr().err
    code = cli.main(["import", str(mesh), "--out", str(tmp_path / "b.yaml"), "--place", "file"])
    out = capsys.readouterr().out
    assert "placed" not in out
    if code == 0:  # the arm may still find a start and goal around the origin
        assert "pose" not in yaml.safe_load((tmp_path / "b.yaml").read_text())["obstacles"][0]


def test_import_cells_are_square_and_about_2_5_cm(tmp_path):
    doc, _ = _imported(tmp_path, SCENES / "cad_box" / "cad_box.glb")
    (w, h), (nx, nz) = doc["plane"]["size"], doc["grid"]
    assert w / nx == pytest.approx(h / nz, rel=1e-9)
    assert w / nx == pytest.approx(0.025, rel=1e-9)


def test_obj_objects_become_parts_by_name_even_when_they_touch(tmp_path):
    """Two boxes sharing a face, as `o bracket_A` / `o bracket_B`: two parts, by name."""
    a = trimesh.creation.box(extents=[50, 600, 430])
    a.apply_translation([375, 0, 405])
    b = trimesh.creation.box(extents=[50, 600, 430])
    b.apply_translation([425, 0, 405])  # touches a along x = 400
    lines, base = [], 1
    for name, m in (("bracket_A", a), ("bracket_B", b)):
        lines.append(f"o {name}")
        lines += [f"v {x:g} {y:g} {z:g}" for x, y, z in m.vertices]
        lines += [f"f {i + base} {j + base} {k + base}" for i, j, k in m.faces]
        base += len(m.vertices)
    path = tmp_path / "brackets.obj"
    path.write_text("\n".join(lines) + "\n")
    doc, _ = _imported(tmp_path, path)
    assert [o["name"] for o in doc["obstacles"]] == ["bracket_A", "bracket_B"]
    from app.tools.cad_parts import read_parts

    assert [q.name for q in read_parts(path)] == ["bracket_A", "bracket_B"]


@pytest.mark.parametrize("suffix", [".stl", ".obj", ".glb", ".ply"])
def test_non_mesh_bytes_are_not_a_mesh_file_of_that_kind(tmp_path, capsys, suffix):
    """A PNG renamed to a mesh extension is named for what it is, on import and in a
    scene (not "has no triangles")."""
    png = tmp_path / f"photo{suffix}"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 4)
    assert cli.main(["import", str(png), "--out", str(tmp_path / "o.yaml")]) == 2
    err = capsys.readouterr().err
    kind = suffix[1:].upper()
    assert (
        f"is not a{'n' if kind in ('STL', 'OBJ') else ''} {kind} file (it looks like a PNG image)"
        in err
    )
    doc = _box_with_mesh_wall(png.name)
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(SceneError, match=f"is not an? {kind} file"):
        load_scene(tmp_path / "s.yaml")


def test_plan_reads_the_apps_scene_zip_directly(tmp_path, capsys):
    """The zip the browser's Export scene gives (YAML at the top, meshes/ beside it) is a
    scene argument of `plan` as it is, and plans like the YAML it holds."""
    from app.ui.export import scene_zip

    scene = load_scene(_meshed_product_box(tmp_path))
    archive = tmp_path / "box_scene.zip"
    archive.write_bytes(scene_zip(scene, "box_scene"))
    assert cli.main(["plan", str(archive)]) == 0
    zipped = capsys.readouterr().out
    assert cli.main(["plan", str(tmp_path / "meshed.yaml")]) == 0
    plain = capsys.readouterr().out
    line = next(ln for ln in plain.splitlines() if "path cells" in ln)
    assert line.split("   search")[0] in zipped


@pytest.mark.parametrize(
    ("members", "words"),
    [
        ({"a.yaml": "x: 1", "../evil.stl": "solid"}, "is not a plain path inside the zip"),
        ({"meshes/a.stl": "solid"}, "holds one scene YAML at its top, this one none"),
        ({"a.yaml": "x", "b.yaml": "y"}, "this one a.yaml, b.yaml"),
    ],
)
def test_a_bad_scene_zip_is_one_line_exit_2(tmp_path, capsys, members, words):
    import zipfile

    archive = tmp_path / "bad.zip"
    with zipfile.ZipFile(archive, "w") as z:
        for name, text in members.items():
            z.writestr(name, text)
    assert cli.main(["plan", str(archive)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
    assert not (tmp_path.parent / "evil.stl").exists()
