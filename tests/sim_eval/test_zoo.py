"""The gripper zoo (issue K, section 3): every gripper of the installed packages and of each kind
goes ``gripper init`` -> ``gripper check`` -> ``evaluate`` to a confirmed grasp on the project's
box or bottle (the grippers too narrow for both: on the mug or the L bracket), each command as a
user runs it, or is refused by init with exit 2 and a message that names the cause (phosphobot's
Piper: fingers that pass through each other), or (an entry marked "check fails", none at present:
phosphobot's SO-100 was until its long faces were measured at their tips) fails ``gripper check``
with the likely cause named (``tests/sim_eval/zoo.py``)."""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import pytest

from zoo import run_entry, zoo

ENTRIES = zoo()
WORKERS = max(1, min(2, os.cpu_count() or 1))  # rows side by side: each row's commands are processes of their own


@pytest.fixture(scope="module")
def zoo_rows(request, tmp_path_factory, graspkit_cache_root) -> dict:
    """The rows of the zoo entries this session selected (``-k`` picks some), run ``WORKERS`` at a
    time (each row's commands are subprocesses, so the rows run side by side) on the session's
    cache folder: name -> row (:func:`zoo.run_entry`)."""
    chosen = [item.callspec.params["entry"] for item in request.session.items
              if item.originalname == "test_every_gripper_of_the_zoo_works_or_is_refused_with_its_cause"]
    env = {"GRASPKIT_CACHE_DIR": str(graspkit_cache_root)}  # the autouse fixture sets it per test, after this one

    def one(entry: dict) -> dict | BaseException | None:
        if entry["urdf"] is not None and not entry["urdf"].is_file():
            return None  # its test says so
        try:
            return run_entry(entry, tmp_path_factory.mktemp("zoo"), entry.get("objects") or ("box", "bottle"), env=env)
        except Exception as exc:  # raised again by that row's test, not by every row's
            return exc

    with ThreadPoolExecutor(WORKERS) as pool:
        return {e["name"]: row for e, row in zip(chosen, pool.map(one, chosen))}


@pytest.mark.parametrize("entry", ENTRIES, ids=[e["name"] for e in ENTRIES])
def test_every_gripper_of_the_zoo_works_or_is_refused_with_its_cause(entry, zoo_rows):
    if entry["urdf"] is not None:
        assert entry["urdf"].is_file(), f"{entry['urdf']} is missing: `make setup` installs requirements/zoo.lock"
    row = zoo_rows[entry["name"]]
    if isinstance(row, BaseException):
        raise row
    if entry["expect"] == "refused":
        assert row["init"] == 2 and entry["reason"] in row["message"] and "Traceback" not in row["message"], row
        return
    if entry["expect"] == "check fails":  # not handled yet: check says why and what to edit
        assert row["init"] == 0 and row["check"] == 1 and entry["reason"] in row["message"], row
        return
    assert row["init"] == 0 and row["check"] == 0, row
    assert row["confirmed"], row  # a grasp that held on one of the objects
    assert set(entry.get("must", ())) <= set(row["confirmed"]), row  # the objects a row is known to hold
