"""The error types bad input raises: they name the file and the line or field.

:class:`InputError` is the one every reader raises; :class:`HingeFitError` is the input error of
data that the skeleton's knees and elbows do not fit (the edit would make it worse).
"""

from __future__ import annotations

import os


class InputError(ValueError):
    """Bad input: ``str()`` is one line ``FILE:LINE: message`` (or ``FILE: field F: message``).

    The CLI prints it and exits with code 2; nothing else escapes a reader.
    """

    def __init__(
        self,
        path: str | os.PathLike[str] | None,
        message: str,
        *,
        line: int | None = None,
        field: str | None = None,
    ) -> None:
        self.path = None if path is None else os.fspath(path)
        self.line = line
        self.field = field
        self.message = " ".join(str(message).split())  # always one line
        super().__init__(str(self))

    def __str__(self) -> str:
        # Without a file (a bad option value) the message stands alone.
        parts = [] if self.path is None else [self.path + (
            f":{self.line}" if self.line is not None else "")]
        if self.field is not None:
            parts.append(f"field {self.field}")
        return ": ".join([*parts, self.message])


class HingeFitError(InputError):
    """The skeleton's hinge model does not fit the data: editing would make it worse.

    ``problems`` lists ``(segment, what does not fit)``; ``advice`` says what to do (it differs
    by caller: a command names its own options).  ``str()`` is one line, as for any
    :class:`InputError`.
    """

    def __init__(
        self,
        problems: list[tuple[str, str]],
        advice: str,
        path: str | os.PathLike[str] | None = None,
    ) -> None:
        self.problems = list(problems)
        self.advice = advice
        what = "; ".join(f"{segment}: {text}" for segment, text in self.problems)
        super().__init__(path, f"the skeleton's hinge does not fit the data: {what}; {advice}")
