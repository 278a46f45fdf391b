"""The command line's conventions (issue I): light imports, one style of flags, exit codes."""
from __future__ import annotations

import json
import os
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


def _options(sub: str) -> dict[str, list[str]]:
    """``--flag -> action`` of a subcommand (``"gripper check"``: the action's own parser)."""
    parser = build_parser()
    action = next(a for a in parser._actions if a.dest == "command")
    command, *nested = sub.split()
    p = action.choices[command]
    if nested:
        p = next(a for a in p._actions if a.dest == "gripper_command").choices[nested[0]]
    return {opt: a for a in p._actions for opt in a.option_strings}


#: every command line the tests check: `gripper` as its two actions
COMMANDS = [c for c in SUBCOMMANDS if c != "gripper"] + ["gripper check", "gripper init"]

#: the subcommands that write nothing (so take no --out): argv of a run of each, checked by
#: test_what_writes_nothing_writes_nothing_but_caches; caches go under $GRASPKIT_CACHE_DIR only
WRITES_NOTHING = {
    "doctor": ["doctor", "--lock", "{lock}"],  # reads versions only
    "gripper check": ["gripper", "check", "parallel_jaw", "--trials", "2"],  # compiles the robot and runs a self-test
}
#: what each leaves in the cache folder (top-level entries)
CACHES = {"doctor": [], "gripper check": ["hulls", "robots"]}


def test_the_cli_is_the_commands_checked_here():
    assert "gripper" in SUBCOMMANDS
    opts = _options("gripper")
    assert set(opts) == {"-h", "--help"}  # `gripper` alone is its two actions, checked one by one
    assert set(WRITES_NOTHING) <= set(COMMANDS)


@pytest.mark.parametrize("sub", COMMANDS)
def test_every_subcommand_has_the_common_flags_and_hyphens(sub):
    opts = _options(sub)
    for flag in ("-v", "--verbose", "-q", "--quiet", "--help") + (() if sub in WRITES_NOTHING else ("--out",)):
        assert flag in opts, (sub, flag)
    if sub in WRITES_NOTHING:
        assert "--out" not in opts, sub  # nothing to put there
    visible = [o for o, a in opts.items() if o.startswith("--") and a.help != "==SUPPRESS=="]
    assert not [o for o in visible if "_" in o and o not in _aliases(opts, o)], (sub, visible)


@pytest.mark.parametrize("sub", sorted(WRITES_NOTHING))
def test_what_writes_nothing_writes_nothing_but_caches(sub, tmp_path):
    """Run in a fresh process from an empty working folder with an empty HOME (and no XDG_*
    folders elsewhere): afterwards both are still empty, and only the cache folder
    ($GRASPKIT_CACHE_DIR) holds what the run cached."""
    from graspkit.versions import installed_versions

    cwd, home, cache = tmp_path / "cwd", tmp_path / "home", tmp_path / "cache"
    cwd.mkdir()
    home.mkdir()
    lock = tmp_path / "lock.txt"  # the installed versions: doctor finds no difference
    lock.write_text("".join(f"{name}=={v}\n" for name, v in installed_versions().items() if v))
    env = {k: v for k, v in os.environ.items() if not k.startswith("XDG_") and k not in ("MPLCONFIGDIR",)}
    env.update(HOME=str(home), GRASPKIT_CACHE_DIR=str(cache), MUJOCO_GL="egl")
    argv = [a.replace("{lock}", str(lock)) for a in WRITES_NOTHING[sub]]
    proc = subprocess.run([sys.executable, "-m", "graspkit_cli.main", *argv], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert sorted(p.relative_to(tmp_path).as_posix() for p in cwd.rglob("*")) == []
    assert sorted(p.relative_to(tmp_path).as_posix() for p in home.rglob("*")) == []
    cached = sorted(p.name for p in cache.iterdir()) if cache.exists() else []
    assert cached == CACHES[sub]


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
