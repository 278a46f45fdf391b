"""``graspkit label``: simulation labels for grasps from any source.  Grasp files from anywhere
are read by :mod:`.files`; :mod:`.run` labels them (``label_grasps``)."""
from graspkit.lazy import lazy_exports

_EXPORTS = {"LABEL_VERSION": "run", "label_grasps": "run", "label_task": "run", "confusion": "run",
            "GraspSet": "files", "read_grasp_file": "files", "GRASP_FILE_SUFFIXES": "files"}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, globals(), _EXPORTS)
