"""URDF assembly: component URDFs (mounts, arms, hands, sensors) in, one merged URDF out.

No physics here: the output is a plain, self-contained URDF folder that yourdfpy and MuJoCo load.
"""

from assembly.errors import AssemblyError, URDFError
from assembly.manager import AssemblyComponent, AttachedSensor, URDFAssemblyManager, signature_path
from assembly.mujoco_compat import write_mujoco_urdf
from assembly.transforms import as_rigid_transform, matrix_from_xyz_rpy, xyz_rpy_from_matrix
from assembly.tree import validate_robot

__all__ = [
    "AssemblyError",
    "URDFError",
    "URDFAssemblyManager",
    "AssemblyComponent",
    "AttachedSensor",
    "signature_path",
    "write_mujoco_urdf",
    "as_rigid_transform",
    "matrix_from_xyz_rpy",
    "xyz_rpy_from_matrix",
    "validate_robot",
]
