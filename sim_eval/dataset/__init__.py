"""Grasp datasets (``graspkit dataset``): every approach direction, physics labels, robustness.

``build_object_dataset`` makes one object's labelled grasps (``sim_eval.dataset.build``),
``run_dataset`` many objects into a folder (``sim_eval.dataset.run``), ``read_object_h5`` reads
one file back (``sim_eval.dataset.io``)."""
from graspkit.lazy import lazy_exports

_EXPORTS = {
    "DatasetCfg": "build", "build_object_dataset": "build", "fibonacci_directions": "build",
    "select_covering": "build", "perturbation_draws": "build", "stable_object_poses": "build",
    "run_dataset": "run", "read_object_h5": "io", "write_object_h5": "io", "ACRONYM_KEYS": "io",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, globals(), _EXPORTS)
