"""Hardening, round two (issue Q): sizes a user sets are bounded before any work, integers in
scientific notation, paths that are not regular files named for what they are, honest messages."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from graspkit_cli.common import MAX_N_SAMPLE, check_n_sample_fits
from graspkit_cli.main import main
from graspkit.paths import path_problem

ROOT = Path(__file__).resolve().parents[2]
BOX = ROOT / "data" / "objects" / "box.obj"


def run(capsys, *argv):
    rc = main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


@pytest.mark.parametrize("argv, flag", [
    (["dataset", BOX, "--grasps-per-object", "1e9"], "--grasps-per-object"),
    (["dataset", BOX, "--robustness", "1e9"], "--robustness"),
    (["dataset", BOX, "--directions", "1000000"], "--directions"),
    (["dataset", BOX, "--n-sample", "1e9"], "--n-sample"),
    (["dataset", BOX, "--stable-poses", "1e6"], "--stable-poses"),
    (["dataset", BOX, "--workers", "1e9"], "--workers"),
    (["dataset", BOX, "--seed", "-1"], "--seed"),
    (["generate", BOX, "--n-sample", "1e9"], "--n-sample"),
    (["generate", BOX, "--top-k", "1e308"], "--top-k"),
    (["generate", BOX, "--seed", "-1"], "--seed"),
    (["generate", BOX, "--seed", "1e30"], "--seed"),
    (["evaluate", BOX, "--top-k", "1e9"], "--top-k"),
    (["evaluate", BOX, "--n-sample", "1e9"], "--n-sample"),
    (["evaluate", BOX, "--workers", "1e9"], "--workers"),
    (["annotate", BOX, "--n-sample", "1e9"], "--n-sample"),
    (["gripper", "check", "parallel_jaw", "--trials", "1e9"], "--trials"),
])
def test_implausible_sizes_are_refused_up_front_naming_the_flag(capsys, tmp_path, argv, flag):
    out = tmp_path / "o"
    extra = ["--out", out] if argv[0] != "gripper" else []
    rc, _, err = run(capsys, *argv, *extra)
    assert rc == 2, err
    assert flag in err and "must be an integer from" in err and "Traceback" not in err
    assert not out.exists()


def test_trials_per_object_are_bounded_across_flags(capsys, tmp_path):
    rc, _, err = run(capsys, "dataset", BOX, "--grasps-per-object", "100000", "--robustness", "1000",
                     "--out", tmp_path / "o")
    assert rc == 2 and "--grasps-per-object 100,000 with --robustness 1,000" in err and "100,100,000 trials" in err
    assert not (tmp_path / "o").exists()


def test_sizes_in_scientific_notation_are_integers(capsys):
    from graspkit_cli.main import build_parser

    a = build_parser().parse_args(["dataset", "x.obj", "--grasps-per-object", "1e3", "--n-sample", "2.5e4"])
    assert (a.grasps_per_object, a.n_sample) == (1000, 25000) and isinstance(a.n_sample, int)
    for bad in ("1.5", "1e-3", "nan", "inf", "ten"):
        with pytest.raises(SystemExit):
            build_parser().parse_args(["dataset", "x.obj", "--grasps-per-object", bad])
    err = capsys.readouterr().err
    assert "'ten' is not an integer" in err and "'1.5' is not an integer" in err


def test_a_float_flag_takes_1e308(capsys):
    from graspkit_cli.main import build_parser

    assert build_parser().parse_args(["dataset", "x.obj", "--timeout", "1e308"]).timeout == 1e308


def test_memory_estimate_refuses_what_this_machine_cannot_hold():
    from graspkit_cli.common import UsageError

    total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    check_n_sample_fits(20000)  # the default fits anywhere
    with pytest.raises(UsageError, match="--n-sample .* in 4096 processes needs about .* GiB"):
        check_n_sample_fits(MAX_N_SAMPLE, processes=4096)
    n = int(total / 1800) + 1  # past this machine's memory at ~1.8 kB per ray
    if n <= MAX_N_SAMPLE:
        with pytest.raises(UsageError, match="more than this machine's"):
            check_n_sample_fits(n)


def test_gripper_check_says_when_it_ran_fewer_trials_than_asked(capsys):
    rc, out, err = run(capsys, "gripper", "check", "parallel_jaw", "--trials", "100")
    assert rc == 0, err
    line = next(l for l in out.splitlines() if "self_test" in l)
    assert "of the 100 asked" in line and "distinct collision-free grasps" in line


# --- paths that are not regular files -------------------------------------------------------

@pytest.fixture()
def odd_paths(tmp_path):
    fifo = tmp_path / "pipe.obj"
    os.mkfifo(fifo)
    folder = tmp_path / "folder.obj"
    folder.mkdir()
    dangling = tmp_path / "dangling.obj"
    dangling.symlink_to(tmp_path / "gone.obj")
    return {"fifo": fifo, "folder": folder, "dangling": dangling, "device": Path("/dev/null"),
            "missing": tmp_path / "missing.obj"}


WORDS = {"fifo": "is a FIFO (named pipe), not a regular file", "folder": "is a folder, not a file",
         "dangling": "is a broken symbolic link", "device": "is a character device, not a regular file",
         "missing": "does not exist"}


@pytest.mark.parametrize("kind", list(WORDS))
def test_generate_names_what_a_path_is(capsys, tmp_path, odd_paths, kind):
    assert path_problem(odd_paths[kind]) == WORDS[kind]
    rc, _, err = run(capsys, "generate", odd_paths[kind], "--out", tmp_path / "o")
    assert rc == 2 and WORDS[kind] in err and "Traceback" not in err


@pytest.mark.parametrize("kind", ["fifo", "device"])
def test_a_batch_input_that_is_not_a_file_is_refused_not_read(capsys, tmp_path, odd_paths, kind):
    rc, _, err = run(capsys, "evaluate", odd_paths[kind], "--out", tmp_path / "o")  # a FIFO would block a reader
    assert rc == 2 and WORDS[kind] in err and not (tmp_path / "o").exists()


def test_load_mesh_names_a_folder(odd_paths):
    from graspkit import MeshError, load_mesh

    with pytest.raises(MeshError, match="is a folder, not a file"):
        load_mesh(odd_paths["folder"])


def test_a_failed_dataset_object_is_not_reported_as_written(capsys, tmp_path):
    bad = tmp_path / "flat.obj"
    bad.write_text("v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nf 1 2 3\n")  # one triangle: no hull, the object fails
    rc, out, err = run(capsys, "dataset", bad, "--grasps-per-object", "8", "--directions", "4", "--n-sample", "1000",
                       "--gripper", "parallel_jaw", "--out", tmp_path / "o", "--no-progress")
    assert rc == 1 and "flat failed" in err
    assert "flat.h5" not in out and "no object file (every object failed)" in out
    assert not (tmp_path / "o" / "flat.h5").exists()


def test_a_number_with_an_exponent_and_no_dot_is_a_number_in_yaml(tmp_path, capsys):
    """PyYAML (YAML 1.1) reads ``7e1`` as a string; a gripper.yaml or spec reader must not."""
    from assembly.spec import _load_yaml as spec_yaml
    from graspkit.gripper import _load_yaml as gripper_yaml

    for load in (gripper_yaml, spec_yaml):
        assert load("a: 1e308\nb: 7e1\nc: -2.5E-3\nd: e5\ne: 1.5\n", "x") == {"a": 1e308, "b": 70.0, "c": -0.0025,
                                                                            "d": "e5", "e": 1.5}
    src = (ROOT / "data" / "grippers" / "franka_hand" / "gripper.yaml").read_text()
    assert "max_finger_force: 70.0 " in src
    (tmp_path / "gripper.yaml").write_text(src.replace("max_finger_force: 70.0 ", "max_finger_force: 7e1 "))
    rc, out, err = run(capsys, "gripper", "check", tmp_path / "gripper.yaml", "--trials", "0")
    assert rc == 0 and "70 N at the jaws" in out, out + err
