"""Mesh resolution (relative, ../, absolute, file://, package://, symlinks) and self-contained
copies: everything lands inside the output folder, OBJ materials and textures travel along."""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh
import yourdfpy
from lxml import etree
from PIL import Image

from assembly import AssemblyError, URDFAssemblyManager
from assembly_testlib import MOUNT, files_under, load_checked


def write_box(path: Path, size: float = 0.05) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    trimesh.creation.box(extents=(size, size, size)).export(str(path))
    return path


def write_textured_obj(folder: Path, mtllib_ref: str, texture_ref: str) -> Path:
    """A unit-square OBJ whose material library and texture sit where the refs say."""
    folder.mkdir(parents=True, exist_ok=True)
    obj = folder / "tile.obj"
    obj.write_text(
        f"mtllib {mtllib_ref}\no tile\n"
        "v 0 0 0\nv 0.1 0 0\nv 0.1 0.1 0\nv 0 0.1 0\n"
        "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl tilemat\nf 1/1 2/2 3/3\nf 1/1 3/3 4/4\n"
    )
    mtl = (folder / mtllib_ref).resolve()
    mtl.parent.mkdir(parents=True, exist_ok=True)
    mtl.write_text(f"newmtl tilemat\nKd 1 1 1\nmap_Kd {texture_ref}\n")
    tex = (mtl.parent / texture_ref).resolve()
    tex.parent.mkdir(parents=True, exist_ok=True)
    Image.new("RGB", (4, 4), (200, 30, 30)).save(tex)
    return obj


def robot_with_meshes(path: Path, visual: str, collision: str | None = None) -> Path:
    coll = (f"<collision><geometry><mesh filename='{collision}'/></geometry></collision>"
            if collision else "")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(
        "<robot name='m'><link name='body'>"
        "<inertial><mass value='0.1'/><inertia ixx='1e-4' ixy='0' ixz='0' iyy='1e-4' iyz='0' izz='1e-4'/></inertial>"
        f"<visual><geometry><mesh filename='{visual}'/></geometry></visual>{coll}"
        "</link></robot>"
    )
    return path


def merge(out: Path, urdf: Path, **params) -> Path:
    mgr = URDFAssemblyManager()
    assert mgr.add_component("arm", MOUNT)
    assert mgr.add_component("hand", urdf, **params)
    mgr.merge_urdfs(out / "robot.urdf")
    return out / "robot.urdf"


def mesh_filenames(urdf: Path) -> list[str]:
    return [m.get("filename") for m in etree.parse(str(urdf)).getroot().iter("mesh")]


def test_parent_relative_absolute_and_file_uri_meshes_land_inside(tmp_path):
    inputs, out = tmp_path / "inputs", tmp_path / "out"
    shared = write_box(tmp_path / "shared_meshes" / "box.stl")          # reached via ../../
    absolute = write_box(tmp_path / "elsewhere" / "abs.stl", 0.03)       # absolute path
    uri = write_box(tmp_path / "uri dir" / "by_uri.stl", 0.02)           # file:// with a space
    urdf = inputs / "urdf" / "hand.urdf"
    urdf.parent.mkdir(parents=True)
    urdf.write_text(
        "<robot name='m'>"
        "<link name='a'><visual><geometry><mesh filename='../../shared_meshes/box.stl'/></geometry></visual>"
        f"<collision><geometry><mesh filename='{absolute}'/></geometry></collision></link>"
        f"<link name='b'><visual><geometry><mesh filename='file://{uri.as_posix().replace(' ', '%20')}'/></geometry></visual></link>"
        "<joint name='j' type='fixed'><parent link='a'/><child link='b'/></joint></robot>"
    )
    before = files_under(tmp_path)
    path = merge(out, urdf)
    new = files_under(tmp_path) - before
    assert new and all(out in p.parents for p in new)  # nothing written outside the output dir
    names = mesh_filenames(path)
    assert names == ["meshes/hand/visual/box.stl", "meshes/hand/collision/abs.stl", "meshes/hand/visual/by_uri.stl"]
    load_checked(path)
    mujoco.MjModel.from_xml_path(str(path))


def test_symlinked_mesh_is_copied_as_a_regular_file_inside(tmp_path):
    target = write_box(tmp_path / "real" / "box.stl")
    link_dir = tmp_path / "inputs"
    link_dir.mkdir()
    os.symlink(target, link_dir / "linked.stl")
    out = tmp_path / "out"
    path = merge(out, robot_with_meshes(link_dir / "h.urdf", "linked.stl", "linked.stl"))
    copied = out / "meshes/hand/visual/linked.stl"
    assert copied.is_file() and not copied.is_symlink()
    assert copied.read_bytes() == target.read_bytes()
    load_checked(path)


def test_symlinked_output_subfolder_pointing_outside_is_refused(tmp_path):
    write_box(tmp_path / "inputs" / "box.stl")
    outside = tmp_path / "outside"
    outside.mkdir()
    out = tmp_path / "out"
    out.mkdir()
    os.symlink(outside, out / "meshes")
    mgr = URDFAssemblyManager()
    assert mgr.add_component("hand", robot_with_meshes(tmp_path / "inputs" / "h.urdf", "box.stl"))
    with pytest.raises(AssemblyError, match="outside the output folder"):
        mgr.merge_urdfs(out / "robot.urdf")
    assert list(outside.iterdir()) == []


def test_package_uri_resolution_order(tmp_path, monkeypatch):
    # the same package name in three places: package_dirs wins, then ROS_PACKAGE_PATH, then the
    # folders above the URDF
    for where, size in (("given", 0.01), ("ros", 0.02), ("above", 0.03)):
        write_box(tmp_path / where / "my_pkg" / "meshes" / "part.stl", size)
    urdf = robot_with_meshes(tmp_path / "above" / "my_pkg" / "urdf" / "h.urdf", "package://my_pkg/meshes/part.stl")

    def extent(out: Path) -> float:
        return float(trimesh.load(str(out / "meshes/hand/visual/part.stl")).extents[0])

    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "ros"))
    merge(tmp_path / "o1", urdf, package_dirs=[tmp_path / "given"])
    assert extent(tmp_path / "o1") == pytest.approx(0.01)
    merge(tmp_path / "o2", urdf, package_dirs={"my_pkg": tmp_path / "given" / "my_pkg"})
    assert extent(tmp_path / "o2") == pytest.approx(0.01)
    merge(tmp_path / "o3", urdf)
    assert extent(tmp_path / "o3") == pytest.approx(0.02)
    monkeypatch.delenv("ROS_PACKAGE_PATH")
    merge(tmp_path / "o4", urdf)
    assert extent(tmp_path / "o4") == pytest.approx(0.03)


def test_unresolvable_package_uri_is_an_error(tmp_path):
    mgr = URDFAssemblyManager()
    assert mgr.add_component("hand", robot_with_meshes(tmp_path / "h.urdf", "package://nope/m.stl"))
    with pytest.raises(AssemblyError, match="package://nope/m.stl"):
        mgr.merge_urdfs(tmp_path / "out" / "robot.urdf")


def test_missing_visuals_drop_leaves_out_what_is_not_found_and_keeps_the_collision(tmp_path, caplog):
    """A simulation needs no visual: with ``missing_visuals = "drop"`` a <visual> whose mesh is not
    found is left out and a missing texture leaves its material's colour, each with a warning
    naming the link and the file; the collision mesh is copied as ever.  The default refuses
    (above), and so does a value other than "error" or "drop"."""
    urdf = robot_with_meshes(tmp_path / "h.urdf", "package://nope/m.stl", collision="box.stl")
    write_box(tmp_path / "box.stl")
    text = urdf.read_text().replace(
        "</link>", "<visual><geometry><box size='0.1 0.1 0.1'/></geometry><material name='skin'>"
        "<color rgba='1 0 0 1'/><texture filename='gone.png'/></material></visual></link>")
    urdf.write_text(text)
    mgr = URDFAssemblyManager()
    mgr.missing_visuals = "drop"
    assert mgr.add_component("hand", urdf)
    out = tmp_path / "out" / "robot.urdf"
    with caplog.at_level("WARNING", logger="assembly.manager"):
        mgr.merge_urdfs(out)
    body = etree.parse(str(out)).getroot().find("link[@name='body']")
    visuals = body.findall("visual")
    assert len(visuals) == 1 and visuals[0].find("geometry/box") is not None  # the mesh visual is gone
    assert visuals[0].find("material/texture") is None and visuals[0].find("material/color").get("rgba") == "1 0 0 1"
    (col,) = body.findall("collision/geometry/mesh")
    assert (out.parent / col.get("filename")).is_file()
    said = caplog.text
    assert "link 'body': visual mesh 'package://nope/m.stl' not found" in said and "texture 'gone.png' not found" in said
    mgr.missing_visuals = "skip"
    with pytest.raises(AssemblyError, match="missing_visuals must be 'error' or 'drop'"):
        mgr.merge_urdfs(tmp_path / "out2" / "robot.urdf")


def test_obj_material_and_texture_travel_and_unsafe_refs_are_rewritten(tmp_path):
    # mtllib points up and out of the mesh folder; the texture lives in a sub-folder of the mtl's
    src = tmp_path / "assets" / "objs"
    obj = write_textured_obj(src, "../mats/tile.mtl", "tex/tile.png")
    out = tmp_path / "out"
    path = merge(out, robot_with_meshes(tmp_path / "assets" / "h.urdf", "objs/tile.obj"))
    folder = out / "meshes/hand/visual"
    copied_obj = (folder / "tile.obj").read_text()
    assert "mtllib tile.mtl" in copied_obj  # '../' reference flattened next to the mesh
    assert (folder / "tile.mtl").read_text().count("map_Kd tex/tile.png") == 1
    assert (folder / "tex" / "tile.png").is_file()
    assert all(out in p.parents for p in files_under(out))
    # trimesh, through yourdfpy, finds the material and its texture
    robot = load_checked(path)
    geom = next(iter(robot.scene.geometry.values()))
    assert geom.visual.kind == "texture" and geom.visual.material.image is not None
    assert obj.read_text().startswith("mtllib ../mats/tile.mtl")  # the source is untouched


def test_same_file_in_two_components_gets_distinct_stems(tmp_path):
    write_box(tmp_path / "inputs" / "finger.stl")
    urdf = robot_with_meshes(tmp_path / "inputs" / "h.urdf", "finger.stl", "finger.stl")
    mgr = URDFAssemblyManager()
    assert mgr.add_component("left_hand", urdf)
    assert mgr.add_component("right_hand", urdf)
    mgr.merge_urdfs(tmp_path / "out" / "robot.urdf")
    names = mesh_filenames(tmp_path / "out" / "robot.urdf")
    stems = [Path(n).stem for n in names]
    assert len(set(stems)) == 4  # MuJoCo's importer names mesh assets by stem
    assert names[0] == "meshes/left_hand/visual/finger.stl"
    assert all(n.startswith(("meshes/left_hand/", "meshes/right_hand/")) for n in names)


def test_geometry_count_check_detects_a_missing_mesh(tmp_path):
    write_box(tmp_path / "inputs" / "box.stl")
    path = merge(tmp_path / "out", robot_with_meshes(tmp_path / "inputs" / "h.urdf", "box.stl"))
    load_checked(path)
    (tmp_path / "out" / "meshes/hand/visual/box.stl").unlink()
    with pytest.raises(AssertionError, match="missing"):  # yourdfpy itself only logs it
        load_checked(path)


def test_mesh_scale_is_kept(tmp_path):
    write_box(tmp_path / "inputs" / "box.stl")
    urdf = tmp_path / "inputs" / "h.urdf"
    urdf.write_text("<robot name='m'><link name='body'><visual><geometry>"
                    "<mesh filename='box.stl' scale='0.001 0.001 0.001'/></geometry></visual></link></robot>")
    path = merge(tmp_path / "out", urdf)
    mesh = next(etree.parse(str(path)).getroot().iter("mesh"))
    assert mesh.get("scale") == "0.001 0.001 0.001"
    robot = load_checked(path)
    np.testing.assert_allclose(robot.scene.extents, [5e-5] * 3, rtol=1e-6)


@pytest.mark.parametrize("ext", [".ply", ".glb"])
def test_meshes_mujoco_cannot_read_become_stl_copies_for_a_simulation(tmp_path, ext):
    # mani-skill's Koch ships .glb collision pieces, its SO-100 .ply: MuJoCo reads STL, OBJ and MSH only
    src = tmp_path / "in" / f"piece{ext}"
    src.parent.mkdir(parents=True)
    trimesh.creation.box(extents=(0.04, 0.02, 0.01)).export(str(src))
    urdf = robot_with_meshes(tmp_path / "in" / "hand.urdf", f"piece{ext}", f"piece{ext}")
    as_is = merge(tmp_path / "plain", urdf)
    assert {Path(n).suffix for n in mesh_filenames(as_is)} == {ext}  # a plain assembly keeps the file
    mgr = URDFAssemblyManager()
    mgr.mujoco_meshes = True
    assert mgr.add_component("arm", MOUNT) and mgr.add_component("hand", urdf)
    out = tmp_path / "sim" / "robot.urdf"
    mgr.merge_urdfs(out)
    names = mesh_filenames(out)
    assert names and all(n.endswith(".stl") for n in names)
    conv = trimesh.load(str(out.parent / names[-1]), force="mesh")
    np.testing.assert_allclose(conv.extents, [0.04, 0.02, 0.01], atol=1e-6)  # the same geometry
    assert conv.volume == pytest.approx(0.04 * 0.02 * 0.01, rel=1e-6)
    model = mujoco.MjModel.from_xml_path(str(out))
    assert model.nmesh >= 1


def test_a_package_uri_without_a_package_name_resolves_beside_the_urdf(tmp_path):
    # phosphobot's Koch: filename="package:///static_side.stl"
    from assembly.meshes import resolve_mesh_path

    mesh = write_box(tmp_path / "koch" / "static_side.stl")
    assert resolve_mesh_path("package:///static_side.stl", tmp_path / "koch") == mesh.absolute()
    assert resolve_mesh_path("package:///static_side.stl", tmp_path / "koch" / "urdf") == mesh.absolute()
    assert resolve_mesh_path("package:///missing.stl", tmp_path / "koch") is None
