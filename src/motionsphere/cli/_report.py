"""The readable (non-JSON) reports of ``inspect``, ``eval`` and ``edit``.

Every figure of a command's JSON object has a labelled place here: a table row or column named
for its key (:data:`LABELS`), or a ``label value`` pair on a line.  Tables are rich tables on
stdout; numbers use one fixed precision per kind (:func:`number`), so text and JSON agree to
that precision.  Statistics ``{"median", "p95", "max"}`` share one cell, ``a / b / c``, under a
header that names them in the same order.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

#: The text label of every JSON key the reports show (row, column or line label).
LABELS: dict[str, str] = {
    # capture
    "frames": "frames",
    "fps": "fps",
    "duration_s": "duration",
    "alpha": "α",
    "segments": "segment",
    # per-segment angles
    "lateral_swing_deg": "lateral swing °",
    "relative_twist_deg": "relative twist °",
    "flexion_deg": "flexion °",
    "kua_fraction": "KUA",
    "missing_frames": "missing frames",
    "orientation_error_deg": "orientation error °",
    "joint_angle_error_deg": "joint angle error °",
    "flexion_error_deg": "flexion error °",
    # statistics
    "median": "median",
    "p95": "p95",
    "max": "max",
    "mean": "mean",
    "rmse": "RMSE",
    "per_metre_pct": "per metre %",
    # sources
    "shmd": "SHMD",
    "ehmd": "EHMD",
    "truth_orientations": "truth orientations",
    "ideal_anchor": "ideal anchor (lower true ankle)",
    # positions
    "joint_position_error_cm": "joint position error cm",
    "pelvis_drift_cm": "horizontal pelvis drift cm",
    "pelvis_drift_3d_cm": "3-D pelvis drift cm",
    "foot_position_rmse_cm": "ankle position RMSE cm",
    "right": "right",
    "left": "left",
    "truth_mismatch": "truth mismatch",
    "alpha_sweep": "α sweep",
    "best_alpha": "best α",
    # the edit
    "edit": "edit",
    "input": "input",
    "written": "written",
    "pairs": "pair",
    "frames_edited": "frames edited",
    "hyperextended_frames": "hyperextended frames",
    "flexion_clamped_frames": "flexion clamped frames",
    "twist_limited_frames": "twist limited frames",
    "ill_conditioned_frames": "ill-conditioned frames",
    "parent_twist_deg_median": "parent twist °, median",
    "parent_twist_deg_max": "parent twist °, max",
    "lateral_kept_frames": "frames keeping laxity",
    "lateral_kept_deg_max": "laxity kept °, max",
    "distal_displacement_cm": "distal displacement cm",
    "rom_clamped_frames": "ROM clamped frames",
    "hinge_axes": "estimated axis",
    "axis": "axis",
    "angle_to_defined_deg": "° to the skeleton's",
    "frames_used": "frames used",
    # the hinge fit check and the hinges estimated from the data
    "hinge_fit": "hinge fit",
    "fits": "fits",
    "checked": "judged",
    "flexed_frames": "flexed frames",
    "wrong_side_fraction": "on the wrong side",
    "data_axis_angle_deg": "data's axis ° from the skeleton's",
    "problems": "problems",
    "zero_deg": "zero °",
    "zero_source": "zero from",
    "zero_reason": "zero because",
    "lateral_zero_deg": "lateral zero °",
    "lateral_zero_source": "lateral zero from",
    "data_axis": "data's axis",
    "frame_axis": "a frame axis",
    "axis_source": "axis from",
    "flipped": "flexes the other way",
    "lateral_rms_deg": "lateral RMS °",
    "warnings": "warning:",
    # key frames
    "keyframes": "key frames",
    "reasons": "reason",
    "scores_deg": "score °",
    "n_frames": "frames in the capture",
    "max_error_deg": "max error °",
    "interp": "interp",
    "ease": "ease",
    "artifacts": "artefacts",
    "vs_full_edit_deg": "key frames vs full edit °",
    "vs_truth_deg": "key frames vs truth °",
    "full_edit_vs_truth_deg": "full edit vs truth °",
    "overall": "overall",
}

STATS = ("median", "p95", "max")
DRIFT = ("mean", "max", "rmse", "per_metre_pct")
SOURCES = ("shmd", "ehmd")


def label(key: str) -> str:
    """The text label of a JSON key (the key itself where it is a name, e.g. a segment)."""
    return LABELS.get(key, key)


def number(value: Any, key: str = "", digits: int = 1) -> str:
    """A JSON value as the reports print it: counts as integers, fractions (``*_fraction``)
    as percent with 1 decimal, ``*_pct`` with 2 decimals and a ``%``, α and fps by ``:g``,
    other floats with ``digits`` decimals, None as ``–``."""
    if value is None:
        return "–"
    if isinstance(value, bool) or isinstance(value, str):
        return str(value)
    if isinstance(value, int):
        return str(value)
    if key.endswith("_fraction"):
        return f"{100.0 * value:.1f}%"
    if key.endswith("_pct"):
        return f"{value:.2f}%"
    if key in ("alpha", "best_alpha", "fps"):
        return f"{value:g}"
    return f"{value:.{digits}f}"


def joined(entry: Mapping[str, Any] | None, keys: Sequence[str]) -> str:
    """``a / b / c`` of ``entry[k]`` for ``keys`` (a whole missing entry is ``–``)."""
    if entry is None:
        return "–"
    return " / ".join(number(entry.get(k), k) for k in keys)


def header(key: str, keys: Sequence[str] = ()) -> str:
    """A column header: the key's label, and the statistics a cell holds on a second line."""
    return label(key) + ("\n" + " / ".join(label(k) for k in keys) if keys else "")


def table(title: str, columns: Iterable[str], *, label_columns: int = 1,
          text_columns: Sequence[int] = ()):
    """A rich table: the first ``label_columns`` columns name the row, the others hold
    numbers (right-aligned).  Cells never wrap, so a row stays one line, except in
    ``text_columns`` (free text, folded onto continuation lines that leave the first column
    empty)."""
    from rich.table import Table

    t = Table(title=title, title_justify="left")
    for i, name in enumerate(columns):
        text = i in text_columns
        t.add_column(name, justify="left" if i < label_columns or text else "right",
                     no_wrap=not text, overflow="fold")
    return t


def line(*parts: tuple[str, str]) -> str:
    """``label value · label value …`` (the labelled scalars of a report on one line)."""
    return " · ".join(f"{k} {v}" for k, v in parts)


def console(stderr: bool = False):
    """The console reports print on: stdout (:func:`~._common.stdout_console`), or stderr at
    the same width rules (a terminal's width, else 120 columns, so tables stay whole in logs)."""
    if not stderr:
        from ._common import stdout_console

        return stdout_console()
    import sys

    from rich.console import Console

    return Console(stderr=True, highlight=False, width=None if sys.stderr.isatty() else 120)


def print_lines(lines: Iterable[str], out=None) -> None:
    """Plain lines (on stdout unless ``out`` is another console), never wrapped: a line is
    one labelled record."""
    from rich.markup import escape

    out = out or console()
    for text in lines:
        out.print(escape(text), soft_wrap=True)


# ------------------------------------------------------------------------ the edit (per pair)
_PAIR_ROWS = ("frames_edited", "missing_frames", "hyperextended_frames",
              "flexion_clamped_frames", "twist_limited_frames", "ill_conditioned_frames",
              "parent_twist_deg_median", "parent_twist_deg_max", "lateral_kept_frames",
              "lateral_kept_deg_max")


def print_edit(edit: Mapping[str, Any], out=None) -> None:
    """The edit report (``edit`` key of ``eval``, the whole report of ``edit``): one column
    per edited pair (named by its child), one row per figure; the estimated hinge axes and
    the ROM-clamped frames; the key frames when the edit went through them.  On stdout unless
    ``out`` is another console."""
    out = out or console()
    pairs: Mapping[str, Mapping[str, Any]] = edit.get("pairs", {})
    if pairs:
        t = table(f"{label('edit')}: {label('alpha')} {number(edit.get('alpha'), 'alpha')}, "
                  f"per {label('pairs')}", [label("pairs"), *pairs])
        for key in _PAIR_ROWS:
            t.add_row(label(key), *(number(p.get(key), key) for p in pairs.values()))
        if any("distal_displacement_cm" in p for p in pairs.values()):
            for stat in STATS:
                t.add_row(f"{label('distal_displacement_cm')}, {label(stat)}",
                          *(number((p.get("distal_displacement_cm") or {}).get(stat), stat)
                            for p in pairs.values()))
        out.print(t)
    if edit.get("hinge_axes"):
        print_hinge_fit({}, edit["hinge_axes"], out=out, within=f"{label('edit')}: ")
    clamped: Mapping[str, int] = edit.get("rom_clamped_frames") or {}
    if clamped:
        t = table(f"{label('edit')}: {label('rom_clamped_frames')}",
                  [label("segments"), label("rom_clamped_frames")])
        for name, n in clamped.items():
            t.add_row(name, number(n))
        out.print(t)
    if edit.get("keyframes"):
        print_keyframes(edit["keyframes"], out)


_FIT_ROWS = ("fits", "checked", "flexed_frames", "wrong_side_fraction", "kua_fraction",
             "data_axis_angle_deg", "zero_deg", "zero_source", "lateral_zero_deg",
             "lateral_zero_source")
_AXIS_ROWS = ("axis", "data_axis", "axis_source", "frame_axis", "flipped",
              "angle_to_defined_deg", "lateral_rms_deg", "frames_used", "zero_deg",
              "zero_source", "lateral_zero_deg", "lateral_zero_source")


def _cell(value: Any, key: str) -> str:
    if isinstance(value, list | tuple):
        return " ".join(f"{v:.2f}" if key == "axis" else number(v, key) for v in value)
    return number(value, key)


def print_hinge_fit(fit: Mapping[str, Mapping[str, Any]], axes: Mapping[str, Mapping[str, Any]],
                    warnings: Sequence[str] | None = None, out=None, within: str = "") -> None:
    """The fit check of every hinge pair (``hinge_fit``), the hinges estimated from the data
    (``hinge_axes``, with ``--estimate-axes``: ``within`` prefixes the table's title, e.g. the
    edit's) and the warnings: one column per pair, one row per figure; the reasons and problems
    as labelled lines."""
    out = out or console()
    for key, entries, rows in (("hinge_fit", fit, _FIT_ROWS), ("hinge_axes", axes, _AXIS_ROWS)):
        if not entries:
            continue
        title = label(key) if key == "hinge_fit" else within + label(key)
        t = table(title, [label("pairs"), *entries])
        for row in rows:
            t.add_row(label(row), *(_cell(e.get(row), row) for e in entries.values()))
        out.print(t)
        lines = []
        for child, e in entries.items():
            lines.append(f"{title} {child} {label('zero_reason')}: {e.get('zero_reason')}")
            if "problems" in e:
                lines.append(f"{title} {child} {label('problems')}: "
                             + ("; ".join(e["problems"]) or "none"))
        print_lines(lines, out)
    if warnings:  # warnings go to stderr, like every warning of the command line
        print_lines([f"{label('warnings')}: {w}" for w in warnings], console(stderr=True))


def print_keyframes(selection: Mapping[str, Any], out=None) -> None:
    """How many key frames were chosen and which (with the reason and score of each)."""
    out = out or console()
    frames = selection.get("frames", [])
    reasons = selection.get("reasons", [])
    scores = selection.get("scores_deg", [])
    print_lines([
        f"{label('keyframes')}: {len(frames)} chosen · "
        + line((label("n_frames"), number(selection.get("n_frames"))),
               (label("max_error_deg"), number(selection.get("max_error_deg"))),
               *((label(k), str(selection[k])) for k in ("interp", "ease") if k in selection))
    ], out)
    t = table(label("keyframes"), [label("keyframes"), label("reasons"), label("scores_deg")],
              text_columns=(1,))
    for i, frame in enumerate(frames):
        t.add_row(number(frame), reasons[i] if i < len(reasons) else "",
                  number(scores[i] if i < len(scores) else None))
    out.print(t)
