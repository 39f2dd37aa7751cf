"""Numbers in text files: tokenizing, parsing and formatting them fast, vectorised over a file.

Two ways in.  :class:`TextTokens` finds every whitespace-separated token of any text file with
numpy and parses them with one ``np.fromstring``; it accepts every layout the formats allow
(tabs or spaces, CRLF, a BOM, blank lines) and finds the line of any bad token.
:func:`fixed_decimals_to_float` is the fast path for the layout datasets write themselves: every
number printed with the same count of decimals.  It parses the digits as integers
(``np.fromstring`` of integers is about ten times faster than of floats) and divides by
``10**k``: an integer below 2**53 and ``10**k`` (k ≤ 22) are exact doubles, so one IEEE
division gives the correctly rounded value of the printed decimal, the same bits a float
parser gives.

Out, :func:`number_cells` formats many numbers at once to a fixed count of decimals or of
significant digits (as C's ``%.6f`` and ``%.6g`` would, without exponents) into a character
matrix, and :func:`join_cells` / :func:`splice` assemble a file from such cells.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from .. import quaternion as qt
from ..errors import InputError

_BOM = b"\xef\xbb\xbf"
_WS_TABLE = np.zeros(256, dtype=bool)
_WS_TABLE[[9, 10, 11, 12, 13, 32]] = True
_CLASS_TABLE = np.full(256, 4, dtype=np.uint8)
_CLASS_TABLE[33:127] = 0
_CLASS_TABLE[[9, 11, 12, 32]] = 1
_CLASS_TABLE[10] = 2
_CLASS_TABLE[13] = 3
_BAD_TABLE = np.ones(256, dtype=bool)
_BAD_TABLE[32:127] = False
_BAD_TABLE[[9, 10, 11, 12, 13]] = False
_NUMBER_RE = re.compile(
    rb"[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|nan|inf|infinity)", re.IGNORECASE
)

#: Absolute slack in the quaternion-norm test on top of the rounding bound (float32 sources).
NORM_SLACK = 1e-6


def read_input_bytes(path: str | os.PathLike[str]) -> bytes:
    """The bytes of ``path``; a missing file, a directory or an empty file is an InputError."""
    p = Path(path)
    if p.is_dir():
        raise InputError(p, "is a directory, expected a file")
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise InputError(p, "file not found") from None
    except OSError as exc:
        raise InputError(p, f"cannot read file: {exc.strerror or exc}") from None
    if not data:
        raise InputError(p, "empty file", line=1)
    return data


class TextTokens:
    """Whitespace tokens of a text file, found with numpy on the whole buffer.

    A line ends at ``\\n``, at ``\\r\\n`` or at a lone ``\\r`` (so CRLF and mixed line endings
    count lines correctly).  A leading UTF-8 BOM is skipped.  Bytes outside printable ASCII
    and the usual whitespace (NUL, control codes, anything ≥ 0x7F) make the file binary
    garbage: InputError at the first such byte.

    Attributes
    ----------
    starts, ends : (N,) byte offsets of every token (``data[starts[i]:ends[i]]``).
    breaks : byte offsets of the line breaks.
    n_lines : number of lines.
    """

    def __init__(self, path: str | os.PathLike[str], data: bytes) -> None:
        self.path = path
        self.data = data
        arr = np.frombuffer(data, dtype=np.uint8)
        self.arr = arr
        offset = len(_BOM) if data.startswith(_BOM) else 0
        cls = _CLASS_TABLE[arr]  # one pass: 0 token byte, 1 blank, 2 LF, 3 CR, 4 bad
        cls[:offset] = 1
        candidates = np.flatnonzero(cls >= 2)
        bad = cls[candidates] == 4
        if bad.any():
            pos = int(candidates[np.argmax(bad)])
            self._line_breaks(candidates[~bad])
            raise InputError(
                path,
                f"binary or non-ASCII data (byte 0x{arr[pos]:02x} at offset {pos}); "
                "expected a text file",
                line=self.line_at(pos),
            )
        ws = cls != 0
        edges = np.flatnonzero(ws[1:] != ws[:-1]) + 1
        if ws.size and not ws[0]:
            edges = np.concatenate([[0], edges])
        if ws.size and not ws[-1]:
            edges = np.concatenate([edges, [ws.size]])
        self.starts = edges[0::2]
        self.ends = edges[1::2]
        self._line_breaks(candidates)
        self.n_lines = self.breaks.size + 1
        self._line_of: np.ndarray | None = None

    def _line_breaks(self, candidates: np.ndarray) -> None:
        """LF, and CR not followed by LF, among the CR/LF offsets ``candidates``."""
        arr = self.arr
        is_cr = arr[candidates] == 13
        nxt = np.minimum(candidates + 1, arr.size - 1)
        crlf = is_cr & (arr[nxt] == 10) & (candidates + 1 < arr.size)
        self.breaks = candidates[~crlf]

    @property
    def line_of(self) -> np.ndarray:
        """(N,) 0-based line index of every token (computed on first use)."""
        if self._line_of is None:
            self._line_of = np.searchsorted(self.breaks, self.starts)
        return self._line_of

    def __len__(self) -> int:
        return int(self.starts.size)

    def line_at(self, pos: int) -> int:
        """1-based line number of byte offset ``pos``."""
        return int(np.searchsorted(self.breaks, pos)) + 1

    def line(self, token: int) -> int:
        """1-based line number of token ``token``."""
        return int(np.searchsorted(self.breaks, self.starts[token])) + 1

    def first_token_of_line(self, line_index: np.ndarray) -> np.ndarray:
        """Index of the first token on each 0-based line (lines must hold a token)."""
        line_index = np.asarray(line_index)
        start_of_line = np.where(line_index > 0, self.breaks[np.maximum(line_index - 1, 0)], 0)
        return np.searchsorted(self.starts, start_of_line)

    def text(self, token: int) -> str:
        return self.data[self.starts[token] : self.ends[token]].decode("ascii")

    def raw(self, token: int) -> bytes:
        return self.data[self.starts[token] : self.ends[token]]

    def tokens_per_line(self) -> np.ndarray:
        """(n_lines,) number of tokens on every line."""
        bounds = np.searchsorted(self.starts, self.breaks)
        return np.diff(np.concatenate([[0], bounds, [self.starts.size]]))

    def numbers(self, skip: np.ndarray | None = None, what: str = "field") -> np.ndarray:
        """Parse every token except those indexed by ``skip`` as float64, in file order.

        The skipped tokens (names) are blanked in a copy of the buffer and the rest is parsed
        by one ``np.fromstring`` call.  Only when that fails does a Python loop look for the
        first token that is not a number, to name its line.
        """
        n_expected = len(self) - (0 if skip is None else int(np.asarray(skip).size))
        if n_expected == 0:
            return np.zeros(0)
        buf = self.arr.copy()
        if self.data.startswith(_BOM):
            buf[: len(_BOM)] = 32
        keep = np.ones(len(self), dtype=bool)
        if skip is not None and np.asarray(skip).size:
            keep[skip] = False
            # Blank the skipped tokens (short names) byte by byte.
            st = self.starts[skip].ravel()
            ln = self.ends[skip].ravel() - st
            width = int(ln.max())
            cols = np.arange(width)
            idx = st[:, None] + cols
            buf[idx[cols < ln[:, None]]] = 32
        # numpy's parser is strict (no hex, no "1_0", no trailing junk), so a failure or a
        # count mismatch is the only signal needed to go looking for the bad token.
        try:
            values = np.fromstring(buf.tobytes(), dtype=np.float64, sep=" ")
        except ValueError:
            values = None
        if values is not None and values.size != n_expected:
            values = None
        if values is None:
            self._raise_first_bad_number(np.flatnonzero(keep), what)
        return values

    def _raise_first_bad_number(self, indices: np.ndarray, what: str) -> None:
        for i in indices.tolist():
            tok = self.raw(i)
            if _NUMBER_RE.fullmatch(tok) is None:
                shown = tok.decode("ascii", "replace")
                raise InputError(
                    self.path, f"non-numeric {what} {shown[:40]!r}", line=self.line(i)
                )
        raise InputError(self.path, f"could not parse the numbers of this file as {what}s")

    def decimals(self, tokens: np.ndarray) -> np.ndarray:
        """Decimal places printed in each token (``0.4741`` → 4, ``1.5e-05`` → 6, ``3`` → 0).

        NaN/inf tokens get 17 (no rounding to explain).
        """
        out = np.empty(tokens.size, dtype=np.int64)
        for k, i in enumerate(tokens.tolist()):
            out[k] = printed_decimals(self.raw(i))
        return out


def printed_decimals(token: bytes | str) -> int:
    """Number of decimal places of a printed number, counting the exponent."""
    if isinstance(token, str):
        token = token.encode("ascii", "replace")
    t = token.lower()
    if b"n" in t:  # nan, inf, infinity
        return 17
    mantissa, _, exponent = t.partition(b"e")
    frac = len(mantissa.partition(b".")[2])
    try:
        exp = int(exponent) if exponent else 0
    except ValueError:
        exp = 0
    return max(frac - exp, 0)


def rounding_tolerance(decimals: np.ndarray) -> np.ndarray:
    """Largest norm error of a quaternion whose components were rounded to ``decimals``.

    Rounding component i to d_i places moves it by at most ``½·10^-d_i``; the norm moves by at
    most the length of that error vector, ``√Σ(½·10^-d_i)²`` (triangle inequality).  A fixed
    slack of :data:`NORM_SLACK` covers sources that normalized in float32 before printing.
    """
    d = np.asarray(decimals, dtype=np.float64)
    return np.sqrt(np.sum((0.5 * 10.0**-d) ** 2, axis=-1)) + NORM_SLACK


def check_quaternion_norms(
    quats: np.ndarray,
    decimals_of,
    raise_at,
) -> None:
    """Reject quaternions whose norm is off by more than their printed precision explains.

    ``quats`` (..., 4); NaN or all-zero samples are missing and skipped.  ``decimals_of(mask)``
    returns the (K, 4) printed decimals of the flagged quaternions, ``raise_at(k_flat, norm,
    tol)`` raises the InputError for the first bad one (flat index into ``quats[..., 0]``).
    """
    q = quats.reshape(-1, 4)
    missing = qt.is_missing(q)
    with np.errstate(invalid="ignore", over="ignore"):
        norms = np.sqrt(np.sum(q * q, axis=-1))
        err = np.abs(norms - 1.0)
    suspicious = ~missing & ~(err <= NORM_SLACK)  # NaN-safe: inf norms are suspicious
    if not suspicious.any():
        return
    idx = np.flatnonzero(suspicious)
    tol = rounding_tolerance(decimals_of(idx))
    bad = ~(err[idx] <= tol)
    if bad.any():
        k = int(np.argmax(bad))
        raise_at(int(idx[k]), float(norms[idx[k]]), float(tol[k]))


def format_float(x: float) -> str:
    """The text we write for a float: :func:`repr`, shortest exact round trip (``nan``)."""
    return repr(float(x))


def format_floats(values: np.ndarray) -> list[str]:
    """:func:`repr` of every value, flattened in C order."""
    return [repr(v) for v in np.asarray(values, dtype=np.float64).ravel().tolist()]


def same_bits(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Elementwise: equal values, or both NaN (what "unchanged" means for stored numbers)."""
    with np.errstate(invalid="ignore"):
        return (a == b) | (np.isnan(a) & np.isnan(b))

