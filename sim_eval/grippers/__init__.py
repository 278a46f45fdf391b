"""Gripper tools: ``graspkit gripper init`` measures a gripper description from a URDF
(:mod:`.init`), ``graspkit gripper check`` checks one against the URDF and MuJoCo (:mod:`.check`)."""
