"""The arm in the loop (issue M, in progress): inverse kinematics of a robot's hand root
(:mod:`.ik`, mink on MuJoCo)."""
