"""Numbers of text files parsed on the whole buffer: any plain decimal, with ``float()``'s bits.

:func:`decimals_to_float` parses every number token of a file at once — ``[-]digits[.digits]``
and ``[-]digits[.digits]e[±]digits`` read by a compiled loop (:func:`plain_decimals`),
correctly rounded — and leaves the tokens of other forms (``nan``, ``inf``, a leading ``+``,
names) to one ``np.fromstring``.
:func:`separators_below` finds the blanks, commas and line ends between tokens in one pass,
:func:`plain_rows` checks that rows follow a writer's separator pattern and returns their cell
spans, :func:`plain_head` reads only the head lines of a plain file.  Readers use these on the
layouts writers produce and keep a line-by-line path for everything else and for naming the
line and field of any error.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import numpy as np

from . import _ctext
from .text import _BOM, _NUMBER_RE, byte_windows, find_bytes, printed_decimals

__all__ = ["decimals_to_float", "plain_decimals", "plain_head", "plain_rows",
           "separators_below", "token_decimals"]


def separators_below(data: bytes, limit: int, start: int = 0, stop: int | None = None
                     ) -> np.ndarray:
    """(N,) offsets in ``start:stop``, in order, of every byte of ``data`` below ``limit``.

    A number's bytes (digits, ``-``, ``.``, ``e``) are all ``>= 45``, so ``limit=33`` finds
    the blanks and line ends of a file and ``limit=45`` the commas as well: one compiled pass
    (:func:`~.text.find_bytes`; int32 offsets for files under 2 GB).
    """
    return find_bytes(data, b"", start, stop, below=limit)


def decimals_to_float(data: bytes, starts: np.ndarray, ends: np.ndarray) -> np.ndarray | None:
    """Values of the number tokens ``data[starts[i]:ends[i]]``, as ``float()`` gives them.

    Tokens hold no byte below 33 (as :func:`separators_below` finds them).  Decimals
    ``[-]digits[.digits][e[±]digits]`` (everything ``repr`` and ``%g`` print for finite
    numbers) are parsed by the compiled loop :func:`plain_decimals`; the tokens of every
    other form (``nan``, ``inf``, ``+1``) are parsed together by :func:`_parse_others`.
    ``None`` when any token is not a number (the caller's general path then names it).
    Either way the result has the bits of a correctly rounded parse: those of Python's
    ``float()`` and numpy's parsers.
    """
    values, others = plain_decimals(data, starts, ends)
    if others.size:
        arr = np.frombuffer(data, np.uint8)
        if not _parse_others(data, arr, np.asarray(starts, dtype=np.int64)[others],
                             np.asarray(ends, dtype=np.int64)[others], values, others):
            return None
    return values


def plain_decimals(data: bytes, starts: np.ndarray, ends: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(values, others): the decimals ``[-]digits[.digits][e[±]digits]`` parsed, and the
    indices of the tokens of any other form (their values are NaN), by one compiled pass.

    A token's digits are read as an integer mantissa ``M`` (up to 19 digits) times ``10**e``:
    within ``10**±22`` and below 2**53 both are exact doubles, so one IEEE multiplication or
    division rounds once (Clinger's fast path).  A larger ``M`` gets ``q = fl(fl(M) / 10**k)``
    corrected by its exact residual ``M − q·10**k`` (a fused multiply-add gives ``q·10**k``
    exactly, Sterbenz's lemma the difference), which decides the nearest double unless the
    decimal is within 10⁻⁶ ulp of a tie.  Near ties, longer mantissas and larger exponents
    go to the C library's ``strtod`` in the C locale, which rounds correctly too (where that
    is not available they are listed in ``others``).
    """
    values = np.empty(np.size(starts))
    others = _ctext.decimals(data, np.ascontiguousarray(starts), np.ascontiguousarray(ends),
                             values)
    return values, np.frombuffer(others, np.int64)


def _parse_others(data: bytes, arr: np.ndarray, starts: np.ndarray, ends: np.ndarray,
                  values: np.ndarray, idx: np.ndarray) -> bool:
    """Put the values of the tokens of other forms (exponents, names, near ties) at ``idx``;
    False if one is not a number.

    Gathered into one space-separated buffer, with a last ``0`` (so trailing junk on the
    last token shows too), they are parsed by one ``np.fromstring``, whose parser stops with
    a warning at the first unmatched byte; only then does ``float()`` take them one by one
    after the strict pattern numbers must match.
    """
    length = ends - starts
    out_end = np.cumsum(length + 1)
    gather = np.repeat(starts - (out_end - length - 1), length + 1) + np.arange(int(out_end[-1]))
    text = arr[np.minimum(gather, arr.size - 1)]
    text[out_end - 1] = 32
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            parsed = np.fromstring(text.tobytes() + b"0", dtype=np.float64, sep=" ")
    except (ValueError, DeprecationWarning):
        parsed = None
    if parsed is not None and parsed.size == idx.size + 1:
        values[idx] = parsed[:-1]
        return True
    for i, a, b in zip(idx.tolist(), starts.tolist(), ends.tolist(), strict=True):
        token = data[a:b]
        if _NUMBER_RE.fullmatch(token) is None:
            return False
        values[i] = float(token)
    return True


def _find_points(arr: np.ndarray, first: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Offset of the point of each token (its end when it has none; only the first 18 bytes
    are looked at), one place further at a time among the tokens not yet resolved: most
    numbers have one integer digit, so two steps resolve nearly all."""
    point = ends.copy()
    todo = np.arange(first.size)
    for k in range(18):
        at = first[todo] + k
        inside = at < ends[todo]
        hit = inside & (arr[np.minimum(at, arr.size - 1)] == 46)
        point[todo[hit]] = at[hit]
        todo = todo[inside & ~hit]
        if todo.size == 0:
            break
    return point


def token_decimals(data: bytes, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """(N,) :func:`printed_decimals` of the tokens ``data[starts[i]:ends[i]]``: the digits
    after the point, vectorised for tokens without an exponent or a name."""
    arr = np.frombuffer(data, np.uint8)
    starts = np.asarray(starts, dtype=np.int64)
    ends = np.asarray(ends, dtype=np.int64)
    point = _find_points(arr, starts, ends)
    out = np.maximum(ends - point - 1, 0)
    # A letter (an exponent, nan, inf) in the first 24 bytes: counted the slow way.
    letters = np.zeros(starts.size, dtype=bool)
    for g in range(3):
        w = byte_windows(data, starts + 8 * g)
        count = np.minimum(np.maximum(ends - starts - 8 * g, 0), 8)
        w = np.where(count > 0, w << ((8 - count) * 8).astype(np.uint64), 0)
        letters |= (w & np.uint64(0x4040404040404040)) != 0  # bit 6: letters, '@' … DEL
    for i in np.flatnonzero(letters | (ends - starts > 24)).tolist():
        out[i] = printed_decimals(data[starts[i] : ends[i]])
    return out


#: Bytes other than ``\n`` and ``\r`` at which :meth:`str.splitlines` ends a line.
_OTHER_LINE_BREAKS = (0x0B, 0x0C, 0x1C, 0x1D, 0x1E)


def plain_head(data: bytes, complete: Callable[[list[str]], bool], max_lines: int = 10000
               ) -> tuple[list[str], int] | None:
    """The first lines of a plain text file (ASCII, ``\\n`` line ends, no BOM, no NUL), read
    until ``complete(lines)`` holds, with the byte offset where the rest begins; ``None``
    when the file is not plain or ``complete`` never holds (the caller then reads all its
    lines with :func:`read_text_lines`, which names what is wrong)."""
    if data.startswith(_BOM) or b"\r" in data or b"\x00" in data or not data or data.isspace():
        return None
    lines: list[str] = []
    at = 0
    while at < len(data) and len(lines) < max_lines:
        stop = data.find(b"\n", at)
        stop = len(data) if stop < 0 else stop + 1
        line = data[at:stop]
        if not line.isascii() or any(c in line for c in _OTHER_LINE_BREAKS):
            return None  # str.splitlines would cut it elsewhere
        lines.append(line.decode("ascii"))
        at = stop
        if complete(lines):
            return lines, at
    return None


def plain_rows(data: bytes, body: int, kinds: bytes, limit: int = 45
               ) -> tuple[np.ndarray, np.ndarray] | None:
    """Cell spans of rows laid out exactly as ``kinds`` says, from byte ``body`` on.

    ``kinds`` is the separator after each cell of a row (e.g. ``b"\\t,,,\\n"``; the last is
    ``\\n``); trailing line ends are not rows.  Returns (starts, ends), each (rows, cells),
    or ``None`` if any separator (byte below ``limit``) is out of that pattern — another
    layout, for the caller's general path to parse or reject.
    """
    end = len(data)
    while end > body and data[end - 1] == 10:
        end -= 1
    if end <= body:
        return None
    arr = np.frombuffer(data, np.uint8)
    seps = separators_below(data, limit, body, end)
    seps = np.append(seps, np.array([end], dtype=seps.dtype))
    width = len(kinds)
    if seps.size % width:
        return None
    pattern = np.frombuffer(kinds, np.uint8)
    found = arr[seps[:-1]]
    if not np.array_equal(found, np.resize(pattern, found.size)):
        return None
    starts = np.concatenate([np.array([body], dtype=seps.dtype), seps[:-1] + 1])
    return starts.reshape(-1, width), seps.reshape(-1, width)
