"""Runner of ``graspkit scene``: table-top scenes (placement and settling: :mod:`.place`; grasps
among neighbours: :mod:`.grasps`; cameras: :mod:`.cameras`; files: :mod:`.files`; the scenes on
the scheduler: :mod:`.run`; summary and picture: :mod:`.summary`; Rerun: :mod:`.rerun_scene`).
Public names are imported on first use."""
from __future__ import annotations

from graspkit.lazy import lazy_exports

_EXPORTS = {"build_scenes": "run", "SceneCfg": "run", "CameraCfg": "cameras", "SceneError": "place",
            "render_views": "cameras", "camera_poses": "cameras", "intrinsics": "cameras"}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, globals(), _EXPORTS)
