"""The interactive annotator behind :meth:`GraspGenerator.annotate`: a viser page with a
rectangle selection of the grasp region.

The page shows the mesh and three buttons:

* **Rect Select Region** — the next left-drag on the canvas draws a rectangle (camera orbit
  is paused for that one drag).  The faces whose three vertices project inside it (with the
  browser's camera, see :mod:`graspkit.selection`) are highlighted, reduced to their largest
  connected component when ``cfg.use_largest_connected_component``, and their antipodal
  pairs are sampled (``generate(face_indices=...)``, so they share its disk cache) and drawn
  as line segments.  Selecting again replaces the selection.
* **Confirm Selection** — stores the pairs (``antipodal_pairs``, used by
  ``get_grasp_poses``), writes the *annotation* cache entry that a later whole-mesh
  ``generate()`` with the same mesh and sampler settings picks up, and previews the top
  grasps for the approach direction as box-model markers.
* **Done** — ends the call after confirming (so does closing the tab, or ``hold_preview``
  seconds of preview when given).

The server binds ``cfg.viser_host`` (127.0.0.1 by default) on ``cfg.viser_port``; a port in
use is an :class:`AnnotationError` naming it (viser itself would silently move to the next
port).  A ``timeout`` or Ctrl-C before a confirmed selection stops the server, frees the
port and raises :class:`AnnotationError`.  viser is imported here only, so graspkit imports
without it.
"""
from __future__ import annotations

import dataclasses
import errno
import logging
import socket
import threading
import time
from typing import Any

import numpy as np
import torch

from .errors import AnnotationError, GraspkitError
from .selection import Camera, faces_in_rect

log = logging.getLogger(__name__)

__all__ = ["AnnotationResult", "Annotator", "check_port_free", "run_annotation"]

MAX_DRAWN_PAIRS = 3000
N_PREVIEW_GRASPS = 10
MESH_COLOR = (170, 185, 200)
SELECTED_COLOR = (235, 90, 40)
PAIR_COLOR = (30, 160, 60)
FINGER_COLOR = (40, 90, 220)
PALM_COLOR = (120, 120, 140)


@dataclasses.dataclass
class AnnotationResult:
    """What a confirmed annotation produced."""

    pairs: torch.Tensor
    """Antipodal pairs ``(N, 2, 3)`` of the selected region (object frame)."""
    face_ids: np.ndarray
    """The selected faces (after the optional largest-component reduction)."""
    rect_min: tuple[float, float]
    rect_max: tuple[float, float]
    """The rectangle, normalised image coordinates (u right, v down)."""
    camera: Camera
    """The browser's camera when the rectangle was drawn."""
    n_preview: int = 0
    """Grasps drawn in the preview."""
    selections: int = 1
    """How many rectangles were drawn in the session (the last one counts)."""


def check_port_free(host: str, port: int) -> None:
    """Raise :class:`AnnotationError` naming ``host:port`` when it cannot be bound."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    s = socket.socket(family, socket.SOCK_STREAM)
    try:
        # Same option as the asyncio server viser starts, so a port in TIME_WAIT is not
        # reported as busy while a listening one is.
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind((host, port))
    except OSError as exc:
        if exc.errno in (errno.EADDRINUSE, errno.EACCES):
            raise AnnotationError(
                f"annotate(): port {port} on {host} is already in use "
                f"({exc.strerror}); stop the program using it or pick another port "
                f"(GraspGeneratorCfg.viser_port / --viser_port)"
            ) from exc
        raise AnnotationError(f"annotate(): cannot bind {host}:{port}: {exc}") from exc
    finally:
        s.close()


def _quat_wxyz(R: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(np.asarray(R, dtype=np.float64)).as_quat()
    return np.array([w, x, y, z])


class Annotator:
    """One annotation session for ``generator`` (a :class:`GraspGenerator`)."""

    def __init__(self, generator: Any, approach_direction: Any = (0.0, 0.0, -1.0), n_preview: int = N_PREVIEW_GRASPS):
        self.gen = generator
        self.approach = [float(x) for x in approach_direction]
        self.n_preview = int(n_preview)
        self.host = generator.cfg.viser_host
        self.port = int(generator.cfg.viser_port)
        self.server = None
        self._lock = threading.RLock()
        self._confirmed = threading.Event()
        self._done = threading.Event()
        self._selection: dict | None = None
        self._n_selections = 0
        self._armed = False
        self.result: AnnotationResult | None = None
        self.error: BaseException | None = None

    # --- server ---------------------------------------------------------------------------

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}"

    def start(self) -> None:
        """Start the server and the page (raises :class:`AnnotationError` on a busy port)."""
        try:
            import viser
        except ImportError as exc:
            raise AnnotationError("annotate() needs viser: pip install viser") from exc
        if self.host not in ("127.0.0.1", "localhost", "::1"):
            log.warning("annotate(): serving on %s:%d, reachable from other machines", self.host, self.port)
        check_port_free(self.host, self.port)
        server = viser.ViserServer(host=self.host, port=self.port, verbose=False)
        self.server = server
        if server.get_port() != self.port:  # lost a race for the port; viser moved on
            self.stop()
            raise AnnotationError(f"annotate(): port {self.port} on {self.host} is already in use; pick another port")
        self._build_scene(server)

    def stop(self) -> None:
        if self.server is not None:
            server, self.server = self.server, None
            server.stop()
            log.info("annotation server on %s stopped", self.url)

    def _build_scene(self, server) -> None:
        v = self.gen.vertices.detach().cpu().numpy().astype(np.float32)
        f = self.gen.triangles.detach().cpu().numpy().astype(np.int32)
        self._v, self._f = v, f
        server.scene.set_up_direction("+z")
        c = self.gen.centroid.detach().cpu().numpy().astype(np.float64)
        r = max(float(self.gen.radius), 1e-3)
        # Front view from -y, a little above: screen right is world +x.
        elev = np.radians(20.0)
        fov = server.initial_camera.fov
        dist = 1.3 * r / np.tan(fov / 2)
        server.initial_camera.position = tuple(c + dist * np.array([0.0, -np.cos(elev), np.sin(elev)]))
        server.initial_camera.look_at = tuple(c)
        server.initial_camera.up = (0.0, 0.0, 1.0)
        server.initial_camera.near = max(1e-4, 0.01 * dist)
        server.initial_camera.far = 100.0 * dist
        self._show_mesh(None)
        gui = server.gui
        gui.configure_theme(control_layout="floating", show_share_button=False)
        gui.add_markdown(
            f"**graspkit annotate** — {v.shape[0]} vertices, {f.shape[0]} faces.\n\n"
            "1. *Rect Select Region*, then drag a rectangle over the grasp region.\n"
            "2. *Confirm Selection* keeps it and previews the top grasps."
        )
        self._status = gui.add_markdown("Status: waiting for a selection.")
        self._btn_select = gui.add_button("Rect Select Region")
        self._btn_confirm = gui.add_button("Confirm Selection", disabled=True)
        self._btn_done = gui.add_button("Done", disabled=True)
        self._btn_select.on_click(lambda _e: self._arm())
        self._btn_confirm.on_click(lambda _e: self._guarded(self._confirm))
        self._btn_done.on_click(lambda _e: self._done.set())

    def _set_status(self, text: str) -> None:
        self._status.content = f"Status: {text}"
        log.info("annotate: %s", text)

    def _guarded(self, fn, *args) -> None:
        """Run a callback; show and log its error instead of losing it in viser's thread pool."""
        try:
            fn(*args)
        except GraspkitError as exc:
            log.error("annotate: %s", exc)
            self._set_status(f"error: {exc}")
        except Exception as exc:  # a bug: keep the page alive, report it, end the session
            log.exception("annotate: callback failed")
            self._set_status(f"internal error: {type(exc).__name__}: {exc}")
            self.error = exc
            self._done.set()

    # --- selection ------------------------------------------------------------------------

    def _arm(self) -> None:
        with self._lock:
            if self._armed:
                return
            self._armed = True
        self.server.scene.on_rect_select()(self._on_rect)
        self._set_status("drag a rectangle over the region (orbiting is paused for that drag).")

    def _on_rect(self, event) -> None:
        with self._lock:
            self._armed = False
        self.server.scene.remove_rect_select_callback("all")
        self._guarded(self._select, event)

    def _select(self, event) -> None:
        cam = Camera.from_viser(event.client.camera)
        lo, hi = tuple(map(float, event.screen_min)), tuple(map(float, event.screen_max))
        with self._lock:
            if self._confirmed.is_set():
                self._set_status("already confirmed; click Done to close.")
                return
            ids = faces_in_rect(
                self._v, self._f, cam, lo, hi, largest_component=bool(self.gen.cfg.use_largest_connected_component)
            ).cpu().numpy()
            self._n_selections += 1
            if ids.size == 0:
                self._selection = None
                self._btn_confirm.disabled = True
                self._show_mesh(None)
                self._show_pairs(None)
                self._set_status("no face has all its vertices inside the rectangle; select again.")
                return
            self._set_status(f"selected {ids.size} faces; sampling antipodal pairs ...")
            pairs = self._sample(ids)
            self._selection = {"face_ids": ids, "pairs": pairs, "rect_min": lo, "rect_max": hi, "camera": cam}
            self._show_mesh(ids)
            self._show_pairs(pairs)
            self._btn_confirm.disabled = pairs.shape[0] == 0
            if pairs.shape[0] == 0:
                self._set_status(f"selected {ids.size} faces but found no antipodal pair on them; select again.")
            else:
                self._set_status(f"selected {ids.size} faces, {pairs.shape[0]} antipodal pairs. Confirm or select again.")

    def _sample(self, ids: np.ndarray) -> torch.Tensor:
        # the cache entry of generate(face_indices=ids); the generator's pairs change only on confirm
        return self.gen.sample_pairs(face_indices=ids)[0]

    # --- confirm and preview --------------------------------------------------------------

    def _confirm(self) -> None:
        with self._lock:
            sel = self._selection
            if sel is None:
                self._set_status("nothing selected yet: click Rect Select Region and drag a rectangle first.")
                return
            if self._confirmed.is_set():
                return
            gen = self.gen
            gen.use_pairs(sel["pairs"])
            gen.save_annotation(sel["pairs"], sel["face_ids"])
            self.result = AnnotationResult(
                pairs=sel["pairs"], face_ids=sel["face_ids"], rect_min=sel["rect_min"], rect_max=sel["rect_max"],
                camera=sel["camera"], selections=self._n_selections,
            )
            self._btn_select.disabled = True
            self._btn_confirm.disabled = True
            self._set_status(f"confirmed {sel['pairs'].shape[0]} pairs; computing the grasp preview ...")
            self._confirmed.set()
            try:
                n = self._preview()
            finally:
                self._btn_done.disabled = False
            self.result.n_preview = n
            if n:
                self._set_status(
                    f"confirmed {sel['pairs'].shape[0]} pairs; previewing the top {n} grasps for approach "
                    f"{tuple(round(a, 3) for a in self.approach)}. Click Done to close."
                )
            else:
                self._set_status(
                    f"confirmed {sel['pairs'].shape[0]} pairs; no collision-free grasp for approach "
                    f"{tuple(round(a, 3) for a in self.approach)}. Click Done to close."
                )

    def _preview(self) -> int:
        from .visualize import box_model_corners

        gen = self.gen
        try:
            ok, poses, widths, _ = gen.get_valid_grasp_poses(torch.eye(4), self.approach)
        except GraspkitError as exc:
            log.error("annotate: grasp preview failed: %s", exc)
            return 0
        if not ok:
            return 0
        k = min(self.n_preview, int(poses.shape[0]))
        poses, widths = poses[:k].detach().cpu().float(), widths[:k].detach().cpu().float()
        centres, half = box_model_corners(poses, widths, gen.gripper_collision_cfg)
        scene = self.server.scene
        for b in range(k):
            q = _quat_wxyz(poses[b, :3, :3].numpy())
            for j, name in enumerate(("left", "right", "palm")):
                scene.add_box(
                    f"/preview/grasp_{b}/{name}", color=PALM_COLOR if j == 2 else FINGER_COLOR,
                    dimensions=tuple(2 * half[j]), position=tuple(centres[b, j]), wxyz=tuple(q),
                    opacity=0.9 if b == 0 else 0.3, cast_shadow=False, receive_shadow=False,
                )
        return k

    # --- drawing --------------------------------------------------------------------------

    def _show_mesh(self, ids: np.ndarray | None) -> None:
        scene = self.server.scene
        if ids is None or ids.size == 0:
            scene.add_mesh_simple("/object/mesh", self._v, self._f, color=MESH_COLOR, side="double", cast_shadow=False, receive_shadow=False)
            scene.add_mesh_simple("/object/selected", self._v, self._f[:1], color=SELECTED_COLOR, visible=False)
            return
        rest = np.ones(self._f.shape[0], bool)
        rest[ids] = False
        if rest.any():
            scene.add_mesh_simple("/object/mesh", self._v, self._f[rest], color=MESH_COLOR, side="double", cast_shadow=False, receive_shadow=False)
        else:
            scene.add_mesh_simple("/object/mesh", self._v, self._f[:1], color=MESH_COLOR, visible=False)
        scene.add_mesh_simple("/object/selected", self._v, self._f[ids], color=SELECTED_COLOR, side="double", cast_shadow=False, receive_shadow=False)

    def _show_pairs(self, pairs: torch.Tensor | None) -> None:
        scene = self.server.scene
        if pairs is None or pairs.shape[0] == 0:
            scene.add_line_segments("/object/pairs", np.zeros((1, 2, 3), np.float32), PAIR_COLOR, visible=False)
            return
        p = pairs.detach().cpu().numpy().astype(np.float32)
        if p.shape[0] > MAX_DRAWN_PAIRS:
            p = p[np.random.default_rng(0).choice(p.shape[0], MAX_DRAWN_PAIRS, replace=False)]
        scene.add_line_segments("/object/pairs", p, PAIR_COLOR, thickness=2.0, thickness_units="screen")

    # --- the blocking loop ----------------------------------------------------------------

    def run(self, timeout: float | None = None, hold_preview: float | None = None) -> AnnotationResult:
        """Serve until a selection is confirmed (then keep the preview up until Done, the
        page closes, ``hold_preview`` seconds pass (None: no limit) or ``timeout`` from the
        start is reached); always stops the server."""
        if timeout is not None and not timeout > 0:
            raise ValueError(f"annotate(): timeout must be > 0 seconds or None, got {timeout!r}")
        if hold_preview is not None and hold_preview < 0:
            raise ValueError(f"annotate(): hold_preview must be >= 0 seconds or None, got {hold_preview!r}")
        t0 = time.monotonic()
        deadline = None if timeout is None else t0 + float(timeout)
        self.start()
        print(f"graspkit annotate: open {self.url} in a browser (Ctrl-C to stop)", flush=True)
        try:
            while not self._confirmed.is_set() and not self._done.is_set():
                if deadline is not None and time.monotonic() >= deadline:
                    raise AnnotationError(
                        f"annotate(): no selection was confirmed within the timeout of {timeout:g} s "
                        f"({self.url}); nothing was stored"
                    )
                self._confirmed.wait(0.1)
            if self.error is not None:
                raise AnnotationError(f"annotate(): the page's callback failed: {self.error}") from self.error
            # Confirmed: the confirm callback draws the preview and then enables Done.
            hold_end = None if hold_preview is None else time.monotonic() + float(hold_preview)
            while not self._done.is_set():
                now = time.monotonic()
                if (hold_end is not None and now >= hold_end and self._btn_done_enabled()) or (
                    deadline is not None and now >= deadline
                ):
                    break
                if not self.server.get_clients() and self._btn_done_enabled():
                    break  # the page was closed: nobody is looking at the preview
                self._done.wait(0.1)
        except KeyboardInterrupt:
            if self.result is None:
                raise AnnotationError("annotate(): interrupted (Ctrl-C) before a selection was confirmed; nothing was stored") from None
            log.info("annotate: interrupted after confirming; keeping the confirmed selection")
        finally:
            self.stop()
        if self.result is None:  # only a failed callback ends the first loop without a result
            raise AnnotationError(f"annotate(): the page's callback failed: {self.error}") from self.error
        return self.result

    def _btn_done_enabled(self) -> bool:
        return not self._btn_done.disabled


def run_annotation(generator: Any, timeout: float | None = None, hold_preview: float | None = None, approach_direction: Any = (0.0, 0.0, -1.0)) -> AnnotationResult:
    """Serve the annotation page for ``generator`` and block until a confirmed selection
    (see the module doc); the server is stopped on every way out."""
    return Annotator(generator, approach_direction=approach_direction).run(timeout=timeout, hold_preview=hold_preview)
