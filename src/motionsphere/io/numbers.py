"""Numbers of text files parsed on the whole buffer: any plain decimal, with ``float()``'s bits.

:func:`decimals_to_float` parses every number token of a file at once — ``[-]digits[.digits]``
read as integer mantissas by SWAR on 8-byte words and divided by a power of ten, correctly
rounded (Clinger's fast path below 2**53, an exact Dekker residual above) — and leaves tokens
of other forms (exponents, names, near ties) to one ``np.fromstring``.  :func:`separators_below`
finds the blanks, commas and line ends between tokens in one comparison per byte,
:func:`plain_rows` checks that rows follow a writer's separator pattern and returns their cell
spans, :func:`plain_head` reads only the head lines of a plain file.  Readers use these on the
layouts writers produce and keep a line-by-line path for everything else and for naming the
line and field of any error.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import numpy as np

from .text import (
    _BOM,
    _EXACT_INT,
    _NUMBER_RE,
    _PARSE_BLOCK,
    byte_windows,
    digit_values,
    printed_decimals,
    scan_bytes,
)

__all__ = ["decimals_to_float", "plain_head", "plain_rows", "separators_below",
           "token_decimals"]

#: Most significant digits a plain decimal may have on the vectorised path (``M < 2**62``).
_MAX_PLAIN_DIGITS = 18

#: 10**k as exact doubles, k = 0 … 22 (beyond 22 a power of ten is no longer exact).
_POW10F = 10.0 ** np.arange(23)

#: 10**k as uint64, k = 0 … 19.
_POW10U = 10 ** np.arange(20, dtype=np.uint64)

#: Veltkamp's splitter for doubles: ``2**27 + 1``.
_SPLITTER = 134217729.0


def separators_below(data: bytes, limit: int, start: int = 0, stop: int | None = None
                     ) -> np.ndarray:
    """(N,) offsets in ``start:stop``, in order, of every byte of ``data`` below ``limit``.

    A number's bytes (digits, ``-``, ``.``, ``e``) are all ``>= 45``, so ``limit=33`` finds
    the blanks and line ends of a file and ``limit=45`` the commas as well: one comparison
    per byte, a few MB at a time (int32 offsets for files under 2 GB).
    """
    return scan_bytes(data, lambda block: block < limit, start, stop)


def _split(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Veltkamp: ``a = hi + lo`` exactly, each with at most 26 significant bits."""
    c = _SPLITTER * a
    hi = c - (c - a)
    return hi, a - hi


def _divide_exactly(m: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The doubles nearest ``m / 10**k`` (m int64 below 2**62, k 0 … 22), and where that
    could not be decided (a near tie: the caller parses those another way).

    ``q = fl(fl(m) / 10**k)`` is within two units in the last place of ``x = m / 10**k``.  The
    residual ``m − q·10**k`` is computed without rounding — ``q·10**k = p + e`` by Dekker's
    product, ``fl(m) − p`` exact by Sterbenz's lemma, ``m − fl(m)`` an exact small integer —
    so ``t = (x − q) / ulp(q)`` is known to ~1e-15, and the nearest double is
    ``q + round(t)·ulp(q)``, unless t is within 1e-6 of a half (a tie) or the step leaves q's
    binade (where ulp changes): those are returned as undecided.
    """
    mh = m.astype(np.float64)
    ml = (m - mh.astype(np.int64)).astype(np.float64)
    scale = _POW10F[k]
    q = mh / scale
    p = q * scale
    qh, ql = _split(q)
    sh, sl = _split(scale)
    e = ((qh * sh - p) + qh * sl + ql * sh) + ql * sl
    ulp = np.spacing(q)
    t = ((mh - p) + (ml - e)) / (ulp * scale)
    j = np.rint(t)
    out = q + j * ulp
    undecided = (np.abs(np.abs(t - j) - 0.5) < 1e-6) | (np.spacing(out) != ulp)
    undecided |= (t < 0) & (np.frexp(q)[0] == 0.5)  # below a power of two ulp halves
    return out, undecided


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


def _plain_block(data: bytes, arr: np.ndarray, starts: np.ndarray, ends: np.ndarray,
                 point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Values of one block of tokens ``[-]digits[.digits]`` and the tokens of another form,
    given each token's first point (its end when it has none).  Steps no token of the block
    needs (a second integer window, digit counts near the limits) are skipped."""
    negative = arr[starts] == 45
    first = starts + negative
    n_int = point - first
    n_frac = np.maximum(ends - point - 1, 0)
    digits = n_int + n_frac
    other = (digits == 0) | (n_int > 16) | (n_frac > 19)
    if other.any():
        n_int = np.where(other, 1, n_int)  # garbage counts would shift by more than 64 bits
        n_frac = np.where(other, 0, n_frac)
    low, ok = digit_values(byte_windows(data, point - 8), np.minimum(n_int, 8), at_end=True)
    ok &= ~other
    if n_int.max(initial=0) > 8:
        high, good = digit_values(byte_windows(data, point - 16),
                                   np.minimum(np.maximum(n_int - 8, 0), 8), at_end=True)
        ok &= good
        low += high * np.uint64(10**8)
    long = digits.max(initial=0) > _MAX_PLAIN_DIGITS
    if long:  # more than 18 digits fit (below 10**19) only behind a zero integer part
        ok &= (digits <= _MAX_PLAIN_DIGITS) | (low == 0)
    most = int(n_frac.max(initial=0))
    mantissa = low * _POW10U.take(n_frac) if most else low
    for g in range(-(-most // 8)):
        rest = n_frac - 8 * g
        count = np.minimum(np.maximum(rest, 0), 8) if g or most > 8 else rest
        part, good = digit_values(byte_windows(data, point + 1 + 8 * g), count, at_end=False)
        ok &= good
        mantissa += part * _POW10U.take(np.maximum(rest - count, 0)) if most > 8 else part
    if long or n_int.max(initial=0) > 8:
        ok &= mantissa < np.uint64(2**62)
    m = mantissa.view(np.int64)
    m[~ok] = 0
    values = m / _POW10F[n_frac]  # exact operands: correctly rounded (Clinger's fast path)
    big = np.flatnonzero(m >= _EXACT_INT)
    if big.size:
        values[big], undecided = _divide_exactly(m[big], n_frac[big])
        ok[big[undecided]] = False
    np.negative(values, out=values, where=negative)
    return values, ~ok


def decimals_to_float(data: bytes, starts: np.ndarray, ends: np.ndarray) -> np.ndarray | None:
    """Values of the number tokens ``data[starts[i]:ends[i]]``, as ``float()`` gives them.

    Tokens are in file order and hold no byte below 33 (as :func:`separators_below` finds
    them).

    Tokens of the form ``[-]digits[.digits]`` with at most :data:`_MAX_PLAIN_DIGITS`
    significant digits (every number ``repr`` or ``%.17g`` prints without an exponent) are
    read as an integer mantissa ``M`` (eight digits per SWAR step, :func:`~.text.digit_values`) and
    divided by ``10**k``: one correctly rounded division while ``M < 2**53`` (Clinger), else
    :func:`_divide_exactly`.  The tokens of every other form (an exponent, ``nan``, ``+1``, a
    near tie) are parsed together by :func:`_parse_others`; ``None`` when any token is not a
    number (the caller's general path then names it).  Either way the result has
    the bits of a correctly rounded parse: those of Python's ``float()`` and numpy's parsers.
    """
    n = int(starts.size)
    values = np.empty(n)
    if n == 0:
        return values
    arr = np.frombuffer(data, np.uint8)
    # Every point of the span, a few MB at a time: when each token holds exactly one (the
    # usual case) they are the tokens' points.  Offsets stay in the callers' dtype (int32
    # for files under 2 GB) and are widened a block at a time.
    point = scan_bytes(data, lambda block: block == 46, int(starts[0]), int(ends[-1]))
    if not (point.size == n and np.all(point >= starts) and np.all(point < ends)):
        # Not one per token: each token takes the first at or after its start, if inside it.
        j = np.searchsorted(point, starts)
        first = point[np.minimum(j, point.size - 1)] if point.size else ends
        point = np.where((j < point.size) & (first < ends), first, ends)
    others = []
    for a in range(0, n, _PARSE_BLOCK):
        b = a + _PARSE_BLOCK
        values[a:b], other = _plain_block(data, arr, starts[a:b].astype(np.int64),
                                          ends[a:b].astype(np.int64),
                                          point[a:b].astype(np.int64))
        if other.any():
            others.append(np.flatnonzero(other) + a)
    if others:
        idx = np.concatenate(others)
        if not _parse_others(data, arr, starts[idx].astype(np.int64),
                             ends[idx].astype(np.int64), values, idx):
            return None
    return values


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
