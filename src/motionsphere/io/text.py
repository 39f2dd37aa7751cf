"""Numbers in text files: tokenizing, parsing and formatting them fast, vectorised over a file.

Two ways in.  :class:`TextTokens` finds every whitespace-separated token of any text file with
numpy and parses them with one ``np.fromstring``; it accepts every layout the formats allow
(tabs or spaces, CRLF, a BOM, blank lines) and finds the line of any bad token.
:func:`find_bytes` is the scan the fast paths for the layouts datasets write themselves start
from (a compiled loop, :mod:`._ctext`), and :mod:`.numbers` parses their numbers.

Out, :func:`number_cells` formats many numbers at once to a fixed count of decimals or of
significant digits (C's ``%.6f`` and ``%#.6g``, without exponents) into NUL-padded byte rows,
and :func:`join_cells` assembles a file from such rows; :func:`splice_numbers` writes new values
into the text of a file, keeping the rest.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from .. import quaternion as qt
from ..errors import InputError
from . import _ctext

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


def read_text_lines(path: str | os.PathLike[str], what: str) -> list[str]:
    """The lines of a text input (ends kept, UTF-8 with or without BOM); a directory, a missing,
    empty (or blank) or binary file is an InputError saying ``what`` was expected (e.g. "an
    OpenSim .sto text file")."""
    data = read_input_bytes(path, what)
    if not data.strip():
        raise InputError(Path(path), "empty file", line=1)
    if b"\x00" in data:
        raise InputError(Path(path), f"binary data; expected {what}")
    return data.decode("utf-8-sig", errors="replace").splitlines(keepends=True)


def read_input_bytes(path: str | os.PathLike[str], what: str = "a file") -> bytes:
    """The bytes of ``path``; a missing file, a directory or an empty file is an InputError
    (a directory's says ``what`` was expected)."""
    p = Path(path)
    if p.is_dir():
        raise InputError(p, f"is a directory, expected {what}")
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
        # np.sum(q * q, axis=-1) in its order (the same bits), without numpy's slow
        # reduction over a last axis of four
        w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
        norms = np.sqrt(((w * w + x * x) + y * y) + z * z)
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



# ============================================================ fast path: fixed decimals
def find_bytes(data: bytes, values: bytes, start: int = 0, stop: int | None = None, *,
               below: int = 0) -> np.ndarray:
    """(N,) offsets in ``start:stop``, in order, of every byte of ``data`` that is one of
    ``values`` or below ``below``: one compiled pass (``memchr`` for a single value), int32
    offsets for data under 2 GB (half the memory), int64 beyond."""
    stop = len(data) if stop is None else stop
    found = _ctext.find(data, below, start, stop, values)
    return np.frombuffer(found, np.int32 if len(data) < 2**31 else np.int64)


def byte_windows(data: bytes, at: np.ndarray) -> np.ndarray:
    """(N,) uint64: the 8 bytes ``data[at[i] : at[i] + 8]`` of each offset, little-endian
    (byte 0 lowest), NUL beyond either end of ``data``."""
    at = np.asarray(at, dtype=np.int64)
    if len(data) >= 8:
        # An overlapping, unaligned view: element i is the 8 bytes from offset i.
        view = np.ndarray((len(data) - 7,), dtype="<u8", buffer=data, strides=(1,))
        if at.size == 0 or (at.min() >= 0 and at.max() <= len(data) - 8):
            return view[at]
        inside = (at >= 0) & (at <= len(data) - 8)
        out = np.zeros(at.size, dtype=np.uint64)
        out[inside] = view[at[inside]]
    else:
        out = np.zeros(at.size, dtype=np.uint64)
        inside = np.zeros(at.size, dtype=bool)
    for i in np.flatnonzero(~inside).tolist():  # at most a few, at the ends of the file
        a = int(at[i])
        lo, hi = max(a, 0), min(a + 8, len(data))
        chunk = b"\0" * (lo - a) + data[lo:hi] if hi > lo else b""
        out[i] = int.from_bytes(chunk.ljust(8, b"\0"), "little")
    return out


# ============================================================ vectorised number formatting
def _digit_table(keep_last: bool) -> np.ndarray:
    """(4, 1000) uint32: "000"…"999" packed little-endian, keeping u = 0…3 of the 3 digits.

    ``keep_last``: keep the last u digits (integer parts: leading zeros dropped), else the first
    u (fractions: trailing digits dropped).  A dropped digit is a NUL byte, removed on output;
    one flat look-up per three digits is far faster than building them one by one.
    """
    v = np.arange(1000, dtype=np.uint32)
    digits = np.stack([48 + v // 100, 48 + v // 10 % 10, 48 + v % 10])  # (3, 1000)
    k = np.arange(3)[None, :, None]
    u = np.arange(4)[:, None, None]
    kept = np.where(k >= 3 - u if keep_last else k < u, digits[None], 0)  # (4, 3, 1000)
    # built with array operations: every command imports this module
    return (kept[:, 0] | kept[:, 1] << 8 | kept[:, 2] << 16).astype(np.uint32).ravel()


_INT_DIGITS = _digit_table(keep_last=True)
_FRAC_DIGITS = _digit_table(keep_last=False)

#: Largest integer whose every neighbour is an exact double (beyond it Python formats).
_EXACT_INT = 2**53

#: 10**k as int64, k = 0 … 18.
_POW10 = 10 ** np.arange(19, dtype=np.int64)

#: Most decimals a number written to significant digits gets (smaller values print as 0).
MAX_SIGNIFICANT_DECIMALS = 8


def _put(words: np.ndarray, offset: int, packed: np.ndarray) -> None:
    """OR 3 packed bytes (uint32, little-endian) into byte ``offset`` of every row's words."""
    w, shift = divmod(offset, 8)
    p = packed.astype(np.uint64)
    words[:, w] |= p << np.uint64(8 * shift)
    if shift > 5:  # the three bytes straddle two words
        words[:, w + 1] |= p >> np.uint64(64 - 8 * shift)


def number_cells(
    values: np.ndarray,
    *,
    decimals: int | None = None,
    significant: int | None = None,
    prefix: bytes = b"",
    suffix: bytes = b"",
) -> np.ndarray:
    """Text of many numbers at once: one row of bytes per number, NUL where nothing is printed.

    Exactly one of ``decimals`` (C's ``%.{d}f``: that many decimals, zeros kept; ``0`` prints
    an integer) or ``significant`` (C's ``%#.{s}g`` but never with an exponent: trailing zeros
    kept, since readers take the printed decimals as the precision — ``0.00000``, ``1.00000``,
    ``12.3457`` — at most :data:`MAX_SIGNIFICANT_DECIMALS` decimals).  NaN prints
    ``nan``, infinities ``inf`` / ``-inf``; a negative number keeps its sign even when it rounds
    to 0.  ``prefix`` / ``suffix`` (a separator, a line end) are put around every number.

    The value printed is ``rint(|x| · 10**d) / 10**d``: within half a unit in the last printed
    place of ``x`` (the product ``|x| · 10**d`` is rounded once more than an exact decimal
    conversion, which moves only values within 2⁻⁵³ relative of a tie to the other side).

    Returns
    -------
    (N, W) uint8, W a multiple of 8 (so that :func:`join_cells` can move rows as 64-bit words):
    the text of ``values.ravel()[i]`` is ``row[row != 0]``.
    """
    if (decimals is None) == (significant is None):
        raise ValueError("give exactly one of decimals= or significant=")
    x = np.asarray(values, dtype=np.float64).ravel()
    n = x.size
    finite = np.isfinite(x)
    ax = np.where(finite, np.abs(x), 0.0)
    if significant is not None:
        with np.errstate(divide="ignore"):
            exponent = np.floor(np.log10(np.where(ax > 0, ax, 1.0)))
        d = np.clip(significant - 1 - exponent, 0, MAX_SIGNIFICANT_DECIMALS).astype(np.int64)
        m = np.rint(ax * _POW10.take(d))
        # 9.999996 at six digits rounds up to 10.0000: one decimal fewer keeps six digits.
        carry = np.flatnonzero((m >= 10.0**significant) & (d > 0))
        d[carry] -= 1
        m[carry] = np.rint(ax[carry] * _POW10.take(d[carry]))
    else:
        d = None
        with np.errstate(over="ignore"):  # beyond 2**53 anyway: formatted by Python below
            m = np.rint(ax * float(_POW10[decimals]))
    fallback = np.flatnonzero(m >= _EXACT_INT)  # beyond exact integers: formatted by Python
    m[fallback] = 0
    mi = m.astype(np.int64)
    del m
    if d is None:
        ip, frac = np.divmod(mi, _POW10[decimals])
        width_frac = int(decimals)
        keep = None
    else:
        ip, frac = np.divmod(mi, _POW10.take(d))
        width_frac = int(d.max(initial=0))
        frac = frac * _POW10.take(width_frac - d)  # left-align to width_frac digits
        keep = d  # trailing zeros are kept: they say how precise the number is
    del mi
    n_int = np.ones(n, dtype=np.int64)
    for k in range(1, 19):
        above = ip >= _POW10[k]
        if not above.any():
            break
        n_int += above
    groups_int = -(-int(n_int.max(initial=1)) // 3)
    groups_frac = -(-width_frac // 3)
    head = len(prefix)
    point = head + 1 + 3 * groups_int
    width = point + 1 + 3 * groups_frac + len(suffix)
    specials = {}
    for i in np.flatnonzero(~finite).tolist():
        specials[i] = "nan" if np.isnan(x[i]) else ("-inf" if x[i] < 0 else "inf")
    for i in fallback.tolist():
        specials[i] = (f"{x[i]:.{decimals}f}" if decimals is not None
                       else np.format_float_positional(x[i], precision=significant,
                                                       unique=False, fractional=False, trim="k"))
    width = max(width, max((head + len(t) + len(suffix) for t in specials.values()), default=0))
    words = np.zeros((n, -(-width // 8)), dtype=np.uint64)
    for k, byte in enumerate(prefix):
        words[:, k // 8] |= np.uint64(byte << 8 * (k % 8))
    sign = (np.signbit(x) & finite).astype(np.uint64) * np.uint64(45)
    w, sh = divmod(head, 8)
    words[:, w] |= sign << np.uint64(8 * sh)
    for r in range(groups_int):  # r = 0: units group, rightmost
        used = np.clip(n_int - 3 * r, 0, 3)
        group = ip // _POW10[3 * r] % 1000 if r else ip % 1000
        _put(words, point - 3 * (r + 1), _INT_DIGITS.take(used * 1000 + group))
    has_point = (keep > 0) if keep is not None else np.full(n, width_frac > 0)
    w, sh = divmod(point, 8)
    words[:, w] |= has_point.astype(np.uint64) * np.uint64(46 << 8 * sh)
    for g in range(groups_frac):  # g = 0: first three decimals
        pad = 3 * groups_frac - width_frac  # fraction digits are left-aligned to 3·groups
        scaled = frac * _POW10[pad] if pad else frac
        group = scaled // _POW10[3 * (groups_frac - 1 - g)] % 1000
        kept = width_frac if keep is None else keep
        used = np.clip(kept - 3 * g, 0, 3)
        _put(words, point + 1 + 3 * g, _FRAC_DIGITS.take(used * 1000 + group))
    cells = words.view(np.uint8).reshape(n, -1)
    tail = point + 1 + 3 * groups_frac
    if suffix:
        cells[:, tail : tail + len(suffix)] = np.frombuffer(suffix, np.uint8)
    for i, t in specials.items():
        cells[i, head:] = 0
        text = t.encode("ascii") + suffix
        cells[i, head : head + len(text)] = np.frombuffer(text, np.uint8)
    return cells


def text_cells(texts: list[bytes], index: np.ndarray) -> np.ndarray:
    """(N, W) uint8 rows ``texts[index[i]]``, NUL-padded to a multiple of 8 bytes."""
    width = -(-max((len(t) for t in texts), default=1) // 8) * 8
    table = np.zeros((len(texts), width), dtype=np.uint8)
    for k, t in enumerate(texts):
        table[k, : len(t)] = np.frombuffer(t, np.uint8)
    return table.view(np.uint64)[np.asarray(index)].view(np.uint8)


def join_cells(cells: list[np.ndarray]) -> bytes:
    """Rows of cells side by side, row after row, without their NUL padding."""
    words = np.concatenate([c.view(np.uint64) for c in cells], axis=1).view(np.uint8).ravel()
    return words[words != 0].tobytes()


#: Bytes of source text one splice step covers at most (the new text is made per step).
_SPLICE_BYTES = 1 << 22


def splice_numbers(
    src: bytes | memoryview, starts: np.ndarray, ends: np.ndarray, values: np.ndarray,
    decimals: int,
) -> Iterator[bytes | memoryview]:
    """``src`` with each span ``src[starts[i]:ends[i]]`` replaced by ``values[i]`` written with
    ``decimals`` decimals, as consecutive pieces made as they are consumed (a writer writes
    each and drops it: the new file is never held whole; kept text is a view of ``src``).

    Spans are sorted and disjoint; everything between them is kept byte for byte.  A number
    is written as :func:`number_cells` writes it (``rint(|x|·10**d) / 10**d``, the sign of a
    negative value, ``nan``, ``inf``), a few MB of source at a time by one compiled loop.
    """
    view = memoryview(src)
    starts = np.ascontiguousarray(starts)
    ends = np.ascontiguousarray(ends)
    values = np.ascontiguousarray(values, dtype=np.float64)
    n = int(starts.size)
    pos = a = 0
    while a < n:
        lo = int(starts[a])
        b = int(np.searchsorted(ends, lo + _SPLICE_BYTES, side="right"))
        b = min(max(b, a + 1), n)
        hi = int(ends[b - 1])
        yield view[pos:lo]
        yield _ctext.splice(view[lo:hi], starts[a:b] - lo, ends[a:b] - lo, values[a:b],
                            decimals)
        pos, a = hi, b
    yield view[pos:]
