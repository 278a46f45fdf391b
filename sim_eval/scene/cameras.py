"""Cameras around a table-top scene, rendered headless with MuJoCo.

* :class:`CameraCfg`: image size, field of view and the ranges camera poses are drawn from.
* :func:`intrinsics`: the pinhole matrix ``K`` of such a camera (pixel centres at integer
  coordinates: the centre of the top-left pixel is ``(0, 0)``).
* :func:`camera_poses`: random camera-to-world poses on a sphere cap around the table centre,
  in the OpenCV convention (x right, y down, z forward along the optical axis).
* :func:`render_views`: depth (metres along the optical axis), per-pixel object index and an
  RGB image of the table and the given meshes, one dict per camera.

All poses are 4x4 numpy arrays.  A MuJoCo camera looks along its local -z with +y up; the
OpenCV camera of the same pose has ``R_opencv = R_mujoco @ diag(1, -1, -1)``.
"""
from __future__ import annotations

import colorsys
import logging
import math

import numpy as np

from graspkit.config import check_int, check_positive, configclass
from graspkit.errors import ConfigError, InputError

__all__ = ["CameraCfg", "intrinsics", "camera_poses", "look_at", "render_views", "OPENCV_TO_MUJOCO"]

log = logging.getLogger(__name__)

#: Right-multiplying an OpenCV camera rotation by this gives the MuJoCo camera rotation (and back).
OPENCV_TO_MUJOCO = np.diag([1.0, -1.0, -1.0])

# Clip planes of the rendered cameras (m).  The near plane is kept well in front of any camera
# (objects closer than this are clipped); the far plane is put behind the whole scene per call.
_NEAR = 0.01
_FAR_MARGIN = 1.0
# Colours of the table and the background of the RGB image.
_TABLE_RGBA = (0.55, 0.42, 0.3, 1.0)


@configclass
class CameraCfg:
    """A pinhole camera and the ranges its poses around the table are drawn from."""

    width: int = 640
    """Image width in pixels."""
    height: int = 480
    """Image height in pixels."""
    fovy_deg: float = 50.0
    """Vertical field of view (degrees); the horizontal one follows from the aspect ratio
    (square pixels)."""
    distance: tuple = (0.6, 1.0)
    """(lo, hi) m from the camera to its look-at point, drawn uniformly."""
    elevation_deg: tuple = (35.0, 70.0)
    """(lo, hi) degrees of the viewing direction above the table plane, drawn uniformly
    (90: straight down)."""
    look_jitter: float = 0.05
    """m: the look-at point is drawn uniformly within +-this in x and y around the table centre."""

    def __post_init__(self):
        check_int(self, "width", "height", minimum=1)
        check_positive(self, "fovy_deg")
        check_positive(self, "look_jitter", allow_zero=True)
        if self.fovy_deg >= 180.0:
            raise ConfigError(f"CameraCfg.fovy_deg must be in (0, 180) degrees, got {self.fovy_deg!r}")
        self.distance = _check_range(self, "distance", lo_min=0.0, lo_open=True)
        self.elevation_deg = _check_range(self, "elevation_deg", lo_min=0.0, lo_open=True, hi_max=90.0)


def _check_range(cfg, name: str, lo_min: float, lo_open: bool, hi_max: float | None = None) -> tuple:
    value = getattr(cfg, name)
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ConfigError(f"CameraCfg.{name} must be a (lo, hi) pair of numbers, got {value!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ConfigError(f"CameraCfg.{name} must be finite, got {value!r}")
    if lo > hi:
        raise ConfigError(f"CameraCfg.{name} must be (lo, hi) with lo <= hi, got {value!r}")
    if lo < lo_min or (lo_open and lo == lo_min):
        bound = f"> {lo_min:g}" if lo_open else f">= {lo_min:g}"
        raise ConfigError(f"CameraCfg.{name} values must be {bound}, got {value!r}")
    if hi_max is not None and hi > hi_max:
        raise ConfigError(f"CameraCfg.{name} values must be <= {hi_max:g}, got {value!r}")
    return (lo, hi)


def intrinsics(cfg: CameraCfg) -> np.ndarray:
    """(3, 3) float64 pinhole matrix of ``cfg``'s camera.

    ``fx = fy = (height / 2) / tan(fovy / 2)``, ``cx = (width - 1) / 2``, ``cy = (height - 1) / 2``:
    pixel ``(u, v)`` (column, row) has its centre at integer coordinates, row 0 at the top.
    """
    f = (cfg.height / 2.0) / math.tan(math.radians(cfg.fovy_deg) / 2.0)
    return np.array([[f, 0.0, (cfg.width - 1) / 2.0],
                     [0.0, f, (cfg.height - 1) / 2.0],
                     [0.0, 0.0, 1.0]])


def look_at(eye: np.ndarray, target: np.ndarray, right: np.ndarray | None = None) -> np.ndarray:
    """(4, 4) OpenCV camera-to-world pose at ``eye`` looking at ``target`` with world +z up.

    ``right`` (world, horizontal) may be given for a camera looking straight down, where "up"
    does not fix it; otherwise it is ``forward x z``.
    """
    eye = np.asarray(eye, np.float64)
    z = np.asarray(target, np.float64) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0]) if right is None else np.asarray(right, np.float64)
    x = x - z * (x @ z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)  # down on screen
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def camera_poses(n: int, cfg: CameraCfg, rng: np.random.Generator, table_top_z: float = 0.0) -> np.ndarray:
    """(n, 4, 4) float64 random OpenCV camera-to-world poses looking at the table.

    Each camera: azimuth uniform in [0, 2 pi), elevation and distance uniform in
    ``cfg.elevation_deg`` / ``cfg.distance``, looking at ``(jx, jy, table_top_z)`` with ``jx, jy``
    uniform in ``+-cfg.look_jitter``.  Camera "up" is world +z: the image x axis is horizontal
    and image rows run downward (world -z-ward) on screen; a camera looking straight down keeps
    its azimuth's horizontal direction as x.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise InputError(f"camera_poses: n must be an integer >= 0, got {n!r}")
    if not math.isfinite(float(table_top_z)):
        raise InputError(f"camera_poses: table_top_z must be finite, got {table_top_z!r}")
    n = int(n)
    az = rng.uniform(0.0, 2.0 * math.pi, n)
    el = np.radians(rng.uniform(*cfg.elevation_deg, n))
    dist = rng.uniform(*cfg.distance, n)
    jitter = rng.uniform(-cfg.look_jitter, cfg.look_jitter, (n, 2))
    poses = np.empty((n, 4, 4))
    for i in range(n):
        target = np.array([jitter[i, 0], jitter[i, 1], float(table_top_z)])
        direction = np.array([math.cos(el[i]) * math.cos(az[i]), math.cos(el[i]) * math.sin(az[i]), math.sin(el[i])])
        right = np.array([-math.sin(az[i]), math.cos(az[i]), 0.0])  # = forward x up, also at 90 deg
        poses[i] = look_at(target + dist[i] * direction, target, right)
    return poses


# --- rendering ------------------------------------------------------------------------------------

def _check_objects(objects) -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    try:
        items = list(objects)
    except TypeError:
        raise InputError(f"render_views: objects must be a list of (V, F) meshes, got {type(objects).__name__}") from None
    for i, item in enumerate(items):
        try:
            V, F = item
        except (TypeError, ValueError):
            raise InputError(f"render_views: objects[{i}] must be a (V (n, 3), F (m, 3)) pair") from None
        V = np.asarray(V, dtype=np.float64)
        F = np.asarray(F)
        if V.ndim != 2 or V.shape[1] != 3 or len(V) < 3:
            raise InputError(f"render_views: objects[{i}] vertices must be (n >= 3, 3), got shape {V.shape}")
        if not np.isfinite(V).all():
            raise InputError(f"render_views: objects[{i}] vertices contain NaN or inf")
        if F.ndim != 2 or F.shape[1] != 3 or len(F) < 1:
            raise InputError(f"render_views: objects[{i}] faces must be (m >= 1, 3), got shape {F.shape}")
        if not np.issubdtype(F.dtype, np.integer):
            raise InputError(f"render_views: objects[{i}] faces must be integer indices, got {F.dtype}")
        if F.min() < 0 or F.max() >= len(V):
            raise InputError(f"render_views: objects[{i}] faces index vertices outside [0, {len(V)})")
        out.append((V, F.astype(np.int32)))
    return out


def _check_poses(poses) -> np.ndarray:
    P = np.asarray(poses, dtype=np.float64)
    if P.ndim != 3 or P.shape[1:] != (4, 4):
        raise InputError(f"render_views: poses must be (C, 4, 4) camera-to-world matrices, got shape {P.shape}")
    if not np.isfinite(P).all():
        raise InputError("render_views: poses contain NaN or inf")
    R = P[:, :3, :3]
    err = np.abs(R @ np.swapaxes(R, 1, 2) - np.eye(3)).max(axis=(1, 2))
    bad = np.flatnonzero((err > 1e-5) | (np.linalg.det(R) < 0) | np.any(np.abs(P[:, 3] - [0, 0, 0, 1]) > 1e-9, axis=1))
    if len(bad):
        raise InputError(f"render_views: poses {bad.tolist()} are not rigid transforms (orthonormal rotation, "
                         "det +1, last row 0 0 0 1)")
    return P


def _colours(n: int) -> np.ndarray:
    """n distinct saturated RGBA colours (hues spread by the golden ratio)."""
    return np.array([(*colorsys.hsv_to_rgb((0.08 + i * 0.618034) % 1.0, 0.75, 0.95), 1.0) for i in range(n)])


def _build_model(objects, table_size, table_top_z, table_thickness, poses, cfg):
    import mujoco

    spec = mujoco.MjSpec()
    spec.modelname = "table_scene"
    # the table
    hx, hy, hz = table_size[0] / 2.0, table_size[1] / 2.0, table_thickness / 2.0
    spec.worldbody.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX, size=[hx, hy, hz],
                            pos=[0.0, 0.0, table_top_z - hz], rgba=list(_TABLE_RGBA), contype=0, conaffinity=0)
    # the objects: static mesh geoms in the world body, vertices already in world coordinates
    names = []
    for i, ((V, F), rgba) in enumerate(zip(objects, _colours(len(objects)))):
        if len(V) < 4:  # MuJoCo wants at least 4 vertices: pad with unused copies of the first
            V = np.concatenate([V, np.repeat(V[:1], 4 - len(V), axis=0)])
        mesh = spec.add_mesh(name=f"object_{i}", uservert=V.ravel(), userface=F.ravel())
        # static geoms need no inertia; shell inertia accepts open and thin meshes
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
        spec.worldbody.add_geom(name=f"object_{i}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"object_{i}",
                                rgba=list(rgba), contype=0, conaffinity=0)
        names.append(f"object_{i}")
    # one camera per pose
    for c, T in enumerate(poses):
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, (T[:3, :3] @ OPENCV_TO_MUJOCO).ravel())
        spec.worldbody.add_camera(name=f"cam_{c}", pos=T[:3, 3].tolist(), quat=quat.tolist(), fovy=float(cfg.fovy_deg))
    # light from above the table
    spec.worldbody.add_light(name="sun", pos=[0.0, 0.0, table_top_z + 3.0], dir=[0.3, 0.2, -1.0],
                             diffuse=[0.7, 0.7, 0.7], specular=[0.1, 0.1, 0.1], castshadow=False)
    # clip planes (znear/zfar are fractions of the extent): near a centimetre, far behind the scene
    corners = [np.array([[sx * hx, sy * hy, z] for sx in (-1, 1) for sy in (-1, 1)
                         for z in (table_top_z, table_top_z - table_thickness)])]
    corners += [V for V, _ in objects]
    pts = np.concatenate(corners)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    box = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    far = float(max(np.linalg.norm(box - T[:3, 3], axis=1).max() for T in poses)) + _FAR_MARGIN
    spec.stat.extent = 1.0
    spec.visual.map.znear = _NEAR
    spec.visual.map.zfar = far
    spec.visual.global_.offwidth = max(int(cfg.width), 1)
    spec.visual.global_.offheight = max(int(cfg.height), 1)
    # no multisampling: each pixel is one sample at its centre, so depth, segmentation and the
    # colour of a pixel come from the same surface (no blended colours or ids at edges)
    spec.visual.quality.offsamples = 0
    try:
        model = spec.compile()
    except ValueError as exc:  # MuJoCo rejects a mesh (degenerate: no area, collinear points)
        raise InputError(f"render_views: MuJoCo could not build the scene: {exc}") from exc
    geom_to_object = np.full(model.ngeom, -1, dtype=np.int32)
    for i, name in enumerate(names):
        geom_to_object[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)] = i
    return model, geom_to_object, _NEAR * model.stat.extent, far * model.stat.extent


def render_views(objects, table_size, table_top_z, poses, cfg: CameraCfg, table_thickness: float = 0.05) -> list[dict]:
    """Render the table and ``objects`` from each camera pose.

    ``objects``: list of ``(V (n, 3) float, F (m, 3) int)`` triangle meshes in world coordinates
    (static, rendered as the meshes themselves, not their convex hulls).  ``table_size``:
    ``(width_x, depth_y)`` m of the table, a box centred at ``(0, 0)`` with its top face at
    ``z = table_top_z`` and ``table_thickness`` thick.  ``poses``: (C, 4, 4) OpenCV
    camera-to-world poses (x right, y down, z forward), e.g. from :func:`camera_poses`.

    Returns one dict per camera:

    * ``"depth"``: float32 (H, W), metres along the optical axis (camera z) of the surface seen
      at each pixel centre; 0.0 where no surface is hit (MuJoCo gives the far plane there).
    * ``"K"``: (3, 3) float64, :func:`intrinsics` of ``cfg``.
    * ``"camera_pose"``: (4, 4) float64, the pose as given.
    * ``"segmentation"``: int32 (H, W), the index in ``objects`` of the object seen at each
      pixel; -1 for the table and the background.
    * ``"rgb"``: uint8 (H, W, 3), each object in its own flat colour under one light.

    Row 0 of every image is the top of the picture (image y down), column 0 its left.  Pixels
    are single samples (no anti-aliasing), so the three images agree pixel by pixel.
    Raises :class:`InputError` (a ``ValueError``) for malformed meshes, table or poses.
    """
    import mujoco

    objects = _check_objects(objects)
    P = _check_poses(poses)
    try:
        tw, td = (float(v) for v in table_size)
    except (TypeError, ValueError):
        raise InputError(f"render_views: table_size must be (width_x, depth_y), got {table_size!r}") from None
    if not (tw > 0 and td > 0 and math.isfinite(tw) and math.isfinite(td)):
        raise InputError(f"render_views: table_size must be two finite sizes > 0, got {table_size!r}")
    table_top_z = float(table_top_z)
    table_thickness = float(table_thickness)
    if not math.isfinite(table_top_z):
        raise InputError(f"render_views: table_top_z must be finite, got {table_top_z!r}")
    if not (table_thickness > 0 and math.isfinite(table_thickness)):
        raise InputError(f"render_views: table_thickness must be a finite number > 0, got {table_thickness!r}")
    if len(P) == 0:
        return []

    model, geom_to_object, near, far = _build_model(objects, (tw, td), table_top_z, table_thickness, P, cfg)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    K = intrinsics(cfg)
    H, W = int(cfg.height), int(cfg.width)
    log.debug("render_views: %d objects, %d cameras %dx%d, clip planes %.3f-%.2f m", len(objects), len(P), W, H, near, far)
    views = []
    renderer = mujoco.Renderer(model, height=H, width=W)
    try:
        for c in range(len(P)):
            renderer.update_scene(data, camera=c)
            rgb = renderer.render().copy()
            renderer.enable_depth_rendering()
            depth = renderer.render().astype(np.float32)
            renderer.disable_depth_rendering()
            renderer.enable_segmentation_rendering()
            seg_raw = renderer.render()
            renderer.disable_segmentation_rendering()
            ids, types = seg_raw[..., 0], seg_raw[..., 1]
            is_geom = (ids >= 0) & (types == int(mujoco.mjtObj.mjOBJ_GEOM))
            seg = np.full((H, W), -1, dtype=np.int32)
            seg[is_geom] = geom_to_object[ids[is_geom]]
            depth[(depth >= far * (1.0 - 1e-5)) | ~np.isfinite(depth)] = 0.0
            views.append({"depth": depth, "K": K.copy(), "camera_pose": P[c].copy(), "segmentation": seg, "rgb": rgb})
    finally:
        renderer.close()
    return views
