"""An MCAP file's records checked before rosbags reads it: every length against the bytes
there are, every checksum the file carries, and the summary against the data.

rosbags' MCAP reader trusts the file: it reads a record of whatever length the length
field says (a damaged field of 3 GB is an allocation, or an ``OverflowError``), it skips a
chunk's checksum when the field is 0 (as rosbags' own writer leaves it), it seeks through
the summary's chunk index without checking it against the chunks, and it drops, without a
word, a message whose channel or time the damage changed. ``check_mcap`` walks the file
once, in bounded memory (one chunk at a time) and time (linear in the file), and raises a
``TraceError`` naming the record's byte offset for:

- a record whose length runs past the end of the file, or past its chunk;
- a chunk that does not decompress to the size it declares (decompression stops there:
  a declared size is never allocated), or whose CRC-32 does not match its data;
- a data section or summary whose CRC-32 (DataEnd, Footer) does not match, where the
  file has one (``rvspec simulate --mcap`` writes all three kinds);
- a message of a channel never defined, or outside its chunk's time range;
- a summary whose chunk index, schemas, channels or statistics disagree with the data.

A field of 0 means "no checksum" in MCAP: such a file is checked for structure only, and
damage inside a message's bytes can go unnoticed (as in a ROS 1 bag or a sqlite3 bag,
which carry no checksums at all).
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

from rvspec.errors import TraceError

MAGIC = b"\x89MCAP0\r\n"
MAX_CHUNK_BYTES = 1 << 30  # a chunk that decompresses to more is refused, not read
_FOOTER_LENGTH = 20
_HEADER, _FOOTER, _SCHEMA, _CHANNEL, _MESSAGE, _CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
_CHUNK_INDEX, _STATISTICS, _DATA_END = 0x08, 0x0B, 0x0F
_IN_CHUNKS = (_SCHEMA, _CHANNEL, _MESSAGE)
_BLOCK = 1 << 20
_RECORD_HEAD = struct.Struct("<BQ")
_MESSAGE_HEAD = struct.Struct("<HIQ")


class _NotMcap(Exception):
    pass


class _Damage(Exception):
    def __init__(self, message: str, offset: int):
        super().__init__(message)
        self.message, self.offset = message, offset


def check_mcap(path: Path, shown: str) -> None:
    """Raise a TraceError (file ``shown``) if the MCAP file ``path`` is damaged."""
    try:
        with open(path, "rb") as f:
            _Walk(f, path.stat().st_size).run()
    except _NotMcap:
        raise TraceError("cannot read the bag: not an MCAP file (it does not start with the "
                         "MCAP magic bytes)", shown) from None
    except _Damage as e:
        raise TraceError(f"damaged MCAP file: {e.message} (at byte offset {e.offset})",
                         shown) from None
    except OSError as e:
        raise TraceError(f"cannot read trace: {e.strerror}", shown) from None


def _u(fmt: str, data: bytes, offset: int, where: int, what: str):
    try:
        return struct.unpack_from(fmt, data, offset)
    except struct.error:
        raise _Damage(f"{what} is cut short", where) from None


def _string(data: bytes, offset: int, where: int, what: str) -> tuple[bytes, int]:
    (n,) = _u("<I", data, offset, where, what)
    end = offset + 4 + n
    if end > len(data):
        raise _Damage(f"{what} of {n} bytes runs past its record", where)
    return data[offset + 4:end], end


def _decompress(compression: bytes, data: bytes, size: int, where: int) -> bytes:
    """The chunk's records, at most ``size`` + 1 bytes of them whatever the data say."""
    if compression == b"":
        return data
    try:
        if compression == b"zstd":
            try:
                from compression import zstd  # Python 3.14
            except ImportError:
                from backports import zstd
            out = zstd.ZstdDecompressor().decompress(data, max_length=size + 1)
        elif compression == b"lz4":
            import lz4.frame

            out = lz4.frame.LZ4FrameDecompressor().decompress(data, max_length=size + 1)
        else:
            raise _Damage(f"a chunk compressed with {compression[:40]!r} (rvspec reads "
                          "none, lz4 and zstd)", where)
    except ImportError as e:
        raise _Damage(f"a chunk compressed with {compression.decode()} needs {e.name}",
                      where) from None
    except _Damage:
        raise
    except Exception as e:  # noqa: BLE001 - the decompressors' errors are of many kinds
        raise _Damage(f"the chunk does not decompress ({compression.decode()}: {e})",
                      where) from None
    return out


class _Walk:
    """One pass over the records (see the module docstring)."""

    def __init__(self, f, size: int):
        self.f, self.size = f, size
        self.schemas: dict[int, bytes] = {}
        self.channels: dict[int, bytes] = {}
        self.chunks: dict[int, tuple] = {}  # offset -> (length, start, end, compression,
        #                                      compressed size, uncompressed size)
        self.messages: dict[int, int] = {}  # channel -> count
        self.boundaries: set[int] = set()

    def read(self, offset: int, n: int) -> bytes:
        self.f.seek(offset)
        data = self.f.read(n)
        if len(data) != n:
            raise _Damage(f"the file ends {n - len(data)} bytes early", offset)
        return data

    def run(self) -> None:
        size = self.size
        if size < len(MAGIC) or self.read(0, len(MAGIC)) != MAGIC:
            raise _NotMcap
        footer_at = size - len(MAGIC) - 9 - _FOOTER_LENGTH
        if footer_at < len(MAGIC) or self.read(size - len(MAGIC), len(MAGIC)) != MAGIC:
            raise _Damage("it does not end with the MCAP magic bytes (cut short?)",
                          max(0, size - len(MAGIC)))
        footer = self.read(footer_at, 9 + _FOOTER_LENGTH)
        op, length, summary_start, summary_offsets, summary_crc = struct.unpack(
            "<BQQQI", footer)
        if op != _FOOTER or length != _FOOTER_LENGTH:
            raise _Damage("the footer record is not where the file's end puts it", footer_at)
        if summary_start and not len(MAGIC) < summary_start <= footer_at:
            raise _Damage(f"the footer's summary offset {summary_start} is outside the "
                          "file", footer_at)
        if summary_crc:  # first: the summary's own checks would name its damage less well
            start = summary_start or footer_at
            crc = self.crc(start, footer_at)
            crc = zlib.crc32(footer[:25], crc)
            if crc != summary_crc:
                raise _Damage(f"the summary's checksum does not match: its bytes are not "
                              f"those written (CRC-32 {summary_crc:08x} recorded, "
                              f"{crc:08x} read)", start)
        self.walk(footer_at, summary_start)
        if summary_start and summary_start not in self.boundaries:
            raise _Damage(f"the footer's summary offset {summary_start} is not a record's "
                          "start", footer_at)
        if summary_offsets and summary_offsets not in self.boundaries | {footer_at}:
            raise _Damage(f"the footer's summary offset index {summary_offsets} is not a "
                          "record's start", footer_at)

    def crc(self, start: int, end: int, crc: int = 0) -> int:
        self.f.seek(start)
        while start < end:
            block = self.f.read(min(_BLOCK, end - start))
            if not block:
                raise _Damage("the file ends early", start)
            crc = zlib.crc32(block, crc)
            start += len(block)
        return crc

    def walk(self, end: int, summary_start: int) -> None:
        pos = len(MAGIC)
        data_crc = zlib.crc32(MAGIC)
        in_summary = False
        first = True
        while pos < end:
            self.boundaries.add(pos)
            if summary_start and pos >= summary_start:
                in_summary = True
            if end - pos < 9:
                raise _Damage(f"{end - pos} stray bytes before the footer", pos)
            head = self.read(pos, 9)
            op, length = struct.unpack("<BQ", head)
            left = end - pos - 9
            if length > left:
                raise _Damage(f"a record (opcode 0x{op:02x}) of {length} bytes runs past the "
                              f"end of the file ({left} bytes left before the footer)", pos)
            if first and op != _HEADER:
                raise _Damage(f"the first record has opcode 0x{op:02x}, not a header", pos)
            first = False
            if op == _DATA_END and not in_summary:
                body = self.read(pos + 9, length)
                if length < 4:
                    raise _Damage("the data end record is cut short", pos)
                (recorded,) = struct.unpack_from("<I", body)
                if recorded and recorded != data_crc:
                    raise _Damage(f"the data section's checksum does not match: its bytes "
                                  f"are not those written (CRC-32 {recorded:08x} recorded, "
                                  f"{data_crc:08x} read)", pos)
                in_summary = True
            elif op in (_CHUNK, _SCHEMA, _CHANNEL, _MESSAGE, _CHUNK_INDEX, _STATISTICS):
                body = self.read(pos + 9, length)
                if not in_summary:
                    data_crc = zlib.crc32(body, zlib.crc32(head, data_crc))
                if op == _CHUNK:
                    if in_summary:
                        raise _Damage("a chunk in the summary section", pos)
                    self.chunk(pos, body)
                elif op in (_SCHEMA, _CHANNEL):
                    self.definition(op, body, pos, in_summary)
                elif op == _MESSAGE and not in_summary:
                    self.message(body, pos, None)
                elif op == _CHUNK_INDEX and in_summary:
                    self.chunk_index(body, pos)
                elif op == _STATISTICS and in_summary:
                    self.statistics(body, pos)
            elif not in_summary:
                data_crc = self.crc(pos, pos + 9 + length, data_crc)
            pos += 9 + length
        self.boundaries.add(pos)

    def definition(self, op: int, body: bytes, where: int, in_summary: bool) -> None:
        """A schema or channel: its strings within the record, and one meaning per id
        (the summary's copy equal to the data's)."""
        (ident,) = _u("<H", body, 0, where, "the record")
        table = self.schemas if op == _SCHEMA else self.channels
        kind = "schema" if op == _SCHEMA else "channel"
        if op == _SCHEMA:
            _, i = _string(body, 2, where, "the schema's name")
            _, i = _string(body, i, where, "the schema's encoding")
            _, i = _string(body, i, where, "the schema's data")
        else:
            (schema,) = _u("<H", body, 2, where, "the channel")
            _, i = _string(body, 4, where, "the channel's topic")
            _, i = _string(body, i, where, "the channel's message encoding")
            _, i = _string(body, i, where, "the channel's metadata")
            if schema and schema not in self.schemas:
                raise _Damage(f"channel {ident} names schema {schema}, which is not defined "
                              "before it", where)
        known = table.get(ident)
        if known is not None and known != body:
            raise _Damage(f"{kind} {ident} is defined twice, differently"
                          + (" (in the summary and in the data)" if in_summary else ""), where)
        if in_summary and known is None and self.chunks:
            raise _Damage(f"the summary defines {kind} {ident}, which the data do not", where)
        table[ident] = body

    def chunk(self, where: int, body: bytes) -> None:
        start, end, usize, crc = _u("<QQQI", body, 0, where, "the chunk record")
        compression, i = _string(body, 28, where, "the chunk's compression")
        (clen,) = _u("<Q", body, i, where, "the chunk record")
        records = body[i + 8:i + 8 + clen]
        if len(records) != clen or i + 8 + clen != len(body):
            raise _Damage(f"the chunk's {clen} bytes of records do not fill its record of "
                          f"{len(body)} bytes", where)
        if usize > MAX_CHUNK_BYTES:
            raise _Damage(f"a chunk of {usize} bytes uncompressed (rvspec reads chunks of at "
                          f"most {MAX_CHUNK_BYTES})", where)
        raw = _decompress(compression, records, usize, where)
        if len(raw) != usize:
            raise _Damage(f"the chunk declares {usize} bytes of records and holds "
                          f"{'more' if len(raw) > usize else len(raw)}", where)
        if crc and zlib.crc32(raw) != crc:
            raise _Damage(f"the chunk's checksum does not match: its data are not those "
                          f"written (CRC-32 {crc:08x} recorded, {zlib.crc32(raw):08x} read)",
                          where)
        self.chunks[where] = (9 + len(body), start, end, compression, clen, usize)
        pos = 0
        data_at = where + 9 + i + 8  # the file offset of the records, for the messages
        head, message_head = _RECORD_HEAD.unpack_from, _MESSAGE_HEAD.unpack_from
        channels, counts = self.channels, self.messages
        while pos < usize:
            if usize - pos < 9:
                raise _Damage(f"{usize - pos} stray bytes at the end of the chunk", data_at + pos)
            op, length = head(raw, pos)
            if length > usize - pos - 9:
                raise _Damage(f"a record (opcode 0x{op:02x}) of {length} bytes runs past the "
                              f"end of its chunk", data_at + pos)
            if op == _MESSAGE:
                # self.message's checks, inline (without a copy of the message: one chunk
                # holds thousands)
                channel, _, log_time = message_head(raw, pos + 9) if length >= 22 else \
                    (None, None, None)
                if channel not in channels or not start <= log_time <= end:
                    self.message(raw[pos + 9:pos + 9 + length], data_at + pos, (start, end))
                counts[channel] = counts.get(channel, 0) + 1
            elif op in _IN_CHUNKS:
                self.definition(op, raw[pos + 9:pos + 9 + length], data_at + pos, False)
            else:
                raise _Damage(f"a chunk holds a record of opcode 0x{op:02x} (chunks hold "
                              "schemas, channels and messages)", data_at + pos)
            pos += 9 + length

    def message(self, body: bytes, where: int, times: tuple[int, int] | None) -> None:
        if len(body) < 22:
            raise _Damage(f"a message record of {len(body)} bytes (at least 22)", where)
        channel, _, log_time = struct.unpack_from("<HIQ", body)
        if channel not in self.channels:
            raise _Damage(f"a message of channel {channel}, which is not defined before it",
                          where)
        if times is not None and not times[0] <= log_time <= times[1]:
            raise _Damage(f"a message logged at {log_time} ns, outside its chunk's time "
                          f"range [{times[0]}, {times[1]}]", where)
        self.messages[channel] = self.messages.get(channel, 0) + 1

    def chunk_index(self, body: bytes, where: int) -> None:
        start, end, offset, length = _u("<QQQQ", body, 0, where, "the chunk index")
        table, i = _string(body, 32, where, "the chunk index's message index offsets")
        if len(table) % 10:
            raise _Damage("the chunk index's message index offsets are cut short", where)
        (_index_length,) = _u("<Q", body, i, where, "the chunk index")
        compression, i = _string(body, i + 8, where, "the chunk index's compression")
        clen, usize = _u("<QQ", body, i, where, "the chunk index")
        chunk = self.chunks.get(offset)
        if chunk is None:
            raise _Damage(f"the summary indexes a chunk at byte offset {offset}, where there "
                          "is none", where)
        if chunk != (length, start, end, compression, clen, usize):
            raise _Damage(f"the summary's index of the chunk at byte offset {offset} "
                          "disagrees with the chunk", where)

    def statistics(self, body: bytes, where: int) -> None:
        (count,) = _u("<Q", body, 0, where, "the statistics")
        table, _ = _string(body, 42, where, "the statistics' message counts")
        if len(table) % 10:
            raise _Damage("the statistics' message counts are cut short", where)
        counts = {c: n for c, n in struct.iter_unpack("<HQ", table)}
        seen = {c: n for c, n in self.messages.items() if n}
        if count != sum(seen.values()) or {c: n for c, n in counts.items() if n} != seen:
            raise _Damage(f"the statistics count {count} messages, the chunks hold "
                          f"{sum(seen.values())}", where)
