"""The kinematic tree of a URDF ``<robot>``: reading, checking, subtrees and validation.

A URDF is a tree of links connected by joints (``parent`` -> ``child``). These functions read that
structure from an lxml ``<robot>`` element and check what the URDF spec requires: unique names,
joints that name existing links, at most one parent per link, no cycles.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from lxml import etree

from assembly.errors import AssemblyError, URDFError

__all__ = ["KinematicTree", "check_numbers", "read_tree", "select_subtree", "single_leaf", "validate_robot"]

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")


@dataclass
class KinematicTree:
    """Links and joints of one ``<robot>``: names in document order and the parent/child maps."""

    links: list[str] = field(default_factory=list)
    joints: dict[str, tuple[str, str]] = field(default_factory=dict)  # name -> (parent, child)
    children: dict[str, list[str]] = field(default_factory=dict)  # link -> child links
    parent_joint: dict[str, str] = field(default_factory=dict)  # child link -> joint name
    roots: list[str] = field(default_factory=list)

    def descendants(self, link: str) -> list[str]:
        """``link`` and every link below it, depth first in document order."""
        out, stack = [], [link]
        while stack:
            cur = stack.pop()
            out.append(cur)
            stack.extend(reversed(self.children.get(cur, [])))
        return out


def _attr(el: etree._Element, name: str, what: str, source: str) -> str:
    value = el.get(name)
    if value is None or not value.strip():
        raise URDFError(f"{source}: {what} has no '{name}' attribute; every {what} needs one.")
    return value


# (element path below a <joint> or <link>, its numeric attributes, how many numbers each may hold)
_JOINT_NUMBERS = (
    ("origin", ("xyz", "rpy"), (3,)),
    ("axis", ("xyz",), (3,)),
    ("limit", ("lower", "upper", "effort", "velocity"), (1,)),
    ("mimic", ("multiplier", "offset"), (1,)),
    ("dynamics", ("damping", "friction"), (1,)),
    ("safety_controller", ("soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity"), (1,)),
    ("calibration", ("rising", "falling"), (1,)),
)
_LINK_NUMBERS = (
    ("inertial/origin", ("xyz", "rpy"), (3,)),
    ("inertial/mass", ("value",), (1,)),
    ("inertial/inertia", ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"), (1,)),
    ("visual/origin", ("xyz", "rpy"), (3,)),
    ("collision/origin", ("xyz", "rpy"), (3,)),
    ("*/geometry/box", ("size",), (3,)),
    ("*/geometry/cylinder", ("radius", "length"), (1,)),
    ("*/geometry/sphere", ("radius",), (1,)),
    ("*/geometry/mesh", ("scale",), (1, 3)),
)


def check_numbers(robot: etree._Element, source: str) -> None:
    """Check the numeric attributes of every ``<joint>`` (origin, axis, limit, mimic, dynamics,
    safety controller, calibration) and ``<link>`` (inertial origin, mass and inertia, visual and
    collision origins, geometry sizes, mesh scale) of ``robot``: each must be as many finite
    numbers as URDF says.  Raises :class:`URDFError` naming ``source``, the joint or link, the
    element and the attribute: a NaN or infinity would otherwise pass into the merged URDF."""
    for kind, specs in (("joint", _JOINT_NUMBERS), ("link", _LINK_NUMBERS)):
        for owner in robot.iterfind(kind):
            for path, attrs, counts in specs:
                for el in owner.iterfind(path):
                    for attr in attrs:
                        text = el.get(attr)
                        if text is not None:
                            _check_number_attr(text, counts, f"{kind} '{owner.get('name')}'",
                                               f"<{etree.QName(el).localname} {attr}>", source)


def _check_number_attr(text: str, counts: tuple[int, ...], owner: str, what: str, source: str) -> None:
    want = " or ".join(("one", "two", "three")[n - 1] for n in counts) + (" number" if counts == (1,) else " numbers")
    try:
        values = [float(p) for p in text.split()]
    except ValueError:
        raise URDFError(f"{source}: {owner}: {what} is {text!r}, not {want}; write {want}.") from None
    if len(values) not in counts:
        raise URDFError(f"{source}: {owner}: {what} is {text!r}, {len(values)} value(s), not {want}.")
    if not all(math.isfinite(v) for v in values):
        raise URDFError(f"{source}: {owner}: {what} is {text!r}, which is not finite (NaN or infinity); "
                        "URDF values must be finite numbers.")


def read_tree(robot: etree._Element, source: str, *, require_single_root: bool = True) -> KinematicTree:
    """Read and check the kinematic tree of ``robot``.

    Raises :class:`URDFError` (naming ``source``) for: a root element that is not ``<robot>``, no
    links, duplicate link or joint names, a joint whose parent/child link does not exist, a link
    with two parents, a cycle, an unknown joint type, a numeric attribute that is not finite or not
    a number (:func:`check_numbers`), and (if ``require_single_root``) more than one root link.
    """
    if not isinstance(robot.tag, str) or etree.QName(robot).localname != "robot":
        raise URDFError(
            f"{source}: the root element is <{robot.tag}>, expected <robot>; is this a URDF file?"
        )
    tree = KinematicTree()
    seen: set[str] = set()
    for link in robot.findall("link"):
        name = _attr(link, "name", "<link>", source)
        if name in seen:
            raise URDFError(f"{source}: link name '{name}' is used twice; link names must be unique.")
        seen.add(name)
        tree.links.append(name)
        tree.children[name] = []
    if not tree.links:
        raise URDFError(f"{source}: the <robot> has no <link>; a URDF needs at least one link.")
    for joint in robot.findall("joint"):
        name = _attr(joint, "name", "<joint>", source)
        if name in tree.joints:
            raise URDFError(f"{source}: joint name '{name}' is used twice; joint names must be unique.")
        jtype = joint.get("type")
        if jtype not in JOINT_TYPES:
            raise URDFError(
                f"{source}: joint '{name}' has type {jtype!r}; use one of {', '.join(JOINT_TYPES)}."
            )
        p_el, c_el = joint.find("parent"), joint.find("child")
        if p_el is None or c_el is None:
            raise URDFError(f"{source}: joint '{name}' needs both <parent link=...> and <child link=...>.")
        parent = _attr(p_el, "link", f"<parent> of joint '{name}'", source)
        child = _attr(c_el, "link", f"<child> of joint '{name}'", source)
        for role, link in (("parent", parent), ("child", child)):
            if link not in tree.children:
                raise URDFError(
                    f"{source}: joint '{name}' names {role} link '{link}', which does not exist "
                    "(dangling joint); add the link or fix the name."
                )
        if child in tree.parent_joint:
            raise URDFError(
                f"{source}: link '{child}' is the child of both joint '{tree.parent_joint[child]}' "
                f"and joint '{name}'; a URDF must be a tree (one parent per link)."
            )
        if child == parent:
            raise URDFError(f"{source}: joint '{name}' connects link '{child}' to itself (a cycle).")
        tree.joints[name] = (parent, child)
        tree.parent_joint[child] = name
        tree.children[parent].append(child)
    for joint in robot.findall("joint"):
        mimic = joint.find("mimic")
        if mimic is not None and mimic.get("joint") not in tree.joints:
            raise URDFError(
                f"{source}: joint '{joint.get('name')}' mimics joint '{mimic.get('joint')}', which "
                "does not exist; fix the <mimic joint=...> name."
            )
    tree.roots = [name for name in tree.links if name not in tree.parent_joint]
    reached: set[str] = set()
    for root in tree.roots:
        reached.update(tree.descendants(root))
    cyclic = [name for name in tree.links if name not in reached]
    if cyclic:
        raise URDFError(
            f"{source}: links {cyclic} form a cycle (no path from a root link reaches them); a URDF "
            "must be a tree."
        )
    check_numbers(robot, source)
    if require_single_root and len(tree.roots) != 1:
        raise URDFError(
            f"{source}: {len(tree.roots)} root links {tree.roots} (links that are nobody's child); "
            "connect them with joints, or pass root_link= to take the subtree under one of them."
        )
    return tree


def select_subtree(
    tree: KinematicTree,
    source: str,
    root_link: str | None = None,
    tip_link: str | None = None,
) -> tuple[str, list[str], list[str]]:
    """Return ``(root, links, joints)`` of the part of ``tree`` to use.

    ``root_link`` None means the tree's single root (:class:`URDFError` if there are several).
    ``tip_link`` cuts the subtree: its descendants are dropped (it stays). Joints are those with
    both ends inside. Lists keep document order.
    """
    if root_link is None:
        if len(tree.roots) != 1:
            raise URDFError(
                f"{source}: {len(tree.roots)} root links {tree.roots}; pass root_link= to choose one."
            )
        root_link = tree.roots[0]
    elif root_link not in tree.children:
        raise URDFError(
            f"{source}: root_link '{root_link}' is not a link of this URDF; links are {tree.links}."
        )
    keep = set(tree.descendants(root_link))
    if tip_link is not None:
        if tip_link not in keep:
            raise URDFError(
                f"{source}: tip_link '{tip_link}' is not in the subtree under '{root_link}'."
            )
        keep -= set(tree.descendants(tip_link)) - {tip_link}
    links = [name for name in tree.links if name in keep]
    joints = [name for name, (p, c) in tree.joints.items() if p in keep and c in keep]
    return root_link, links, joints


def single_leaf(tree: KinematicTree, links: list[str]) -> str | None:
    """The only leaf among ``links`` (a link without children in the subset), or None if not one."""
    subset = set(links)
    leaves = [n for n in links if not any(c in subset for c in tree.children.get(n, []))]
    return leaves[0] if len(leaves) == 1 else None


def validate_robot(
    robot: etree._Element,
    source: str = "<assembly>",
    mesh_exists: Callable[[str], bool] | None = None,
) -> KinematicTree:
    """Check a finished ``<robot>``: exactly one root, a tree, unique names, meshes present.

    ``mesh_exists(filename)`` says whether a ``<mesh filename=...>`` is present; None skips that
    check. Raises :class:`AssemblyError` describing the first problem; returns the tree.
    """
    try:
        tree = read_tree(robot, source, require_single_root=True)
    except URDFError as exc:
        raise AssemblyError(f"the assembled robot is invalid: {exc}") from exc
    if mesh_exists is not None:
        for link in robot.findall("link"):
            for mesh in link.iterfind("./*/geometry/mesh"):
                filename = mesh.get("filename", "")
                if not filename or not mesh_exists(filename):
                    raise AssemblyError(
                        f"{source}: link '{link.get('name')}' uses mesh '{filename}', which is "
                        "missing; copy the mesh next to the URDF or fix the path."
                    )
    return tree
