"""Signature: an unchanged assembly is reused; any changed input rebuilds it."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import trimesh

from assembly import URDFAssemblyManager, matrix_from_xyz_rpy, signature_path
from assembly_testlib import MOUNT


def make_assembly(tmp_path: Path) -> tuple[URDFAssemblyManager, Path, Path]:
    mesh = tmp_path / "inputs" / "palm.stl"
    mesh.parent.mkdir()
    trimesh.creation.box(extents=(0.05, 0.05, 0.02)).export(str(mesh))
    urdf = tmp_path / "inputs" / "hand.urdf"
    urdf.write_text("<robot name='h'><link name='palm'><visual><geometry><mesh filename='palm.stl'/>"
                    "</geometry></visual></link></robot>")
    mgr = URDFAssemblyManager()
    assert mgr.add_component("arm", MOUNT)
    assert mgr.add_component("hand", urdf)
    return mgr, mesh, tmp_path / "out" / "robot.urdf"


def built(out: Path, caplog) -> bool:
    """True if the last merge wrote the output (not reused)."""
    return any("wrote" in r.getMessage() for r in caplog.records)


def test_unchanged_is_reused_and_changes_rebuild(tmp_path, caplog):
    mgr, mesh, out = make_assembly(tmp_path)
    caplog.set_level(logging.INFO, logger="assembly")
    mgr.merge_urdfs(out)
    assert built(out, caplog)
    record = json.loads(signature_path(out).read_text())
    assert record["files"] == ["meshes/hand/visual/palm.stl"]
    stat = out.stat()

    caplog.clear()
    root = mgr.merge_urdfs(out)
    assert not built(out, caplog) and any("up to date" in r.getMessage() for r in caplog.records)
    assert out.stat().st_mtime_ns == stat.st_mtime_ns and out.stat().st_ino == stat.st_ino
    assert root.find("link[@name='palm']") is not None  # the reused file is returned

    # a touched mesh rebuilds, and the new bytes are what lands in the output
    trimesh.creation.box(extents=(0.06, 0.05, 0.02)).export(str(mesh))
    caplog.clear()
    mgr.merge_urdfs(out)
    assert built(out, caplog)
    assert (out.parent / "meshes/hand/visual/palm.stl").read_bytes() == mesh.read_bytes()

    # a changed transform rebuilds
    caplog.clear()
    assert mgr.add_component("hand", mgr.get_component("hand").urdf_path, matrix_from_xyz_rpy([0, 0, 0.1]))
    mgr.merge_urdfs(out)
    assert built(out, caplog)

    # prefixes and case are part of the signature
    caplog.clear()
    mgr.component_prefix = {"hand": "h_"}
    mgr.merge_urdfs(out)
    assert built(out, caplog) and "h_palm" in out.read_text()
    caplog.clear()
    mgr.name_case = {"joint": "lower", "link": "lower"}
    mgr.merge_urdfs(out)
    assert built(out, caplog) and "mount_x_joint" in out.read_text()


def test_output_name_edits_and_missing_files_rebuild(tmp_path, caplog):
    mgr, _, out = make_assembly(tmp_path)
    caplog.set_level(logging.INFO, logger="assembly")
    mgr.merge_urdfs(out)
    first = signature_path(out).read_text()

    caplog.clear()
    other = out.with_name("other.urdf")
    mgr.merge_urdfs(other)
    assert built(other, caplog)
    assert json.loads(signature_path(other).read_text())["signature"] != json.loads(first)["signature"]

    out.write_text(out.read_text().replace("assembly_robot", "edited"))  # hand-edited output
    caplog.clear()
    mgr.merge_urdfs(out)
    assert built(out, caplog) and "edited" not in out.read_text()

    (out.parent / "meshes/hand/visual/palm.stl").unlink()  # a copied mesh went missing
    caplog.clear()
    mgr.merge_urdfs(out)
    assert built(out, caplog) and (out.parent / "meshes/hand/visual/palm.stl").is_file()

    caplog.clear()
    mgr.merge_urdfs(out, use_signature_check=False)
    assert built(out, caplog)

    signature_path(out).write_text("{not json")
    caplog.clear()
    mgr.merge_urdfs(out)
    assert built(out, caplog)


def test_changed_urdf_file_rebuilds(tmp_path, caplog):
    mgr, _, out = make_assembly(tmp_path)
    caplog.set_level(logging.INFO, logger="assembly")
    mgr.merge_urdfs(out)
    urdf = mgr.get_component("hand").urdf_path
    urdf.write_text(urdf.read_text().replace("name='h'", "name='h2'"))
    caplog.clear()
    mgr.merge_urdfs(out)
    assert built(out, caplog)
    np.testing.assert_equal(mgr.get_component("hand").transform, np.eye(4))
