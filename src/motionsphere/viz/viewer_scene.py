"""The browser viewer's 3-D scene: avatars, Motion-spheres, markers, and frame updates.

:class:`ViewerScene` is mixed into :class:`~motionsphere.viz.viewer.Viewer` and draws on its
state (the server, the :class:`Track` of the SHMD and of the EHMD, the shown segments, the
KCA regions); :class:`Track` is one capture prepared for display, every per-frame quantity
computed once, vectorized, so that a frame change sends only transforms.

Software WebGL (headless chromium, SwiftShader) pays per vertex: the scene keeps vertex
counts low (10° shell cells, 10°-chord grid lines, direction letters as strokes in the grid
node instead of text labels, one title label per sphere, ≤ 1000 trajectory segments).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import quaternion as qt
from ..motion import Motion
from ..sphere import SegmentAngles, segment_angles
from . import viewer_geometry as vg

SPHERE_RADIUS = 0.38  #: metres on screen
_SPACING = 1.06
_AVATAR_GAP = 1.0  #: EHMD avatar offset (+x, the viewer's right) in side-by-side layout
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


def pretty(name: str) -> str:
    """``right_lower_leg`` → ``right lower leg`` (labels only)."""
    return name.replace("_", " ")


@dataclass
class Track:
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


class ViewerScene:
    """The 3-D scene of :class:`~motionsphere.viz.viewer.Viewer` (a mixin: it draws the
    viewer's state and keeps its scene nodes on it)."""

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
        cv, cf = vg.cylinder(0.012, 1.0, 12)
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
