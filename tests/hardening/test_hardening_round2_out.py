"""Hardening, round two (issue Q): symlinks inside --out, dataset --resume that checks what it
keeps, one run at a time in an --out."""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from graspkit_cli.main import main
from sim_eval.batch.outlock import LOCK_NAME, OutputInUseError, out_lock

ROOT = Path(__file__).resolve().parents[2]
BOX = ROOT / "data" / "objects" / "box.obj"
FAST = ["--gripper", "parallel_jaw", "--top-k", "1", "--n-sample", "3000", "--no-progress"]
DS_FAST = ["--grasps-per-object", "16", "--directions", "8", "--n-sample", "3000", "--gripper", "parallel_jaw", "-q"]


def _user_folder(path: Path) -> dict[str, bytes]:
    """A folder of a user's own files with the names of a batch's object files."""
    path.mkdir(parents=True)
    files = {"results.json": b'{"mine": true}', "grasps.npz": b"not ours", "traceback.txt": b"keep me",
             "run.rrd": b"a recording", "notes.md": b"notes"}
    for name, data in files.items():
        (path / name).write_bytes(data)
    return files


def _unchanged(path: Path, files: dict[str, bytes]) -> None:
    assert sorted(p.name for p in path.iterdir()) == sorted(files)
    for name, data in files.items():
        assert (path / name).read_bytes() == data, name


@pytest.mark.parametrize("where", ["object", "objects"])
def test_a_symlink_inside_out_is_replaced_never_followed(tmp_path, capsys, where):
    elsewhere = tmp_path / "elsewhere"
    files = _user_folder(elsewhere)
    out = tmp_path / "out"
    (out / "objects").mkdir(parents=True)
    if where == "object":  # OUT/objects/box -> elsewhere
        (out / "objects" / "box").symlink_to(elsewhere, target_is_directory=True)
    else:  # OUT/objects -> elsewhere (holding a "box" folder of its own)
        (out / "objects").rmdir()
        (out / "objects").symlink_to(elsewhere, target_is_directory=True)
    for resume in ([], ["--resume"]):
        rc = main(["evaluate", str(BOX), *FAST, "--out", str(out), *resume])
        assert rc == 0, capsys.readouterr().err
        _unchanged(elsewhere, files)
        assert not (out / "objects").is_symlink() and not (out / "objects" / "box").is_symlink()
        assert json.loads((out / "objects" / "box" / "results.json").read_text())["status"] == "ok"
    assert not (out / LOCK_NAME).exists()  # the lock is gone with the run


def test_a_file_in_place_of_the_objects_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "objects").write_text("a user's file")
    rc = main(["evaluate", str(BOX), *FAST, "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "exists and is not a folder" in err and "Traceback" not in err
    assert (out / "objects").read_text() == "a user's file"


# --- dataset --resume keeps only what is complete --------------------------------------------

@pytest.fixture(scope="module")
def dataset_dir(tmp_path_factory):
    src = tmp_path_factory.mktemp("src")
    shutil.copy(BOX, src / "box.obj")
    out = tmp_path_factory.mktemp("ds") / "out"
    assert main(["dataset", str(src / "box.obj"), *DS_FAST, "--out", str(out)]) == 0
    return src / "box.obj", out


def _key(out: Path) -> str:
    with h5py.File(out / "box.h5", "r") as f:
        return str(f.attrs["key"])


def _damage(path: Path, dataset: str, fn) -> None:
    with h5py.File(path, "r+") as f:
        d = f[dataset]
        d[...] = fn(d[()])


def _damage_json(path: Path) -> None:
    data = json.loads(path.read_text())
    data["grasps"]["transforms"][3][0][3] = float("nan")
    path.write_text(json.dumps(data))


DAMAGE = {
    "json missing": lambda out: (out / "box.json").unlink(),
    "h5 missing": lambda out: (out / "box.h5").unlink(),
    "NaN transforms": lambda out: _damage(out / "box.h5", "grasps/transforms", lambda a: np.full_like(a, np.nan)),
    "non-rigid grasp frames": lambda out: _damage(out / "box.h5", "graspkit/grasp_frames", lambda a: a * 2.0),
    "labels zeroed": lambda out: _damage(out / "box.h5", "grasps/qualities/flex/object_in_gripper", np.zeros_like),
    "success zeroed": lambda out: _damage(out / "box.h5", "graspkit/success", np.zeros_like),
    "json transforms NaN": lambda out: _damage_json(out / "box.json"),
    "json truncated": lambda out: (out / "box.json").write_text((out / "box.json").read_text()[:100]),
    "h5 truncated": lambda out: (out / "box.h5").write_bytes((out / "box.h5").read_bytes()[:2000]),
}


@pytest.mark.parametrize("case", list(DAMAGE))
def test_resume_keeps_only_complete_loadable_outputs(dataset_dir, tmp_path, case):
    from sim_eval.dataset.run import _complete

    _, built = dataset_dir
    out = tmp_path / "out"
    shutil.copytree(built, out)
    key = _key(out)
    rec = _complete(out, "box", key)
    assert rec is not None and rec["grasps"] == 16  # intact: kept
    assert _complete(out, "box", "another key") is None
    DAMAGE[case](out)
    assert _complete(out, "box", key) is None, case


def test_resume_recomputes_a_damaged_object_end_to_end(dataset_dir, tmp_path, capsys):
    mesh, built = dataset_dir
    out = tmp_path / "out"
    shutil.copytree(built, out)
    (out / "box.json").unlink()
    DAMAGE["NaN transforms"](out)
    capsys.readouterr()
    assert main(["dataset", str(mesh), *DS_FAST[:-1], "--out", str(out), "--resume"]) == 0
    assert "already complete" not in capsys.readouterr().err
    with h5py.File(out / "box.h5", "r") as f:
        assert np.isfinite(f["grasps/transforms"][()]).all()
    assert len(json.loads((out / "box.json").read_text())["grasps"]["transforms"]) == 16
    index = json.loads((out / "dataset.json").read_text())
    assert [o["status"] for o in index["objects"]] == ["ok"]


# --- one run at a time in an --out --------------------------------------------------------------

def test_a_second_run_into_an_out_in_use_exits_2_naming_the_holder(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    with out_lock(out, "graspkit dataset"):
        for argv in (["dataset", str(BOX), *DS_FAST, "--out", str(out)], ["evaluate", str(BOX), *FAST, "--out", str(out)]):
            rc = main(argv)
            err = capsys.readouterr().err
            assert rc == 2 and "is in use by `graspkit dataset`" in err and f"pid {os.getpid()}" in err, err
            assert "Traceback" not in err
        with pytest.raises(OutputInUseError):
            with out_lock(out, "graspkit evaluate"):
                pass
    assert sorted(p.name for p in out.iterdir()) == []  # refused before writing anything; the lock removed


def test_a_killed_holder_leaves_the_out_free(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    code = ("import sys, time; from pathlib import Path; from sim_eval.batch.outlock import out_lock\n"
            "with out_lock(Path(sys.argv[1]), 'graspkit dataset'):\n    print('held', flush=True); time.sleep(120)\n")
    proc = subprocess.Popen([sys.executable, "-c", code, str(out)], stdout=subprocess.PIPE, cwd=ROOT, text=True)
    try:
        assert proc.stdout.readline().strip() == "held"
        with pytest.raises(OutputInUseError, match=f"pid {proc.pid}"):
            with out_lock(out, "graspkit evaluate"):
                pass
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    with out_lock(out, "graspkit evaluate") as path:  # the kernel released the dead holder's lock
        assert path.is_file() and json.loads(path.read_text())["pid"] == os.getpid()


def test_a_symlinked_lock_file_is_refused(tmp_path):
    from graspkit.errors import InputError

    out = tmp_path / "out"
    out.mkdir()
    target = tmp_path / "target.txt"
    target.write_text("x")
    (out / LOCK_NAME).symlink_to(target)
    with pytest.raises(InputError, match="symbolic link"):
        with out_lock(out, "graspkit dataset"):
            pass
    assert target.read_text() == "x"


def test_evaluate_resume_runs_again_an_object_whose_grasps_were_damaged(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["evaluate", str(BOX), *FAST, "--out", str(out)]) == 0
    npz = out / "objects" / "box" / "grasps.npz"
    with np.load(npz) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["poses"] = np.full_like(arrays["poses"], np.nan)  # loads, with the recorded count, but NaN
    np.savez(npz, **arrays)
    damaged = npz.stat().st_mtime_ns
    assert main(["evaluate", str(BOX), *FAST, "--out", str(out), "--resume"]) == 0
    with np.load(npz) as z:
        assert np.isfinite(z["poses"]).all()  # run again
    again = npz.stat().st_mtime_ns
    assert again != damaged
    assert main(["evaluate", str(BOX), *FAST, "--out", str(out), "--resume"]) == 0
    assert npz.stat().st_mtime_ns == again  # intact now: kept
