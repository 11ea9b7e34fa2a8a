"""Count-then-values files of linear cell indices: LoRR's agents and tasks files.

A count line ``n`` and then ``n`` lines of one integer each (a 2023 file), or
of one or more integers separated by commas (a 2026 tasks file: the errands
of a task). Lines starting with ``#`` are skipped, as the Start-Kit's reader
skips them. The whole file is checked at once, byte by byte with numpy, and
the first bad line is named.

>>> import tempfile
>>> from pathlib import Path
>>> path = Path(tempfile.mkdtemp()) / "tiny.tasks"
>>> _ = path.write_text("# three tasks\\n3\\n2\\n3,4\\n7\\n")
>>> values, lines, count, count_line = read_indices(path, "tasks", "task", several=True)
>>> values.tolist(), lines.tolist(), count, count_line
([2, 3, 4, 7], [3, 4, 4, 5], 3, 2)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fleet.envs.errors import EnvError

__all__ = ["read_indices"]

# Byte classes of an agents or tasks file, looked up for the whole file at once.
_DIGIT, _MINUS, _BLANK, _NEWLINE, _OTHER = range(5)
_CLASS = np.full(256, _OTHER, dtype=np.uint8)
_CLASS[np.frombuffer(b"0123456789", dtype=np.uint8)] = _DIGIT
_CLASS[ord("-")] = _MINUS
_CLASS[np.frombuffer(b" \t\r", dtype=np.uint8)] = _BLANK
_CLASS[ord("\n")] = _NEWLINE
_MAX_DIGITS = 18  # int64 holds every 18-digit number; longer ones are off any map anyway


def read_indices(path: Path, items: str, item: str,
                 several: bool = False) -> tuple[np.ndarray, np.ndarray, int, int]:
    """The values of a count-then-values file and their lines.

    Args:
        path: the file.
        items, item: what the file holds, for messages (``robots`` and ``start``, ``tasks`` and ``task``).
        several: a line after the count holds one or more values separated by commas (a 2026 tasks file).

    Returns:
        ``(values, lines, count, count_line)``: int64 values and their 1-based
        lines (one entry per value, so a line's values are those with its
        number), the count line's value and line.

    Raises:
        EnvError: naming the file, the line (and column) and what it should
            hold, for a file that cannot be read, a byte that is no digit, sign
            or blank, a blank line or a line of several values, a lone minus
            sign, a number too long, a negative count, or a count that
            disagrees with the lines after it.
    """
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise EnvError(f"{path}: cannot read the file ({exc})") from None
    f = _IndexFile(path, data, items, item, several)
    f.check_bytes()
    at, line = f.numbers()
    f.check_signs()
    long = np.flatnonzero(np.flatnonzero(f.last) - at + 1 > _MAX_DIGITS)
    if long.size:
        i = int(line[long[0]])
        raise EnvError(f"{path}: line {i + 1}: {f.line_text(i)!r} is too large for a cell index")
    values = np.fromstring(f.b.tobytes().decode("ascii"), dtype=np.int64, sep=" ")
    assert len(values) == len(at), (path, len(values), len(at))
    count, count_line = int(values[0]), f.count_at + 1
    if count < 0:
        raise EnvError(f"{path}: line {count_line}: the number of {items} must be at least 0, got {count}")
    lines = line[1:] + 1
    rows = int(np.count_nonzero(np.diff(lines)) + 1) if len(lines) else 0  # lines with values after the count
    if count != rows:
        follow = f"{rows} follow" + (f" (lines {lines[0]} to {lines[-1]})" if len(lines) else "")
        raise EnvError(f"{path}: line {count_line}: says {count} {items}, but {follow}")
    return values[1:], lines, count, count_line


class _IndexFile:
    """One file's bytes, its lines, and the checks of ``read_indices`` on them."""

    def __init__(self, path: Path, data: bytes, items: str, item: str, several: bool) -> None:
        self.path, self.data, self.items, self.item, self.several = path, data, items, item, several
        b = np.frombuffer(data, dtype=np.uint8)
        newlines = np.flatnonzero(b == ord("\n"))
        starts = np.concatenate(([0], newlines + 1))
        if starts[-1] == len(b):  # the file ends with a newline: no line after it
            starts = starts[:-1]
        self.starts, self.ends = starts, np.concatenate((newlines, [len(b)]))[: len(starts)]
        self.comment = np.zeros(len(starts), dtype=bool)
        if b"#" in data or several:  # the Start-Kit skips lines that start with '#': blank them out
            self.comment = (b[np.minimum(starts, max(len(b) - 1, 0))] == ord("#")) & (starts < self.ends)
            b = b.copy()
            for i in np.flatnonzero(self.comment):
                b[starts[i]:self.ends[i]] = ord(" ")
            if several:
                b[b == ord(",")] = ord(" ")
        self.b, self.cls = b, _CLASS[b]
        word = self.cls <= _MINUS
        self.first, self.last = word.copy(), word.copy()  # the first and the last byte of each number
        self.first[1:] &= ~word[:-1]
        self.last[:-1] &= ~word[1:]
        number = self.cls < _BLANK  # digits and minus signs; the first is on the count line
        self.count_at = int(np.searchsorted(starts, np.argmax(number), side="right")) - 1 if number.any() \
            else len(starts)

    def line_of(self, pos: int) -> int:
        """The (0-based) line of byte ``pos``."""
        return int(np.searchsorted(self.starts, pos, side="right")) - 1

    def line_text(self, i: int) -> str:
        return self.data[self.starts[i]:self.ends[i]].decode("utf-8", errors="replace").rstrip("\r")

    def expected(self, i: int) -> str:
        """What line ``i`` should hold: the count, or then one value."""
        if i <= self.count_at:
            return f"the number of {self.items}"
        if self.several:
            return f"one {self.item} (its errands' linear cell indices, comma-separated)"
        return f"one {self.item} (a linear cell index row * width + col)"

    def _bad_at(self, pos: int) -> EnvError:
        i = self.line_of(pos)
        return EnvError(f"{self.path}: line {i + 1}, column {pos - self.starts[i] + 1}: expected {self.expected(i)}, "
                        f"got {self.line_text(i)!r}")

    def check_bytes(self) -> None:
        """Every byte a digit, a minus sign or a blank (the first other one is named)."""
        bad = np.flatnonzero(self.cls == _OTHER)
        if not bad.size:
            return
        pos = int(bad[0])
        if self.data[pos:pos + 1] == b"," and self.item == "task":
            i = self.line_of(pos)
            raise EnvError(f"{self.path}: line {i + 1}: {self.line_text(i)!r} is a task of several errands, which "
                           f"only a LoRR 2026 problem has (its JSON has agentCounter, agentSize or delayConfig)")
        raise self._bad_at(pos)

    def numbers(self) -> tuple[np.ndarray, np.ndarray]:
        """Where the numbers start, and their lines: one number a line (or one
        or more under ``several``), an ``EnvError`` naming the first line that breaks it."""
        at = np.flatnonzero(self.first)
        line = np.searchsorted(self.starts, at, side="right") - 1
        per_line = np.bincount(line, minlength=len(self.starts))
        if at.size == 0:
            raise EnvError(f"{self.path}: no numbers in the file (expected the number of {self.items} on its "
                           "first line)")
        per = per_line[: line[-1] + 1]
        if self.several:  # the count line holds one value, the others one or more
            per = np.where(np.arange(len(per)) == line[0], per != 1, per < 1)
        else:
            per = per != 1
        wrong = np.flatnonzero(per & ~self.comment[: line[-1] + 1])
        if wrong.size:  # a blank line, or two numbers on one line, before the last number
            i = int(wrong[0])
            got = "a blank line" if per_line[i] == 0 else repr(self.line_text(i))
            raise EnvError(f"{self.path}: line {i + 1}: expected {self.expected(i)}, got {got}")
        return at, line

    def check_signs(self) -> None:
        """A minus sign only at the start of a number, before a digit."""
        minus = np.flatnonzero(self.cls == _MINUS)
        if minus.size:
            nxt = self.cls[np.minimum(minus + 1, len(self.cls) - 1)]
            lone = ~self.first[minus] | (minus + 1 >= len(self.cls)) | (nxt != _DIGIT)
            if lone.any():
                raise self._bad_at(int(minus[np.argmax(lone)]))
