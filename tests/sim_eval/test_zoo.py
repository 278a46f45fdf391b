"""The gripper zoo (issue K, section 3): every gripper of the installed packages and of each kind
goes ``gripper init`` -> ``gripper check`` -> ``evaluate`` to a confirmed grasp on the project's
box or bottle (the grippers too narrow for both: on the mug or the L bracket), each command as a
user runs it, or is refused by init with exit 2 and a message that names the cause (phosphobot's
Piper: fingers that pass through each other), or (an entry marked "check fails", none at present:
phosphobot's SO-100 was until its long faces were measured at their tips) fails ``gripper check``
with the likely cause named (``tests/sim_eval/zoo.py``)."""
from __future__ import annotations

import pytest

from zoo import run_entry, zoo

ENTRIES = zoo()


@pytest.mark.parametrize("entry", ENTRIES, ids=[e["name"] for e in ENTRIES])
def test_every_gripper_of_the_zoo_works_or_is_refused_with_its_cause(entry, tmp_path):
    if entry["urdf"] is not None:
        assert entry["urdf"].is_file(), f"{entry['urdf']} is missing: `make setup` installs requirements/zoo.lock"
    objects = entry.get("objects") or ("box", "bottle")
    row = run_entry(entry, tmp_path, objects)
    if entry["expect"] == "refused":
        assert row["init"] == 2 and entry["reason"] in row["message"] and "Traceback" not in row["message"], row
        return
    if entry["expect"] == "check fails":  # not handled yet: check says why and what to edit
        assert row["init"] == 0 and row["check"] == 1 and entry["reason"] in row["message"], row
        return
    assert row["init"] == 0 and row["check"] == 0, row
    assert row["confirmed"], row  # a grasp that held on one of the objects
