"""The ``.sensors`` fast path in pieces: many small blocks, edits written frames at a
time; either way the bits of the one-block, general-path results."""

from __future__ import annotations

import numpy as np
import pytest

from motionsphere.io import totalcapture as tc
from motionsphere.io.text import TextTokens
from test_io_totalcapture import make_capture

FIELDS = ("quaternions", "acc", "gyro", "mag", "frame_numbers")


def _same(one, other) -> None:
    for name in FIELDS:
        a, b = getattr(one, name), getattr(other, name)
        assert (a is None) == (b is None)
        if a is not None:
            assert np.array_equal(a, b) and np.array_equal(np.signbit(a), np.signbit(b))


@pytest.mark.parametrize("aux", [False, True])
def test_compiled_fast_path_gives_the_general_parsers_bits_or_declines(tmp_path, aux):
    """The compiled loop parses the whole body; any byte out of the layout — in the middle,
    on the last line, at the very end — sends the file to the general parser, and whatever it
    does parse has the general parser's bits."""
    data = make_capture(tmp_path, n_frames=40, seed=2, fixed=True, aux=aux).read_bytes()
    fast = tc._parse_sensors_fast(data)
    assert fast is not None
    _same(fast, tc._parse_sensors_tokens("<x>", data)[0])
    assert tc._parse_sensors_fast(data.rstrip(b"\n")) is not None  # no final line end: same
    last = data.rstrip(b"\n").rsplit(b"\t", 1)[0]
    middle = len(data) // 2 + data[len(data) // 2 :].index(b"\t0.")
    for bad in (data.replace(b"\t0.", b"\t0x", 1),  # a letter in a number
                data[:middle] + b"\t-.5" + data[middle + 3 :],  # no integer digit: general
                data[:middle] + b"\t 0." + data[middle + 3 :],  # a space
                data[:middle] + b"\t0.1234567" + data[middle + 3 :],  # another count of decimals
                last + b"\t1.0000000\n",  # the last number with too many decimals
                last + b"\n",  # a field short on the last line
                data + b"1\n",  # a line too many
                data.replace(b"\nHead\t", b"\nHeed\t", 1)):  # a name not frame 1's
        assert tc._parse_sensors_fast(bad) is None, bad[-60:]


@pytest.mark.parametrize("aux", [False, True])
def test_edits_written_frames_at_a_time_are_the_general_writers_text(tmp_path, monkeypatch,
                                                                      aux):
    src = make_capture(tmp_path, n_frames=30, seed=5, fixed=True, aux=aux)
    data = src.read_bytes()
    old = tc._parse_sensors_fast(data)
    new = tc.SensorsFile(old.sensors, old.quaternions.copy(), old.acc.copy(),
                         None if old.gyro is None else old.gyro.copy(),
                         None if old.mag is None else old.mag.copy(),
                         old.frame_numbers, data)
    rng = np.random.default_rng(0)
    # quaternions changed in some frames of every chunk, a channel value alone in others
    for t in (0, 3, 4, 11, 12, 29):
        new.quaternions[t, t % 13] = -new.quaternions[t, t % 13]
    new.acc[7, 2, 1] += 0.5
    new.acc[29, 12, 2] = rng.normal()
    if aux:
        new.mag[5, 0, 2] = 123.25
    monkeypatch.setattr(tc, "WRITE_FRAMES", 4)
    chunked = b"".join(tc._splice(new, old, None))
    general = b"".join(tc._splice(new, old, TextTokens(src, data)))
    assert chunked == general
    assert chunked != data
    back = tc._parse_sensors("<new>", chunked)[0]
    assert np.array_equal(back.acc[7, 2], np.round(new.acc[7, 2], 6))
    # nothing changed: the source itself
    assert b"".join(tc._splice(old, old, None)) == data


def _later(text: str, old: str, new: str) -> str:
    """``text`` with the last occurrence of ``old`` replaced (a frame well past the first)."""
    at = text.rindex(old)
    return text[:at] + new + text[at + len(old):]


@pytest.mark.parametrize(
    "mutate",
    [
        lambda t: _later(t, "\nR_Foot\t", "\nL_Foot\t"),       # another frame's name
        lambda t: _later(t, "\nHead\t", "\nHeat\t"),           # same length, other bytes
        lambda t: _later(t, "\nHead\t", "\nHeadd\t"),          # longer name
        lambda t: _later(t, "\n17\n", "\n17\t\n"),             # a tab in a frame-number line
        lambda t: _later(t, "\n17\n", "\n1\t7\n"),
        lambda t: _later(t, "\nSternum\t", "\nSternum\t\t"),   # an empty field
        lambda t: _later(t, "\nPelvis\t", "\n\tPelvis\t"),     # an empty name
    ],
)
def test_every_line_is_checked(tmp_path, mutate):
    text = make_capture(tmp_path, n_frames=30, fixed=True).read_text()
    assert tc._parse_sensors_fast(text.encode("ascii")) is not None
    assert tc._parse_sensors_fast(mutate(text).encode("ascii")) is None
