"""The object's mass properties (sim_eval.physics.scene.hull_mass_properties and the compiled MuJoCo
body) against boxes whose mass, centre of mass and inertia are written out by hand."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from graspkit import load_mesh
from sim_eval import GraspEvaluator, GraspTrialCfg
from sim_eval.physics.scene import hull_mass_properties

REL = 1e-9
BOX_OBJ = Path(__file__).resolve().parents[2] / "data" / "objects" / "box.obj"


def box_hull(size, centre=(0.0, 0.0, 0.0), R=np.eye(3)):
    """A box's 8 vertices and 12 faces (outward winding), rotated by ``R`` about its centre."""
    b = trimesh.creation.box(size)
    return np.asarray(b.vertices) @ np.asarray(R).T + np.asarray(centre), np.asarray(b.faces, np.int64)


def box_inertia(mass, size, R=np.eye(3)):
    """Inertia (3, 3) of a solid box about its centre: m/12 (b²+c², a²+c², a²+b²), rotated."""
    a, b, c = size
    local = mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    return R @ local @ R.T


def shifted(I, mass, d):
    """Parallel-axis theorem: the inertia about a point ``-d`` from the centre of mass."""
    d = np.asarray(d, float)
    return I + mass * (d @ d * np.eye(3) - np.outer(d, d))


def full_inertia(principal, quat_wxyz):
    R = Rotation.from_quat([quat_wxyz[1], quat_wxyz[2], quat_wxyz[3], quat_wxyz[0]]).as_matrix()
    return R @ np.diag(principal) @ R.T


def assert_rel(actual, expected, rel=REL):
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    scale = max(np.abs(expected).max(), 1e-300)
    assert np.abs(actual - expected).max() <= rel * scale, (actual, expected)


def test_one_known_box():
    size, centre, rho = (0.04, 0.06, 0.1), (0.01, -0.02, 0.05), 500.0
    mass, com, principal, quat = hull_mass_properties([box_hull(size, centre)], rho, None)
    m = rho * 0.04 * 0.06 * 0.1
    assert mass == pytest.approx(m, rel=REL)
    assert_rel(com, centre)
    assert_rel(sorted(principal), sorted(np.diag(box_inertia(m, size))))
    assert_rel(full_inertia(principal, quat), box_inertia(m, size))
    assert np.linalg.norm(quat) == pytest.approx(1.0, abs=1e-12)


def test_rotated_box_has_a_rotated_principal_frame():
    R = Rotation.from_euler("xyz", [0.3, -0.7, 1.1]).as_matrix()
    size = (0.02, 0.05, 0.09)
    mass, com, principal, quat = hull_mass_properties([box_hull(size, (0.1, 0.2, 0.3), R)], 1000.0, None)
    m = 1000.0 * 0.02 * 0.05 * 0.09
    assert mass == pytest.approx(m, rel=REL)
    assert_rel(com, (0.1, 0.2, 0.3))
    assert_rel(full_inertia(principal, quat), box_inertia(m, size, R))


def _two_boxes():
    s1, c1 = (0.04, 0.04, 0.02), np.array([0.0, 0.0, 0.01])
    s2, c2 = (0.01, 0.03, 0.08), np.array([0.05, 0.01, 0.06])
    return (s1, c1), (s2, c2)


def _two_boxes_by_hand(rho):
    (s1, c1), (s2, c2) = _two_boxes()
    m1, m2 = rho * np.prod(s1), rho * np.prod(s2)
    com = (m1 * c1 + m2 * c2) / (m1 + m2)
    inertia = shifted(box_inertia(m1, s1), m1, c1 - com) + shifted(box_inertia(m2, s2), m2, c2 - com)
    return m1 + m2, com, inertia


def test_union_of_two_disjoint_boxes():
    (s1, c1), (s2, c2) = _two_boxes()
    hulls = [box_hull(s1, c1), box_hull(s2, c2)]
    mass, com, principal, quat = hull_mass_properties(hulls, 400.0, None)
    m, c, inertia = _two_boxes_by_hand(400.0)
    assert mass == pytest.approx(m, rel=REL)
    assert_rel(com, c)
    assert_rel(full_inertia(principal, quat), inertia)
    # trimesh's mass properties of the same solid as one mesh agree
    both = trimesh.util.concatenate([trimesh.Trimesh(*h, process=False) for h in hulls])
    both.density = 400.0
    assert mass == pytest.approx(both.mass, rel=REL)
    assert_rel(com, both.center_mass)
    assert_rel(full_inertia(principal, quat), both.moment_inertia)


def test_mass_override_and_inward_winding():
    (s1, c1), (s2, c2) = _two_boxes()
    v2, f2 = box_hull(s2, c2)
    hulls = [box_hull(s1, c1), (v2, f2[:, ::-1].copy())]  # the second hull wound inward
    mass, com, principal, quat = hull_mass_properties(hulls, 400.0, 2.5)
    m, c, inertia = _two_boxes_by_hand(400.0)
    assert mass == pytest.approx(2.5, rel=REL)
    assert_rel(com, c)
    assert_rel(full_inertia(principal, quat), inertia * 2.5 / m)


def load_mesh_of(hulls):
    """One triangle mesh (float32/int64 like load_mesh) made of the hulls."""
    mesh = trimesh.util.concatenate([trimesh.Trimesh(*h, process=False) for h in hulls])
    return np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.int64)


def test_compiled_object_body_has_the_hand_computed_properties():
    """What MuJoCo simulates: the object body's mass, centre of mass (body frame) and inertia."""
    import mujoco

    (s1, c1), (s2, c2) = _two_boxes()
    hulls = [box_hull(s1, c1), box_hull(s2, c2)]
    v, f = load_mesh_of(hulls)
    ev = GraspEvaluator(v, f, gripper="parallel_jaw", hulls=hulls, trial_cfg=GraspTrialCfg(object_density=700.0))
    m, c, inertia = _two_boxes_by_hand(700.0)
    b = ev.index.object_body
    model = ev.model
    assert model.body_mass[b] == pytest.approx(m, rel=REL)
    assert ev.index.object_mass == pytest.approx(m, rel=REL)
    assert_rel(model.body_ipos[b] + ev.body_in_mesh, c)  # the body frame sits at the mesh's middle
    assert_rel(full_inertia(model.body_inertia[b], model.body_iquat[b]), inertia, rel=1e-7)
    # a given mass replaces the density
    heavy = GraspEvaluator(v, f, gripper="parallel_jaw", hulls=hulls, trial_cfg=GraspTrialCfg(object_mass=3.0))
    assert heavy.model.body_mass[heavy.index.object_body] == pytest.approx(3.0, rel=REL)
    assert_rel(full_inertia(heavy.model.body_inertia[b], heavy.model.body_iquat[b]), inertia * 3.0 / m, rel=1e-7)
    # and the hull geoms add nothing of their own
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    assert model.body_subtreemass[b] == pytest.approx(m, rel=REL)


def test_project_box_mass_from_density():
    """data/objects/box.obj is 5 x 8 x 12 cm: at 400 kg/m³ the object weighs 0.192 kg."""
    v, f = load_mesh(BOX_OBJ)
    ev = GraspEvaluator(v, f, gripper="parallel_jaw")
    assert ev.index.object_mass == pytest.approx(400.0 * 0.05 * 0.08 * 0.12, rel=1e-4)
