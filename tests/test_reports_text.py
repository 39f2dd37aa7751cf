"""The text reports are as complete as the JSON: every figure of ``inspect --json``,
``eval --json`` (with a truth, with key frames, with estimated axes) and ``edit --json`` is in
the readable output, in a place labelled for its key.

The test parses the rich tables (title, multi-line headers, rows; a row whose first cell is
empty continues the one above) and the plain lines, then walks the JSON: for each leaf, the
value as the reports print it (fixed precision per kind) must sit in a cell whose context —
the table's title, the cell's column header (for ``a / b / c`` cells: the matching statistic
of the header), the row's other labelled cells and the first column's header — holds the label
of every key on the leaf's path; or on a plain line that holds them all.  A JSON key without a
label (:data:`motionsphere.cli._report.LABELS`, or the key itself where it is a name such as a
segment) fails the test, so a figure added to the JSON must be added to the text too.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from motionsphere.cli import main
from motionsphere.cli._report import LABELS
from motionsphere.synth import synthesize, write_capture


# ------------------------------------------------------------------------------ parsing
@dataclass
class Table:
    title: str
    headers: list[list[str]]  # per column, its non-empty header lines
    rows: list[list[str]] = field(default_factory=list)


def _cells(line: str, sep: str) -> list[str]:
    return [c.strip() for c in line.strip().strip(sep).split(sep)]


def parse(text: str) -> tuple[list[Table], list[str]]:
    """The rich tables and the plain lines (table titles included) of a report."""
    tables: list[Table] = []
    plain: list[str] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if not line.lstrip().startswith("┏"):
            plain.append(line.rstrip())
            i += 1
            continue
        title = plain[-1].strip() if plain else ""
        i += 1
        header_lines = []
        while not lines[i].lstrip().startswith("┡"):
            header_lines.append(_cells(lines[i], "┃"))
            i += 1
        headers = [[h[j] for h in header_lines if h[j]] for j in range(len(header_lines[0]))]
        table = Table(title, headers)
        i += 1
        while not lines[i].lstrip().startswith("└"):
            if lines[i].lstrip().startswith("│"):
                cells = _cells(lines[i], "│")
                if cells[0] == "" and table.rows:  # a folded cell continues the row above
                    prev = table.rows[-1]
                    table.rows[-1] = [f"{a} {b}".strip() for a, b in zip(prev, cells,
                                                                         strict=True)]
                else:
                    table.rows.append(cells)
            i += 1
        i += 1
        tables.append(table)
    return tables, plain


# ------------------------------------------------------------------------------ expectations
def expected(path: tuple[str, ...], value: Any) -> str:
    """The value as the text prints it (the precision rules the reports document)."""
    key = next((k for k in reversed(path) if not k.isdigit()), "")
    fraction = any(k.endswith("_fraction") for k in path)
    if value is None:
        return "–"
    if isinstance(value, (bool, str)):
        return str(value)
    if isinstance(value, int):
        return str(value)
    if fraction:
        return f"{100 * value:.1f}%"
    if key.endswith("_pct"):
        return f"{value:.2f}%"
    if key in ("alpha", "best_alpha", "fps"):
        return f"{value:g}"
    return f"{value:.1f}"


def leaves(obj: Any, path: tuple[str, ...] = ()):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from leaves(v, (*path, str(k)))
    else:
        yield path, obj


def _has_letters(cell: str) -> bool:
    return any(ch.isalpha() for ch in cell)


def _in_row(label: str, cells: list[str]) -> bool:
    return any(c == label or (label in c and _has_letters(c)) for c in cells)


def _found_in_cell(labels: list[str], want: str, table: Table, row: list[str], j: int) -> bool:
    cell, header = row[j], table.headers[j]
    others = [c for k, c in enumerate(row) if k != j]
    head_all = " ".join(header)
    parts, names, prefix = [cell], [head_all], ""
    if " / " in cell and header and len(header[-1].split(" / ")) == len(cell.split(" / ")):
        parts, names, prefix = cell.split(" / "), header[-1].split(" / "), " ".join(header[:-1])
    first_header = " ".join(table.headers[0])
    for part, name in zip(parts, names, strict=True):
        if part != want and not (want == "–" and cell == "–"):
            continue
        context = f"{table.title} {prefix} {name} {first_header}"
        if all(lab in context or _in_row(lab, others) for lab in labels):
            return True
    return False


def _tokens(line: str) -> list[str]:
    return [t for t in re.split(r"[\s,;:()·]+", line) if t]


def found(path: tuple[str, ...], value: Any, tables: list[Table], plain: list[str]) -> bool:
    labels = [LABELS.get(k, k) for k in path]
    if isinstance(value, list):
        items = [expected(path, v) if not isinstance(v, float) or path[-1] != "axis"
                 else f"{v:.2f}" for v in value]
        # a column holding the items in order ...
        for t in tables:
            for j, header in enumerate(t.headers):
                column = [r[j] for r in t.rows]
                context = f"{t.title} {' '.join(header)}"
                if column == items and all(lab in context for lab in labels):
                    return True
        # ... or the items on one cell or line, space- or comma-separated
        for sep in (" ", ", "):
            want = sep.join(items)
            for t in tables:
                for row in t.rows:
                    for j in range(len(row)):
                        if row[j] == want and _found_in_cell(labels, want, t, row, j):
                            return True
            if any(want in ln and all(lab in ln for lab in labels) for ln in plain):
                return True
        return False
    want = expected(path, value)
    for t in tables:
        for row in t.rows:
            for j in range(len(row)):
                if _found_in_cell(labels, want, t, row, j):
                    return True
    alternatives = {want, "none"} if value is None else {want}
    for ln in plain:
        if alternatives & set(_tokens(ln)) or (isinstance(value, str) and value in ln):
            if all(lab in ln for lab in labels):
                return True
    return False


def missing_from_text(report: dict, text: str, skip: tuple[str, ...] = ()) -> list[str]:
    tables, plain = parse(text)
    # an empty list (no warnings, no problems) holds no figure to show
    return [".".join(p) + f" = {v!r}" for p, v in leaves(report)
            if p[0] not in skip and v != [] and not found(p, v, tables, plain)]


# ------------------------------------------------------------------------------ the runs
@pytest.fixture(scope="module")
def capture(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("reports")
    write_capture(synthesize("walk", seconds=6.0, seed=2), root)
    return root / "s1_walk_Xsens.sensors"


def both(capsys, argv: list[str]) -> tuple[dict, str, str]:
    """(JSON report, text stdout, text stderr) of one command."""
    assert main([*argv, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert main(argv) == 0
    out = capsys.readouterr()
    return report, out.out, out.err


def test_parser_reads_a_table_and_its_folded_rows():
    text = "\n".join([
        "title here",
        "┏━━━━━┳━━━━━━━━━━━━━━┓",
        "┃     ┃    speed ° ┃",
        "┃ seg ┃ median / max ┃",
        "┡━━━━━╇━━━━━━━━━━━━━━┩",
        "│ a   │  1.0 / 2.0 │",
        "│ b   │ long words │",
        "│     │ continued  │",
        "└─────┴────────────┘",
        "after: x 3",
    ])
    tables, plain = parse(text)
    assert tables[0].title == "title here" and tables[0].headers[1] == ["speed °",
                                                                      "median / max"]
    assert tables[0].rows == [["a", "1.0 / 2.0"], ["b", "long words continued"]]
    assert found(("a_key",), None, [], ["after: a_key –"])
    labels_ok = _found_in_cell(["seg", "a", "speed °", "max"], "2.0", tables[0],
                               tables[0].rows[0], 1)
    wrong_stat = _found_in_cell(["seg", "a", "speed °", "median"], "2.0", tables[0],
                                tables[0].rows[0], 1)
    assert labels_ok and not wrong_stat
    assert plain[-1] == "after: x 3"


def test_inspect_text_has_every_json_figure(capture, capsys):
    report, text, err = both(capsys, ["inspect", str(capture)])
    assert missing_from_text(report, text + "\n" + err) == []  # warnings are on stderr


def test_eval_text_with_truth_has_every_json_figure(capture, capsys):
    report, text, _err = both(capsys, ["eval", str(capture), "--truth", str(capture.parent)])
    for key in ("joint_position_error_cm", "pelvis_drift_cm", "alpha_sweep", "truth_mismatch"):
        assert key in report
    assert "ideal_anchor" in report["pelvis_drift_cm"]
    assert "distal_displacement_cm" in report["edit"]["pairs"]["right_lower_leg"]
    assert missing_from_text(report, text) == []


def test_eval_text_with_keyframes_and_estimated_axes_has_every_json_figure(capture, capsys):
    report, text, _err = both(capsys, ["eval", str(capture), "--truth", str(capture.parent),
                                       "--keyframes", "auto", "--count", "6",
                                       "--estimate-axes"])
    assert report["keyframes"]["artifacts"]["overall"]["vs_truth_deg"] is not None
    assert report["edit"]["hinge_axes"]
    assert missing_from_text(report, text) == []


def test_eval_text_without_truth_manual_keyframes(capture, capsys):
    report, text, _err = both(capsys, ["eval", str(capture), "--keyframes", "0,90,200,359",
                                       "--clamp-rom"])
    assert report["keyframes"]["artifacts"]["overall"]["vs_truth_deg"] is None
    assert "truth_mismatch" not in report and "alpha_sweep" not in report
    assert missing_from_text(report, text) == []


def test_edit_text_says_which_keyframes_and_every_figure(capture, tmp_path, capsys):
    """``edit`` prints the paths written on stdout (one per line, for scripts) and the rest
    of its report, labelled, on stderr — including how many key frames it chose and which."""
    out = tmp_path / "edited.npz"
    argv = ["edit", str(capture), "-o", str(out), "--keyframes", "auto", "--count", "5"]
    assert main([*argv, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    out.unlink()
    assert main(argv) == 0
    text = capsys.readouterr()
    assert text.out.splitlines() == report["written"]
    assert f"key frames: {len(report['keyframes']['frames'])} chosen" in text.err
    assert missing_from_text(report, text.err, skip=("written",)) == []


def test_a_figure_without_a_label_is_caught(capture, capsys):
    """The walk fails for a key the text does not show (so the test can fail)."""
    report, text, _err = both(capsys, ["inspect", str(capture)])
    report["segments"]["chest"]["new_figure_deg"] = {"median": 1.234}
    assert missing_from_text(report, text) == ["segments.chest.new_figure_deg.median = 1.234"]


def test_eval_plot_says_it_wrote_the_file(capture, tmp_path, capsys):
    figure = tmp_path / "drift.png"
    assert main(["eval", str(capture), "--truth", str(capture.parent), "--plot",
                 str(figure), "--json"]) == 0
    err = capsys.readouterr().err
    assert figure.stat().st_size > 0
    assert f"wrote the pelvis trajectory figure {figure}" in err.splitlines()
