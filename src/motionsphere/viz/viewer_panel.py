"""The browser viewer's control panel: timeline, key frames, display, edit, export, plot.

:class:`ViewerPanel` is mixed into :class:`~motionsphere.viz.viewer.Viewer`: it builds the
viser GUI, wires every control to the viewer's public methods (so the page edits exactly as
the API does), and writes the status, key-frame and edit-report texts.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .. import keyframes as kf
from . import viewer_geometry as vg
from .viewer_scene import pretty

_SPEEDS = ("0.1x", "0.25x", "0.5x", "1x", "2x", "4x")
_KEY_LINES = 40  #: key frames listed in the GUI (the rest are counted)


class ViewerPanel:
    """The GUI panel of :class:`~motionsphere.viz.viewer.Viewer` (a mixin: its controls are
    attributes of the viewer, which its callbacks drive)."""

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
