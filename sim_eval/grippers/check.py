"""``graspkit gripper check``: is a gripper description usable, before any object is touched?

Each check returns a :class:`Check` (name, ok, message naming the file, link or joint).  The
cheap ones read the files (yaml, URDF with yourdfpy, MuJoCo compile); the last one runs a
sim self-test: the generator's top grasps on a box sized to the gripper, grasped across its
narrow side from above, must all hold.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from assembly.inertia import MOVING_LINK_MASS

log = logging.getLogger(__name__)

__all__ = ["Check", "check_gripper_description", "self_test_box", "self_test_grasps", "self_test_cause"]


@dataclass
class Check:
    name: str
    ok: bool
    message: str
    warn: bool = False  # passed, with a warning the user should read


#: the self-test box's depth over the largest opening: a 4 cm depth let a 50 mm jaw (Koch v1.1) grasp the box
#: across it, where its turned jaw met the box's top edge: not the narrow-side grasp the test is for
SELF_TEST_DEPTH = 1.25
GRIP_MARGIN = 2.0  # x the test box's weight two pads' friction must carry: lift and shake accelerate it (~1.6 g)


def self_test_box(gripper) -> tuple[np.ndarray, np.ndarray]:
    """A closed box mesh ``(vertices (8, 3), faces (12, 3))`` sized to ``gripper``: its narrow
    side (x) half the largest opening, its depth (y) 1.25 times the largest opening (at least
    4 cm: wider than the jaws open, so every grasp is across the narrow side), its height 1.5
    finger lengths (at least 6 cm), resting on z = 0."""
    box = gripper.box_model
    sx = 0.5 * gripper.max_opening
    sy = max(SELF_TEST_DEPTH * gripper.max_opening, 0.04)
    sz = max(1.5 * box.finger_length, 0.06)
    v = np.array([[x, y, z] for x in (-sx / 2, sx / 2) for y in (-sy / 2, sy / 2) for z in (0.0, sz)])
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return v, f


def _urdf_checks(g) -> list[Check]:
    from sim_eval.assets import load_yourdfpy
    from sim_eval.grippers.init import joint_range, subtree_links

    out: list[Check] = []
    try:
        robot = load_yourdfpy(g.urdf_path, build_scene_graph=False, build_collision_scene_graph=False)
    except Exception as exc:  # yourdfpy raises many kinds
        return [Check("urdf", False, f"{g.urdf_path}: yourdfpy cannot load it ({type(exc).__name__}: {exc})")]
    out.append(Check("urdf", True, f"{g.urdf_path} loads ({len(robot.link_map)} links, {len(robot.joint_map)} joints)"))
    if g.root_link not in robot.link_map:
        out.append(Check("root_link", False, f"{g.source}: root_link {g.root_link!r} is not a link of {g.urdf_path}"))
        return out
    out.append(Check("root_link", True, f"root link {g.root_link!r}"))
    sub = set(subtree_links(robot, g.root_link))
    problems = []
    for k, fj in enumerate(g.finger_joints):
        j = robot.joint_map.get(fj.name)
        if j is None:
            problems.append(f"finger joint {fj.name!r} is not in {g.urdf_path}")
            continue
        if j.child not in sub:
            problems.append(f"finger joint {fj.name!r} is not below root_link {g.root_link!r}")
        if j.type not in ("prismatic", "revolute"):
            problems.append(f"finger joint {fj.name!r} is {j.type}, not prismatic or revolute")
            continue
        rng = joint_range(j)  # the URDF's defaults, as init reads them
        if rng is None:
            problems.append(f"finger joint {fj.name!r} has no <limit lower upper>")
            continue
        lower, upper = rng
        for opening in g.opening_range:
            q = g.joint_values(opening)[fj.name]
            if not lower - 1e-6 <= q <= upper + 1e-6:
                problems.append(f"opening {opening} m needs {fj.name}={q:.4g}, outside its limits "
                                f"[{lower}, {upper}] (check the gains/offset or the kinematics table)")
        if g.version == 1 and j.mimic is not None and j.mimic.joint in g.drive_joints:
            continue
        if j.mimic is not None:
            problems.append(f"finger joint {fj.name!r} mimics {j.mimic.joint!r} in the URDF; drive its leader")
    for name in g.mimics:
        j = robot.joint_map.get(name)
        if j is None or j.mimic is None:
            problems.append(f"drive.mimics: {name!r} is not a <mimic> joint of {g.urdf_path}")
    for name in g.held:  # held at 0 and locked there in the simulation
        j = robot.joint_map.get(name)
        rng = joint_range(j) if j is not None and j.type in ("prismatic", "revolute") else None
        if j is None or j.child not in sub:
            problems.append(f"drive.held: {name!r} is not a joint below root_link {g.root_link!r} of {g.urdf_path}")
        elif j.type not in ("prismatic", "revolute", "continuous"):
            problems.append(f"drive.held: {name!r} is a {j.type} joint of {g.urdf_path}: only a moving joint is held")
        elif rng is not None and not rng[0] - 1e-9 <= 0.0 <= rng[1] + 1e-9:  # a continuous joint has no limits
            problems.append(f"drive.held: {name!r} is held at 0, outside its limits {list(rng)}")
    out.append(Check("finger_joints", not problems, "; ".join(problems) or
                     f"{len(g.finger_joints)} driven joint(s) within their limits over {list(g.opening_range)} m"))
    moving = {j.child for j in robot.joint_map.values() if j.type != "fixed" and j.child in sub}
    fixed_kids: dict[str, list[str]] = {}
    for j in robot.joint_map.values():
        if j.type == "fixed":
            fixed_kids.setdefault(j.parent, []).append(j.child)

    def rigid_mass(link: str) -> float:  # the link and what is welded to it
        inertial = robot.link_map[link].inertial
        m = float(inertial.mass) if inertial is not None and inertial.mass is not None else 0.0
        return m + sum(rigid_mass(c) for c in fixed_kids.get(link, []))

    massless = sorted(n for n in moving if not rigid_mass(n) > 0)
    if massless:  # the simulation's merge gives them a small mass (assembly.inertia.complete_moving_masses)
        out.append(Check("masses", True, f"moving link(s) {massless} have no <inertial><mass> (nor does anything "
                         f"fixed to them); the simulation gives each {MOVING_LINK_MASS:g} kg with the inertia of its "
                         "collision geometry: add the real mass to the URDF if you know it", warn=True))
    else:
        out.append(Check("masses", True, f"{len(moving)} moving link(s) have a mass"))
    pads = []
    if g.pads:
        for p in g.pads:
            if p not in robot.link_map:
                pads.append(f"pad link {p!r} is not in {g.urdf_path}")
            elif p not in sub:
                pads.append(f"pad link {p!r} is not below root_link {g.root_link!r}")
            elif not robot.link_map[p].collisions and not (p in g.collision_from_visual and robot.link_map[p].visuals):
                pads.append(f"pad link {p!r} has no collision geometry (a gripper body sold without fingertips?)")
    else:
        for fj in g.finger_joints:
            j = robot.joint_map.get(fj.name)
            if j is not None and not any(robot.link_map[n].collisions or n in g.collision_from_visual
                                         for n in subtree_links(robot, j.child)):
                pads.append(f"finger joint {fj.name!r}: no link at or below {j.child!r} has collision geometry "
                            "(a gripper body sold without fingertips?)")
    for ln in g.collision_proxies:
        if ln not in sub:
            pads.append(f"collision_proxies: link {ln!r} is not below root_link {g.root_link!r} in {g.urdf_path}")
    for ln in g.collision_from_visual:
        if ln not in sub:
            pads.append(f"collision_from_visual: link {ln!r} is not below root_link {g.root_link!r} in {g.urdf_path}")
        elif not robot.link_map[ln].visuals:
            pads.append(f"collision_from_visual: link {ln!r} has no <visual> geometry in {g.urdf_path} to collide")
        elif robot.link_map[ln].collisions:
            pads.append(f"collision_from_visual: link {ln!r} has <collision> geometry in {g.urdf_path}, which is "
                        "collided: remove it from collision_from_visual")
    out.append(Check("pads", not pads, "; ".join(pads) or "every pad has collision geometry" + (
        f"; collision geometry of {list(g.collision_proxies)} left out (collision_proxies)" if g.collision_proxies else "")
        + (f"; {list(g.collision_from_visual)} collide their <visual> geometry (collision_from_visual)"
           if g.collision_from_visual else "")))
    if problems or pads:
        return out
    out += _visual_checks(g, robot, sub)
    out += _kinematics_checks(g)
    return out


def _visual_checks(g, robot, sub: set[str]) -> list[Check]:
    """A warning naming the visual meshes that are not found: the simulation leaves them out
    (its trials collide the collision geometry), a recording shows no visual for them."""
    from assembly.meshes import resolve_mesh_path

    missing = sorted({(n, v.geometry.mesh.filename) for n in sub for v in robot.link_map[n].visuals
                      if v.geometry is not None and v.geometry.mesh is not None
                      and resolve_mesh_path(v.geometry.mesh.filename, g.urdf_path.parent) is None})
    if not missing:
        return []
    shown = ", ".join(f"{n!r}: {f!r}" for n, f in missing[:4]) + (f" and {len(missing) - 4} more" if len(missing) > 4 else "")
    return [Check("visuals", True, f"{len(missing)} visual mesh(es) of {g.urdf_path} not found ({shown}): the "
                  "simulation leaves them out (its trials collide the collision geometry) and a recording shows "
                  "no visual there; fix the paths (package:// is searched in ROS_PACKAGE_PATH and the folders "
                  "above the URDF) to see them", warn=True)]


KINEMATICS_TOL = 1e-3  # m: the table's openings against forward kinematics of the URDF
MIN_COVERAGE = 0.9  # share of the collision hulls (points on them) the box model must cover at every table row


def _kinematics_checks(g) -> list[Check]:
    from sim_eval.grippers.init import GripperInitError, box_model_coverage, fk_openings

    try:
        fk, mids = fk_openings(g)
        cov = box_model_coverage(g)
    except GripperInitError as exc:
        return [Check("kinematics", False, f"{g.source}: {exc}")]
    err = np.abs(fk - g.table_opening)
    k = int(np.argmax(err))
    problems = []
    if err.max() > KINEMATICS_TOL:
        problems.append(f"the opening table says {g.table_opening[k] * 1000:.1f} mm at "
                        f"{dict(zip(g.drive_joints, np.round(g.table_q[k], 5).tolist()))}, forward kinematics of the "
                        f"URDF gives {fk[k] * 1000:.1f} mm")
    # version 2's table also holds the pad middle per row (what tcp_at and the trial's hand placement
    # use); version 1 has no such column (its TCP is given, and the table's pads do not move along it)
    mid_err = np.linalg.norm(mids - g.table_tcp, axis=1) if g.version >= 2 else np.zeros(len(fk))
    j = int(np.argmax(mid_err))
    if mid_err.max() > KINEMATICS_TOL:
        problems.append(f"the table's pad middle (kinematics.tcp) is {np.round(g.table_tcp[j] * 1000, 1).tolist()} mm "
                        f"at {dict(zip(g.drive_joints, np.round(g.table_q[j], 5).tolist()))}, forward kinematics of "
                        f"the URDF gives {np.round(mids[j] * 1000, 1).tolist()} mm ({mid_err[j] * 1000:.1f} mm apart)")
    middles = (f" and its pad middles within {mid_err.max() * 1000:.2f} mm" if g.version >= 2 else
               " (version 1: no pad-middle column; the TCP is the yaml's)")
    out = [Check("kinematics", not problems,
                 (f"the opening table matches forward kinematics of {g.urdf_path} within {err.max() * 1000:.2f} mm"
                  f"{middles} over {len(fk)} rows") if not problems else
                 f"{g.source}: {'; '.join(problems)} (re-run `graspkit gripper init`)")]
    ok = cov["fraction"] >= MIN_COVERAGE
    msg = (f"the box model covers {cov['fraction'] * 100:.1f} % of the collision hulls (points 4 mm apart) over {cov['rows']} table rows "
           f"(worst: link {cov['worst_link']!r}, {cov['worst_outside'] * 1000:.1f} mm outside)")
    out.append(Check("box_model", ok, msg if ok else f"{g.source}: {msg}; below {MIN_COVERAGE * 100:.0f} %: grasps the "
                     "generator calls free would hit the object in sim (enlarge box_model or re-run gripper init)"))
    return out


def check_gripper_description(name_or_path, sim_trials: int = 10) -> list[Check]:
    """Run every check on a gripper (shipped name or gripper.yaml); stops early when a check
    makes the later ones meaningless (the yaml does not load, MuJoCo cannot compile it)."""
    from graspkit.errors import GraspkitError
    from graspkit.gripper import load_gripper

    from sim_eval.physics.evaluator import GraspEvaluator
    from sim_eval.physics.scene import check_gripper

    try:
        g = load_gripper(name_or_path)
    except GraspkitError as exc:
        return [Check("description", False, str(exc))]
    checks = [Check("description", True, f"{g.source}: {g.name} (version {g.version}), opening "
                    f"{list(g.opening_range)} m, {g.actuation.max_finger_force:g} N at the jaws")]
    checks += _urdf_checks(g)
    if not all(c.ok for c in checks):
        return checks
    try:
        check_gripper(g)
    except GraspkitError as exc:
        return checks + [Check("mujoco", False, str(exc))]
    checks.append(Check("mujoco", True, "the merged robot compiles in MuJoCo"))
    if sim_trials <= 0:
        return checks
    v, f = self_test_box(g)
    ev = GraspEvaluator(v, f, gripper=g)
    checks.append(_grip_check(g, ev))
    grasps = self_test_grasps(g, v, f, ev, sim_trials)
    if grasps is None:
        return checks + [Check("self_test", False, "no collision-free grasp on the self-test box "
                               f"({np.ptp(v, axis=0).round(3).tolist()} m) from above: is the box model right?")]
    P, W = grasps
    results = ev.evaluate(P, W)
    held = sum(r.success for r in results)
    outcomes = sorted({r.outcome for r in results if not r.success})
    fewer = (f" (ran {len(results)} of the {sim_trials} asked: the box has {len(results)} distinct collision-free "
             "grasps from above)" if len(results) < sim_trials else "")
    msg = (f"{held}/{len(results)} grasps of the self-test box ({np.ptp(v, axis=0).round(3).tolist()} m) held{fewer}"
           + (f"; others: {outcomes} ({results[[r.success for r in results].index(False)].detail})" if held < len(results) else ""))
    if held < len(results):
        msg += "; " + self_test_cause(g, outcomes, ev)
    return checks + [Check("self_test", held == len(results), msg)]


def self_test_grasps(g, v: np.ndarray, f: np.ndarray, ev, n: int) -> tuple[np.ndarray, np.ndarray] | None:
    """The ``n`` best-ranked collision-free grasps ``(poses (n, 4, 4), open lengths (n,))``, world,
    from above, of the self-test box ``(v, f)`` standing where ``ev`` (its evaluator) placed it, as
    the self-test tries them; None when there is none."""
    from graspkit import GraspGenerator

    gen = GraspGenerator(v, f, gripper_collision_cfg=g.collision_cfg(), hulls=ev.hulls, use_cache=False)
    gen.generate()
    ok, P, W, _ = gen.get_valid_grasp_poses(ev.object_pose, [0, 0, -1])
    return (P[:n].cpu().numpy(), W[:n].cpu().numpy()) if ok else None


def _grip(g, ev) -> tuple[float, float]:
    """``(hold, weight)`` in N: two pads' friction at the gripper's full force, and the weight of
    the evaluator's object."""
    return 2 * ev.trial_cfg.friction * g.actuation.max_finger_force, 9.81 * ev.index.object_mass


def _grip_check(g, ev) -> Check:
    """Whether two pads' friction at the gripper's force carries the self-test box with margin."""
    hold, weight = _grip(g, ev)
    msg = (f"{g.actuation.max_finger_force:g} N at the jaws hold {hold:.1f} N by friction ({ev.trial_cfg.friction:g}), "
           f"{hold / weight:.1f}x the self-test box's {weight:.2f} N")
    if hold >= GRIP_MARGIN * weight:
        return Check("grip", True, msg)
    return Check("grip", True, f"{msg}: less than {GRIP_MARGIN:g}x, so lifting and shaking it may drop it; check "
                               "drive.force (a URDF effort of 0 or none gives init's guess)", warn=True)


def self_test_cause(g, outcomes, ev) -> str:
    """The likely cause of failed self-test grasps, by outcome, and what to edit in the yaml."""
    from sim_eval.grippers.init import box_model_coverage

    causes = []
    if "collision_at_start" in outcomes:
        cov = box_model_coverage(g)
        if cov["worst_outside"] > 1e-3:
            causes.append(f"likely cause: the box model: link {cov['worst_link']!r} sticks out of it by "
                          f"{cov['worst_outside'] * 1000:.1f} mm, so grasps the generator calls free hit the box; "
                          "enlarge box_model (x_thickness, y_thickness, root_x_width, root_y_thickness, root_z_width; "
                          "a negative finger_extension raises the palm box between the fingers, for a palm or a link "
                          "standing between the jaws) or re-run gripper init")
        else:
            causes.append("likely cause: the box model or the TCP depth: the fingers reach the box on the approach "
                          "though the box model covers them; check tcp's z (the pad middle) and finger_length")
    if "missed" in outcomes:
        causes.append("likely cause: the TCP / pad depth: the pads close beside or above the box where the generator "
                      "puts the grasp point; check tcp (or kinematics.tcp) against the pads, and max_open_length")
    if {"dropped", "slipped"} & set(outcomes):
        hold, weight = _grip(g, ev)
        if hold < 5 * weight:
            causes.append(f"likely cause: the grip: {g.actuation.max_finger_force:g} N at the jaws (drive.force) "
                          f"hold {hold:.0f} N by friction against the {weight:.1f} N box; raise drive.force if the "
                          "datasheet allows")
        else:
            causes.append(f"likely cause: not the force ({g.actuation.max_finger_force:g} N at the jaws against a "
                          f"{weight:.1f} N box): the pads meet the box at an edge, or one pad only; check the pad "
                          "middle per opening (kinematics.tcp) against the pads' faces")
    if "unstable" in outcomes:
        causes.append("likely cause: masses or drive gains: a moving link with a tiny mass or inertia, or a drive "
                      "force the joint's mass cannot follow")
    return "; ".join(causes) if causes else "see the outcomes above"
