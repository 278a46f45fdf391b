"""The MuJoCo trial: its configuration (:mod:`.config`), the scene (:mod:`.scene`: gripper on
its floating mount, the object's hulls, the floor), the close-and-lift trial (:mod:`.trial`),
the evaluator that runs many of them (:mod:`.evaluator`), the robustness perturbations
(:mod:`.perturb`) and replaying a trial's motion on the robot's links (:mod:`.replay`)."""
