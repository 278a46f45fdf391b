"""The bad-input corpus (scripts/make_bad_inputs.py) through the real CLI: every case gets a
typed, explained error with exit code 2 naming the file, or is handled safely."""
from __future__ import annotations

import importlib.util
import json
import logging
import sys
from pathlib import Path

import pytest

from graspkit_cli.main import main

ROOT = Path(__file__).resolve().parents[2]
BOX = ROOT / "data" / "objects" / "box.obj"


def _load_corpus_module():
    spec = importlib.util.spec_from_file_location("make_bad_inputs", ROOT / "scripts" / "make_bad_inputs.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    return _load_corpus_module().make_corpus(tmp_path_factory.mktemp("corpus"))


def run(capsys, *argv):
    rc = main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


# Where trimesh's reader itself fails on a file (or reads it as nothing), the project says so with
# one of its own two sentences; which of the two depends on the trimesh release (raise, or return
# an empty or partial mesh), so either is right. What must hold: rc 2, the file named, the reason.
_UNREADABLE = ("is not a mesh file trimesh can read", "cannot read mesh file")


@pytest.mark.parametrize("case, messages", [
    ("garbage_bytes", _UNREADABLE),
    ("garbage_stl", _UNREADABLE),
    ("points_only", ("3 points and no triangles",)),
    ("empty", _UNREADABLE),
    ("nan_vertex", ("NaN",)),
    ("nan_stl", ("NaN",)),
    ("index_out_of_range", ("face indices out of range", "cannot read mesh file")),
    ("degenerate_only", ("degenerate",)),
])
def test_generate_refuses_a_bad_mesh_with_its_reason(corpus, capsys, tmp_path, case, messages):
    rc, out, err = run(capsys, "generate", corpus[case], "--out", tmp_path / "o", "--n-sample", "500")
    assert rc == 2, err
    assert any(m in err for m in messages), err
    assert corpus[case].name in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()  # nothing written for a refused input


def test_a_millimetre_mesh_warns_once_with_the_cli_spelling(corpus, capsys, tmp_path, caplog):
    with caplog.at_level(logging.WARNING):
        rc, out, err = run(capsys, "generate", corpus["millimetres"], "--out", tmp_path / "o", "--n-sample", "500")
    warnings = [r.getMessage() for r in caplog.records if "largest extent" in r.getMessage()]
    assert len(warnings) == 1, warnings
    assert "--scale 0.001" in warnings[0] and corpus["millimetres"].name in warnings[0]
    assert not [r for r in caplog.records if "scale=0.001" in r.getMessage() and "--scale" not in r.getMessage()]
    rc, out, err = run(capsys, "generate", corpus["millimetres"], "--scale", "0.001", "--out", tmp_path / "o2",
                       "--n-sample", "2000")
    assert rc == 0 and "millimetres" not in err


@pytest.mark.parametrize("argv, message", [
    (["--top-k", "0"], "--top-k"), (["--n-sample", "-3"], "--n-sample"), (["--scale", "0"], "--scale"),
    (["--scale", "nan"], "--scale"), (["--approach", "0", "0", "0"], "non-zero direction"),
    (["--approach", "nan", "0", "1"], "--approach"),
])
def test_generate_refuses_bad_arguments(capsys, tmp_path, argv, message):
    rc, out, err = run(capsys, "generate", BOX, *argv, "--out", tmp_path / "o")
    assert rc == 2 and message in err
    assert not (tmp_path / "o").exists()


def test_a_tiny_approach_is_still_a_direction(capsys, tmp_path):
    rc, out, err = run(capsys, "generate", BOX, "--approach", "1e-12", "0", "0", "--out", tmp_path / "o",
                       "--n-sample", "3000", "--gripper", "parallel_jaw")
    assert rc in (0, 1) and "error" not in err  # a direction: the run happens (rc 1 = no grasp from the side)
    summary = json.loads((tmp_path / "o" / "grasps.json").read_text())
    assert summary["approach"] == [1e-12, 0.0, 0.0]
    rc2, _, _ = run(capsys, "generate", BOX, "--approach", "1", "0", "0", "--out", tmp_path / "x", "--n-sample", "3000",
                    "--gripper", "parallel_jaw")
    unit = json.loads((tmp_path / "x" / "grasps.json").read_text())
    assert rc2 == rc and summary["n_grasps"] == unit["n_grasps"] > 0
    assert [g["pose"] for g in summary["grasps"]] == [g["pose"] for g in unit["grasps"]]  # the same as +x


@pytest.mark.parametrize("command", ["generate", "evaluate", "annotate", "demo", "export", "assemble"])
def test_out_pointing_at_a_file_fails_before_any_work(capsys, tmp_path, command, monkeypatch):
    monkeypatch.setenv("GRASPKIT_CACHE_DIR", str(tmp_path / "cache"))
    target = tmp_path / "taken"
    target.write_text("mine")
    args = {"generate": [BOX], "evaluate": [BOX], "annotate": [BOX], "demo": [BOX],
            "export": [tmp_path, "--format", "acronym"], "assemble": [ROOT / "data" / "grippers" / "README.md"]}[command]
    rc, out, err = run(capsys, command, *args, "--out", target)
    assert rc == 2, err
    assert "exists and is not a folder" in err and str(target) in err
    assert target.read_text() == "mine"
    assert not (tmp_path / "cache").exists()  # no hull, pair or robot was computed


def test_evaluate_checks_its_arguments_up_front(capsys, tmp_path, corpus):
    base = ["evaluate", BOX, "--out", tmp_path / "o"]
    for extra, msg in [(["--approach", "0", "0", "0"], "non-zero direction"), (["--workers", "0"], "--workers"),
                       (["--timeout", "-1"], "--timeout"), (["--gripper", "no_such_gripper"], "unknown gripper"),
                       (["--gripper", corpus["gripper_malformed"]], "gripper_malformed.yaml"),
                       (["--gripper", corpus["gripper_binary"]], "gripper_binary.yaml"),
                       (["--scales", corpus["scales_binary"]], "scales_binary.csv"),
                       (["--scales", corpus["scales_bad_column"]], "'object' and 'scale'"),
                       (["--scales", corpus["scales_bad_value"]], "positive")]:
        rc, out, err = run(capsys, *base, *extra)
        assert rc == 2 and msg in err and "Traceback" not in err, (extra, err)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("case, message", [("spec_garbage", "not a UTF-8 text file"),
                                           ("spec_malformed", "cannot read the spec"),
                                           ("spec_not_mapping", "must be a mapping")])
def test_assemble_names_the_bad_spec(corpus, capsys, tmp_path, case, message):
    rc, out, err = run(capsys, "assemble", corpus[case], "--out", tmp_path / "o")
    assert rc == 2 and message in err and corpus[case].name in err


def test_bare_graspkit_shows_help_and_version(capsys):
    rc, out, err = run(capsys)
    assert rc == 0 and "generate" in out and "exit codes" in out
    rc, out, err = run(capsys, "--version")
    assert rc == 0 and out.startswith("graspkit ")
