"""Hardening, round two: linear-time XML pre-scans, deeply nested YAML, non-finite URDF numbers,
file modes under the umask, unknown gripper.yaml keys.

The hostile inputs are about 1 MB: the old quadratic scans ran for many minutes on them (390 KB of
repeated ``<!DOCTYPE a [`` took 107 s), so a regression shows up as a hang, not as a timing assert.
"""
from __future__ import annotations

import json
import logging
import os
import re
import shutil
import stat
from pathlib import Path

import numpy as np
import pytest

from assembly import URDFAssemblyManager, URDFError
from assembly.errors import AssemblyError
from assembly.spec import load_assembly_spec
from assembly.tree import read_tree
from assembly.xmlio import atomic_write_bytes as assembly_atomic_write, file_mode, parse_xml_bytes, parse_xml_file
from graspkit import fileio
from graspkit.errors import GripperError, MeshError
from graspkit.gripper import gripper_from_copy, load_gripper
from graspkit_cli.main import main

ROOT = Path(__file__).resolve().parents[2]
BOX = ROOT / "data" / "objects" / "box.obj"
PARALLEL_JAW = ROOT / "data" / "grippers" / "parallel_jaw"
MB = 1 << 20


def run(capsys, *argv):
    rc = main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _spec(tmp_path: Path, urdf: Path, name: str = "spec.yaml") -> Path:
    spec = tmp_path / name
    spec.write_text(f"components:\n  - type: arm\n    urdf: {urdf}\n")
    return spec


# ----------------------------------------------------------------------------- 2: linear scans
@pytest.mark.parametrize("fragment", [b"<!DOCTYPE a [", b"<!DOCTYPE a [ ]", b"<!DOCTYPE a "])
def test_a_megabyte_of_doctype_openings_is_refused_as_malformed(fragment, tmp_path, caplog):
    data = fragment * (MB // len(fragment))
    with pytest.raises(URDFError, match="malformed XML"):
        parse_xml_bytes(data, "doctypes.urdf")
    path = tmp_path / "doctypes.urdf"
    path.write_bytes(data)
    with caplog.at_level(logging.ERROR, logger="assembly"):
        assert URDFAssemblyManager().add_component("arm", path) is False
    assert any("malformed XML" in r.getMessage() and str(path) in r.getMessage() for r in caplog.records)


def test_assemble_cli_refuses_the_doctype_file_with_exit_2(tmp_path, capsys):
    urdf = tmp_path / "doctypes.urdf"
    urdf.write_bytes(b"<!DOCTYPE a [" * (MB // 13))
    rc, out, err = run(capsys, "assemble", _spec(tmp_path, urdf), "--out", tmp_path / "out")
    assert rc == 2, err
    assert "malformed XML" in err and str(urdf) in err and "Traceback" not in err
    assert not (tmp_path / "out" / "assembly_robot.urdf").exists()


def test_entity_declarations_are_still_found_by_the_pre_scan():
    # the linear pre-scan (before libxml2 sees the body) still finds the declarations in the subset
    doc = b'<!DOCTYPE r [<!ENTITY a "' + b"x" * 1000 + b'">]><robot name="r"><link name="&a;"/></robot>'
    with pytest.raises(URDFError, match="declares XML entities in its DOCTYPE"):
        parse_xml_bytes(doc, "ent.urdf")
    with pytest.raises(URDFError, match="entit"):  # a parameter entity, also declared in the subset
        parse_xml_bytes(b'<!DOCTYPE r [ <!ENTITY % p "x"> ]><robot name="r"><link name="a"/></robot>', "pe.urdf")


def test_undeclared_prefixes_with_a_megabyte_of_unclosed_openers_in_cdata(caplog):
    # the prefix repair scans the text: unclosed '<?' and '<' + blanks inside CDATA are well-formed
    # XML, and made the old patterns (``<\?.*?\?>``, ``<\s*/?\s*``) quadratic
    doc = (b"<robot name='r'><link name='a'/><drake:x v='1'/><![CDATA[" + b"<?" * (MB // 4)
           + b"<!--" * (MB // 8) + b"<" + b" " * (MB // 2) + b"]]></robot>")
    with caplog.at_level(logging.WARNING, logger="assembly"):
        root = parse_xml_bytes(doc, "cdata.urdf")
    assert [el.get("name") for el in root.findall("link")] == ["a"]
    assert not [el for el in root.iter() if isinstance(el.tag, str) and "drake" in el.tag]
    assert any("['drake']" in r.getMessage() for r in caplog.records)


def test_the_prefix_repair_finds_the_root_after_a_megabyte_of_unclosed_openers():
    from assembly.xmlio import _declare_prefixes

    for junk in (b"<?", b"<!--", b"< "):
        data = junk * (MB // len(junk)) + b"<robot name='r'><x:a/></robot>"
        fixed = _declare_prefixes(data, ["x"])
        assert fixed.startswith(data[:-len(b" name='r'><x:a/></robot>")] + b' xmlns:x="'), junk


def test_an_unclosed_xml_declaration_with_many_versions_is_refused(tmp_path):
    from sim_eval.assets import read_urdf

    path = tmp_path / "decl.urdf"
    path.write_bytes(b"<?xml " + b"version='' " * (MB // 11))
    with pytest.raises(MeshError, match="decl.urdf"):
        read_urdf(path)
    # the pybullet_data habit this code exists for still works: version 0.0 is dropped
    path.write_bytes(b'<?xml version="0.0" ?>\n<robot name="r"><link name="a"/></robot>')
    assert read_urdf(path).get("name") == "r"


# ------------------------------------------------------------------------- 7: deeply nested YAML
NESTED = "[" * 5000 + "]" * 5000


def _gripper_copy(tmp_path: Path, extra: str = "") -> Path:
    folder = tmp_path / "grip"
    shutil.copytree(PARALLEL_JAW, folder)
    path = folder / "gripper.yaml"
    path.write_text(path.read_text() + extra)
    return path


@pytest.mark.parametrize("text, reason", [
    (f"name: x\nkinematics: {NESTED}\n", "nests too deeply"),
    ("name: x\nbox_model: " + "[" * 5000 + "\n", "nests too deeply"),  # unclosed: the parser recursed
    ("name: x\nbox_model: " + "[" * 40 + "1" + "]" * 40 + "\n", "nests too deeply"),  # parses, still too deep
    ("name: x\nbox_model: &a [*a]\n", "nests too deeply"),  # an alias that contains itself
    ("a0: &a0 [1,1,1,1,1,1,1,1,1,1]\n"
     + "".join(f"a{i}: &a{i} [" + ",".join([f"*a{i - 1}"] * 10) + "]\n" for i in range(1, 9)),
     "expands to more than"),  # 10^9 values from a few lines
])
def test_nested_gripper_yaml_raises_gripper_error(tmp_path, text, reason):
    path = tmp_path / "gripper.yaml"
    path.write_text(text)
    with pytest.raises(GripperError, match=reason) as info:
        load_gripper(path)
    assert str(path) in str(info.value)
    with pytest.raises(GripperError, match=reason):  # the copy `graspkit export` re-reads
        gripper_from_copy(text, path)


def test_generate_with_a_nested_gripper_exits_2_with_one_line(tmp_path, capsys):
    grip = tmp_path / "gripper.yaml"
    grip.write_text(f"name: x\nkinematics: {NESTED}\n")
    rc, out, err = run(capsys, "generate", BOX, "--gripper", grip, "--out", tmp_path / "o", "--n-sample", "500")
    assert rc == 2, err
    assert err.strip().splitlines() == [err.strip()] and "nests too deeply" in err and str(grip) in err
    assert "Traceback" not in err + out
    assert not (tmp_path / "o").exists()


def test_gripper_check_reports_a_nested_gripper_as_a_failed_check(tmp_path, capsys):
    grip = tmp_path / "gripper.yaml"
    grip.write_text(f"name: x\nkinematics: {NESTED}\n")
    rc, out, err = run(capsys, "gripper", "check", grip, "--trials", "0")
    assert rc == 1, out + err  # gripper check: 1 = a check failed, with one message per problem
    fails = [line for line in out.splitlines() if line.startswith("FAIL")]
    assert len(fails) == 1 and "nests too deeply" in fails[0]
    assert "Traceback" not in out + err


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    """A real one-object batch of `graspkit evaluate`, written under umask 022."""
    out = tmp_path_factory.mktemp("round2_batch") / "batch"
    old = os.umask(0o022)
    try:
        rc = main(["evaluate", str(BOX), "--gripper", "parallel_jaw", "--top-k", "1", "--n-sample", "3000",
                   "--workers", "1", "--no-progress", "--out", str(out), "-q"])
    finally:
        os.umask(old)
    assert rc == 0
    return out


def test_export_skips_a_record_whose_stored_gripper_nests_too_deeply(batch, tmp_path, capsys):
    copy = tmp_path / "batch"
    shutil.copytree(batch, copy)
    results = copy / "objects" / "box" / "results.json"
    rec = json.loads(results.read_text())
    assert rec["status"] == "ok" and rec["gripper_yaml"]
    rec["gripper_yaml"] = f"name: x\nkinematics: {NESTED}\n"  # the stored copy `graspkit export` re-reads
    results.write_text(json.dumps(rec))
    rc, out, err = run(capsys, "export", copy, "--format", "graspgen", "--out", tmp_path / "x")
    assert rc == 1, out + err  # export: 1 = no object could be exported
    skipped = [line for line in (out + err).splitlines() if line.startswith("skipped box:")]
    assert len(skipped) == 1 and "nests too deeply" in skipped[0]
    assert "Traceback" not in out + err


@pytest.mark.parametrize("components, reason", [
    (NESTED, "nests too deeply"),
    ("[" * 5000, "nests too deeply"),
    ("&a [*a]", "nests too deeply"),
])
def test_nested_assembly_spec_raises_assembly_error_and_assemble_exits_2(tmp_path, capsys, components, reason):
    spec = tmp_path / "spec.yaml"
    spec.write_text(f"components: {components}\n")
    with pytest.raises(AssemblyError, match=reason) as info:
        load_assembly_spec(spec)
    assert str(spec) in str(info.value)
    rc, out, err = run(capsys, "assemble", spec, "--out", tmp_path / "out")
    assert rc == 2, err
    assert err.strip().splitlines() == [err.strip()] and reason in err and "Traceback" not in err


def test_a_nested_signature_file_is_rebuilt_not_a_crash(tmp_path):
    urdf = tmp_path / "r.urdf"
    urdf.write_text("<robot name='r'><link name='a'/></robot>")
    mgr = URDFAssemblyManager()
    assert mgr.add_component("arm", urdf)
    out = tmp_path / "out" / "robot.urdf"
    mgr.merge_urdfs(out)
    sig = out.with_name(out.name + ".signature.json")
    sig.write_text("[" * 100000)
    mgr.merge_urdfs(out)  # unreadable signature: rebuilt (with a warning)
    assert sig.read_text().startswith("{")


# ------------------------------------------------------------------- 8: non-finite URDF numbers
def _robot(joint_extra: str = "", link_extra: str = "", origin: str = 'xyz="0 0 0.1" rpy="0 0 0"') -> str:
    return f"""<robot name="r">
  <link name="base"/>
  <link name="tip">{link_extra}</link>
  <joint name="j_bad" type="revolute">
    <parent link="base"/><child link="tip"/>
    <origin {origin}/>
    <axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/>
    {joint_extra}
  </joint>
</robot>"""


def test_a_joint_origin_of_nan_and_inf_is_refused_naming_the_joint(tmp_path, caplog):
    path = tmp_path / "nan.urdf"
    path.write_text(_robot(origin='xyz="nan 0 inf"'))
    with pytest.raises(URDFError, match=r"joint 'j_bad': <origin xyz> is 'nan 0 inf', which is not finite"):
        read_tree(parse_xml_file(path), str(path))
    mgr = URDFAssemblyManager()
    with caplog.at_level(logging.ERROR, logger="assembly"):
        assert mgr.add_component("arm", path) is False
    msgs = [r.getMessage() for r in caplog.records if r.levelno == logging.ERROR]
    assert any("j_bad" in m and "<origin xyz>" in m and str(path) in m for m in msgs), msgs
    with pytest.raises(AssemblyError, match="no components"):
        mgr.merge_urdfs(tmp_path / "out" / "robot.urdf")


def test_assemble_cli_exits_2_on_a_non_finite_joint_origin(tmp_path, capsys):
    urdf = tmp_path / "nan.urdf"
    urdf.write_text(_robot(origin='xyz="nan 0 inf"'))
    rc, out, err = run(capsys, "assemble", _spec(tmp_path, urdf), "--out", tmp_path / "out")
    assert rc == 2, err
    assert "j_bad" in err and "<origin xyz>" in err and "not finite" in err and "Traceback" not in err
    assert not list(tmp_path.glob("out/*.urdf"))


@pytest.mark.parametrize("kw, owner, what", [
    (dict(origin='xyz="0 0 0" rpy="0 nan 0"'), "joint 'j_bad'", "<origin rpy>"),
    (dict(joint_extra='<axis xyz="0 0 inf"/>'), "joint 'j_bad'", "<axis xyz>"),
    (dict(joint_extra='<limit lower="-inf" upper="1" effort="1" velocity="1"/>'), "joint 'j_bad'", "<limit lower>"),
    (dict(joint_extra='<limit lower="-1" upper="nan" effort="1" velocity="1"/>'), "joint 'j_bad'", "<limit upper>"),
    (dict(joint_extra='<limit lower="-1" upper="1" effort="inf" velocity="1"/>'), "joint 'j_bad'", "<limit effort>"),
    (dict(joint_extra='<limit lower="-1" upper="1" effort="1" velocity="NaN"/>'), "joint 'j_bad'", "<limit velocity>"),
    (dict(joint_extra='<mimic joint="j_bad" multiplier="inf"/>'), "joint 'j_bad'", "<mimic multiplier>"),
    (dict(joint_extra='<mimic joint="j_bad" offset="nan"/>'), "joint 'j_bad'", "<mimic offset>"),
    (dict(link_extra='<inertial><origin xyz="nan 0 0"/><mass value="1"/></inertial>'), "link 'tip'", "<origin xyz>"),
    (dict(link_extra='<inertial><mass value="inf"/></inertial>'), "link 'tip'", "<mass value>"),
    (dict(link_extra='<inertial><mass value="1"/><inertia ixx="nan" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>'
                     '</inertial>'), "link 'tip'", "<inertia ixx>"),
])
def test_non_finite_numbers_are_refused_naming_the_owner_and_attribute(tmp_path, kw, owner, what):
    path = tmp_path / "bad.urdf"
    path.write_text(_robot(**kw))
    with pytest.raises(URDFError) as info:
        read_tree(parse_xml_file(path), str(path))
    msg = str(info.value)
    assert str(path) in msg and owner in msg and what in msg and "not finite" in msg


def test_numbers_that_are_not_numbers_or_the_wrong_count_are_refused(tmp_path):
    for origin, why in (('xyz="a b c"', "not three numbers"), ('xyz="0 0"', "2 value(s), not three numbers")):
        path = tmp_path / "bad.urdf"
        path.write_text(_robot(origin=origin))
        with pytest.raises(URDFError, match=re.escape(why)):
            read_tree(parse_xml_file(path), str(path))
    path.write_text(_robot())  # the well-formed one is fine
    assert read_tree(parse_xml_file(path), str(path)).joints == {"j_bad": ("base", "tip")}


# ------------------------------------------------------------------------- 10: modes and umask
def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.fixture(params=[0o022, 0o077, 0o002])
def umask(request):
    old = os.umask(request.param)
    try:
        yield request.param
    finally:
        os.umask(old)


def test_current_umask_reads_it_without_changing_it(umask):
    assert fileio.current_umask() == umask
    assert file_mode() == 0o666 & ~umask
    assert os.umask(umask) == umask  # unchanged by the reads


def test_graspkit_atomic_writers_honour_the_umask(tmp_path, umask):
    want = 0o666 & ~umask
    paths = [fileio.atomic_write_bytes(tmp_path / "a.bin", b"x"), fileio.atomic_write_text(tmp_path / "a.md", "x"),
             fileio.atomic_write_json(tmp_path / "a.json", {"a": 1}),
             fileio.atomic_write_npz(tmp_path / "a.npz", {"a": np.zeros(2)})]
    assert {p.name: oct(_mode(p)) for p in paths} == {p.name: oct(want) for p in paths}
    fileio.atomic_write_text(tmp_path / "a.md", "replaced")  # a replaced file too
    assert _mode(tmp_path / "a.md") == want


def test_assembly_writes_honour_the_umask(tmp_path, umask):
    want = 0o666 & ~umask
    assembly_atomic_write(tmp_path / "a.urdf", b"<robot/>")
    assert _mode(tmp_path / "a.urdf") == want
    shutil.copy(BOX, tmp_path / "box.obj")
    urdf = tmp_path / "r.urdf"
    urdf.write_text("<robot name='r'><link name='a'><visual><geometry><mesh filename='box.obj'/></geometry>"
                    "</visual><collision><geometry><mesh filename='box.obj'/></geometry></collision></link></robot>")
    mgr = URDFAssemblyManager()
    assert mgr.add_component("arm", urdf)
    out = tmp_path / "out" / "robot.urdf"
    mgr.merge_urdfs(out)
    files = [p for p in out.parent.rglob("*") if p.is_file()]
    assert len(files) >= 3  # the URDF, its signature, the mesh(es)
    assert {str(p.relative_to(out.parent)): oct(_mode(p)) for p in files} == \
        {str(p.relative_to(out.parent)): oct(want) for p in files}


def test_generate_cli_outputs_honour_the_umask(tmp_path, capsys, fresh_cache):
    old = os.umask(0o022)
    try:
        rc, out, err = run(capsys, "generate", BOX, "--out", tmp_path / "o", "--n-sample", "500", "-q")
    finally:
        os.umask(old)
    assert rc == 0, err
    written = sorted(p for root in (tmp_path / "o", fresh_cache) for p in root.rglob("*") if p.is_file())
    assert {p.name for p in written} >= {"grasps.json", "grasps.npz"}
    assert {str(p): oct(_mode(p)) for p in written} == {str(p): "0o644" for p in written}


def test_evaluate_cli_outputs_honour_the_umask(batch):
    written = sorted(p for p in batch.rglob("*") if p.is_file())
    assert {p.suffix for p in written} >= {".json", ".npz", ".md", ".csv", ".png"}
    assert {str(p): oct(_mode(p)) for p in written} == {str(p): "0o644" for p in written}


def test_the_robot_cache_folder_honours_the_umask(tmp_path):
    from sim_eval.physics.scene import robot_urdf

    old = os.umask(0o022)
    try:
        path = robot_urdf(load_gripper("parallel_jaw"), tmp_path / "robots")
    finally:
        os.umask(old)
    assert _mode(path.parent) == 0o755
    assert {p.name: oct(_mode(p)) for p in path.parent.rglob("*") if p.is_file()} == \
        {p.name: "0o644" for p in path.parent.rglob("*") if p.is_file()}


# ------------------------------------------------------------- 11: unknown gripper.yaml keys
def test_unknown_top_level_gripper_keys_are_warned_about(tmp_path, caplog):
    path = _gripper_copy(tmp_path, "colour: red\nmax_force: 3\naxes: {approach: [0, 0, 1]}\n")
    with caplog.at_level(logging.WARNING, logger="graspkit.gripper"):
        grip = load_gripper(path)
    assert grip.name == "parallel_jaw"
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1, warnings
    # 'axes' is a version-2 key: in this version-1 file it is ignored too
    assert str(path) in warnings[0] and "['axes', 'colour', 'max_force']" in warnings[0]


def test_shipped_grippers_have_no_unknown_keys(caplog):
    with caplog.at_level(logging.WARNING, logger="graspkit.gripper"):
        for name in ("parallel_jaw", "franka_hand", "robotiq_2f_85", "schunk_egk40"):
            try:
                load_gripper(name)
            except GripperError as exc:  # a gripper whose package is not installed
                assert "not installed" in str(exc)
    assert not [r for r in caplog.records if "not part of" in r.getMessage()]
