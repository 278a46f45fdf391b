"""Where MuJoCo puts the gripper's root link for a trial: the reference that the root-link
frames in grasp files (h5 ``grasps/transforms``, exports) are checked against, read from the
compiled trial scene instead of recomputed with the writers' formula.

A grasp is run with ``record=True``; the last frame of the approach sweep is the hand standing
at the grasp, jaws open, before the close (kinematic: the mount joints set, ``mj_forward``).
Its recorded body poses are MuJoCo's ``xpos``/``xquat`` of the object and of the hand's links."""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def pose_of(p7: np.ndarray) -> np.ndarray:
    """(4, 4) of a recorded pose ``x y z, quaternion w x y z``."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(np.asarray(p7)[[4, 5, 6, 3]]).as_matrix()
    T[:3, 3] = p7[:3]
    return T


def root_link_body(model) -> str:
    """The MuJoCo body of the gripper's root link: the one body the flange carries (the merged
    robot attaches the hand's root link to the flange through the inverse TCP)."""
    flange = model.body("flange").id
    children = [b for b in range(model.nbody) if b != flange and model.body_parentid[b] == flange]
    assert len(children) == 1, [model.body(b).name for b in children]
    return model.body(children[0]).name


def root_link_in_mesh_frame(evaluator, world_grasps: np.ndarray, open_lengths: np.ndarray) -> np.ndarray:
    """(N, 4, 4) the root link body's pose in the object's mesh frame, as MuJoCo has them when the
    hand stands at each grasp (world grasp frames ``(N, 4, 4)`` at ``open_lengths (N,)``) before
    closing."""
    root = root_link_body(evaluator.model)
    out = []
    for r in evaluator.evaluate(np.asarray(world_grasps), np.asarray(open_lengths), record=True):
        t = r.trajectory
        k = int(np.nonzero(t["phase"] == 0)[0][-1])  # the last approach pose: at the grasp, jaws open
        j = list(t["link_names"]).index(root)
        out.append(np.linalg.inv(pose_of(t["object"][k])) @ pose_of(t["links"][k, j]))
    return np.stack(out)


def assert_same_frames(A: np.ndarray, B: np.ndarray, mm: float = 1.0, rad: float = 1e-3) -> None:
    """Every pose of ``A (N, 4, 4)`` within ``mm`` millimetres and ``rad`` radians of ``B``'s."""
    A, B = np.asarray(A, np.float64).reshape(-1, 4, 4), np.asarray(B, np.float64).reshape(-1, 4, 4)
    assert A.shape == B.shape, (A.shape, B.shape)
    dist = np.linalg.norm(A[:, :3, 3] - B[:, :3, 3], axis=1)
    dR = np.einsum("nji,njk->nik", A[:, :3, :3], B[:, :3, :3])
    angle = np.arccos(np.clip((np.trace(dR, axis1=1, axis2=2) - 1) / 2, -1.0, 1.0))
    assert dist.max() <= mm * 1e-3, f"positions differ by up to {dist.max() * 1000:.3f} mm (grasp {int(dist.argmax())})"
    assert angle.max() <= rad, f"orientations differ by up to {angle.max():.2e} rad (grasp {int(angle.argmax())})"
