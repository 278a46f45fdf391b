"""End to end: annotate() in a thread, the page in headless Chromium (Debian's ``chromium``,
installed by ``make setup``) driven by Playwright: Rect Select Region, a drag over the mug's
handle side, Confirm Selection, the grasp preview, Done.

A missing /usr/bin/chromium or playwright is a failure, not a skip: ``make setup`` installs
both.  The machine has no network, hence the flags that keep Chromium off it.
"""
from __future__ import annotations

import shutil
import socket
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from graspkit import AntipodalSamplerCfg, GraspGenerator, GraspGeneratorCfg

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _require_browser():
    if not Path(CHROMIUM).is_file():
        pytest.fail(f"{CHROMIUM} is missing: run `make setup` as root (or apt-get install chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.fail("the playwright package is missing: run `make setup` (pip install -e '.[dev]')")
    import viser  # noqa: F401  (installed by make setup: a missing one must fail)
    return sync_playwright


def test_rect_select_confirm_in_chromium(mug_mesh, tmp_path):
    sync_playwright = _require_browser()
    t_start = time.monotonic()
    v, f = mug_mesh
    port = _free_port()
    # A seed of its own, so the annotation entry this writes cannot feed another test's
    # generate(); removed at the end.
    cfg = GraspGeneratorCfg(viser_port=port, antipodal_sampler_cfg=AntipodalSamplerCfg(n_sample=4000, seed=9090))
    gen = GraspGenerator(v, f, cfg)
    gen.clear_annotation()
    out: dict = {}

    def serve():
        try:
            out["pairs"] = gen.annotate(timeout=55, hold_preview=None)
        except BaseException as exc:  # reported by the main thread
            out["error"] = exc

    th = threading.Thread(target=serve, daemon=True)
    th.start()
    profile = tempfile.mkdtemp(prefix="chromium-profile-", dir=tmp_path)
    try:
        with sync_playwright() as pw:
            # A fresh profile (--user-data-dir): Playwright passes it through launch_persistent_context.
            ctx = pw.chromium.launch_persistent_context(
                profile, executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS,
                viewport={"width": 960, "height": 600},
            )
            try:
                page = ctx.new_page()
                for _ in range(100):  # the server starts in the thread
                    try:
                        page.goto(f"http://127.0.0.1:{port}/", timeout=5000)
                        break
                    except Exception:
                        if "error" in out:
                            raise out["error"]
                        time.sleep(0.2)
                select = page.get_by_role("button", name="Rect Select Region")
                select.wait_for(timeout=20000)
                page.wait_for_timeout(500)  # first camera message from the client
                select.click()
                page.get_by_text("drag a rectangle over the region").wait_for(timeout=10000)
                box = page.locator("canvas").first.bounding_box()
                # Right part of the image, below the floating control panel's top: the handle side.
                x0, y0 = box["x"] + 0.58 * box["width"], box["y"] + 0.05 * box["height"]
                x1, y1 = box["x"] + 0.97 * box["width"], box["y"] + 0.95 * box["height"]
                page.mouse.move(x0, y0)
                page.mouse.down()
                page.mouse.move(x1, y1, steps=12)
                page.mouse.up()
                page.get_by_text("antipodal pairs. Confirm or select again").wait_for(timeout=20000)
                page.screenshot(path=str(tmp_path / "selection.png"))
                page.get_by_role("button", name="Confirm Selection").click()
                page.get_by_text("Click Done to close").wait_for(timeout=30000)
                page.wait_for_timeout(300)
                page.screenshot(path=str(tmp_path / "preview.png"))
                status = page.get_by_text("Status:").inner_text()
                page.get_by_role("button", name="Done").click()
            finally:
                ctx.close()
    finally:
        th.join(30)
        shutil.rmtree(profile, ignore_errors=True)
    assert not th.is_alive(), "annotate() did not return after Done"
    if "error" in out:
        raise out["error"]
    assert (tmp_path / "selection.png").stat().st_size > 0 and (tmp_path / "preview.png").stat().st_size > 0

    pairs = out["pairs"]
    res = gen.last_annotation
    assert pairs.ndim == 3 and pairs.shape[1:] == (2, 3) and pairs.shape[0] > 0
    assert torch.equal(gen.antipodal_pairs, pairs)
    assert 0 < res.face_ids.size < f.shape[0]
    assert res.n_preview > 0 and f"previewing the top {res.n_preview} grasps" in status
    # The rectangle the server recorded is the one dragged (normalised image coordinates).
    np.testing.assert_allclose(res.rect_min, (0.58, 0.05), atol=0.01)
    np.testing.assert_allclose(res.rect_max, (0.97, 0.95), atol=0.01)
    # The camera is the page's initial one: on -y of the centroid, z up, so image right is +x
    # and u > 0.5 means x > centroid x, whatever the distance and elevation.
    c = gen.centroid.numpy()
    cam_dir = np.asarray(res.camera.position) - c
    assert abs(cam_dir[0]) < 1e-6 and cam_dir[1] < 0
    assert bool((pairs[:, 1, 0] > float(c[0])).all()), "a sampled point lies left of the selected part"
    # Every sampled point lies on a selected face, and all selected faces are on the +x side.
    import trimesh

    part = trimesh.Trimesh(v.numpy(), f.numpy()[res.face_ids], process=False)
    _, dist, _ = trimesh.proximity.closest_point(part, pairs[:, 1].numpy())
    assert float(dist.max()) < 1e-5
    assert bool((v[f[torch.from_numpy(res.face_ids)]][..., 0] > float(c[0])).all())
    # The handle (x > 4.2 cm, outside the body) is part of it.
    assert bool((pairs[:, 1, 0] > 0.045).any())
    # Same cache entry as a scripted region call, and a whole-mesh generate() on the same
    # mesh and settings uses the annotation.
    again = GraspGenerator(v, f, cfg)
    assert torch.equal(again.generate(face_indices=res.face_ids), pairs) and again.last_from_cache
    assert torch.equal(again.generate(use_annotation=True), pairs) and again.last_from_annotation
    assert again.clear_annotation()
    print(f"browser test took {time.monotonic() - t_start:.1f} s")
