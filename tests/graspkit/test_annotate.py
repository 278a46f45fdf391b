"""annotate() without a browser: server lifecycle (timeout, busy port, Ctrl-C), the page's
callbacks driven directly, the annotation cache and its pickup by generate()."""
from __future__ import annotations

import json
import logging
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from graspkit import AntipodalSamplerCfg, GraspGenerator, GraspGeneratorCfg
from graspkit.errors import AnnotationError, GraspkitError
from graspkit.selection import Camera

ROOT = Path(__file__).resolve().parents[2]
BOX = ROOT / "data" / "objects" / "box.obj"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def port_is_free(port: int) -> bool:
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
            return True
        except OSError:
            return False


def wait_serving(port: int, timeout: float) -> bool:
    """True once the page answers an HTTP GET (a bare TCP probe makes websockets log an error)."""
    import urllib.request

    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2) as r:
                if r.status == 200:
                    return True
        except OSError:
            pass
        time.sleep(0.2)
    return False


def make_gen(mesh, port, seed=4242, n_sample=3000, **kw):
    v, f = mesh
    cfg = GraspGeneratorCfg(viser_port=port, antipodal_sampler_cfg=AntipodalSamplerCfg(n_sample=n_sample, seed=seed), **kw)
    return GraspGenerator(v, f, cfg)


def test_error_type():
    assert issubclass(AnnotationError, GraspkitError) and issubclass(AnnotationError, RuntimeError)


def test_timeout_stops_server_and_frees_port(box_mesh):
    import viser  # noqa: F401  (installed by make setup: a missing one must fail)
    port = free_port()
    gen = make_gen(box_mesh, port)
    t0 = time.monotonic()
    with pytest.raises(AnnotationError, match="no selection was confirmed within the timeout of 1 s"):
        gen.annotate(timeout=1.0)
    assert time.monotonic() - t0 < 15
    assert port_is_free(port)
    assert gen.antipodal_pairs is None
    with pytest.raises(ValueError):
        gen.annotate(timeout=-1)


def test_port_in_use_names_the_port(box_mesh):
    import viser  # noqa: F401  (installed by make setup: a missing one must fail)
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        gen = make_gen(box_mesh, port)
        with pytest.raises(AnnotationError, match=f"port {port} on 127.0.0.1 is already in use"):
            gen.annotate(timeout=5)


def test_graspkit_imports_without_viser():
    code = (
        "import sys; sys.modules['viser'] = None\n"
        "import graspkit, graspkit.annotate, graspkit.selection\n"
        "from graspkit.errors import AnnotationError\n"
        "v, f = graspkit.load_mesh(sys.argv[1])\n"
        "g = graspkit.GraspGenerator(v, f, use_cache=False)\n"
        "try:\n"
        "    g.annotate(timeout=1)\n"
        "except AnnotationError as e:\n"
        "    print('OK', e)\n"
    )
    r = subprocess.run([sys.executable, "-c", code, str(BOX)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "OK annotate() needs viser: pip install viser" in r.stdout


class _FakeCamera:
    def __init__(self, cam: Camera):
        self.position, self.wxyz, self.fov, self.aspect = np.array(cam.position), np.array(cam.wxyz), cam.fov, cam.aspect


class _FakeEvent:
    def __init__(self, cam: Camera, lo, hi):
        self.client = type("C", (), {"camera": _FakeCamera(cam)})()
        self.screen_min, self.screen_max = lo, hi


def test_page_callbacks_select_replace_confirm(mug_mesh, caplog):
    """Drive the server's callbacks with synthetic rect-select events (the browser test does
    the real thing): empty rectangle, a selection, a replacing one, confirm, cache entries."""
    import viser  # noqa: F401  (installed by make setup: a missing one must fail)
    from graspkit.annotate import Annotator

    gen = make_gen(mug_mesh, free_port(), seed=4243)
    gen.clear_annotation()
    c = gen.centroid.numpy()
    cam = Camera.looking_at(c + [0.0, -0.3, 0.0], c, (0, 0, 1), aspect=1.6)
    ann = Annotator(gen)
    ann.start()
    try:
        ann._confirm()  # nothing selected: a message, no result
        assert ann.result is None and "nothing selected" in ann._status.content
        ann._arm()
        ann._on_rect(_FakeEvent(cam, (0.0, 0.0), (0.02, 0.02)))
        assert ann._selection is None and "no face" in ann._status.content
        ann._on_rect(_FakeEvent(cam, (0.0, 0.0), (0.45, 1.0)))  # left part: the body
        first = ann._selection["face_ids"]
        ann._on_rect(_FakeEvent(cam, (0.6, 0.0), (1.0, 1.0)))  # replaces it: the handle side
        sel = ann._selection
        assert not np.intersect1d(first, sel["face_ids"]).size
        assert gen.antipodal_pairs is None  # stored only on confirm
        ann._confirm()
        res = ann.result
    finally:
        ann.stop()
    assert res is not None and res.selections == 3
    assert torch.equal(res.pairs, gen.antipodal_pairs) and res.pairs.shape[0] > 0
    assert np.array_equal(res.face_ids, sel["face_ids"])
    assert bool((res.pairs[:, 1, 0] > float(c[0])).all())  # sampled points right of the centroid
    # Same disk entry as a scripted region call; the annotation entry for whole-mesh calls.
    again = make_gen(mug_mesh, free_port(), seed=4243)
    p = again.generate(face_indices=res.face_ids)
    assert again.last_from_cache and torch.equal(p, res.pairs)
    plain = again.generate()  # off by default: no hidden state changes a result
    assert not again.last_from_annotation and not torch.equal(plain, res.pairs)
    with caplog.at_level(logging.INFO, logger="graspkit.generator"):
        whole = again.generate(use_annotation=True)
    assert again.last_from_annotation and torch.equal(whole, res.pairs)
    assert "annotated antipodal pairs" in caplog.text
    again.generate(use_annotation=False)
    assert not again.last_from_annotation
    other = make_gen(mug_mesh, free_port(), seed=4244)  # other sampler settings: not used
    other.generate(use_annotation=True)
    assert not other.last_from_annotation
    assert again.clear_annotation() and not again.clear_annotation()
    again.generate(use_annotation=True)
    assert not again.last_from_annotation


def test_annotation_cache_needs_cache_and_valid_file(box_mesh, tmp_path, monkeypatch):
    monkeypatch.setenv("GRASPKIT_CACHE_DIR", str(tmp_path))
    gen = make_gen(box_mesh, 15531, seed=1)
    pairs = torch.zeros((3, 2, 3))
    gen.save_annotation(pairs, np.array([0, 1]))
    assert gen.load_annotation()["pairs"].shape == (3, 2, 3)
    # A file with wrong contents is ignored (and logged), not trusted.
    np.savez(gen.annotation_cache_path(), pairs=np.zeros((2, 3)), face_ids=np.array([99]))
    assert gen.load_annotation() is None
    nocache = GraspGenerator(*box_mesh, gen.cfg, use_cache=False)
    nocache.save_annotation(pairs, np.array([0]))
    nocache.generate(use_annotation=True)
    assert not nocache.last_from_annotation


def _sigint_default() -> None:
    # a suite started as a background job (`make test &`, nohup ... &) runs with SIGINT ignored, and
    # a child inherits that: Python then installs no KeyboardInterrupt handler and the Ctrl-C test
    # waits out its timeout; the CLI under test gets the disposition an interactive shell gives it
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _cli(*args):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen(
        [sys.executable, "-m", "graspkit_cli.main", "annotate", *args], cwd=ROOT, env=env,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_sigint_default,
    )


def test_cli_ctrl_c_ends_cleanly(tmp_path):
    import viser  # noqa: F401  (installed by make setup: a missing one must fail)
    port = free_port()
    proc = _cli("--mesh_path", str(BOX), "--viser_port", str(port), "--n_sample", "2000", "--out", str(tmp_path))
    try:
        assert wait_serving(port, 90), "the annotate server did not start"
        time.sleep(0.3)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 2, (out, err)
    assert "graspkit annotate: error: annotate(): interrupted (Ctrl-C) before a selection was confirmed" in err
    assert "Traceback" not in err
    assert port_is_free(port)


def test_cli_timeout_and_busy_port(tmp_path):
    import viser  # noqa: F401  (installed by make setup: a missing one must fail)
    port = free_port()
    proc = _cli("--mesh_path", str(BOX), "--viser_port", str(port), "--timeout", "1", "--out", str(tmp_path))
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 2 and "within the timeout of 1 s" in err, (out, err)
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        proc = _cli("--mesh_path", str(BOX), "--viser_port", str(port), "--out", str(tmp_path))
        out, err = proc.communicate(timeout=120)
    assert proc.returncode == 2 and f"port {port} on 127.0.0.1 is already in use" in err, (out, err)


def test_cli_generate_says_it_uses_the_annotation(box_mesh, tmp_path, monkeypatch, capsys, caplog):
    """What `graspkit annotate` stores, `graspkit generate` with the same settings picks up."""
    from graspkit_cli.main import main

    monkeypatch.setenv("GRASPKIT_CACHE_DIR", str(tmp_path / "cache"))
    # The sampler settings `graspkit generate --gripper parallel_jaw --n-sample 3000` uses (seed 0, default lengths).
    gen = make_gen(box_mesh, 15531, seed=0)
    ids = np.array([0, 1])  # one side of the box
    pairs = gen.generate(face_indices=ids)
    gen.save_annotation(pairs, ids)
    # parallel_jaw: its largest opening is the sampler's default max_length (0.1 m)
    rc = main(["generate", str(BOX), "--n-sample", "3000", "--gripper", "parallel_jaw", "--out", str(tmp_path / "plain")])
    assert rc in (0, 1) and json.loads((tmp_path / "plain" / "grasps.json").read_text())["annotation"] is False
    assert "annotated" not in capsys.readouterr().out
    with caplog.at_level(logging.INFO, logger="graspkit.generator"):
        rc = main(["generate", str(BOX), "--n-sample", "3000", "--gripper", "parallel_jaw", "--use-annotation",
                   "--out", str(tmp_path / "out")])
    out = capsys.readouterr().out
    assert rc == 0  # 0: the annotated side of the box has collision-free grasps from above (1: none)
    assert f"using {pairs.shape[0]} annotated antipodal pairs (2 selected faces)" in caplog.text
    assert f"{pairs.shape[0]} antipodal pairs (from the annotated region)" in out
    with np.load(tmp_path / "out" / "grasps.npz", allow_pickle=False) as d:
        assert np.array_equal(d["pairs"], pairs.numpy())
        n_grasps = d["poses"].shape[0]
    summary = json.loads((tmp_path / "out" / "grasps.json").read_text())
    assert summary["success"] is True and summary["annotation"] is True
    assert summary["n_pairs"] == pairs.shape[0] and summary["n_grasps"] == n_grasps > 0


def test_cli_annotate_bad_device():
    # in a process that sees no GPU (CUDA_VISIBLE_DEVICES=""), so it runs on CUDA machines too
    import os
    import subprocess
    import sys

    env = {**os.environ, "CUDA_VISIBLE_DEVICES": ""}
    code = ("import sys; from graspkit_cli.main import main; "
            f"sys.exit(main(['annotate', '--mesh_path', {str(BOX)!r}, '--device', 'cuda']))")
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "torch has no CUDA device here" in proc.stderr


def test_cli_annotate_writes_the_confirmed_selection(tmp_path, monkeypatch, capsys):
    """The CLI's success path (the page itself is covered by the browser test)."""
    from graspkit.annotate import AnnotationResult
    from graspkit_cli.main import main

    seen = {}

    def fake_annotate(self, timeout=None, hold_preview=None, approach_direction=(0, 0, -1)):
        seen.update(port=self.cfg.viser_port, n=self.cfg.antipodal_sampler_cfg.n_sample, timeout=timeout,
                    approach=list(approach_direction))
        pairs = torch.zeros((4, 2, 3))
        self.last_annotation = AnnotationResult(
            pairs=pairs, face_ids=np.array([0, 1]), rect_min=(0.1, 0.2), rect_max=(0.5, 0.6),
            camera=Camera((0, -1, 0), (1, 0, 0, 0), 1.0, 1.5),
        )
        return pairs

    monkeypatch.setattr(GraspGenerator, "annotate", fake_annotate)
    out = tmp_path / "out"
    rc = main(["annotate", "--mesh_path", str(BOX), "--viser_port", "15999", "--n_sample", "1234",
               "--timeout", "7", "--out", str(out)])
    stdout = capsys.readouterr().out
    assert rc == 0
    assert seen == {"port": 15999, "n": 1234, "timeout": 7.0, "approach": [0.0, 0.0, -1.0]}
    with np.load(out / "annotation.npz", allow_pickle=False) as d:
        assert d["pairs"].shape == (4, 2, 3) and d["face_ids"].tolist() == [0, 1]
        np.testing.assert_allclose(d["rect"], [[0.1, 0.2], [0.5, 0.6]])
    assert "confirmed 4 antipodal pairs on 2 faces" in stdout
    assert f"graspkit generate {BOX} --gripper parallel_jaw --n-sample 1234 --seed 0 --use-annotation` uses these pairs" in stdout
