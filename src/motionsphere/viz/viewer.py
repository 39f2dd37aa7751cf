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

Software WebGL (headless chromium, SwiftShader) pays per vertex: the scene keeps vertex
counts low (10° shell cells, 10°-chord grid lines, direction letters as strokes in the grid
node instead of text labels, one title label per sphere, ≤ 1000 trajectory segments).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import re
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import keyframes as kf
from .. import quaternion as qt
from ..io.atomic import atomic_write
from ..motion import Motion
from ..sphere import SegmentAngles, segment_angles
from . import viewer_geometry as vg

#: Segments whose spheres are shown by default: both lower arms and lower legs.
DEFAULT_SEGMENTS: tuple[str, ...] = (
    "right_lower_arm",
    "left_lower_arm",
    "right_lower_leg",
    "left_lower_leg",
)

#: Default export directory (relative to the working directory of the process).
DEFAULT_EXPORT_DIR = Path("motionsphere-export")

SPHERE_RADIUS = 0.38  #: metres on screen
_SPACING = 1.06
_AVATAR_GAP = 1.0  #: EHMD avatar offset (+x, the viewer's right) in side-by-side layout
_SPEEDS = ("0.1x", "0.25x", "0.5x", "1x", "2x", "4x")
_SHMD_RGB = (110, 150, 215)
_EHMD_RGB = (235, 140, 55)
_KCA_RGB = (105, 205, 120)
_KUA_RGB = (95, 95, 112)
_TRAJ_OK = (30, 50, 120)
_TRAJ_KUA = (220, 30, 30)
_KEY_RGB = (200, 30, 190)  #: key-frame rings (magenta: no other scene colour is near it)
_KEY_LIFT = 1.06  #: key-frame rings sit just outside the twist beads (× sphere radius)
_LETTER_RGB = (90, 90, 100)
_GUI_PERIOD = 0.2  #: seconds between status-line updates during playback
_KEY_LINES = 40  #: key frames listed in the GUI (the rest are counted)
_FILE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,127}$")


def pretty(name: str) -> str:
    """``right_lower_leg`` → ``right lower leg`` (labels only)."""
    return name.replace("_", " ")


# ====================================================================== data per capture


@dataclass
class _Track:
    """One capture prepared for display: everything per frame, computed once, vectorized."""

    label: str
    motion: Motion
    local: np.ndarray = field(init=False)
    centers: np.ndarray = field(init=False)  # (T, S, 3) float32, root xz at frame 0 removed
    rotations: np.ndarray = field(init=False)  # (T, S, 4) float32
    radii: np.ndarray = field(init=False)  # (S, 3)
    root_xz: np.ndarray = field(init=False)  # (T, 3): horizontal root offset (for "in place")
    _angles: dict[str, SegmentAngles] = field(default_factory=dict, init=False)
    _display: dict[str, np.ndarray] = field(default_factory=dict, init=False)

    def __post_init__(self) -> None:
        m = self.motion
        self.local = m.local()
        root = vg.root_positions_of(m)
        geo = vg.avatar_geometry(m.orientations, m.skeleton, root)
        centers = np.asarray(geo.centers, dtype=np.float64)
        # Stand on the floor (y = 0) at frame 0 and start at the origin horizontally.
        finite = centers[np.isfinite(centers).all(-1)]
        lowest = float(np.min(finite[:, 1])) if finite.size else 0.0
        foot = float(np.min(geo.radii)) if geo.radii.size else 0.0
        ground = np.array([0.0, lowest - foot, 0.0])
        root_xz = np.zeros((m.n_frames, 3))
        if root is not None:
            r = np.nan_to_num(np.asarray(root, dtype=np.float64))
            root_xz[:, [0, 2]] = r[:, [0, 2]] - r[:1, [0, 2]]
            ground[[0, 2]] = r[0, [0, 2]]
        self.centers = (centers - ground).astype(np.float32)
        self.root_xz = root_xz.astype(np.float32)
        rot = np.asarray(geo.rotations, dtype=np.float64)
        self.rotations = np.where(np.isfinite(rot), rot, qt.IDENTITY).astype(np.float32)
        self.radii = np.asarray(geo.radii, dtype=np.float64)

    @property
    def n_frames(self) -> int:
        return self.motion.n_frames

    def angles(self, name: str) -> SegmentAngles:
        if name not in self._angles:
            self._angles[name] = segment_angles(self.local, self.motion.skeleton, name)
        return self._angles[name]

    def display(self, name: str) -> np.ndarray:
        """(T, 3) float32 display coordinates of ŵ on the unit sphere (NaN where missing)."""
        if name not in self._display:
            w = self.angles(name).direction
            m = vg.display_matrix(self.motion.skeleton, name)
            self._display[name] = vg.to_display(w, m).astype(np.float32)
        return self._display[name]


# ====================================================================== the viewer


class Viewer:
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
        self._shmd = _Track("SHMD", motion)
        self._ehmd = _Track("EHMD", edited) if edited is not None else None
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
            self._ehmd = _Track("EHMD", motion)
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

    # ------------------------------------------------------------------ scene
    def _layout(self) -> dict[tuple[str, str], np.ndarray]:
        """Sphere centres: SHMD in a 2-column grid left of the avatars, EHMD to the right (or
        on the SHMD spheres when overlaid).  Subject's right limbs on the viewer's left."""
        n_rows = max(1, math.ceil(len(self._shown) / 2))
        out = {}
        for k, name in enumerate(self._shown):
            row, col = divmod(k, 2)
            y = 0.58 + (n_rows - 1 - row) * (_SPACING + 0.06)
            out[("SHMD", name)] = np.array([-1.95 + col * _SPACING, y, 0.0])
            ex = out[("SHMD", name)] if self._overlay else np.array(
                [_AVATAR_GAP + 0.9 + col * _SPACING, y, 0.0])
            out[("EHMD", name)] = ex
        return out

    def _build_scene(self) -> None:
        scene = self.server.scene
        scene.add_grid("/floor", width=9.0, height=5.0, plane="xz", position=(0.5, 0.0, 0.0),
                       cell_size=0.25, section_size=1.0, cell_color=(215, 215, 220),
                       section_color=(170, 170, 180), shadow_opacity=0.0)
        # Vertex counts kept low for software WebGL (module doc): ellipsoids and marker balls
        # 12×24, grid lines in 10° chords; the shells keep 5° cells (a KCA border drawn in
        # 10° cells zigzags visibly).
        self._unit_sphere = vg.uv_sphere(12, 24)
        self._mesh_sphere = vg.uv_sphere(36, 72)
        self._centroids = vg.face_centroids(*self._mesh_sphere)
        grid = vg.grid_lines(10.0, samples_per_line=36) * SPHERE_RADIUS
        letters = np.concatenate([
            vg.letter_segments(text, np.multiply(pos, SPHERE_RADIUS), 0.09)
            for text, pos in (("F", (0, 0, 1.2)), ("B", (0, 0, -1.2)),
                              ("L", (1.22, 0, 0)), ("R", (-1.22, 0, 0)))])
        self._grid = np.concatenate([grid, letters])
        self._grid_colors = np.concatenate([
            np.full((len(grid), 2, 3), (175, 175, 185), dtype=np.uint8),
            np.full((len(letters), 2, 3), _LETTER_RGB, dtype=np.uint8)])
        self._ring = vg.torus(1.0, 0.25, 12, 4)
        self._avatar_nodes: dict[str, Any] = {}
        self._build_avatars()
        self._rebuild_spheres()

    def _avatar_offset(self, label: str) -> np.ndarray:
        dx = _AVATAR_GAP if (label == "EHMD" and not self._overlay) else 0.0
        return np.array([dx, 0.0, 0.0], dtype=np.float32)

    def _build_avatars(self) -> None:
        verts, faces = self._unit_sphere
        for label, track, rgb in (("SHMD", self._shmd, _SHMD_RGB), ("EHMD", self._ehmd, _EHMD_RGB)):
            for key in (label, label + "_label"):
                old = self._avatar_nodes.pop(key, None)
                if old is not None:
                    old.remove()
            if track is None:
                continue
            s = len(self.skeleton)
            node = self.server.scene.add_batched_meshes_simple(
                f"/avatar/{label}", verts, faces,
                batched_wxyzs=track.rotations[0], batched_positions=track.centers[0],
                batched_scales=track.radii.astype(np.float32),
                batched_colors=np.tile(np.array(rgb, dtype=np.uint8), (s, 1)),
                opacity=0.55 if (label == "EHMD" and self._overlay) else None,
                lod="off", material="standard", cast_shadow=False, receive_shadow=False,
            )
            self._avatar_nodes[label] = node
            head = float(np.nanmax(track.centers[0, :, 1])) + 0.25
            self._avatar_nodes[label + "_label"] = self._add_title(
                f"/avatar_label/{label}", label, 0.1,
                (float(self._avatar_offset(label)[0]), head, 0.0),
                visible=not (label == "EHMD" and self._overlay))

    def _add_title(self, node: str, text: str, height: float, bottom: Sequence[float],
                   visible: bool = True) -> Any:
        """A text quad facing the default camera (+z), bottom-centred at ``bottom``.

        Not :meth:`add_label`: a text label costs software WebGL more per frame than a whole
        Motion-sphere (module doc; ``benchmarks/bench_viewer.py --browser``).
        """
        image = vg.text_image(text, px=48, rgb=(20, 20, 30), bold=2)
        width = height * image.shape[1] / image.shape[0]
        x, y, z = (float(v) for v in bottom)
        # viser's image quad follows the camera convention (rows along −y, front towards −z):
        # half a turn about x makes it upright and facing the default camera.
        return self.server.scene.add_image(node, image, render_width=width,
                                           render_height=height, format="png",
                                           wxyz=(0.0, 1.0, 0.0, 0.0),
                                           position=(x, y + height / 2, z), cast_shadow=False,
                                           receive_shadow=False, visible=visible)

    def _rebuild_spheres(self) -> None:
        for key in list(self._sphere_nodes):
            self._remove_sphere(key)
        for name in self._shown:
            self._add_sphere("SHMD", name)
            if self._ehmd is not None:
                self._add_sphere("EHMD", name)
        self._build_markers()
        self._build_keyframe_markers()

    def _remove_sphere(self, key: tuple[str, str]) -> None:
        nodes = self._sphere_nodes.pop(key, {})
        root = nodes.get("root")
        if root is not None:
            root.remove()  # removes the children too

    def _add_sphere(self, variant: str, name: str) -> None:
        """(Re)create one Motion-sphere: shell (KCA/KUA), grid, labels, trajectory, beads."""
        self._remove_sphere((variant, name))
        track = self._shmd if variant == "SHMD" else self._ehmd
        assert track is not None
        centre = self._layout()[(variant, name)]
        base = f"/spheres/{variant}/{name}"
        scene = self.server.scene
        nodes: dict[str, Any] = {}
        nodes["root"] = scene.add_frame(base, show_axes=False, position=centre)
        r = SPHERE_RADIUS  # children are in metres: frame scale is not inherited
        overlaid = self._overlay and variant == "EHMD"
        matrix = vg.display_matrix(self.skeleton, name)
        if not overlaid:
            verts, faces = self._mesh_sphere
            region = self._regions.get(name)
            if region is None:
                inside = np.ones(len(faces), dtype=bool)
            else:
                inside = np.asarray(
                    region.contains(vg.from_display(self._centroids, matrix)), bool)
            f_in, f_out = vg.split_faces(verts, faces, inside)
            if len(f_in):
                scene.add_mesh_simple(f"{base}/kca", verts * r, f_in, color=_KCA_RGB,
                                      opacity=0.6, side="double", cast_shadow=False,
                                      receive_shadow=False)
            if len(f_out):
                scene.add_mesh_simple(f"{base}/kua", verts * (0.998 * r), f_out,
                                      color=_KUA_RGB, opacity=0.4, side="double",
                                      cast_shadow=False, receive_shadow=False)
            # Grid and the F/B/L/R letters (the body's front, back, left, right): one node.
            scene.add_line_segments(f"{base}/grid", self._grid, self._grid_colors,
                                    thickness=1.0, thickness_units="screen")
            self._add_title(f"{base}/title", f"{pretty(name)} · {variant}", 0.085,
                            (0.0, 1.08 * r, 0.0))
        # Trajectory (subsampled), red where in the KUA.
        disp = track.display(name)
        idx = vg.decimation(track.n_frames, self.max_trajectory)
        kua = self.kua_frames(name, variant)[idx]
        pts = disp[idx] * (r * (1.012 if variant == "SHMD" else 1.03))
        seg = np.stack([pts[:-1], pts[1:]], axis=1)
        ok = np.isfinite(seg).all(axis=(1, 2))
        if ok.any():
            bad = kua[:-1] | kua[1:]
            cols = np.where(bad[:, None], _TRAJ_KUA, _TRAJ_OK if variant == "SHMD"
                            else (150, 80, 20)).astype(np.uint8)
            scene.add_line_segments(f"{base}/traj", seg[ok],
                                    np.repeat(cols[ok][:, None], 2, axis=1),
                                    thickness=2.0, thickness_units="screen")
        # Twist beads: an instanced point cloud (one draw call for all of them).
        bidx = vg.decimation(track.n_frames, self.max_beads)
        bpts = disp[bidx] * (r * (1.02 if variant == "SHMD" else 1.04))
        good = np.isfinite(bpts).all(axis=1)
        if good.any():
            tw = track.angles(name).twist[bidx][good]
            nodes["beads"] = scene.add_point_cloud(
                f"{base}/beads", bpts[good].astype(np.float32),
                vg.twist_colors(tw, self._twist_limit), point_size=0.026,
                point_shape="circle", point_shading="flat")
            nodes["bead_twist"] = tw
        self._sphere_nodes[(variant, name)] = nodes

    def _build_keyframe_markers(self) -> None:
        """Rings at the key frames' sphere points of every shown sphere: one instanced mesh.

        Key frames are fixed, so the rings are static (nothing per frame).  A ring lies
        tangent to the sphere (its axis +y turned onto ŵ), just outside the twist beads.
        """
        old = self._avatar_nodes.pop("keys", None)
        if old is not None:
            old.remove()
        if self._keys is None or not self._sphere_nodes:
            return
        layout = self._layout()
        frames = self._keys.frames
        pos, rot = [], []
        for variant, name in self._sphere_nodes:
            track = self._shmd if variant == "SHMD" else self._ehmd
            if track is None:
                continue
            d = track.display(name)[frames].astype(np.float64)
            d = d[np.isfinite(d).all(axis=1)]
            pos.append(layout[(variant, name)] + SPHERE_RADIUS * _KEY_LIFT * d)
            rot.append(vg.marker_rotation(d))
        if not pos or not sum(len(p) for p in pos):
            return
        positions = np.concatenate(pos).astype(np.float32)
        n = len(positions)
        verts, faces = self._ring
        self._avatar_nodes["keys"] = self.server.scene.add_batched_meshes_simple(
            "/markers/keys", verts, faces,
            batched_wxyzs=np.concatenate(rot).astype(np.float32), batched_positions=positions,
            batched_scales=np.full(n, 0.045, dtype=np.float32),
            batched_colors=np.tile(np.array(_KEY_RGB, dtype=np.uint8), (n, 1)), lod="off",
            flat_shading=True, cast_shadow=False, receive_shadow=False)

    def _build_markers(self) -> None:
        """Current-frame markers (balls) and needles of all spheres: two instanced meshes."""
        for key in ("marker", "needle"):
            old = self._avatar_nodes.pop(key, None)
            if old is not None:
                old.remove()
        keys = list(self._sphere_nodes)
        self._marker_keys = keys
        if not keys:
            return
        layout = self._layout()
        self._marker_centres = np.array([layout[k] for k in keys], dtype=np.float32)
        n = len(keys)
        verts, faces = self._unit_sphere
        colours = np.array([(250, 200, 20) if k[0] == "SHMD" else (255, 110, 0) for k in keys],
                           dtype=np.uint8)
        self._avatar_nodes["marker"] = self.server.scene.add_batched_meshes_simple(
            "/markers/ball", verts, faces, batched_wxyzs=np.tile(qt.IDENTITY, (n, 1)),
            batched_positions=self._marker_centres, batched_scales=np.full(n, 0.035),
            batched_colors=colours, lod="off", cast_shadow=False, receive_shadow=False)
        cv, cf = _cylinder(0.012, 1.0, 12)
        self._avatar_nodes["needle"] = self.server.scene.add_batched_meshes_simple(
            "/markers/needle", cv, cf, batched_wxyzs=np.tile(qt.IDENTITY, (n, 1)),
            batched_positions=self._marker_centres,
            batched_scales=np.full(n, SPHERE_RADIUS, dtype=np.float32),
            batched_colors=np.full((n, 3), 40, dtype=np.uint8), lod="off",
            cast_shadow=False, receive_shadow=False)

    # ------------------------------------------------------------------ per frame
    def _render(self, i: int, gui: bool | None = None) -> None:
        """Show frame ``i``: only transforms and one status line are sent.

        During playback the status line and slider follow at most every ``_GUI_PERIOD``
        seconds (``gui=None``): re-rendering the panel 30 times a second halved the software
        renderer's frame rate, and nobody reads a status line at 30 Hz.
        """
        server = self.server
        with self._lock, server.atomic():
            for label, track in (("SHMD", self._shmd), ("EHMD", self._ehmd)):
                node = self._avatar_nodes.get(label)
                if track is None or node is None:
                    continue
                pos = track.centers[i] + self._avatar_offset(label)
                if self._in_place:
                    pos = pos - track.root_xz[i]
                node.batched_positions = np.where(np.isfinite(pos), pos, -1e3)
                node.batched_wxyzs = track.rotations[i]
            if self._marker_keys:
                d = np.stack([(self._shmd if v == "SHMD" else self._ehmd).display(n)[i]
                              for v, n in self._marker_keys])
                d = np.where(np.isfinite(d), d, np.nan)
                ok = np.isfinite(d).all(axis=1)
                d = np.where(ok[:, None], d, (0.0, -1.0, 0.0))
                pos = self._marker_centres + SPHERE_RADIUS * 1.03 * d
                self._avatar_nodes["marker"].batched_positions = np.where(
                    ok[:, None], pos, -1e3).astype(np.float32)
                self._avatar_nodes["needle"].batched_wxyzs = vg.marker_rotation(d).astype(
                    np.float32)
            now = time.perf_counter()
            if gui or (gui is None and (not self._playing
                                        or now - self._gui_time >= _GUI_PERIOD)):
                self._gui_time = now
                self._status.content = self._status_text(i)
                self._slider.value = i

    def _status_text(self, i: int) -> str:
        t = i / self.motion.fps
        bad = [f"{pretty(n)} ({v})" for n in self._shown for v in ("SHMD", "EHMD")
               if (v == "SHMD" or self._ehmd is not None) and self.kua_frames(n, v)[i]]
        kua = ", ".join(bad) if bad else "none"
        key = ""
        if self._keys is not None and i in self._keys.frames:
            k = int(np.searchsorted(self._keys.frames, i))
            key = f" · key frame {k + 1}/{len(self._keys)} ({self._keys.reasons[k]})"
        return (f"**Frame {i}** / {self.n_frames - 1} · t = {t:.2f} s{key}  \n"
                f"In KUA: {kua}")

    def _keys_text(self) -> str:
        keys = self._keys
        if keys is None:
            return ("No key frames yet: *Add key frame* adds the current frame, "
                    "*Auto-select* chooses them.")
        head = f"**{len(keys)} key frame{'s' if len(keys) != 1 else ''}**"
        if keys.max_error_deg is not None:
            head += f" · SLERP between them errs ≤ {keys.max_error_deg:.1f}°"
        items = [f"- `{f}` ({f / self.motion.fps:.2f} s): {why}" for f, why in
                 list(zip(keys.frames.tolist(), keys.reasons, strict=True))[:_KEY_LINES]]
        if len(keys) > _KEY_LINES:
            items.append(f"- … and {len(keys) - _KEY_LINES} more")
        return head + "\n\n" + "\n".join(items)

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

    # ------------------------------------------------------------------ GUI
    def _build_gui(self) -> None:
        gui = self.server.gui
        m = self.motion
        gui.add_markdown(
            f"**motionsphere viewer** — `{self._title}`  \n"
            f"{m.n_frames} frames · {m.fps:g} Hz · {m.duration:.1f} s")
        self._status = gui.add_markdown("")

        with gui.add_folder("Timeline"):
            self._slider = gui.add_slider("Frame", min=0, max=max(1, m.n_frames - 1), step=1,
                                          initial_value=0)
            self._play_button = gui.add_button("Play", icon="player-play")
            self._speed_dd = gui.add_dropdown("Speed", _SPEEDS, initial_value="1x")
            self._next_button = gui.add_button("Next violation", icon="alert-triangle",
                                               hint="next frame where a shown segment is in "
                                               "the KUA")

        with gui.add_folder("Key frames"):
            self._keys_md = gui.add_markdown("")
            self._prev_key_button = gui.add_button("Previous key frame",
                                                   icon="player-track-prev")
            self._next_key_button = gui.add_button("Next key frame", icon="player-track-next")
            self._add_key_button = gui.add_button("Add key frame", icon="plus",
                                                  hint="make the current frame a key frame")
            self._remove_key_button = gui.add_button("Remove key frame", icon="minus",
                                                     hint="remove the current frame from the "
                                                     "key frames")
            self._key_count = gui.add_number("Key frame count", 8, min=2,
                                             max=max(2, m.n_frames), step=1)
            self._auto_key_button = gui.add_button(
                "Auto-select key frames", icon="sparkles",
                hint="replace the key frames by the frames where SLERP between keys errs most "
                "on the limbs (turning points first); long captures take a while")
            self._mode_dd = gui.add_dropdown("Interpolation", kf.MODES, initial_value="slerp")
            self._ease_dd = gui.add_dropdown("Ease", kf.EASES, initial_value="in-out",
                                             disabled=True, hint="for sine … circ")

        with gui.add_folder("Display"):
            self._layout_dd = gui.add_dropdown("SHMD / EHMD", ("side by side", "overlaid"),
                                               initial_value="side by side")
            self._in_place_cb = gui.add_checkbox("Avatar in place", True,
                                                 hint="subtract the root's horizontal motion")
            self._twist_range = gui.add_number("Twist colour ±°", 90.0, min=5.0, max=180.0,
                                               step=5.0)
            self._legend = gui.add_html(vg.colorbar_css(90.0))
            with gui.add_folder("Motion-spheres", expand_by_default=False):
                self._seg_boxes = {
                    n: gui.add_checkbox(pretty(n), n in self._shown) for n in self._candidates
                }

        with gui.add_folder("Edit"):
            self._focus_dd = gui.add_dropdown("Segment", tuple(self._candidates),
                                              initial_value=self._focus)
            self._alpha = gui.add_slider("α (pose preservation)", min=0.0, max=1.0, step=0.05,
                                         initial_value=1.0)
            self._kca_lat = gui.add_number("KCA lateral ±°", 10.0, min=0.0, max=90.0, step=1.0)
            self._kca_fmin = gui.add_number("KCA flexion min°", 0.0, min=-90.0, max=180.0,
                                            step=1.0)
            self._kca_fmax = gui.add_number("KCA flexion max°", 150.0, min=-90.0, max=180.0,
                                            step=1.0)
            self._kca_rad = gui.add_number("KCA caps ±° (radius)", 0.0, min=-60.0, max=90.0,
                                           step=1.0, hint="degrees added to every cap radius")
            self._kca_none = gui.add_markdown("*No KCA for this segment (unconstrained).*")
            self._kca_controls = ((self._kca_lat, "lateral_tolerance"),
                                  (self._kca_fmin, "flexion_min"),
                                  (self._kca_fmax, "flexion_max"),
                                  (self._kca_rad, "cap_margin"))
            self._kca_params: dict[str, dict[str, float]] = {}
            self._syncing = False
            self._clamp = gui.add_checkbox("Clamp ROM (ball joints)", False,
                                           hint="clamp upper arms/legs in the KUA to the KCA "
                                           "border (off: the paper edits, it does not clip)")
            self._through_cb = gui.add_checkbox(
                "Through key frames", False,
                hint="edit only the key frames and interpolate the rest (Key frames folder); "
                "the report shows how far that is from the full per-frame edit")
            self._apply_button = gui.add_button("Apply edit", icon="wand", color="blue")
            self._report_md = gui.add_markdown(
                "EHMD: " + ("given on the command line" if self._ehmd is not None
                            else "none yet — press *Apply edit*"))
            if self.hinge_misfit is not None:
                self._apply_button.disabled = True
                self._report_md.content = (
                    "**The skeleton's hinge does not fit the data, so the edit (which would "
                    f"make it worse) is not applied:** {self.hinge_misfit}. Open the capture "
                    "with a `--profile` giving the hinge axes.")

        with gui.add_folder("Export"):
            stem = Path(str(m.meta.get("path", "capture"))).stem or "capture"
            self._export_name = gui.add_text("File name", f"{stem}_edited.npz")
            self._export_button = gui.add_button("Export edited", icon="download")
            self._png_button = gui.add_button("Save PNG of current view", icon="camera")
            self._export_md = gui.add_markdown(f"Writes into `{self.export_dir}`")

        self._plot_folder = gui.add_folder("Plot")
        self._plot = None
        self._update_plot()

        self._keys_md.content = self._keys_text()
        self._sync_kca_controls()
        self._wire()

    def _wire(self) -> None:
        @self._slider.on_update
        def _(_event: Any) -> None:
            self._set_frame(int(self._slider.value))

        @self._play_button.on_click
        def _(_event: Any) -> None:
            self.play(not self._playing)

        @self._speed_dd.on_update
        def _(_event: Any) -> None:
            self._speed = float(self._speed_dd.value.rstrip("x"))

        @self._next_button.on_click
        def _(event: Any) -> None:
            if self.next_violation() is None:
                self._notify(event, "No violation", "The shown segments stay in their KCA.")

        @self._layout_dd.on_update
        def _(_event: Any) -> None:
            with self._lock:
                self._overlay = self._layout_dd.value == "overlaid"
                self._build_avatars()
                self._rebuild_spheres()
                self._render(self._frame)

        @self._in_place_cb.on_update
        def _(_event: Any) -> None:
            self._in_place = bool(self._in_place_cb.value)
            self._render(self._frame)

        @self._twist_range.on_update
        def _(_event: Any) -> None:
            self._twist_limit = np.deg2rad(float(self._twist_range.value))
            self._legend.content = vg.colorbar_css(float(self._twist_range.value))
            for nodes in self._sphere_nodes.values():
                if "beads" in nodes:
                    nodes["beads"].colors = vg.twist_colors(nodes["bead_twist"],
                                                            self._twist_limit)

        @self._prev_key_button.on_click
        def _(event: Any) -> None:
            if self.previous_keyframe() is None:
                self._notify(event, "No earlier key frame")

        @self._next_key_button.on_click
        def _(event: Any) -> None:
            if self.next_keyframe() is None:
                self._notify(event, "No later key frame")

        @self._add_key_button.on_click
        def _(_event: Any) -> None:
            self.add_keyframe()

        @self._remove_key_button.on_click
        def _(event: Any) -> None:
            keys = self._keys
            if keys is None or self._frame not in keys.frames:
                self._notify(event, f"Frame {self._frame} is not a key frame")
                return
            self.remove_keyframe()

        @self._auto_key_button.on_click
        def _(_event: Any) -> None:
            self._auto_key_button.disabled = True
            self._keys_md.content = "*Selecting key frames …*"
            try:
                self.auto_keyframes(count=int(self._key_count.value))
            except Exception as exc:  # noqa: BLE001 - report in the page, keep serving
                self._keys_md.content = f"Selection failed: {exc}"
            finally:
                self._auto_key_button.disabled = False

        @self._mode_dd.on_update
        def _(_event: Any) -> None:
            self._ease_dd.disabled = self._mode_dd.value not in kf.EASED_MODES

        for name, box in self._seg_boxes.items():
            box.on_update(lambda _e, n=name: self._toggle_segment(n))

        @self._focus_dd.on_update
        def _(_event: Any) -> None:
            self._focus = self._focus_dd.value
            self._sync_kca_controls()
            self._update_plot()

        for control, _key in self._kca_controls:
            control.on_update(lambda _e: self._kca_changed())

        @self._apply_button.on_click
        def _(event: Any) -> None:
            self._apply_button.disabled = True
            try:
                self.apply_edit()
            except Exception as exc:  # noqa: BLE001 - report in the page, keep serving
                self._report_md.content = f"Edit failed: {exc}"
            finally:
                self._apply_button.disabled = False

        @self._export_button.on_click
        def _(_event: Any) -> None:
            try:
                path = self.export_edited(self._export_name.value)
                self._export_md.content = f"Exported `{path.name}` into `{self.export_dir}`"
            except Exception as exc:  # noqa: BLE001
                self._export_md.content = f"Export failed: {exc}"

        @self._png_button.on_click
        def _(event: Any) -> None:
            try:
                stem = Path(self._export_name.value).stem or "view"
                path = self.save_png(f"{stem}_frame{self._frame:06d}.png", client=event.client)
                self._export_md.content = f"Saved `{path.name}` into `{self.export_dir}`"
            except Exception as exc:  # noqa: BLE001
                self._export_md.content = f"PNG failed: {exc}"

    @staticmethod
    def _notify(event: Any, title: str, body: str = "") -> None:
        if event.client is not None:
            event.client.add_notification(title, body, auto_close_seconds=3.0)

    def _toggle_segment(self, name: str) -> None:
        with self._lock:
            want = {n for n, b in self._seg_boxes.items() if b.value}
            self._shown = [n for n in self._candidates if n in want]
            self._rebuild_spheres()
            self._render(self._frame)

    def _sync_kca_controls(self) -> None:
        """Show the KCA controls that fit the focus segment's region, with its values."""
        params = self._kca_params.setdefault(
            self._focus, vg.region_parameters(self._base_regions.get(self._focus)))
        self._syncing = True
        try:
            for control, key in self._kca_controls:
                control.visible = key in params
                if key in params:
                    control.value = round(float(params[key]), 1)
            self._kca_none.visible = not params
        finally:
            self._syncing = False

    def _kca_changed(self) -> None:
        if self._syncing:
            return
        params = self._kca_params.get(self._focus, {})
        if not params:
            return
        for control, key in self._kca_controls:
            if key in params:
                params[key] = float(control.value)
        if "flexion_min" in params:
            params["flexion_min"], params["flexion_max"] = sorted(
                (params["flexion_min"], params["flexion_max"]))
        self.set_region(self._focus, **params)

    def _update_plot(self) -> None:
        from viser import uplot

        name = self._focus
        idx = vg.decimation(self.n_frames, 2500)
        t = idx / self.motion.fps
        data = [t]
        series: list[Any] = [uplot.Series(label="t (s)")]
        for track, colours in ((self._shmd, ("#2a5caa", "#6aa0e0")),
                               (self._ehmd, ("#d0601a", "#f0a868"))):
            if track is None:
                continue
            a = track.angles(name)
            data.append(np.nan_to_num(np.rad2deg(a.lateral[idx])))
            data.append(np.nan_to_num(np.rad2deg(a.twist[idx])))
            series.append(uplot.Series(label=f"β {track.label}", stroke=colours[0], width=1.5))
            series.append(uplot.Series(label=f"τ {track.label}", stroke=colours[1], width=1.0,
                                       dash=[4, 3]))
        if self._plot is not None:
            self._plot.remove()
        with self._plot_folder:
            self._plot = self.server.gui.add_uplot(
                tuple(np.asarray(d, dtype=np.float64) for d in data), tuple(series),
                title=f"{pretty(name)}: lateral swing β, twist τ (°)", aspect=1.6)

    def _report_text(self, alpha: float) -> str:
        assert self._ehmd is not None
        lines = [f"EHMD from the edit with α = {alpha:.2f}."]
        art, info = self.last_keyframe_artifacts, self.last_edit or {}
        if art is not None:
            vs = art["overall"]["vs_full_edit_deg"] or {}
            n = len(info.get("keyframes") or ())
            mode = str(info.get("mode"))
            how = f"{mode}, {info.get('ease')}" if mode in kf.EASED_MODES else mode
            lines[0] = (f"EHMD through {n} key frame{'s' if n != 1 else ''} ({how}), "
                        f"α = {alpha:.2f}.")
            if vs:
                lines.append(f"Interpolation artefact vs the full edit: p95 {vs['p95']:.2f}°, "
                             f"max {vs['max']:.2f}°")
        for name in self._shown:
            s = float(np.mean(self.kua_frames(name, "SHMD"))) * 100
            e = float(np.mean(self.kua_frames(name, "EHMD"))) * 100
            lines.append(f"- {pretty(name)}: KUA {s:.1f}% → {e:.1f}% of frames")
        return "  \n".join(lines)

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


def _cylinder(radius: float, length: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """A thin closed-side cylinder from y = 0 to y = length (for the sphere needles)."""
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.stack([radius * np.cos(a), np.zeros(n), radius * np.sin(a)], axis=1)
    verts = np.concatenate([ring, ring + (0.0, length, 0.0)])
    i = np.arange(n)
    j = (i + 1) % n
    faces = np.concatenate([np.stack([i, i + n, j + n], 1), np.stack([i, j + n, j], 1)])
    return verts.astype(np.float32), faces.astype(np.uint32)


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
