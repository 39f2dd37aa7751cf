"""The whole-buffer parsers give the bits of the paths they replace: ``float()`` for every
decimal token (or None for a non-number), scipy's ``from_euler`` for BVH rotations; the
compiled scan and splice give numpy's offsets and the vectorised formatter's text."""

from __future__ import annotations

from decimal import Decimal, getcontext

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from motionsphere.io.numbers import (
    decimals_to_float,
    separators_below,
    token_decimals,
)
from motionsphere.io.text import find_bytes, number_cells, printed_decimals, splice_numbers


def _spans(data: bytes, limit: int = 33) -> tuple[np.ndarray, np.ndarray]:
    seps = separators_below(data, limit)
    return np.concatenate([[0], seps + 1]), np.concatenate([seps, [len(data)]])


def _parse(tokens: list[str], sep: str = " ") -> np.ndarray | None:
    data = sep.join(tokens).encode("ascii")
    starts, ends = _spans(data, 45 if sep == "," else 33)
    return decimals_to_float(data, starts, ends)


def test_bits_of_float_on_repr_fixed_and_hard_cases() -> None:
    rng = np.random.default_rng(7)
    values = np.concatenate([rng.normal(size=20000), rng.normal(size=5000) * 1e-3,
                             rng.normal(size=5000) * 1e7, rng.uniform(0, 1, 5000),
                             [0.0, -0.0, 1.0, 0.1, 0.5, 2.0**53, 2.0**60, 1e-5, 5e-324]])
    tokens = ([repr(float(v)) for v in values] + [f"{v:.16g}" for v in values[:5000]]
              + [f"{v:.6f}" for v in values[:5000]] + [f"{v:.17f}" for v in values[:5000]]
              + ["007", "1.", ".5", "-.5", "9007199254740993", "9007199254740993.0",
                 "0.30000000000000001665", "1.50000000000000000001", "123456789012345678",
                 "0.9999999999999999444888487687159014", "4.35", "-12.5e-3", "nan",
                 # exponents beyond 10**±22, denormals, over- and underflow, long mantissas
                 "1.2345678901234567e-25", "2.2250738585072011e-308", "4.9e-324", "1e-400",
                 "1.7976931348623157e308", "1e309", "-3e+40", "12345678901234567890123e-3",
                 "0.000000000000000000000000001", "1E5", "7e0000001"])
    # '+' sorts below '-': split at commas, "1e+18" is two tokens (the CSV reader's structure
    # check then sends the file to the line-by-line path).
    for sep, these in ((" ", [*tokens, "+1.5", "inf"]), (",", [t for t in tokens if "+" not in t])):
        expected = np.array([float(t) for t in these])
        got = _parse(these, sep)
        assert got is not None
        assert np.array_equal(got.view(np.int64), expected.view(np.int64))


def test_halfway_cases_between_doubles_round_to_even() -> None:
    # Exact decimal midpoints between neighbouring doubles (ties) and one digit either side.
    rng = np.random.default_rng(3)
    x = rng.uniform(1, 2, 300)
    tokens = []
    getcontext().prec = 60
    for v in x:
        m = (Decimal(float(v)) + Decimal(float(np.nextafter(v, 3.0)))) / 2
        tokens += [format(m, "f"), f"{m:.17f}", format(m, "f")[:19]]
    expected = np.array([float(t) for t in tokens])
    got = _parse(tokens)
    assert got is not None
    assert np.array_equal(got.view(np.int64), expected.view(np.int64))


@pytest.mark.parametrize("bad", ["1x", "1.2.3", "-", ".", "1_0", "--1", "1-2", "1e", "0x10",
                                 "1,5", "in", "1+2"])
def test_not_a_number_is_none(bad: str) -> None:
    assert _parse(["1.5", bad, "-2.25"]) is None


def test_token_decimals_match_printed_decimals() -> None:
    tokens = ["1.5", "-0.25", "3", "1e-5", "1.5E+3", "nan", "-inf", "0.1234567890123456789012",
              "12345678.1234567890123", ".5", "-.25", "7."]
    data = " ".join(tokens).encode("ascii")
    starts, ends = _spans(data)
    assert token_decimals(data, starts, ends).tolist() == [printed_decimals(t) for t in tokens]


@pytest.mark.parametrize("axes", ["ZXY", "XYZ", "ZYX", "YZX", "ZX", "Y"])
def test_bvh_euler_conversion_has_scipys_bits(axes: str) -> None:
    from scipy.spatial.transform import Rotation

    from motionsphere.io.bvh import _euler_to_quat

    rng = np.random.default_rng(11)
    angles = np.concatenate([rng.uniform(-180, 180, (20000, len(axes))),
                             rng.normal(size=(2000, len(axes))) * 1e-3,
                             np.zeros((3, len(axes)))])
    angles[5, 0] = np.nan  # a missing sample stays missing
    got = _euler_to_quat(angles, axes)
    ok = ~np.isnan(angles).any(axis=1)
    want = Rotation.from_euler(axes, angles[ok], degrees=True).as_quat(scalar_first=True)
    assert np.isnan(got[~ok]).all()
    assert np.array_equal(got[ok].view(np.int64), want.view(np.int64))


def test_find_bytes_is_numpys_scan() -> None:
    rng = np.random.default_rng(11)
    data = rng.choice(np.frombuffer(b"\t\n ,0123456789.-abc", np.uint8), 100_000).tobytes()
    arr = np.frombuffer(data, np.uint8)
    assert np.array_equal(find_bytes(data, b"\t"), np.flatnonzero(arr == 9))
    assert np.array_equal(find_bytes(data, b"\t,", 17, 90_001),
                          17 + np.flatnonzero(np.isin(arr[17:90_001], [9, 44])))
    assert np.array_equal(separators_below(data, 45, 5), 5 + np.flatnonzero(arr[5:] < 45))
    assert find_bytes(data, b"\t").dtype == np.int32
    assert find_bytes(b"", b"\n").size == 0


@settings(max_examples=60, deadline=None)
@given(st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64),
                          st.floats(-2.0, 2.0), st.sampled_from([0.0, -0.0, -1e-9, 5e-7,
                                                                 -4.9999999e-7, 2.5e-6])),
                min_size=1, max_size=300),
       st.integers(0, 8))
def test_splice_numbers_writes_what_the_vectorised_formatter_writes(values, decimals) -> None:
    """Spans of a source replaced by numbers: the text is number_cells' (rint of the scaled
    magnitude, the sign of any negative value, nan, inf; printf's %f beyond 2**53), and the
    bytes between spans are kept."""
    x = np.array(values, dtype=np.float64)
    src = b"|".join(b"<%d>" % i for i in range(x.size))
    starts = np.array([src.index(b"<%d>" % i) for i in range(x.size)], dtype=np.int64)
    ends = starts + np.array([len(b"<%d>" % i) for i in range(x.size)])
    out = b"".join(splice_numbers(src, starts, ends, x, decimals))
    cells = number_cells(x, decimals=decimals)
    assert out == b"|".join(row[row != 0].tobytes() for row in cells)
    for v, text in zip(x.tolist(), out.split(b"|"), strict=True):
        if np.isfinite(v) and abs(v) * 10.0**decimals >= 2**53:
            assert text == f"{v:.{decimals}f}".encode()
