"""Hexadecimal numbers of a Fluent file's section bodies, parsed as whole numpy arrays.

Fluent writes node, cell and face ids in hexadecimal. A body arrives here as
its bytes (``(n,) uint8``) and leaves as numbers with the line each came
from: column by column where a run of lines of one length keeps its numbers
in the same columns (zero-padded files, as pentamesh writes them: about 3.5
times faster), number by number elsewhere (:func:`hex_tokens`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Equal-length lines needed before a run is read column by column.
FIXED_MIN_LINES = 256

#: Hex digit value of every byte; -1 for whitespace, -2 for anything else.
_HEX_DIGIT = np.full(256, -2, dtype=np.int8)
_HEX_DIGIT[[ord(c) for c in " \t\n\r\f\v"]] = -1
for _value, _chars in enumerate(zip("0123456789abcdef", "0123456789ABCDEF")):
    _HEX_DIGIT[[ord(c) for c in _chars]] = _value


def hex_tokens(chars: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The whitespace-separated hexadecimal numbers in a byte array.

    Parameters
    ----------
    chars : (b,) uint8

    Returns
    -------
    values : (v,) int64
    starts : (v,) int64
        Offset of each number's first digit in ``chars``.
    bad : (e,) int64
        Offsets of bytes that are neither hex digits nor whitespace (``values``
        and ``starts`` are empty when there are any).
    """
    digits = _HEX_DIGIT[chars]
    bad = np.flatnonzero(digits == -2)
    if len(bad):
        return np.empty(0, np.int64), np.empty(0, np.int64), bad
    edges = np.diff((digits >= 0).view(np.int8), prepend=np.int8(0), append=np.int8(0))
    starts = np.flatnonzero(edges == 1)
    lengths = np.flatnonzero(edges == -1) - starts
    del edges
    values = np.empty(len(starts), dtype=np.int64)
    counts = np.bincount(lengths)
    if len(counts) > 16:
        return values[:0], starts[:0], starts[lengths > 15][:1]
    for length in np.flatnonzero(counts):  # all numbers of one length at once, digit by digit
        pick = slice(None) if counts[length] == len(starts) else np.flatnonzero(lengths == length)
        first = starts[pick]
        value = digits[first].astype(np.int64)
        for k in range(1, length):
            value <<= 4
            value += digits[first + k]
        values[pick] = value
    return values, starts, bad


@dataclass(frozen=True)
class HexLines:
    """The hexadecimal numbers of a block of text, line by line.

    Attributes
    ----------
    values : (v,) int64
        Every number, in order.
    first : (l,) int64
        Index into ``values`` of the first number of each non-blank line.
    count : (l,) int64
        Numbers on each non-blank line.
    offset : (l,) int64
        Byte offset of each of those lines' first number in the block.
    bad : int
        Byte offset of the first byte that is neither a hex digit nor
        whitespace; -1 if there is none (the other arrays are then complete).
    """

    values: np.ndarray
    first: np.ndarray
    count: np.ndarray
    offset: np.ndarray
    bad: int = -1


def hex_lines(chars: np.ndarray) -> HexLines:
    """Parse a block of lines of hexadecimal numbers.

    Runs of at least :data:`FIXED_MIN_LINES` lines of one length whose numbers
    sit in the same columns (zero-padded files, as pentamesh writes them) are
    read column by column; everything else number by number
    (:func:`hex_tokens`). Both give the same result.

    Parameters
    ----------
    chars : (b,) uint8

    Returns
    -------
    HexLines
    """
    parts, at = [], 0
    for start, stop, width in _line_runs(chars):
        block = chars[start:stop]
        part = (_fixed_lines(block, width) if width else None) or _free_lines(block)
        if part.bad >= 0:
            return HexLines(*(np.empty(0, np.int64),) * 4, bad=start + part.bad)
        parts.append(HexLines(part.values, part.first + at, part.count, part.offset + start))
        at += len(part.values)
    if not parts:
        return HexLines(*(np.empty(0, np.int64),) * 4)
    return HexLines(*(np.concatenate([getattr(p, name) for p in parts])
                      for name in ("values", "first", "count", "offset")))


def _line_runs(chars: np.ndarray):
    """Yield ``(start, stop, width)``: runs of equal-length lines (``width`` > 0) and the text between them (0)."""
    ends = np.flatnonzero(chars == ord("\n")) + 1
    if len(ends) == 0 or ends[-1] != len(chars):
        ends = np.append(ends, len(chars))
    starts = np.concatenate([[0], ends[:-1]])
    widths = ends - starts
    change = np.flatnonzero(np.diff(widths)) + 1
    run_first = np.concatenate([[0], change])
    run_stop = np.concatenate([change, [len(widths)]])
    done = 0
    for run in np.flatnonzero(run_stop - run_first >= FIXED_MIN_LINES):  # at most lines / FIXED_MIN_LINES
        start, stop = starts[run_first[run]], ends[run_stop[run] - 1]
        if start > done:
            yield done, start, 0
        yield start, stop, widths[run_first[run]]
        done = stop
    if done < len(chars):
        yield done, len(chars), 0


def _free_lines(block: np.ndarray) -> HexLines:
    """HexLines of any block, number by number."""
    values, starts, bad = hex_tokens(block)
    if len(bad):
        return HexLines(values, starts, starts, starts, bad=int(bad[0]))
    line = np.cumsum(block == ord("\n"), dtype=np.int64)[starts]
    first = np.flatnonzero(np.diff(line, prepend=-1) != 0)
    return HexLines(values, first, np.diff(first, append=len(values)), starts[first])


def _fixed_lines(block: np.ndarray, width: int) -> HexLines | None:
    """HexLines of equal-length lines with their numbers in the same columns; None if they are not."""
    digits = _HEX_DIGIT[block.reshape(-1, width)]
    layout = digits[0] >= 0
    if (digits < -1).any() or ((digits >= 0) != layout).any():
        return None  # a stray byte, or numbers out of line: read number by number
    edges = np.diff(layout.view(np.int8), prepend=np.int8(0), append=np.int8(0))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    if len(starts) == 0 or (ends - starts).max() > 15:
        return None
    table = np.empty((len(digits), len(starts)), dtype=np.int64)
    for number, (start, end) in enumerate(zip(starts, ends)):  # the numbers of one line, not the lines
        value = digits[:, start].astype(np.int64)
        for column in range(start + 1, end):
            value <<= 4
            value += digits[:, column]
        table[:, number] = value
    rows, per_line = table.shape
    return HexLines(table.ravel(), np.arange(rows) * per_line, np.full(rows, per_line),
                    np.arange(rows) * width + starts[0])
