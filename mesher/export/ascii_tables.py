"""Integer and float tables as ASCII bytes, built by table look-up, and written in order from threads.

Text mesh formats spend their time formatting numbers. Here a whole table
becomes one byte array: integers as zero-padded hexadecimal, four digits per
gather from a table of "0000" .. "ffff"; floats as fixed-point decimals, three
digits and the blank, sign or point before them per gather; each gather is
stored as one word (an unaligned strided view of the block); no Python loop
over rows. Large tables
are formatted in chunks of :data:`CHUNK_ROWS` rows, which
:func:`write_in_order` formats on threads while writing them in order.
"""

from __future__ import annotations

import numpy as np

from ..errors import ExportError
from ..threads import pool_size

#: Rows formatted at a time (about 3 MB of face lines: each thread's temporaries stay in
#: cache; 65,536 took 10 to 20 % less CPU than 200,000 on 10 M wedges).
CHUNK_ROWS = 1 << 16

_BLANK, _NEWLINE = ord(" "), ord("\n")


def _char_codes(texts: list[str], dtype) -> np.ndarray:
    """Equal-length ASCII strings as little-endian words: one gather writes a whole string."""
    return np.frombuffer("".join(texts).encode("ascii"), dtype=np.dtype(dtype).newbyteorder("<")).astype(dtype)


#: Hex digits "00" .. "ff" (two bytes) and "0000" .. "ffff" (four bytes) as words.
_HEX2 = _char_codes([f"{i:02x}" for i in range(256)], np.uint16)
_HEX4 = _char_codes([f"{i:04x}" for i in range(1 << 16)], np.uint32)

#: Three decimal digits and the character before them, as 4-byte words, one row
#: per role of the triple in a number (index ``role * 1000 + triple``).
#: Words are stored right to left, each covering the last digit of the triple to
#: its left, which is stored after it; so the character before is only kept
#: where nothing is stored after it: a leading triple's blank or sign, a
#: fraction's point. A blank triple before a three-digit negative one ends in
#: its minus sign.
_INNER, _LEAD, _LEAD_NEGATIVE, _BLANKS, _BLANKS_MINUS, _AFTER_POINT = range(6)
_DEC_WORDS = np.concatenate([
    _char_codes([f" {i:03d}" for i in range(1000)], np.uint32),
    _char_codes([f"{i:>4d}" for i in range(1000)], np.uint32),
    _char_codes([f"{'-' + str(i):>4}" for i in range(1000)], np.uint32),
    _char_codes(["    "] * 1000, np.uint32),
    _char_codes(["   -"] * 1000, np.uint32),
    _char_codes([f".{i:03d}" for i in range(1000)], np.uint32),
])


def _words(block: np.ndarray, offset: int, stride: int, dtype, count: int) -> np.ndarray:
    """A view of ``count`` words of ``dtype`` in a uint8 ``block``, ``stride`` bytes apart (unaligned)."""
    return np.ndarray((count,), dtype=dtype, buffer=block, offset=offset, strides=(stride,))


def hex_width(max_value: int) -> int:
    """Hex digits for values up to ``max_value``, rounded up to whole bytes."""
    return 2 * max(1, (int(max_value).bit_length() + 7) // 8)


def hex_lines(values: np.ndarray, width: int, prefix: bytes = b"") -> memoryview:
    """Format an integer table as zero-padded lowercase hex, one row per line.

    Fixed widths let the whole block be built as one byte array: the block
    starts as blanks and line ends, and every column's digits are stored four
    (or two) at a time as one word gathered from a table of ``"0000"`` ..
    ``"ffff"``; no Python loop over rows. Leading zeros are valid hexadecimal
    for every reader.

    Parameters
    ----------
    values : (r, c) int, each >= 0 and below ``16 ** width``
    width : int
        Even number of hex digits per value.
    prefix : bytes
        Written at the start of every line (e.g. ``b"3 "``, the node count of
        a mixed-face line).

    Returns
    -------
    memoryview
        ``r`` lines, each ending in ``\n``: the bytes of one array (no copy
        into a ``bytes`` object; files write it as it is).
    """
    values = np.asarray(values)
    n_rows, n_cols = values.shape
    if width % 2:
        raise ValueError(f"width must be even, got {width}")
    field = width + 1
    lead = len(prefix)
    line = lead + n_cols * field
    text = np.empty((n_rows, line), dtype=np.uint8)
    for start in range(0, n_rows, CHUNK_ROWS):  # a few MB of temporaries at a time
        chunk = values[start:start + CHUNK_ROWS]
        rows = len(chunk)
        block = text[start:start + rows]
        block.fill(_BLANK)
        block[:, -1] = _NEWLINE
        for at, char in enumerate(prefix):  # column by column: a broadcast row copy is slower
            block[:, at] = char
        for column in range(n_cols):
            value = chunk[:, column].astype(np.uint64 if width > 8 else np.uint32, copy=False)
            left = width  # digits still to store, right to left
            while left:
                digits = 4 if left >= 4 else 2
                left -= digits
                table, dtype = (_HEX4, np.uint32) if digits == 4 else (_HEX2, np.uint16)
                shift = 4 * (width - left - digits)
                piece = value >> value.dtype.type(shift) if shift else value
                if left:  # the leftmost digits need no mask: values are below 16 ** width
                    piece = piece & value.dtype.type((1 << 4 * digits) - 1)
                _words(block, lead + column * field + left, line, dtype, rows)[...] = table.take(piece)
    return memoryview(text.reshape(-1))


def decimal_lines(values: np.ndarray, decimals: int = 9) -> memoryview:
    """Format floats as fixed-point decimals, one row per line, built as one byte array.

    Each number is right-aligned in a common width (blanks before the sign), so
    the block needs no Python loop over values; ``decimals`` digits after the
    point (9: 1e-9 mm, far below any mesh size). Digits are stored three at a
    time with the character before them, as one 4-byte word gathered from a
    table (:data:`_DEC_WORDS`): the blanks, the sign and the point come with
    the digits.

    Parameters
    ----------
    values : (r, c) float64
        Finite, with ``|value| < 1e9``.
    decimals : int
        A multiple of 3.

    Returns
    -------
    memoryview
        The lines, as :func:`hex_lines` gives them.
    """
    values = np.asarray(values, dtype=np.float64)
    n_rows, n_cols = values.shape
    if n_rows == 0:
        return memoryview(b"")
    if not np.isfinite(values).all() or np.abs(values).max() >= 1e9:
        raise ExportError("coordinates must be finite and below 1e9 mm in magnitude")
    if decimals % 3:
        raise ValueError(f"decimals must be a multiple of 3, got {decimals}")
    scale = 10 ** decimals
    # Width from the rounded largest value: 999.9999999996 prints as 1000.000000000.
    int_digits = len(str(int(np.rint(np.abs(values).max() * scale)) // scale))
    int_triples = -(-int_digits // 3)
    int_width = 3 * int_triples
    field = 1 + int_width + 1 + decimals  # sign or blank, digits, point, decimals
    line_len = n_cols * (field + 1)
    text = np.empty((n_rows, line_len), dtype=np.uint8)
    for start in range(0, n_rows, CHUNK_ROWS):
        chunk = values[start:start + CHUNK_ROWS].ravel()
        count = len(chunk)
        scaled = np.rint(np.abs(chunk) * scale).astype(np.int64)
        whole, frac = np.divmod(scaled, scale)
        block = text[start:start + CHUNK_ROWS]
        block.fill(_BLANK)
        block[:, -1] = _NEWLINE

        def store(at, words):  # the 4-byte word whose digits start at ``at`` + 1 in every field
            _words(block, at, field + 1, np.uint32, count)[...] = _DEC_WORDS.take(words)

        frac = frac.astype(np.uint32)
        for j in reversed(range(decimals // 3)):  # right to left: each word covers the digit before it
            triple = (frac // np.uint32(10 ** (decimals - 3 - 3 * j))) % np.uint32(1000)
            store(1 + int_width + 3 * j, triple + (1000 * (_AFTER_POINT if j == 0 else _INNER)))
        # The leading triple (first non-zero, or the last) is blank-padded and takes
        # the sign; triples before it are blank. Rounded to zero: no sign.
        negative = (chunk < 0) & (scaled > 0)
        lead_role = np.where(negative, _LEAD_NEGATIVE, _LEAD)
        if int_triples == 1:
            store(0, whole + 1000 * lead_role)
        else:
            leading = np.full(count, int_triples - 1, dtype=np.int64)  # index of the leading triple
            for power in range(3, int_width, 3):
                leading -= whole >= 10 ** power
            # Its minus sign sits before it when it has three digits: in the blank triple before.
            minus_before = negative & (whole >= 10 ** (3 * (int_triples - 1 - leading) + 2))
            blank_role = np.where(minus_before, _BLANKS_MINUS, _BLANKS)
            for j in reversed(range(int_triples)):
                triple = (whole // 10 ** (int_width - 3 - 3 * j)) % 1000
                role = np.where(j == leading, lead_role, _INNER)
                role = np.where(j == leading - 1, blank_role, np.where(j < leading, _BLANKS, role))
                store(3 * j, triple + 1000 * role)
    return memoryview(text.reshape(-1))


def write_in_order(out, pieces, workers: int = 2, ahead: int = 3) -> None:
    """Write a sequence of bytes and chunk formatters, formatting on threads.

    Parameters
    ----------
    out : binary file
    pieces : iterable of bytes-like or callable, or a function returning one
        Callables take no argument and return bytes-like objects (bytes, a
        memoryview); they run on ``workers``
        threads (numpy's formatting work releases the GIL), at most
        ``ahead`` of them waiting to be written, so memory stays bounded.
        A function is given the pool's ``submit`` and returns the iterable:
        the pieces can then start other work on the same threads early and
        wait for its result (work already submitted, so it cannot starve).
    """
    from collections import deque
    from concurrent.futures import Future, ThreadPoolExecutor

    workers = pool_size(workers)
    with ThreadPoolExecutor(max_workers=workers) as pool:
        if callable(pieces):
            pieces = pieces(pool.submit)
        waiting = deque()
        for piece in pieces:
            waiting.append(pool.submit(piece) if callable(piece) else piece)
            while len(waiting) > ahead:
                first = waiting.popleft()
                out.write(first.result() if isinstance(first, Future) else first)
        for piece in waiting:
            out.write(piece.result() if isinstance(piece, Future) else piece)
