"""One-moving-jaw grippers (issue K, section 1): a fixed jaw and one jaw driven toward it, sliding
(prismatic) or rotating (revolute, as on the low-cost arms' grippers), go through
``gripper init`` -> ``gripper check`` -> ``evaluate`` to a confirmed grasp.  The URDFs are written
here from their dimensions, so the pad middle's path is known independently of the code: for
the sliding jaw the fixed pad's face is at x = 40 mm and the moving pad's at 40 mm - opening."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from graspkit.gripper import load_gripper
from graspkit_cli.main import main

ROOT = Path(__file__).resolve().parents[2]

from zoo import HINGE, LONG_HINGE, SLIDE  # the URDFs, written from their dimensions


def _described(tmp_path, text: str):
    urdf = tmp_path / "jaw.urdf"
    urdf.write_text(text)
    out = tmp_path / "g"
    assert main(["gripper", "init", str(urdf), "--out", str(out), "-q"]) == 0
    return load_gripper(out / "gripper.yaml")


def _evaluate(tmp_path, g, objects) -> dict:
    out = tmp_path / "ev"
    main(["evaluate", *map(str, objects), "--gripper", str(g.source), "--top-k", "5", "--out", str(out), "-q"])
    return {o.stem: json.loads((out / "objects" / o.stem / "results.json").read_text()) for o in objects}


def test_a_sliding_jaw_against_a_fixed_one_is_measured_checked_and_confirms_grasps(tmp_path):
    g = _described(tmp_path, SLIDE)
    assert g.drive_joints == ("slide",) and g.opening_range == pytest.approx((0.0, 0.07), abs=1e-6)
    x = g.tcp[:3, 0] * np.sign(g.tcp[0, 0])  # the closing axis, pointing to the fixed jaw (+x in the palm)
    for w in (0.07, 0.05, 0.02):  # the pad middle slides with the moving jaw: x = 40 mm - w / 2
        T = g.tcp_at(w)
        assert T[:3, 3] @ x == pytest.approx(0.04 - w / 2, abs=1e-3), w
        assert T[2, 3] == pytest.approx(g.tcp_at(0.07)[2, 3], abs=1e-6)  # not along the approach
    assert main(["gripper", "check", str(g.source), "-q"]) == 0  # its self-test holds the box
    res = _evaluate(tmp_path, g, [ROOT / "data" / "objects" / "box.obj", ROOT / "data" / "objects" / "bottle.obj"])
    for name, rec in res.items():
        outcomes = [t["outcome"] for t in rec["trials"]]
        assert outcomes and outcomes[0] == "success", (name, outcomes)
        assert "collision_at_start" not in outcomes  # each jaw starts margin / 2 clear of its contact


def test_a_rotating_jaw_against_a_fixed_one_is_measured_checked_and_confirms_a_grasp(tmp_path):
    g = _described(tmp_path, HINGE)
    assert g.drive_joints == ("hinge",) and g.actuation.force == pytest.approx(2.0)  # N m: the URDF effort
    assert main(["gripper", "check", str(g.source), "-q"]) == 0
    res = _evaluate(tmp_path, g, [ROOT / "data" / "objects" / "l_bracket.obj"])
    outcomes = [t["outcome"] for t in res["l_bracket"]["trials"]]
    assert outcomes and outcomes[0] == "success", outcomes


def test_pad_face_angles_are_measured_from_the_faces_that_face_each_other():
    """Two 1 x 2 x 6 cm jaw faces, one turned by 10 deg about the approach-normal axis: 10 deg
    apart (to 0.1 deg); parallel ones: 0; a line of points has no plane (NaN)."""
    from scipy.spatial.transform import Rotation

    from sim_eval.grippers.init import pad_face_angles

    g = np.stack(np.meshgrid(np.linspace(-0.005, 0.005, 3), np.linspace(-0.01, 0.01, 5), np.linspace(0, 0.06, 13)), -1)
    jaw = g.reshape(-1, 3)
    left = jaw - [0.03, 0, 0]
    x = np.array([1.0, 0.0, 0.0])
    for deg in (0.0, 10.0):
        right = Rotation.from_euler("y", deg, degrees=True).apply(jaw) + [0.03, 0, 0]
        got = np.degrees(pad_face_angles([{"l": left, "r": right}], "l", "r", x))[0]
        assert got == pytest.approx(deg, abs=0.1)
    line = np.column_stack([np.zeros(5), np.zeros(5), np.linspace(0, 0.05, 5)])
    assert np.isnan(pad_face_angles([{"l": left, "r": line + [0.03, 0, 0]}], "l", "r", x)[0])


def test_init_says_where_a_rotating_jaw_makes_an_antipodal_pair(tmp_path):
    g = _described(tmp_path, HINGE)
    header = Path(g.source).read_text()
    assert "the pads' faces are not parallel everywhere" in header and "where the jaws make an antipodal pair" in header
    (tmp_path / "s").mkdir()
    slide = _described(tmp_path / "s", SLIDE)
    assert "the pads' faces stay parallel (within 0.0 deg)" in Path(slide.source).read_text()


def test_a_long_rotating_jaw_is_measured_at_its_tips_where_its_v_holds_an_object(tmp_path):
    """LONG_HINGE's 70 mm jaw turns about a hinge 60 mm below its face, so its whole face closes at
    much the same rate and the faces open as a V.  The opening and the pad middle are measured
    where such jaws hold an object, the last 15 mm of the faces toward the tips; not at the
    smallest gap, which lies at the V's narrow end.  Reference, from the URDF's dimensions (palm
    frame): the moving face's point h along the jaw at hinge angle q is at
    x = -25 + 5 cos q + h sin q (mm), the fixed face at x = 25 mm, the faces' tips at z = 110 mm."""
    g = _described(tmp_path, LONG_HINGE)
    assert "open as a V and hold an object near their tips" in Path(g.source).read_text()

    def x_moving(h, q):
        return -0.025 + 0.005 * np.cos(q) + h * np.sin(q)

    # closed (q = 0.25, closing past parallel): narrowest at the very tip, h = 130 mm
    assert g.table_opening[0] == pytest.approx(0.025 - x_moving(0.13, 0.25), abs=5e-4)
    # open (q = -0.35): narrowest at the band's lower edge, h = 115..118 mm (the faces cut
    # through 3 mm triangles); at the face's foot (h = 60 mm) the gap is 65.9 mm, not this
    widest = float(g.table_opening[-1])
    assert 0.025 - x_moving(0.115, -0.35) - 5e-4 <= widest <= 0.025 - x_moving(0.118, -0.35) + 5e-4
    assert widest > 0.025 - x_moving(0.06, -0.35) + 0.015
    # the pad middle stays in the tip band (z 95..110 mm) at every row
    assert np.all((g.table_tcp[:, 2] > 0.095 - 1e-3) & (g.table_tcp[:, 2] < 0.110 + 1e-3)), g.table_tcp[:, 2]
    assert main(["gripper", "check", str(g.source), "-q"]) == 0
    res = _evaluate(tmp_path, g, [ROOT / "data" / "objects" / "box.obj"])
    outcomes = [t["outcome"] for t in res["box"]["trials"]]
    assert outcomes and outcomes[0] == "success", outcomes
