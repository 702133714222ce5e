"""Errors raised by the ASF/AMC readers (and other input readers), and the strict number
syntax the ASF/AMC readers share.

Every defect in an input file is reported as :class:`ParseError` (file, line, what was
expected, what was found). Line numbers count ``\\n`` terminators, so they agree with editors
for both LF and CRLF files.

Numbers are read with one grammar for both formats: optional sign, ASCII digits with an
optional decimal point, optional exponent (``-7.62852e-016``, ``.5``, ``20``). Python's
``float`` is deliberately not the judge: it also accepts ``nan``, ``inf``, ``1_0`` and
non-ASCII digits, none of which belong in a mocap file.

Both readers first check the text's layout: :func:`check_line_structure`.
"""

from __future__ import annotations

import re
from pathlib import Path

from aedmp.atomic import require_regular_file

#: One decimal number, ASCII only (no ``nan``/``inf``, no ``_`` separators).
NUMBER_PATTERN = r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?"
NUMBER_RE = re.compile(NUMBER_PATTERN)
#: One or more numbers separated by single spaces (for tokens re-joined with " ").
NUMBER_LIST_RE = re.compile(rf"{NUMBER_PATTERN}(?: {NUMBER_PATTERN})*")
INTEGER_RE = re.compile(r"[+-]?[0-9]+")


class UserInputError(Exception):
    """Base of the errors caused by the data or settings a user gave, not by the code.

    Their message is one line that names the file (or trial, or key) and what was expected;
    a workflow job that fails with one reports that line and no traceback
    (:func:`aedmp.steps.run_rule`).
    """


class ParseError(ValueError, UserInputError):
    """A malformed ASF or AMC input (or manifest, or index).

    ``path``: the file (or a pseudo-name such as ``"<string>"``) being read; ``line``: the
    1-based number of the offending line, ``None`` if the defect is not on one line;
    ``expected``: what the reader expected, in words; ``got``: the text found instead
    (``None``: the input ended).
    """

    def __init__(self, path: str, line: int | None, expected: str, got: str | None = None) -> None:
        self.path = str(path)
        self.line = line
        self.expected = expected
        self.got = got
        where = self.path if line is None else f"{self.path}:{line}"
        found = "end of input" if got is None else repr(got)
        super().__init__(f"{where}: expected {expected}, got {found}")

    def __reduce__(self):
        # The default exception pickling calls cls(*self.args) with the formatted
        # message only; rebuild from the structured fields instead (multiprocessing).
        return (type(self), (self.path, self.line, self.expected, self.got))


class InputFileError(ValueError, UserInputError):
    """A file that was read but is not what it should be (a checkpoint, a dataset).

    The message is one line: ``PATH: not an aedmp ... (why)``. Subclassed where such
    files are read (:class:`aedmp.models.model_file.ModelFileError`,
    :class:`aedmp.data.preprocess.DatasetFileError`), so that the command line can report
    them without importing those modules.
    """


def parse_float(token: str, *, path: str, line: int, expected: str) -> float:
    """Return ``token`` as a finite float, or raise :class:`ParseError` at ``line``."""
    if NUMBER_RE.fullmatch(token) is None:
        raise ParseError(path, line, expected, token)
    value = float(token)
    if value in (float("inf"), float("-inf")):
        # Syntactically a number but overflows float64 (e.g. 1e999).
        raise ParseError(path, line, f"{expected} (finite in float64)", token)
    return value


def parse_int(token: str, *, path: str, line: int, expected: str) -> int:
    """Return ``token`` as an int, or raise :class:`ParseError` at ``line``."""
    if INTEGER_RE.fullmatch(token) is None:
        raise ParseError(path, line, expected, token)
    return int(token)


def decode_text(data: bytes, path: str) -> str:
    """Decode file bytes as UTF-8 (CMU files are ASCII); undecodable bytes are a ParseError."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        bad = data[exc.start : exc.end].decode("latin-1")
        raise ParseError(path, line, "UTF-8 text", bad) from None


def check_line_structure(text: str, path: str) -> None:
    """Raise :class:`ParseError` unless ``text`` is lines that each end with LF (CRLF is LF
    preceded by a CR), the last one included.

    Rejected, each with a message that says what it is rather than as a confusing first-line
    error: a leading byte-order mark, CR-only (classic Mac) line ends, and a non-empty last
    line without its terminator (a truncated file: CMU's files end with a line terminator).
    The empty text passes (the parsers report it).
    """
    if text.startswith("\ufeff"):
        raise ParseError(
            path,
            1,
            "plain ASCII text without a byte-order mark (the file starts with a BOM)",
            text[0],
        )
    if "\r" in text and "\n" not in text:
        raise ParseError(
            path,
            None,
            "LF or CRLF line ends",
            "CR-only line ends (classic Mac text): convert to LF",
        )
    if text and not text.endswith("\n"):
        last_line = text[text.rfind("\n") + 1 :]
        raise ParseError(
            path,
            text.count("\n") + 1,
            "a line terminator at the end of the last line (file ends inside a line: truncated?)",
            last_line.strip() or last_line,
        )


def read_text(path) -> str:
    """Read a whole input file as text.

    A path that is not a regular file (FIFO, device, directory) raises
    :class:`~aedmp.atomic.NotARegularFileError` without being opened; other OSErrors
    (missing file, ...) propagate unchanged.
    """
    require_regular_file(path)
    return decode_text(Path(path).read_bytes(), str(path))
