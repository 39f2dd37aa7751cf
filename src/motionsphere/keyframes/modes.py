"""Interpolation modes and the easing curves between two key frames (Blender's, after Penner)."""

from __future__ import annotations

import numpy as np

from ..errors import InputError

#: Interpolation modes, Blender's names (``slerp`` is Blender's "linear"; ``linear`` is accepted).
MODES: tuple[str, ...] = (
    "slerp", "constant", "sine", "quad", "cubic", "quart", "quint", "expo", "circ", "spline",
)
#: Modes whose curve is an easing of the normalized time (``ease`` applies to them).
EASED_MODES: tuple[str, ...] = ("sine", "quad", "cubic", "quart", "quint", "expo", "circ")
EASES: tuple[str, ...] = ("in", "out", "in-out")

_POWERS = {"quad": 2, "cubic": 3, "quart": 4, "quint": 5}


def check_mode(mode: str, ease: str) -> tuple[str, str]:
    mode = "slerp" if mode == "linear" else mode
    if mode not in MODES:
        raise InputError(
            None, f"unknown interpolation {mode!r}; use one of {', '.join(MODES)}", field="interp"
        )
    if ease not in EASES:
        raise InputError(None, f"unknown ease {ease!r}; use one of {', '.join(EASES)}",
                         field="ease")
    return mode, ease


def easing(u: np.ndarray, mode: str = "quad", ease: str = "in-out") -> np.ndarray:
    """Easing curve ``s = E(u)`` mapping normalized time u ∈ [0, 1] to the SLERP fraction s.

    Robert Penner's equations, as Blender uses them (``ease`` = ``in`` starts slowly, ``out``
    ends slowly, ``in-out`` both, symmetric about u = ½):

    * sine — in 1 − cos(πu/2); out sin(πu/2); in-out (1 − cos πu)/2
    * quad, cubic, quart, quint (n = 2…5) — in uⁿ; out 1 − (1 − u)ⁿ;
      in-out 2ⁿ⁻¹uⁿ for u < ½, 1 − (2 − 2u)ⁿ/2 after
    * expo — in 2^(10u − 10); out 1 − 2^(−10u); in-out 2^(20u − 10)/2, (2 − 2^(10 − 20u))/2
    * circ — in 1 − √(1 − u²); out √(1 − (u − 1)²);
      in-out (1 − √(1 − 4u²))/2, (1 + √(1 − (2 − 2u)²))/2

    ``expo`` is pinned to E(0) = 0 and E(1) = 1 as in Penner's code, so it steps by 2⁻¹⁰ (0.1 %
    of the arc) just after the key it leaves (``in``) or before the one it reaches (``out``).
    ``slerp`` is s = u and ``constant`` s = 0.  Every curve is non-decreasing with E(0) = 0 and
    E(1) = 1, which makes the angle from the previous key monotone between two keys.
    """
    mode, ease = check_mode(mode, ease)
    u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
    if mode == "slerp" or mode == "spline":
        return u.copy()
    if mode == "constant":
        return np.zeros_like(u)

    def e_in(x: np.ndarray) -> np.ndarray:
        if mode == "sine":
            return 1.0 - np.cos(0.5 * np.pi * x)
        if mode == "expo":
            return np.where(x <= 0.0, 0.0, np.exp2(10.0 * x - 10.0))
        if mode == "circ":
            return 1.0 - np.sqrt(np.maximum(1.0 - x * x, 0.0))
        return x ** _POWERS[mode]

    # out(u) = 1 − in(1 − u) and in-out is in/out compressed into each half: exact identities
    # for every Penner curve, except that expo's pinned end points need restating below.
    if ease == "in":
        s = e_in(u)
    elif ease == "out":
        s = 1.0 - e_in(1.0 - u)
    else:
        s = np.where(u < 0.5, 0.5 * e_in(2.0 * u), 1.0 - 0.5 * e_in(2.0 - 2.0 * u))
    if mode == "expo":
        s = np.where(u <= 0.0, 0.0, np.where(u >= 1.0, 1.0, s))
    return s

