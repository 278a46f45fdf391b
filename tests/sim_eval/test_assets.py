"""sim_eval.assets: object URDFs of pybullet_data → mesh with the URDF's scale."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import pybullet_data  # noqa: F401  (installed by make setup: a missing one must fail)

from graspkit import load_mesh  # noqa: E402
from graspkit.errors import MeshError  # noqa: E402
from sim_eval.assets import load_urdf_object, pybullet_data_path, pybullet_object, urdf_parser  # noqa: E402


def _raw(path: Path) -> np.ndarray:
    return load_mesh(path)[0].numpy()


URDF_TMPL = """<?xml version="1.0"?>
<robot name="t">
  <link name="base">
    <visual><geometry><mesh filename="{vis}" scale="{vscale}"/></geometry></visual>
    <collision><geometry><mesh filename="{col}" {scale_attr}/></geometry></collision>
  </link>
</robot>
"""


@pytest.fixture
def blob_obj() -> Path:
    return pybullet_object("random_urdfs/000/000.obj")


def _write_urdf(tmp_path: Path, col: str, scale_attr: str = "", vis: str | None = None, vscale: str = "1 1 1") -> Path:
    p = tmp_path / "obj.urdf"
    p.write_text(URDF_TMPL.format(col=col, scale_attr=scale_attr, vis=vis or col, vscale=vscale))
    return p


def test_pybullet_object_resolves_inside_the_package():
    p = pybullet_object("objects/mug.obj")
    assert p.is_file()
    assert p.parent.parent == pybullet_data_path()
    with pytest.raises(FileNotFoundError, match="no_such_file.obj"):
        pybullet_object("objects/no_such_file.obj")
    with pytest.raises(ValueError, match="relative"):
        pybullet_object("../secret.txt")


def test_pybullet_object_without_pybullet_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "pybullet_data", None)  # import now raises ImportError
    with pytest.raises(ImportError, match="pip install pybullet"):
        pybullet_object("objects/mug.obj")


def test_random_urdf_scale_is_parsed_and_applied(blob_obj):
    v, f, scale, mesh_path = load_urdf_object(pybullet_object("random_urdfs/000/000.urdf"))
    assert mesh_path.resolve() == blob_obj.resolve()
    assert scale == pytest.approx((0.015, 0.015, 0.015))
    raw = _raw(blob_obj)
    assert v.shape == raw.shape and f.shape[1] == 3 and f.shape[0] > 0
    np.testing.assert_allclose(v.numpy(), raw * 0.015, rtol=1e-5, atol=1e-7)
    # an object a few centimetres across, not a few metres
    assert 0.01 < float(np.ptp(v.numpy(), axis=0).max()) < 0.2


def test_collision_mesh_differs_from_visual_and_which_picks_it():
    urdf = pybullet_object("duck_vhacd.urdf")
    v, _, scale, path = load_urdf_object(urdf)
    assert path.name == "duck_vhacd.obj" and scale == pytest.approx((0.05, 0.05, 0.05))
    np.testing.assert_allclose(v.numpy(), _raw(path) * 0.05, rtol=1e-5, atol=1e-7)
    vv, _, vscale, vpath = load_urdf_object(urdf, which="visual")
    assert vpath.name == "duck.obj" and vscale == pytest.approx((0.05, 0.05, 0.05))
    # the mug's collision mesh is mug_col.obj, the visual one mug.obj; no scale attribute -> 1
    _, _, s_col, p_col = load_urdf_object(pybullet_object("objects/mug.urdf"))
    _, _, s_vis, p_vis = load_urdf_object(pybullet_object("objects/mug.urdf"), which="visual")
    assert (p_col.name, p_vis.name) == ("mug_col.obj", "mug.obj")
    assert s_col == 1.0 and s_vis == 1.0
    with pytest.raises(ValueError, match="which"):
        load_urdf_object(urdf, which="inertial")


def test_teddy_scale():
    v, _, scale, path = load_urdf_object(pybullet_object("teddy_vhacd.urdf"))
    assert path.name == "teddy2_VHACD_CHs.obj" and scale == pytest.approx((0.1, 0.1, 0.1))
    np.testing.assert_allclose(v.numpy(), _raw(path) * 0.1, rtol=1e-5, atol=1e-7)


def test_per_axis_scale_is_applied_per_axis(tmp_path, blob_obj):
    urdf = _write_urdf(tmp_path, str(blob_obj), 'scale="0.01 0.02 0.03"')
    v, _, scale, _ = load_urdf_object(urdf)
    assert scale == pytest.approx((0.01, 0.02, 0.03))
    np.testing.assert_allclose(v.numpy(), _raw(blob_obj) * np.array([0.01, 0.02, 0.03]), rtol=1e-5, atol=1e-7)


def test_single_number_and_missing_scale(tmp_path, blob_obj):
    v, _, scale, _ = load_urdf_object(_write_urdf(tmp_path, str(blob_obj), 'scale="0.5"'))
    assert scale == 0.5
    np.testing.assert_allclose(v.numpy(), _raw(blob_obj) * 0.5, rtol=1e-5, atol=1e-7)
    v, _, scale, _ = load_urdf_object(_write_urdf(tmp_path, str(blob_obj)))
    assert scale == 1.0
    np.testing.assert_allclose(v.numpy(), _raw(blob_obj), rtol=1e-6)


def test_filename_is_relative_to_the_urdf(tmp_path, blob_obj):
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "blob.obj").write_bytes(blob_obj.read_bytes())
    v, _, _, path = load_urdf_object(_write_urdf(tmp_path, "meshes/blob.obj", 'scale="2 2 2"'))
    assert path == tmp_path / "meshes" / "blob.obj"
    np.testing.assert_allclose(v.numpy(), _raw(blob_obj) * 2, rtol=1e-5)


def test_urdf_without_mesh_raises(tmp_path):
    p = tmp_path / "box.urdf"
    p.write_text('<robot name="b"><link name="l"><collision><geometry><box size="1 1 1"/></geometry>'
                 '</collision></link></robot>')
    with pytest.raises(MeshError, match="no <collision> element with a <mesh>"):
        load_urdf_object(p)


def test_bad_urdfs_raise_mesh_error(tmp_path, blob_obj):
    with pytest.raises(MeshError, match="does not exist"):
        load_urdf_object(tmp_path / "missing.urdf")
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot><link>")
    with pytest.raises(MeshError, match="cannot read URDF"):
        load_urdf_object(broken)
    notrobot = tmp_path / "sdf.urdf"
    notrobot.write_text("<sdf/>")
    with pytest.raises(MeshError, match="expected <robot>"):
        load_urdf_object(notrobot)
    with pytest.raises(MeshError, match="not found"):
        load_urdf_object(_write_urdf(tmp_path, "nowhere.obj"))
    with pytest.raises(MeshError, match="scale"):
        load_urdf_object(_write_urdf(tmp_path, str(blob_obj), 'scale="1 2"'))
    with pytest.raises(MeshError, match="scale"):
        load_urdf_object(_write_urdf(tmp_path, str(blob_obj), 'scale="-1 1 1"'))
    with pytest.raises(MeshError, match="no filename"):
        load_urdf_object(_write_urdf(tmp_path, ""))
    garbage = tmp_path / "garbage.obj"
    garbage.write_text("this is not a mesh\n")
    with pytest.raises(MeshError, match="URDF"):
        load_urdf_object(_write_urdf(tmp_path, "garbage.obj"))


def test_external_entities_are_not_resolved(tmp_path):
    from lxml import etree

    secret = tmp_path / "secret.txt"
    secret.write_text("SECRET_TEXT")
    doc = f'<!DOCTYPE r [<!ENTITY x SYSTEM "file://{secret}">]><robot name="r"><n>&x;</n></robot>'
    root = etree.fromstring(doc.encode(), urdf_parser())
    assert b"SECRET_TEXT" not in etree.tostring(root)
    # and a URDF whose mesh filename is an external entity is refused, not followed
    p = tmp_path / "xxe.urdf"
    p.write_text(f'<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file://{secret}">]>'
                 '<robot name="r"><link name="l"><collision><geometry><mesh filename="&x;"/>'
                 '</geometry></collision></link></robot>')
    with pytest.raises(MeshError) as info:
        load_urdf_object(p)
    assert "SECRET_TEXT" not in str(info.value)


def test_an_object_urdf_with_undeclared_drake_tags_loads(tmp_path, blob_obj):
    """What yourdfpy and MuJoCo accept, the object loader accepts too (issue F: URDF tolerance)."""
    import trimesh

    p = tmp_path / "o.urdf"
    p.write_text(f'<?xml version="1.0"?><robot name="o"><link name="b"><collision><geometry>'
                 f'<mesh filename="{blob_obj}" scale="0.5"/></geometry><drake:proximity_properties>'
                 f'<drake:hydroelastic_modulus value="5e7"/></drake:proximity_properties></collision></link></robot>')
    v, f, scale, mesh = load_urdf_object(p)
    ref = trimesh.load(str(blob_obj), force="mesh", process=False)
    assert scale == 0.5 and Path(mesh) == Path(blob_obj)
    np.testing.assert_allclose(v.numpy(), np.asarray(ref.vertices) * 0.5, atol=1e-6)
