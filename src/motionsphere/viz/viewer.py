"""The interactive browser viewer/editor: avatar + Motion-spheres + timeline + edit.

One viser page (a three.js client served from the viser wheel, nothing else from disk):

* the avatar (ellipsoids) of the capture (SHMD) and of its edit (EHMD), side by side or
  overlaid;
* a Motion-sphere per selected segment (paper §III, Fig. 1): unit sphere in the parent frame
  drawn in the attention-pose orientation (:mod:`.viewer_geometry`), 10°×10° grid,
  Front/Back/Left/Right labels, the swing trajectory ŵ(t) (eq. 1; red where it is in the
  KUA), twist beads coloured by τ (a point cloud, so 10⁴ beads stay smooth), the KCA
  highlighted and the KUA darkened, and a needle + marker for the current frame;
* a timeline (slider, play/pause, speed, next violation), the edit (α, the KCA of a segment,
  apply), export of the edited capture and a PNG of the view into one export directory, and a
  uPlot panel of lateral swing β and twist τ over time, SHMD vs EHMD;
* key frames (:mod:`motionsphere.keyframes`): a list with the reason of each key,
  previous/next key frame, add/remove the current frame, auto-select a count; rings on the
  Motion-spheres at the key frames' points; the interpolation mode and ease; *Apply edit*
  *through key frames* edits only the keys (:func:`~motionsphere.keyframes.edit_keyframes`),
  synthesizes the rest and reports the interpolation artefact against the full per-frame edit
  (:func:`~motionsphere.keyframes.keyframe_artifacts`).

Responsiveness (a 36,000-frame capture): every per-frame quantity (ellipsoid poses, sphere
points) is precomputed vectorized on load; a frame change sends only transforms (batched
instance poses); trajectories and beads are subsampled for display (``max_trajectory``,
``max_beads``).  ``benchmarks/bench_viewer.py`` measures load time and frame updates per second.

Safety: the server binds 127.0.0.1 by default, and nothing from the browser can name a path:
exports go to ``export_dir`` under a plain file name (no directories, no dot files, no
symlinks leaving the directory).

The 3-D scene is drawn by :mod:`.viewer_scene`, the control panel by :mod:`.viewer_panel`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import re
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .. import keyframes as kf
from ..io.atomic import atomic_write
from ..motion import Motion
from . import viewer_geometry as vg
from .viewer_panel import ViewerPanel
from .viewer_scene import Track, ViewerScene

#: Segments whose spheres are shown by default: both lower arms and lower legs.
DEFAULT_SEGMENTS: tuple[str, ...] = (
    "right_lower_arm",
    "left_lower_arm",
    "right_lower_leg",
    "left_lower_leg",
)

#: Default export directory (relative to the working directory of the process).
DEFAULT_EXPORT_DIR = Path("motionsphere-export")

_FILE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,127}$")


# ====================================================================== the viewer


class Viewer(ViewerScene, ViewerPanel):
    """A running viewer (non-blocking).  Create with :func:`launch_viewer`.

    Attributes
    ----------
    server : the :class:`viser.ViserServer`.
    motion : the capture shown (SHMD); ``edited`` the current EHMD (or ``None``).
    export_dir : the only directory the viewer writes to.
    """

    def __init__(
        self,
        motion: Motion,
        *,
        edited: Motion | None = None,
        host: str = "127.0.0.1",
        port: int = 8080,
        export_dir: str | os.PathLike[str] = DEFAULT_EXPORT_DIR,
        constraints: Any = None,
        segments: Sequence[str] = DEFAULT_SEGMENTS,
        max_beads: int = 1500,
        max_trajectory: int = 1000,
        title: str | None = None,
    ) -> None:
        import viser

        if motion.n_frames < 1:
            raise ValueError("the capture has no frames")
        t_start = time.perf_counter()
        self.motion = motion
        self.skeleton = motion.skeleton
        self.export_dir = Path(export_dir).expanduser().resolve()
        self.max_beads = int(max_beads)
        self.max_trajectory = int(max_trajectory)
        self._title = title or str(motion.meta.get("source", motion.meta.get("path", "capture")))
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._frame = 0
        self._position = 0.0
        self._playing = False
        self._speed = 1.0
        self._overlay = False
        self._in_place = True
        self._twist_limit = np.deg2rad(90.0)
        self.last_report: Any = None
        #: What the last *Apply edit* did: ``alpha``, ``through_keyframes``, ``keyframes``
        #: (frames), ``mode``, ``ease``, ``seconds``.
        self.last_edit: dict[str, Any] | None = None
        #: :func:`motionsphere.keyframes.keyframe_artifacts` of the last edit through key frames.
        self.last_keyframe_artifacts: dict[str, Any] | None = None
        self._keys: kf.KeyframeSelection | None = None
        self._gui_time = 0.0
        self._constraints, self._regions = self._initial_constraints(constraints)
        from ..hinge_fit import check_hinge_fit, misfits

        #: the fit check of every hinge pair (:func:`motionsphere.hinge_fit.check_hinge_fit`);
        #: ``hinge_misfit`` says what does not fit (then *Apply edit* is disabled: the edit
        #: would make such data worse, and :meth:`apply_edit` raises HingeFitError)
        self.hinge_findings = check_hinge_fit(motion, self._constraints)
        bad = misfits(self.hinge_findings)
        self.hinge_misfit = "; ".join(f"{c}: {w}" for c, w in bad) if bad else None
        self._shmd = Track("SHMD", motion)
        self._ehmd = Track("EHMD", edited) if edited is not None else None
        if self._ehmd is not None and self._ehmd.n_frames != motion.n_frames:
            raise ValueError("the edited capture must have as many frames as the input")
        skel = self.skeleton
        candidates = [n for n, p in zip(skel.names, skel.parents, strict=True) if p >= 0]
        self._candidates = candidates
        # A capture without some segments (a lower-body set) shows those it has.
        wanted = {self.skeleton.resolve(s, strict=False) for s in segments}
        self._shown = [n for n in candidates if n in wanted]
        self._focus = self._shown[0] if self._shown else candidates[0]
        self._kua_cache: dict[tuple[str, str], np.ndarray] = {}
        self._sphere_nodes: dict[tuple[str, str], dict[str, Any]] = {}

        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.host, self.port = host, self.server.get_port()
        self.server.scene.set_up_direction("+y")
        # No shadow maps: with them the software renderer draws every line segment (grids,
        # trajectories) a second time per light and playback fell below 1 fps.
        self.server.scene.configure_default_lights(True, cast_shadow=False)
        self.server.gui.configure_theme(control_width="medium", show_logo=False,
                                        show_share_button=False, brand_color=(40, 90, 170))
        self.server.gui.main_panel.dock_right()  # the panel must not cover the scene
        self.server.initial_camera.position = (0.55, 1.5, 3.55)
        self.server.initial_camera.look_at = (0.55, 0.92, 0.0)
        self._build_scene()
        self._build_gui()
        self._render(0)
        self.load_seconds = time.perf_counter() - t_start
        self._thread = threading.Thread(target=self._play_loop, name="viewer-play", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ public API
    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"

    @property
    def frame(self) -> int:
        """The frame shown (0-based); assigning moves the timeline."""
        return self._frame

    @frame.setter
    def frame(self, value: int) -> None:
        self._set_frame(int(value))

    @property
    def n_frames(self) -> int:
        return self.motion.n_frames

    @property
    def edited(self) -> Motion | None:
        return None if self._ehmd is None else self._ehmd.motion

    @property
    def playing(self) -> bool:
        return self._playing

    @property
    def shown_segments(self) -> tuple[str, ...]:
        return tuple(self._shown)

    def play(self, playing: bool = True) -> None:
        """Start (or stop) playback at the chosen speed."""
        with self._lock:
            self._playing = bool(playing)
            self._position = float(self._frame)
            self._play_button.label = "Pause" if self._playing else "Play"
            self._play_button.icon = "player-pause" if self._playing else "player-play"
            if not self._playing:
                self._render(self._frame, gui=True)  # the status may lag during playback

    def kua_frames(self, name: str, which: str = "SHMD") -> np.ndarray:
        """(T,) bool: frames where segment ``name`` of the SHMD/EHMD is in the KUA."""
        track = self._shmd if which == "SHMD" else self._ehmd
        if track is None:
            return np.zeros(self.n_frames, dtype=bool)
        key = (track.label, name)
        if key not in self._kua_cache:
            from ..constraints import violations

            if name in self._constraints:
                report = violations(track.local, self.skeleton, {name: self._constraints[name]})
                self._kua_cache[key] = np.asarray(report[name].in_kua, dtype=bool)
            else:  # unconstrained segment: the whole sphere is its KCA
                self._kua_cache[key] = np.zeros(self.n_frames, dtype=bool)
        return self._kua_cache[key]

    def next_violation(self) -> int | None:
        """The next frame after the current one (wrapping) where a shown segment is in the KUA.

        The shown EHMD counts too.  Moves the timeline there and returns it (``None`` if the
        shown segments never leave the KCA).
        """
        mask = np.zeros(self.n_frames, dtype=bool)
        for name in self._shown:
            mask |= self.kua_frames(name, "SHMD")
            if self._ehmd is not None:
                mask |= self.kua_frames(name, "EHMD")
        hits = np.flatnonzero(mask)
        if hits.size == 0:
            return None
        later = hits[hits > self._frame]
        target = int(later[0] if later.size else hits[0])
        self._set_frame(target)
        return target

    def set_region(self, name: str, **params: float) -> None:
        """Change the KCA of ``name``: degrees ``lateral_tolerance``, ``flexion_min``,
        ``flexion_max`` (hinge bands) or ``cap_margin`` (ball-joint caps, relative to the
        region the viewer started with).  Shading and violations follow; the next edit uses
        the new set (it matters to the edit with *Clamp ROM*)."""
        name = self.skeleton.resolve(name)
        base = self._base_regions.get(name)
        if base is None:
            raise ValueError(f"segment {name!r} has no KCA region to change")
        region = vg.with_region_parameters(base, params)
        self._regions[name] = region
        new = self._constraints.copy()
        new[name] = dataclasses.replace(self._constraints[name], region=region)
        self._constraints = new
        for track in ("SHMD", "EHMD"):
            self._kua_cache.pop((track, name), None)
        with self._lock:
            for variant in ("SHMD", "EHMD"):
                if (variant, name) in self._sphere_nodes:
                    self._add_sphere(variant, name)
            self._render(self._frame)

    # ------------------------------------------------------------------ key frames
    @property
    def keyframes(self) -> kf.KeyframeSelection | None:
        """The key frames (``frames``, ``reasons``, ``scores``), or ``None`` if there are none."""
        return self._keys

    def set_keyframes(
        self, keys: kf.KeyframeSelection | Sequence[int] | None
    ) -> kf.KeyframeSelection | None:
        """Replace the key frames: a selection, a list of frames (reason "manual") or ``None``.

        A list is validated by :meth:`KeyframeSelection.manual` (``InputError`` with field
        ``keyframes`` for frames out of range, unsorted or repeated).
        """
        if keys is not None and not isinstance(keys, kf.KeyframeSelection):
            keys = kf.KeyframeSelection.manual(list(keys), self.n_frames)
        if keys is not None and keys.n_frames != self.n_frames:
            raise ValueError(f"the key frames belong to {keys.n_frames} frames, "
                             f"the capture has {self.n_frames}")
        if keys is not None and len(keys) == 0:
            keys = None
        with self._lock:
            self._keys = keys
            self._build_keyframe_markers()
            self._keys_md.content = self._keys_text()
            self._status.content = self._status_text(self._frame)
        return keys

    def add_keyframe(self, frame: int | None = None) -> kf.KeyframeSelection:
        """Make ``frame`` (default: the current one) a key frame with reason "manual"."""
        f = int(self._frame if frame is None else frame)
        old = self._keys
        if old is not None and f in old.frames:
            return old
        frames = [f] if old is None else [*old.frames.tolist(), f]
        reasons = ["manual"] if old is None else [*old.reasons, "manual"]
        scores = [np.nan] if old is None else [*old.scores.tolist(), np.nan]
        order = np.argsort(frames, kind="stable")
        base = kf.KeyframeSelection.manual(np.asarray(frames)[order], self.n_frames)
        keys = dataclasses.replace(base, reasons=[reasons[k] for k in order],
                                   scores=np.asarray(scores, dtype=np.float64)[order])
        self.set_keyframes(keys)
        return keys

    def remove_keyframe(self, frame: int | None = None) -> kf.KeyframeSelection | None:
        """Remove ``frame`` (default: the current one) from the key frames (no-op if absent)."""
        f = int(self._frame if frame is None else frame)
        old = self._keys
        if old is None or f not in old.frames:
            return old
        keep = old.frames != f
        if not keep.any():
            return self.set_keyframes(None)
        # The remaining keys keep their reasons; the remaining error is no longer known.
        keys = dataclasses.replace(old, frames=old.frames[keep], scores=old.scores[keep],
                                   reasons=[r for r, k in zip(old.reasons, keep, strict=True)
                                            if k], max_error_deg=None, errors_deg=None)
        return self.set_keyframes(keys)

    def auto_keyframes(
        self,
        count: int | None = None,
        tolerance_deg: float | None = None,
        segments: Sequence[str] | None = None,
    ) -> kf.KeyframeSelection:
        """Replace the key frames by :func:`motionsphere.keyframes.select_keyframes` (local
        orientations): ``count`` keys, or as many as ``tolerance_deg`` needs.

        ``segments`` default to the limb pairs' (``skeleton.limb_pairs``): the segments the
        edit changes and :func:`~motionsphere.keyframes.edit_keyframes` re-synthesizes; the
        others are copied from the input, so keys placed for them would buy nothing (and the
        selection takes ~40 % less time).
        """
        if segments is None:
            segments = list(dict.fromkeys(n for pair in self.skeleton.limb_pairs for n in pair))
        keys = kf.select_keyframes(self.motion, count=count, tolerance_deg=tolerance_deg,
                                   segments=segments or None)
        self.set_keyframes(keys)
        return keys

    def next_keyframe(self) -> int | None:
        """Move to the first key frame after the current one; ``None`` (no move) if none."""
        return self._step_keyframe(+1)

    def previous_keyframe(self) -> int | None:
        """Move to the last key frame before the current one; ``None`` (no move) if none."""
        return self._step_keyframe(-1)

    def _step_keyframe(self, direction: int) -> int | None:
        if self._keys is None:
            return None
        frames = self._keys.frames
        hits = frames[frames > self._frame] if direction > 0 else frames[frames < self._frame]
        if hits.size == 0:
            return None
        target = int(hits[0] if direction > 0 else hits[-1])
        self._set_frame(target)
        return target

    # ------------------------------------------------------------------ edit
    def apply_edit(
        self,
        alpha: float | None = None,
        *,
        through_keyframes: bool | None = None,
        mode: str | None = None,
        ease: str | None = None,
    ) -> Motion:
        """Edit with α and the current KCA (:func:`motionsphere.edit.edit_motion`); show the EHMD.

        With ``through_keyframes`` (default: the GUI checkbox) only the key frames are edited
        and every other frame is interpolated (:func:`motionsphere.keyframes.edit_keyframes`,
        ``mode``/``ease`` default to the GUI's); the full per-frame edit is computed as well, so
        :attr:`last_keyframe_artifacts` holds :func:`~motionsphere.keyframes.keyframe_artifacts`
        of the result against it (paper §VI: the artefacts of interpolation, measured).
        Arguments given here also set the GUI controls.
        """
        from ..edit import edit_motion

        a = float(self._alpha.value if alpha is None else alpha)
        through = bool(self._through_cb.value if through_keyframes is None else through_keyframes)
        mode = str(self._mode_dd.value if mode is None else mode)
        ease = str(self._ease_dd.value if ease is None else ease)
        mode = "slerp" if mode == "linear" else mode
        if mode not in kf.MODES or ease not in kf.EASES:
            raise ValueError(f"interpolation {mode!r}/{ease!r}: choose from {kf.MODES} and "
                             f"{kf.EASES}")
        keys = self._keys
        if through and keys is None:
            raise ValueError("no key frames: add the current frame or auto-select first")
        clamp = bool(self._clamp.value)
        constraints = self._constraints
        t0 = time.perf_counter()

        def edit(m: Motion) -> Any:
            return edit_motion(m, alpha=a, constraints=constraints, clamp_rom=clamp)

        full = edit(self.motion)
        artifacts = None
        motion = full.motion
        if through:
            assert keys is not None
            motion = kf.edit_keyframes(self.motion, keys, edit_fn=lambda m: edit(m).motion,
                                       mode=mode, ease=ease)
            artifacts = kf.keyframe_artifacts(motion, full.motion, keyframes=keys)
        self.last_report = full.report  # the per-frame edit's (what each limb pair did)
        self.last_keyframe_artifacts = artifacts
        self.last_edit = {"alpha": a, "through_keyframes": through,
                          "keyframes": None if not through else keys.frames.tolist(),
                          "mode": mode if through else None, "ease": ease if through else None,
                          "seconds": time.perf_counter() - t0}
        with self._lock:
            self._alpha.value = a
            self._through_cb.value = through
            self._mode_dd.value = mode
            self._ease_dd.value = ease
            self._ease_dd.disabled = mode not in kf.EASED_MODES
            self._ehmd = Track("EHMD", motion)
            self._kua_cache = {k: v for k, v in self._kua_cache.items() if k[0] != "EHMD"}
            self._rebuild_spheres()
            self._build_avatars()
            self._update_plot()
            self._render(self._frame)
        self._report_md.content = self._report_text(a)
        return motion

    def export_edited(self, file_name: str) -> Path:
        """Write the EHMD through :func:`motionsphere.io.write` to ``export_dir/file_name``."""
        if self._ehmd is None:
            raise ValueError("nothing to export yet: apply the edit first")
        from .. import io as msio

        path = self._export_path(file_name)
        path.parent.mkdir(parents=True, exist_ok=True)
        msio.write(self._ehmd.motion, path)
        return path

    def save_png(self, file_name: str, client: Any = None, timeout: float = 20.0) -> Path:
        """Ask a connected browser to render the current view and write it as a PNG."""
        from PIL import Image

        if not file_name.lower().endswith(".png"):
            file_name += ".png"
        path = self._export_path(file_name)
        if client is None:
            clients = list(self.server.get_clients().values())
            if not clients:
                raise ValueError("no browser connected to render the view")
            client = clients[0]
        try:
            h, w = client.camera.image_height, client.camera.image_width
        except AssertionError:  # the client has not reported its camera yet
            h, w = 720, 1280
        image = client.get_render(height=h, width=w, transport_format="png", timeout=timeout)
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_write(path, "wb") as handle:
            Image.fromarray(np.asarray(image)).save(handle, format="PNG")
        return path

    def stop(self) -> None:
        """Stop playback and the server (idempotent)."""
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)
        with contextlib.suppress(Exception):
            self.server.stop()

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ------------------------------------------------------------------ constraints
    def _initial_constraints(self, constraints: Any) -> tuple[Any, dict[str, Any]]:
        """(the ConstraintSet passed to the edit, the KCA region of every segment or None)."""
        from ..constraints import ConstraintSet, SegmentConstraint, default_constraints

        if constraints is None:
            constraints = default_constraints(self.skeleton)
        elif not isinstance(constraints, ConstraintSet):
            constraints = ConstraintSet(
                {self.skeleton.resolve(k): v if isinstance(v, SegmentConstraint)
                 else SegmentConstraint(v) for k, v in dict(constraints).items()})
        # (a segment without a constraint, or with region None: the whole sphere is its KCA)
        regions = {n: None if (c := constraints.get(n)) is None else c.region
                   for n in self.skeleton.names}
        self._base_regions = dict(regions)
        return constraints, regions

    # ------------------------------------------------------------------ timeline
    def _set_frame(self, value: int) -> None:
        i = int(np.clip(value, 0, self.n_frames - 1))
        with self._lock:
            if i == self._frame and self._slider.value == i:
                return
            self._frame = i
            if not self._playing:
                self._position = float(i)
            self._render(i)

    def _play_loop(self) -> None:
        last = time.perf_counter()
        while not self._stop.wait(1.0 / 30.0):
            now = time.perf_counter()
            dt, last = now - last, now
            if not self._playing:
                continue
            with self._lock:
                self._position = (self._position + dt * self.motion.fps * self._speed) % max(
                    1, self.n_frames)
                target = int(self._position)
            if target != self._frame:
                try:
                    self._set_frame(target)
                except Exception:  # noqa: BLE001 - a closed server ends playback quietly
                    if self._stop.is_set():
                        return
                    raise

    # ------------------------------------------------------------------ paths
    def _export_path(self, file_name: str) -> Path:
        """``export_dir / file_name`` for a plain file name, else :class:`ValueError`.

        Only names of letters, digits, ``._-`` (not starting with a dot) are accepted, and the
        resolved path must stay directly inside ``export_dir`` (a symlink planted there cannot
        redirect the write).
        """
        name = str(file_name).strip()
        if not _FILE_NAME.match(name) or ".." in name:
            raise ValueError(f"not a plain file name: {name!r} (letters, digits, '._-' only)")
        path = self.export_dir / name
        if path.is_symlink() or path.resolve().parent != self.export_dir:
            raise ValueError(f"{name!r} would leave the export directory")
        return path


def launch_viewer(
    motion: Motion,
    *,
    edited: Motion | None = None,
    host: str = "127.0.0.1",
    port: int = 8080,
    export_dir: str | os.PathLike[str] = DEFAULT_EXPORT_DIR,
    constraints: Any = None,
    **options: Any,
) -> Viewer:
    """Start the browser viewer/editor for ``motion`` (and optionally its edit) and return.

    Non-blocking: the viser server runs in background threads; call :meth:`Viewer.stop`.
    ``options`` go to :class:`Viewer` (``segments``, ``max_beads``, ``max_trajectory``,
    ``title``).
    """
    return Viewer(motion, edited=edited, host=host, port=port, export_dir=export_dir,
                  constraints=constraints, **options)
