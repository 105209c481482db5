"""The text layer of the CSV readers: bytes to text, text to rows, and the checks that need the
text itself (encoding, binary data, ragged rows, a last line cut by an interrupted write or copy).

Every message starts with ``file:line:`` (the header is line 1) or names the byte offset (from 0,
as ``cmp`` and hex editors count) where the text is not UTF-8.

A cut last line (docs/faults.md): a complete CSV file ends with a line break (every writer we know
of adds one: numpy, pandas, the csv module, spreadsheets), so only a file that does **not** is
suspected, and only its last line, which is where a cut falls. That line is refused when it has
fewer fields than the header, when its last value is not a number (``5.44e-``), or when that value
is written more briefly than the same column in the rows above it (up to :data:`NEIGHBOURS`):
without an exponent where they all have one (``5.44`` of ``5.44e-05``), with fewer exponent digits
(``5.44e-0``), or with fewer mantissa digits than the shortest of those written like it
(``0.3763`` under 17-digit values). A complete value written like its neighbours always passes; a
hand-made file whose last value is legitimately shorter is refused with a hint to end the file with
a line break. A cut that falls exactly on a line break removes whole rows and cannot be seen.
"""

from __future__ import annotations

import csv
import itertools
import re
from collections import deque
from collections.abc import Iterator
from io import StringIO
from pathlib import Path
from typing import BinaryIO


class TelemetryError(ValueError):
    """A telemetry file that cannot be used as it is; the message names file, row and column."""


_BOM = b"\xef\xbb\xbf"
#: Rows above the last one whose writing of a column the last value is compared with.
NEIGHBOURS = 50
_DECIMAL = re.compile(r"^\s*[+-]?(?P<mant>\d+\.?\d*|\.\d+)(?:[eE][+-]?(?P<exp>\d+))?\s*$")


def _line_of(raw: bytes, offset: int) -> int:
    return raw.count(b"\n", 0, offset) + 1


def decode(path: Path, raw: bytes, error: type[ValueError] = TelemetryError) -> str:
    """UTF-8 text of ``raw`` (a leading byte-order mark dropped); else ``error`` naming the byte."""
    if raw[:2] in (b"\xff\xfe", b"\xfe\xff"):
        raise error(f"{path}: UTF-16 text (byte-order mark at byte offset 0); save the file as UTF-8")
    if raw[:4] == b"PAR1":
        raise error(f"{path}: a Parquet file (it starts with PAR1), not CSV text; name it .parquet")
    start = len(_BOM) if raw.startswith(_BOM) else 0
    nul = raw.find(b"\x00", start)
    if nul >= 0:
        raise error(f"{path}:{_line_of(raw, nul)}: byte offset {nul}: a NUL byte, binary data, not text")
    try:
        return raw[start:].decode("utf-8")
    except UnicodeDecodeError as exc:
        off = start + exc.start
        raise error(
            f"{path}:{_line_of(raw, off)}: byte offset {off}: byte 0x{raw[off]:02X} is not UTF-8 text "
            f"({exc.reason}); save the file as UTF-8"
        ) from None


def parse(path: Path, text: str) -> tuple[list[str], list[list[str]], list[int]]:
    """(header, data rows, the file line where each row starts); blank lines are not rows.

    Raises :class:`TelemetryError` for an empty file, a line the csv module cannot parse, a row
    whose field count differs from the header's, and a cut last line (module doc)."""
    skipped, text = split_comments(text)
    reader = csv.reader(StringIO(text, newline=""))
    rows: list[list[str]] = []
    lines: list[int] = []
    last_is_data = False
    try:
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise TelemetryError(f"{path}: empty file (no header row)") from None
        prev = reader.line_num
        for r in reader:
            start, prev = prev + 1, reader.line_num
            last_is_data = any(c.strip() for c in r)
            if last_is_data:
                rows.append(r)
                lines.append(start)
    except csv.Error as exc:
        raise TelemetryError(f"{path}:{reader.line_num + skipped}: not a CSV line ({exc})") from None
    lines = [n + skipped for n in lines]
    cut_end = last_is_data and not text.endswith(("\n", "\r"))
    width = len(header)
    for i, r in enumerate(rows):
        _check_width(path, header, r, lines[i], i, last=cut_end and i == len(rows) - 1)
    if cut_end and width:
        _check_last_value(path, header[-1], rows, lines)
    return header, rows, lines


def split_comments(text: str) -> tuple[int, str]:
    """(number of leading ``#`` lines, the text after them): ``# key = value`` metadata before the
    header row (an estimate's method and epoch) is not part of the table."""
    lines = text.splitlines(keepends=True)
    n = 0
    while n < len(lines) and lines[n].startswith("#"):
        n += 1
    return n, "".join(lines[n:])


def comment_pairs(text: str) -> dict[str, str]:
    """The ``key = value`` pairs of the leading ``#`` lines (other comment lines are ignored)."""
    n, _ = split_comments(text)
    pairs = (line.lstrip("#").split("=", 1) for line in text.splitlines()[:n])
    return {p[0].strip(): p[1].strip() for p in pairs if len(p) == 2 and p[0].strip()}


def _shape(token: str) -> tuple[int, int | None] | None:
    """(mantissa digits, exponent digits or None) of a decimal literal; None for anything else."""
    m = _DECIMAL.match(token)
    if m is None:
        return None
    exp = m.group("exp")
    return sum(c.isdigit() for c in m.group("mant")), None if exp is None else len(exp)


def looks_cut(token: str, above: list[str]) -> str | None:
    """Why ``token`` (the last value of a file without a final line break) looks cut when the same
    column reads ``above`` in the rows before it; None when it looks complete."""
    try:
        float(token)
    except ValueError:
        return "is not a complete number"
    shape = _shape(token)
    shapes = [s for s in (_shape(a) for a in above) if s is not None]
    if shape is None or not shapes:
        return None
    digits, exp = shape
    exps = [e for _, e in shapes]
    if all(e is not None for e in exps):
        if exp is None:
            return "has no exponent where every row above has one"
        if exp < min(e for e in exps if e is not None):
            return "has fewer exponent digits than the rows above"
    if exp is None:
        plain = [d for d, e in shapes if e is None]
        if plain and digits < min(plain):
            return f"has {digits} digits where the rows above have at least {min(plain)}"
    return None


def _check_last_value(path: Path, column: str, rows: list[list[str]], lines: list[int]) -> None:
    above = [r[-1] for r in rows[-1 - NEIGHBOURS : -1]]
    _check_cut_value(path, column, rows[-1][-1], above, len(rows), lines[-1])


# ------------------------------------------------------------------------------ the file in chunks

#: Bytes read from the file at a time; a block is cut after its last line break, so a multi-byte
#: UTF-8 character or a CR LF pair never straddles two blocks.
BLOCK_BYTES = 1 << 20


class _TextState:
    """What the line reader knows of the file so far: the last character (a cut last line)."""

    last_char = ""


def _lines(path: Path, fh: BinaryIO, state: _TextState, error: type[ValueError]) -> Iterator[str]:
    """The file's lines (as ``StringIO(text, newline="")`` splits them), decoded block by block with
    the checks of :func:`decode`; byte offsets and lines count from the start of the file."""
    return itertools.chain.from_iterable(_blocks(path, fh, state, error))


def _blocks(path: Path, fh: BinaryIO, state: _TextState, error: type[ValueError]) -> Iterator[StringIO]:
    offset = newlines = 0
    carry = b""
    first = True
    while True:
        block = fh.read(BLOCK_BYTES)
        data = carry + block
        if first:
            if len(data) < 4 and block:
                carry = data  # the checks of the first bytes need four of them (or the whole file)
                continue
            first = False
            if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
                raise error(f"{path}: UTF-16 text (byte-order mark at byte offset 0); save the file as UTF-8")
            if data[:4] == b"PAR1":
                raise error(f"{path}: a Parquet file (it starts with PAR1), not CSV text; name it .parquet")
            if data.startswith(_BOM):
                data, offset = data[len(_BOM) :], len(_BOM)
        cut = len(data) if not block else data.rfind(b"\n") + 1
        if block and cut == 0:
            carry = data  # a line longer than a block: read on
            continue
        piece, carry = data[:cut], data[cut:]
        nul = piece.find(b"\x00")
        if nul >= 0:
            line = newlines + piece.count(b"\n", 0, nul) + 1
            raise error(f"{path}:{line}: byte offset {offset + nul}: a NUL byte, binary data, not text")
        try:
            text = piece.decode("utf-8")
        except UnicodeDecodeError as exc:
            off = offset + exc.start
            line = newlines + piece.count(b"\n", 0, exc.start) + 1
            raise error(
                f"{path}:{line}: byte offset {off}: byte 0x{piece[exc.start]:02X} is not UTF-8 text "
                f"({exc.reason}); save the file as UTF-8"
            ) from None
        offset += cut
        newlines += piece.count(b"\n")
        if text:
            state.last_char = text[-1]
        yield StringIO(text, newline="")
        if not block:
            return


def parse_chunks(
    path: Path, chunk_rows: int, error: type[ValueError] = TelemetryError
) -> Iterator[tuple[list[str], list[list[str]], list[int]]]:
    """:func:`parse` of the file at ``path`` (read as :func:`decode` reads it) in chunks of at most
    ``chunk_rows`` data rows: (header, rows, their file lines) per chunk, at least one chunk (empty
    when the file has no data row). Every check and message of :func:`decode` and :func:`parse`;
    only a file with several faults may see another one named first (the first in file order)."""
    state = _TextState()
    with open(path, "rb") as fh:
        lines = _lines(path, fh, state, error)
        skipped = 0
        first_line = next(lines, None)
        while first_line is not None and first_line.startswith("#"):
            skipped += 1
            first_line = next(lines, None)
        body = lines if first_line is None else itertools.chain([first_line], lines)
        reader = csv.reader(body)
        try:
            try:
                header = [h.strip() for h in next(reader)]
            except StopIteration:
                raise TelemetryError(f"{path}: empty file (no header row)") from None
            width = len(header)
            above: deque[str] = deque(maxlen=NEIGHBOURS)  # the last column of the rows before
            rows: list[list[str]] = []
            starts: list[int] = []
            prev = reader.line_num
            n_rows = 0
            yielded = last_is_data = False
            add_row, add_start = rows.append, starts.append
            base = 1 + skipped  # a row starts on the line after the previous record's last
            for r in reader:
                if r and (r[0].strip() or any(map(str.strip, r))):
                    last_is_data = True
                    add_row(r)
                    add_start(prev + base)
                    if len(rows) > chunk_rows:
                        # The newest row waits for the next chunk: only the file's last row is judged as such.
                        held, held_start = rows.pop(), starts.pop()
                        _check_widths(path, header, rows, starts, n_rows, cut_end=False)
                        above.extend(x[-1] for x in rows[-NEIGHBOURS:])
                        yield header, rows, starts
                        n_rows += len(rows)
                        yielded = True
                        rows, starts = [held], [held_start]
                        add_row, add_start = rows.append, starts.append
                else:
                    last_is_data = False
                prev = reader.line_num
        except csv.Error as exc:
            raise TelemetryError(f"{path}:{reader.line_num + skipped}: not a CSV line ({exc})") from None
        cut_end = last_is_data and state.last_char not in ("\n", "\r")
        _check_widths(path, header, rows, starts, n_rows, cut_end)
        if rows and cut_end and width:
            neighbours = [*above, *(x[-1] for x in rows[:-1])][-NEIGHBOURS:]
            _check_cut_value(path, header[-1], rows[-1][-1], neighbours, n_rows + len(rows), starts[-1])
        if rows or not yielded:
            yield header, rows, starts


def _check_widths(
    path: Path, header: list[str], rows: list[list[str]], starts: list[int], n0: int, cut_end: bool
) -> None:
    """The field counts of a chunk of rows (the first is data row ``n0``, 0-based; the last is the
    file's last when ``cut_end``, the file not ending with a line break)."""
    width = len(header)
    for i in (i for i, r in enumerate(rows) if len(r) != width):
        _check_width(path, header, rows[i], starts[i], n0 + i, last=cut_end and i == len(rows) - 1)


def _check_width(path: Path, header: list[str], r: list[str], line: int, index: int, last: bool) -> None:
    """The field count of data row ``index`` (0-based) against the header's (:func:`parse`)."""
    width = len(header)
    if len(r) == width:
        return
    if last and len(r) < width:
        raise TelemetryError(
            f"{path}:{line}: row {index + 1}, column {header[len(r)]}: missing; the last line has "
            f"{len(r)} of {width} fields and the file does not end with a line break (cut short?)"
        )
    raise TelemetryError(f"{path}:{line}: row {index + 1} has {len(r)} fields, the header has {width}")


def _check_cut_value(path: Path, column: str, token: str, above: list[str], row: int, line: int) -> None:
    why = looks_cut(token, above)
    if why is not None:
        example = f" (e.g. {above[-1].strip()!r})" if above else ""
        raise TelemetryError(
            f"{path}:{line}: row {row}, column {column}: {token.strip()!r} {why}{example}, and the file "
            "does not end with a line break: the last line looks cut (if the value is complete, end the file "
            "with a line break)"
        )
