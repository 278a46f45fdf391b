"""The command line's conventions (issue I): light imports, one style of flags, exit codes."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from graspkit_cli.main import SUBCOMMANDS, build_parser, main

HEAVY = ("mujoco", "rerun", "open3d", "ray", "torch", "trimesh", "coacd", "viser", "matplotlib")


@pytest.mark.parametrize("argv", [["generate", "--help"], ["evaluate", "--help"], ["--help"], []])
def test_help_imports_no_heavy_package(argv):
    code = ("import sys, json\nfrom graspkit_cli.main import main\nrc = main(%r)\n"
            "print(json.dumps([rc, sorted(m for m in %r if m in sys.modules)]))" % (argv, HEAVY))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    rc, loaded = json.loads(proc.stdout.strip().splitlines()[-1])
    assert rc == 0 and loaded == [], (loaded, proc.stderr)


def _options(sub) -> dict[str, list[str]]:
    parser = build_parser()
    action = next(a for a in parser._actions if a.dest == "command")
    p = action.choices[sub]
    nested = [a for a in p._actions if a.dest == "gripper_command"]
    if nested:  # `graspkit gripper check|init`: the actions' own parsers (init's flags checked here)
        p = nested[0].choices["init"]
    return {opt: a for a in p._actions for opt in a.option_strings}


WRITES_NOTHING = {"doctor"}  # reads versions only; (`gripper check` only reads too, but `gripper init` is the one checked)


@pytest.mark.parametrize("sub", SUBCOMMANDS)
def test_every_subcommand_has_the_common_flags_and_hyphens(sub):
    opts = _options(sub)
    for flag in ("-v", "--verbose", "-q", "--quiet", "--help") + (() if sub in WRITES_NOTHING else ("--out",)):
        assert flag in opts, (sub, flag)
    visible = [o for o, a in opts.items() if o.startswith("--") and a.help != "==SUPPRESS=="]
    assert not [o for o in visible if "_" in o and o not in _aliases(opts, o)], (sub, visible)


def _aliases(opts, flag):
    """A flag that is an alias of a hyphenated one (annotate's old spellings)."""
    a = opts[flag]
    return [o for o in a.option_strings if "_" in o and any("-" in p[2:] for p in a.option_strings)]


def test_annotate_accepts_the_old_underscore_spellings():
    p = build_parser()
    new = p.parse_args(["annotate", "m.obj", "--viser-port", "9000", "--n-sample", "10", "--max-length", "0.2"])
    old = p.parse_args(["annotate", "--mesh_path", "m.obj", "--viser_port", "9000", "--n_sample", "10",
                        "--max_length", "0.2"])
    assert (new.viser_port, new.n_sample, new.max_length) == (old.viser_port, old.n_sample, old.max_length) == (9000, 10, 0.2)
    assert new.mesh == "m.obj" and old.mesh_path == "m.obj"


def test_defaults_are_shown_and_exit_codes_documented(capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "250")
    assert main(["evaluate", "--help"]) == 0
    out = capsys.readouterr().out
    assert "(default: 10)" in out and "(default: franka_hand)" in out and "(default: 0 0 -1)" in out
    assert "(default: None)" not in out and "(default: False)" not in out and "MuJoCo" in out
    assert "0 done" in out and "2 bad arguments" in out


def test_verbose_after_the_subcommand_sets_the_log_level(tmp_path):
    import logging

    assert main(["generate", "/nonexistent.obj", "-v", "--out", str(tmp_path / "o")]) == 2
    assert logging.getLogger().level == logging.INFO
    assert main(["generate", "/nonexistent.obj", "-q", "--out", str(tmp_path / "o")]) == 2
    assert logging.getLogger().level == logging.ERROR
    assert main(["-q", "generate", "/nonexistent.obj", "--out", str(tmp_path / "o")]) == 2
    assert logging.getLogger().level == logging.ERROR


def test_dataset_refuses_a_depth_jitter_outside_zero_to_one(tmp_path, capsys):
    for bad in ("1.5", "-0.1", "nan", "deep"):
        assert main(["dataset", str(tmp_path), "--depth-jitter", bad, "--out", str(tmp_path / "o")]) == 2
        assert "--depth-jitter" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()  # refused before any work or output
