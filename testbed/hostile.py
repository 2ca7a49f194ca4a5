"""Hostile input for the ingest readers: seed logs, mutations, and the known attack vectors.

* ``seed(name)``: a small clean log written by each format's writer (``indicial.synth.writers``, 4 s of
  ``small_flight``), for the five ``SEEDS`` (DataFlash, tlog, ULog, MCAP with ROS 2 CDR and
  with JSON messages).
* ``mutate(name, data, ops)``: applies mutation operations ``(kind, where, seed)`` to a log's
  bytes, in memory. ``GENERIC`` kinds know nothing of the format (bit flips, cuts, inserted
  garbage, duplicated or swapped chunks, deletions); ``CRAFTED`` kinds know its records
  (a lying header field, a forged record that still passes the format's own checks).
  Every operation is a pure function of its integers, so a hypothesis test and a random
  campaign (``bench.fuzz``) drive the same code and any case can be replayed.
* ``VECTORS``: one fixture per hostile input named in ``../shared/LOG_FORMATS.md`` ("Bad input",
  and those the fuzzing found), each with the outcome the readers must give: a named error, a flagged
  partial log, or a log read by content.
* ``damaged_copies(data, n, seed)``: reproducible random damage of a log's bytes (cuts, bit flips,
  random bursts, zeroed runs), for the readers' "damage never escapes as a library exception".
"""

from __future__ import annotations

import random
import struct
import tempfile
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Final, Literal

import numpy as np
from indicial.ingest.errors import DamagedLog, IngestError, UnknownFormat
from indicial.ingest.formats.dataflash import layout as dataflash
from indicial.ingest.formats.dataflash.walk import index_records
from indicial.ingest.formats.mcap.topics import MAGIC as MCAP_MAGIC
from indicial.ingest.formats.tlog.layout import WANTED as TLOG_WANTED
from indicial.ingest.formats.tlog.layout import message_layout
from indicial.ingest.formats.tlog.read import x25
from indicial.ingest.formats.tlog.walk import tile_records
from indicial.ingest.formats.ulog.definitions import MAGIC as ULOG_MAGIC
from indicial.ingest.px4 import WANTED as PX4_WANTED
from indicial.synth.writers import dataflash as dataflash_writer
from indicial.synth.writers import mcap as mcap_writer
from indicial.synth.writers import tlog as tlog_writer
from indicial.synth.writers import ulog as ulog_writer

from testbed.flights import small_flight

SEEDS: Final = ("dataflash", "tlog", "ulog", "mcap-ros2", "mcap-json")
SUFFIX: Final = {"dataflash": ".bin", "tlog": ".tlog", "ulog": ".ulg", "mcap-ros2": ".mcap", "mcap-json": ".mcap"}
SEED_DURATION_S: Final = 4.0
GENERIC: Final = ("flip", "cut", "insert", "copy", "swap", "zero", "delete", "stamp")
CRAFTED: Final = ("header", "record")
Op = tuple[str, int, int]  # (kind, where: any int, taken modulo the size, seed of what is written)

#: values that break length fields and counters
_INTERESTING: Final = (0, 1, 2, 3, 0x7F, 0x80, 0xFF, 0xFFFF, 0x7FFFFFFF, 0xFFFFFFFF, 2**63, 2**64 - 1)
_SPECIAL_FLOATS: Final = (float("nan"), float("inf"), float("-inf"), 1e38, -0.0, 1e-45)


# --- seeds --------------------------------------------------------------------------------


def _write_seed(name: str, path: Path) -> None:
    flight = small_flight(duration_s=SEED_DURATION_S)
    if name == "dataflash":
        dataflash_writer.write(flight, path)
    elif name == "tlog":
        tlog_writer.write(flight, path)
    elif name == "ulog":
        ulog_writer.write(flight, path)
    else:  # several small chunks, so that damage can hit one of many
        mcap_writer.write(flight, path, encoding=name.split("-")[1], chunk_size=1 << 12)  # type: ignore[arg-type]


@cache
def seed(name: str) -> bytes:
    """The clean seed log ``name`` (one of ``SEEDS``), written by its adapter."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"seed{SUFFIX[name]}"
        _write_seed(name, path)
        return path.read_bytes()


def ulog_messages(data: bytes) -> list[int]:
    """Offsets of the messages of a clean ULog file (after its 16-byte header)."""
    starts, pos = [], 16
    while pos + 3 <= len(data):
        starts.append(pos)
        pos += 3 + struct.unpack_from("<H", data, pos)[0]
    return starts


def mcap_records(data: bytes) -> list[int]:
    """Offsets of the top-level records of a clean MCAP file (after its leading magic)."""
    starts, pos = [], 8
    while pos + 9 <= len(data):
        starts.append(pos)
        pos += 9 + struct.unpack_from("<Q", data, pos + 1)[0]
    return starts


@cache
def record_starts(name: str) -> tuple[int, ...]:
    """Byte offsets where the seed's records (messages, packets, top-level MCAP records) start."""
    return starts_of(name, seed(name))


def starts_of(name: str, data: bytes) -> tuple[int, ...]:
    """Byte offsets where the records of the clean log ``data`` of format ``name`` start."""
    if name == "dataflash":
        return tuple(index_records(data, "seed").starts.tolist())
    if name == "tlog":
        return tuple(tile_records(data).tolist())  # type: ignore[union-attr]
    return tuple(ulog_messages(data) if name == "ulog" else mcap_records(data))


# --- generic mutations --------------------------------------------------------------------------


def _generic(d: bytearray, kind: str, where: int, rng: random.Random) -> bytearray:
    """One format-blind mutation of ``d`` at ``where`` (already within the data)."""
    n = len(d)
    if kind == "flip":
        d[where] ^= 1 << rng.randrange(8)
    elif kind == "cut":
        del d[where:]
    elif kind == "insert":
        d[where:where] = rng.randbytes(rng.randint(1, 64))
    elif kind == "copy":
        src = rng.randrange(n)
        d[where:where] = d[src:src + rng.randint(1, 512)]
    elif kind == "swap":
        length, other = rng.randint(1, 256), rng.randrange(n)
        a, b = sorted((where, other))
        if b - a >= length:
            d[a:a + length], d[b:b + length] = d[b:b + length], d[a:a + length]
    elif kind == "zero":
        length = rng.randint(1, 64)
        d[where:where + length] = bytes(len(d[where:where + length]))
    elif kind == "delete":
        del d[where:where + rng.randint(1, 256)]
    elif kind == "stamp":  # an interesting integer over whatever is there
        width = rng.choice((1, 2, 4, 8))
        d[where:where + width] = (rng.choice(_INTERESTING) % 2 ** (8 * width)).to_bytes(width, "little")
    else:
        raise ValueError(f"{kind=} is not a mutation; kinds are {', '.join(GENERIC + CRAFTED)}")
    return d


# --- crafted mutations: DataFlash -----------------------------------------------------------------

_DF_SIZES: Final = {"a": 64, "b": 1, "B": 1, "g": 2, "h": 2, "H": 2, "i": 4, "I": 4, "f": 4, "d": 8, "n": 4,
                    "N": 16, "Z": 64, "c": 2, "C": 2, "e": 4, "E": 4, "L": 4, "M": 1, "q": 8, "Q": 8}
_DF_SAME_SIZE: Final = {c: "".join(o for o, s in _DF_SIZES.items() if s == size) for c, size in _DF_SIZES.items()}
_DF_NAMES: Final = (*dataflash.WANTED, "FMTU", "UNIT", "MULT", "XKF1")
_DF_COLUMNS: Final = ("TimeUS", "I", "Name", "Value", "Message", "FmtType", "UnitIds", "GyrY", "Pitch", "C2", "Alt")


def _df_fmt(rng: random.Random) -> bytes:
    """A FMT record for a wanted (or other) name with a random layout, its length usually right."""
    chars = "".join(rng.choice(tuple(_DF_SIZES)) for _ in range(rng.randint(1, 6)))
    columns = ",".join(rng.sample(_DF_COLUMNS, len(chars)))
    length = 3 + sum(_DF_SIZES[c] for c in chars)
    if rng.random() < 0.1:
        length = rng.choice((0, 1, 2, 3, length - 1, length + 1, 255)) & 0xFF
    mtype = rng.choice((rng.randrange(256), 200, 201))
    return dataflash.FMT_HEAD + struct.pack("<BB4s16s64s", mtype, length & 0xFF, rng.choice(_DF_NAMES).encode(),
                                             chars.encode(), columns.encode())


def _df_records(rng: random.Random, fmt: bytes) -> bytes:
    """A few records of the type ``fmt`` defines, random payloads (special floats among them)."""
    mtype, length = fmt[3], fmt[4]
    out = bytearray(fmt)
    for _ in range(rng.randint(0, 4)):
        payload = bytearray(rng.randbytes(max(length - 3, 0)))
        for i in range(0, len(payload) - 3, 4):
            if rng.random() < 0.3:
                payload[i:i + 4] = struct.pack("<f", rng.choice(_SPECIAL_FLOATS))
        out += dataflash.MAGIC + bytes([mtype]) + payload
    return bytes(out)


def _df_header(d: bytearray, at: int, rng: random.Random) -> None:
    """A lying field in the record at ``at``: for an FMT its length, type, name or one format
    character (replaced by one of the same size, so that the length still agrees)."""
    if d[at + 2:at + 3] != b"\x80" or at + 89 > len(d):
        d[at + 2] = rng.choice((rng.randrange(256), 128))
        return
    field = rng.randrange(4)
    if field == 0:
        d[at + 4] = rng.choice((0, 1, 2, 3, d[at + 4] - 1, d[at + 4] + 1, 255)) & 0xFF
    elif field == 1:
        d[at + 3] = rng.randrange(256)
    elif field == 2:
        d[at + 5:at + 9] = rng.choice(_DF_NAMES).encode().ljust(4, b"\0")
    else:
        fmt = dataflash.fixed_string(bytes(d[at + 9:at + 25]))
        if fmt:
            i = rng.randrange(len(fmt))
            d[at + 9 + i] = ord(rng.choice(_DF_SAME_SIZE.get(fmt[i], fmt[i])))


# --- crafted mutations: tlog ------------------------------------------------------------------------


def _tlog_packet(rng: random.Random, stamp_us: int) -> bytes:
    """A MAVLink packet of a wanted message id with a random payload and a valid CRC."""
    layout = message_layout(rng.choice(TLOG_WANTED))
    size = layout.dtype.itemsize
    plen = rng.choice((0, 1, size // 2, size, size, min(size + 7, 255)))
    payload = bytearray(rng.randbytes(plen))
    for i in range(0, plen - 3, 4):
        if rng.random() < 0.2:
            payload[i:i + 4] = struct.pack("<f", rng.choice(_SPECIAL_FLOATS))
    sysid = rng.choice((1, 1, 1, 2, 255))
    if layout.msgid > 255 or rng.random() < 0.7:
        head = bytes([plen, 0, 0, rng.randrange(256), sysid, 1]) + layout.msgid.to_bytes(3, "little")
        magic = b"\xfd"
    else:
        head, magic = bytes([plen, rng.randrange(256), sysid, 1, layout.msgid]), b"\xfe"
    body = head + bytes(payload)
    crc = int(x25(np.frombuffer(body, np.uint8)[None, :], layout.crc_extra)[0])
    return struct.pack(">Q", stamp_us % 2**64) + magic + body + struct.pack("<H", crc)


def _tlog_header(d: bytearray, at: int, rng: random.Random) -> None:
    """A lying field in the record at ``at``: length, magic, flags, message id or receive time."""
    field = rng.randrange(5)
    if at + 18 > len(d):
        return
    if field == 0:
        d[at + 9] = rng.choice((0, 1, 255, (d[at + 9] + rng.randint(1, 40)) & 0xFF))
    elif field == 1:
        d[at + 8] = rng.choice((0xFD, 0xFE, rng.randrange(256)))
    elif field == 2:
        d[at + 10] = rng.choice((1, 0xFF, rng.randrange(256)))  # MAVLink 2: signed
    elif field == 3:
        d[at + 15:at + 18] = rng.randrange(2**24).to_bytes(3, "little")
    else:
        d[at:at + 8] = rng.choice((0, 2**64 - 1, rng.randrange(2**64))).to_bytes(8, "big")


# --- crafted mutations: ULog ------------------------------------------------------------------------

_ULOG_TYPES: Final = (*("uint8_t", "int32_t", "uint64_t", "float", "double", "char", "bool"), "a", "b", "nope")
_ULOG_COUNTS: Final = ("", "[0]", "[1]", "[3]", "[65535]", "[6_5535]", "[+3]", "[ 3]", "[-1]", "[99999999]")


def _ulog_message(rng: random.Random) -> bytes:
    """A format (nested, huge, self-referencing, oddly counted), subscription, data or string message."""
    kind = rng.choice("FFFAADL")
    if kind == "F":
        name = rng.choice(("a", "b", *PX4_WANTED[:3]))
        decls = [f"{rng.choice(_ULOG_TYPES)}{rng.choice(_ULOG_COUNTS)} f{i}" for i in range(rng.randint(0, 4))]
        body = f"{name}:uint64_t timestamp;{';'.join(decls)};".encode()
    elif kind == "A":
        body = struct.pack("<BH", rng.randrange(3), rng.randrange(8)) + rng.choice(("a", "b", *PX4_WANTED)).encode()
    elif kind == "D":
        body = struct.pack("<H", rng.randrange(8)) + rng.randbytes(rng.randint(0, 80))
    else:
        body = struct.pack("<BQ", rng.randrange(256), rng.randrange(2**64)) + rng.randbytes(rng.randint(0, 30))
    return struct.pack("<HB", len(body), ord(kind)) + body


def _ulog_header(d: bytearray, at: int, rng: random.Random) -> None:
    """A lying message size or type in the message at ``at``."""
    if at + 3 > len(d):
        return
    if rng.random() < 0.5:
        d[at:at + 2] = rng.choice((0, 1, 2, 0xFFFF, 10001, rng.randrange(2**16))).to_bytes(2, "little")
    else:
        d[at + 2] = rng.choice((0, *b"FIMPQBADLCSOR", rng.randrange(256)))


# --- crafted mutations: MCAP ------------------------------------------------------------------------


def _mcap_record(rng: random.Random) -> bytes:
    """A top-level record: a chunk declaring any size (zstd, lz4 or none), or any opcode with junk."""
    if rng.random() < 0.5:
        inner = rng.randbytes(rng.randint(0, 200))
        compression, data = rng.choice((("zstd", None), ("lz4", None), ("", inner), ("bz2", inner)))
        if data is None:
            if compression == "zstd":
                import zstandard

                data = zstandard.ZstdCompressor().compress(inner)
            else:
                import lz4.frame

                data = lz4.frame.compress(inner)
        declared = rng.choice((len(inner), 0, 2**31, 2**63, rng.randrange(2**20)))
        body = struct.pack("<QQQI", 0, 0, declared, rng.choice((0, zlib.crc32(inner))))
        body += struct.pack("<I", len(compression)) + compression.encode() + struct.pack("<Q", len(data)) + data
        return b"\x06" + struct.pack("<Q", len(body)) + body
    body = rng.randbytes(rng.randint(0, 64))
    return bytes([rng.randrange(1, 20)]) + struct.pack("<Q", len(body)) + body


def _mcap_header(d: bytearray, at: int, rng: random.Random) -> None:
    """A lying opcode or length in the record at ``at``; for a chunk, its declared size, CRC or
    compression."""
    if at + 9 > len(d):
        return
    field = rng.randrange(4) if d[at] == 0x06 and at + 9 + 40 <= len(d) else rng.randrange(2)
    if field == 0:
        d[at] = rng.randrange(256)
    elif field == 1:
        old = int.from_bytes(d[at + 1:at + 9], "little")
        d[at + 1:at + 9] = (rng.choice((0, old - 1, old + 1, 2**63, 2**64 - 1)) % 2**64).to_bytes(8, "little")
    elif field == 2:  # uncompressed_size, then uncompressed_crc
        d[at + 25:at + 33] = rng.choice((0, 2**30 + 1, 2**62, rng.randrange(2**24))).to_bytes(8, "little")
    else:
        d[at + 33:at + 37] = rng.randbytes(4)


_CRAFT: Final = {
    "dataflash": (_df_header, lambda rng, d, at: _df_records(rng, _df_fmt(rng))),
    "tlog": (_tlog_header, lambda rng, d, at: _tlog_packet(rng, int.from_bytes(d[at:at + 8], "big")
                                                           + rng.randint(-10**6, 10**6))),
    "ulog": (_ulog_header, lambda rng, d, at: _ulog_message(rng)),
    "mcap-ros2": (_mcap_header, lambda rng, d, at: _mcap_record(rng)),
    "mcap-json": (_mcap_header, lambda rng, d, at: _mcap_record(rng)),
}


def mutate(name: str, data: bytes, ops: Sequence[Op], starts: Sequence[int] | None = None) -> bytes:
    """``data`` (the seed ``name`` or a mutation of it) after ``ops`` in order.

    Each op is ``(kind, where, seed)``: ``where`` is taken modulo the current size (crafted
    kinds: modulo the seed's record count, a record boundary), ``seed`` draws everything else.
    ``starts`` are the record offsets crafted kinds aim at: the seed's by default, or those
    of another clean log of the same format (``starts_of``) when ``data`` is one.
    """
    d = bytearray(data)
    header, record = _CRAFT[name]
    starts = record_starts(name) if starts is None else starts
    for kind, where, op_seed in ops:
        rng = random.Random(op_seed)
        if not d:
            break
        if kind in GENERIC:
            d = _generic(d, kind, where % len(d), rng)
            continue
        at = starts[where % len(starts)]
        if at >= len(d):
            continue
        if kind == "header":
            header(d, at, rng)
        elif kind == "record":
            d[at:at] = record(rng, d, at)
        else:
            raise ValueError(f"{kind=} is not a mutation; kinds are {', '.join(GENERIC + CRAFTED)}")
    return bytes(d)


def random_ops(rng: random.Random, *, crafted: float = 0.4, most: int = 4) -> list[Op]:
    """1 to ``most`` random operations, a share ``crafted`` of them format-aware."""
    return [(rng.choice(CRAFTED if rng.random() < crafted else GENERIC), rng.randrange(2**31), rng.randrange(2**31))
            for _ in range(rng.randint(1, most))]


# --- the known vectors -----------------------------------------------------------------------------

Outcome = Literal["error", "partial", "read"]


@dataclass(frozen=True, kw_only=True)
class Vector:
    """One hostile input and what the readers must make of it.

    ``outcome``: "error" raises ``error`` with a message matching ``match``; "partial" returns
    a log with ``partial`` set, issues, and one UserWarning matching ``match``; "read"
    returns a log (``match`` then matches its format name, or its issues when it has any).
    """

    name: str
    reader: str  # the format whose reader meets it, or "any"
    what: str  # the bad input, in words (for the README table)
    make: Callable[[Path], Path]  # builds the input inside a folder; returns the path to open
    outcome: Outcome
    match: str
    error: type[IngestError] = DamagedLog


def _file(suffix: str, build: Callable[[], bytes]) -> Callable[[Path], Path]:
    def make(folder: Path) -> Path:
        path = folder / f"hostile{suffix}"
        path.write_bytes(build())
        return path
    return make


def _fmt_at(data: bytes, name: str) -> int:
    """Offset of the FMT record defining ``name`` in a DataFlash seed (the writer puts FMTs first)."""
    for at in record_starts("dataflash"):
        if data[at + 2] == 0x80 and data[at + 5:at + 9].rstrip(b"\0") == name.encode():
            return at
    raise ValueError(f"no FMT for {name}")


def _df_fmt_length(length: int) -> bytes:
    d = bytearray(seed("dataflash"))
    d[_fmt_at(bytes(d), "AOA") + 4] = length  # AOA is "Qff": 19 bytes with the header
    return bytes(d)


def _middle(name: str) -> int:
    starts = record_starts(name)
    return starts[len(starts) // 2]


def df_unknown_type_mid_file() -> bytes:
    """A 40-byte record of type 200, which no FMT defines, halfway through the seed."""
    d, at = seed("dataflash"), _middle("dataflash")
    return d[:at] + dataflash.MAGIC + bytes([200]) + bytes(range(37)) + d[at:]


def _df_fmt_redefined() -> bytes:
    d, at = bytearray(seed("dataflash")), _middle("dataflash")
    fmt = bytearray(d[_fmt_at(bytes(d), "ATT"):_fmt_at(bytes(d), "ATT") + 89])
    fmt[9:9 + 10] = b"f" * 10  # same type, another layout (10 floats: 43 bytes)
    fmt[4] = 43
    return bytes(d[:at] + fmt + d[at:])


def _df_parm_layout() -> bytes:
    d = bytearray(seed("dataflash"))
    at = _fmt_at(bytes(d), "PARM")  # "QNff" -> "QNnf": Value becomes a 4-character string, same length
    d[at + 9:at + 13] = b"QNnf"
    return bytes(d)


def df_log(*formats: tuple[int, str, str, str], records: Sequence[tuple[int, bytes]] = ()) -> bytes:
    """A DataFlash log from scratch: FMT-for-FMT, the ``(type, name, format, columns)`` FMTs,
    then the ``(type, payload)`` records (payloads padded or cut to their FMT's length)."""
    lengths = {128: 89}
    out = bytearray(seed("dataflash")[:89])  # the writer's FMT-for-FMT comes first
    for mtype, name, fmt, columns in formats:
        lengths[mtype] = 3 + sum(_DF_SIZES[c] for c in fmt)
        out += dataflash.FMT_HEAD + struct.pack("<BB4s16s64s", mtype, lengths[mtype], name.encode(), fmt.encode(),
                                                 columns.encode())
    for mtype, payload in records:
        out += dataflash.MAGIC + bytes([mtype]) + payload.ljust(lengths[mtype] - 3, b"\0")[:lengths[mtype] - 3]
    return bytes(out)


def _df_fmtu_nan_type() -> bytes:
    """FMTU whose FmtType is a float, NaN in its one record."""
    return df_log((200, "IMU", "QB", "TimeUS,I"), (201, "FMTU", "QfNN", "TimeUS,FmtType,UnitIds,MultIds"),
                  records=[(201, struct.pack("<Qf16s", 1, float("nan"), b"s#")), (200, struct.pack("<QB", 1, 0))])


def _df_float_instance() -> bytes:
    """FMTU marking a float field the instance column, NaN in the record."""
    return df_log((200, "IMU", "Qf", "TimeUS,I"), (201, "FMTU", "QBNN", "TimeUS,FmtType,UnitIds,MultIds"),
                  records=[(201, struct.pack("<QB16s", 1, 200, b"s#")), (200, struct.pack("<Qf", 1, float("nan")))])


def _tlog_records() -> list[tuple[int, int]]:
    starts = record_starts("tlog")
    return list(zip(starts, np.diff([*starts, len(seed("tlog"))]).tolist()))


def tlog_swallowing_length() -> bytes:
    """An (unsigned MAVLink 2) packet whose length byte claims the next record too: the records
    still chain from byte 0 to the end, so only the CRC can catch it."""
    d = bytearray(seed("tlog"))
    records = _tlog_records()
    k = next(i for i in range(len(records) // 2, len(records) - 1)
             if d[records[i][0] + 9] + records[i + 1][1] <= 255 and d[records[i][0] + 10] & 1 == 0)
    d[records[k][0] + 9] += records[k + 1][1]
    return bytes(d)


def _tlog_length_255() -> bytes:
    d = bytearray(seed("tlog"))
    d[_middle("tlog") + 9] = 255
    return bytes(d)


def _tlog_garbage() -> bytes:
    d, at = seed("tlog"), _middle("tlog")
    return d[:at] + bytes(range(256)) * 2 + d[at:]


def tlog_garbage_everywhere(copies: int = 64, every: int = 250) -> bytes:
    """About 2 MB of telemetry with a junk byte after every ``every`` bytes (a noisy link):
    each one costs a resynchronisation, which must not rescan the rest of the file."""
    d = seed("tlog") * copies
    return b"".join(d[i:i + every] + b"\x00" for i in range(0, len(d), every))


def _tlog_crc() -> bytes:
    d = bytearray(seed("tlog"))
    at = _middle("tlog")
    d[at + 8 + 10 + 2] ^= 0x40  # a payload byte
    return bytes(d)


def ulog_crafted(formats: Sequence[bytes], subscribe: bytes, *, repeat: int = 1) -> bytes:
    """A minimal ULog: header, the given format messages and ``repeat`` subscriptions to one."""
    msgs = [struct.pack("<HB", len(f), ord("F")) + f for f in formats]
    msgs += [struct.pack("<HB", 3 + len(subscribe), ord("A")) + struct.pack("<BH", 0, 0) + subscribe] * repeat
    return ULOG_MAGIC + b"\x01" + bytes(8) + b"".join(msgs)


def _ulog_bad_header_near_end() -> bytes:
    """The last definition message's header zeroed, and the file cut at the data section:
    pyulog's definitions loop steps back a byte at a time there and never ends."""
    d = seed("ulog")
    starts = ulog_messages(d)
    first_data = next(at for at in starts if d[at + 2] == ord("A"))
    last = starts[starts.index(first_data) - 1]
    return d[:last] + struct.pack("<HB", 0, 0) + d[last + 3:first_data]


def _flip_payload(name: str) -> bytes:
    d = bytearray(seed(name))
    d[_middle(name) + 12] ^= 0x10  # a data byte well inside a record
    return bytes(d)


def _half(name: str) -> bytes:
    d = seed(name)
    return d[:len(d) // 2 + 1]


def _mcap_chunks(data: bytes) -> list[int]:
    return [at for at in mcap_records(data) if data[at] == 0x06]


def _mcap_huge_chunk() -> bytes:
    d = bytearray(seed("mcap-ros2"))
    at = _mcap_chunks(bytes(d))[1]
    d[at + 25:at + 33] = struct.pack("<Q", 1 << 62)  # uncompressed_size
    return bytes(d)


def mcap_zstd_bomb(declared: int = 1 << 30) -> bytes:
    """A 33 KB MCAP whose one chunk inflates to ``declared`` bytes of zeros (empty records)."""
    import zstandard

    stream, zeros = zstandard.ZstdCompressor().compressobj(), bytes(1 << 20)
    comp = b"".join(stream.compress(zeros[:min(1 << 20, declared - i)]) for i in range(0, declared, 1 << 20))
    comp += stream.flush()
    body = struct.pack("<QQQI", 0, 0, declared, 0) + struct.pack("<I", 4) + b"zstd"
    body += struct.pack("<Q", len(comp)) + comp
    header = b"\x01" + struct.pack("<Q", 8) + struct.pack("<II", 0, 0)
    footer = b"\x02" + struct.pack("<Q", 20) + bytes(20)
    return MCAP_MAGIC + header + b"\x06" + struct.pack("<Q", len(body)) + body + footer + MCAP_MAGIC


@cache
def _uncompressed_mcap() -> bytes:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "plain.mcap"
        mcap_writer.write(small_flight(duration_s=SEED_DURATION_S), path, compression="none", chunk_size=1 << 12)
        return path.read_bytes()


def _mcap_bad_crc() -> bytes:
    d = bytearray(_uncompressed_mcap())
    d[_mcap_chunks(bytes(d))[2] + 200] ^= 0x01  # a byte inside the chunk's records: only the CRC can tell
    return bytes(d)


def _mcap_wrong_magic() -> bytes:
    return b"\x89MCAP1\r\n" + seed("mcap-ros2")[8:]


def _mcap_bad_trailing_magic() -> bytes:
    return seed("mcap-ros2")[:-8] + b"\x00" * 8


def _folder(folder: Path) -> Path:
    (folder / "a_directory.bin").mkdir(exist_ok=True)
    return folder / "a_directory.bin"


def _all_formats() -> list[Vector]:
    """Zero-length, 16-byte and wrongly named files, for each format."""
    vectors = []
    for name in ("dataflash", "tlog", "ulog", "mcap-ros2"):
        suffix = SUFFIX[name]
        vectors += [
            Vector(name=f"empty{suffix}", reader="any", what=f"zero-length file named {suffix}",
                   make=_file(suffix, lambda: b""), outcome="error", error=UnknownFormat, match="is empty"),
            Vector(name=f"16-bytes-of-{name}", reader=name.split("-")[0], what=f"the first 16 bytes of a {name} log",
                   make=_file(suffix, lambda n=name: seed(n)[:16]), outcome="error",
                   match="truncated|nothing readable|nothing but a ULog header"),
        ]
    others = {"dataflash": ".ulg", "tlog": ".mcap", "ulog": ".bin", "mcap-ros2": ".tlog"}
    for name, wrong in others.items():
        fmt = name.split("-")[0]
        vectors.append(Vector(name=f"{name}-named{wrong}", reader=fmt, what=f"a {fmt} log named *{wrong}",
                              make=_file(wrong, lambda n=name: seed(n)), outcome="read", match=fmt))
    vectors += [
        Vector(name="16-random-bytes", reader="any", what="16 random bytes named .bin",
               make=_file(".bin", lambda: bytes.fromhex("5e1f0c77a2b4d9e8013f6a5c7b2d9e10")), outcome="error",
               error=UnknownFormat, match="although its name ends in .bin"),
        Vector(name="text-named.tlog", reader="any", what="a text file named .tlog",
               make=_file(".tlog", lambda: b"time,pitch\n0.0,0.1\n" * 20), outcome="error", error=UnknownFormat,
               match="not a DataFlash, tlog, ULog or MCAP log although its name ends in .tlog"),
        Vector(name="gzip-named.mcap", reader="any", what="a gzip-compressed log named .mcap",
               make=_file(".mcap", lambda: __import__("gzip").compress(seed("mcap-ros2"))), outcome="error",
               error=UnknownFormat, match="first bytes 1f 8b"),
        Vector(name="directory", reader="any", what="a directory", make=_folder, outcome="error",
               error=IngestError, match="is a directory"),
        Vector(name="nonexistent", reader="any", what="a path that does not exist",
               make=lambda folder: folder / "missing.ulg", outcome="error", error=IngestError, match="no such file"),
    ]
    return vectors


VECTORS: Final[tuple[Vector, ...]] = (
    # DataFlash
    Vector(name="df-fmt-length-2", reader="dataflash", what="FMT declaring a record length of 2 (< 3)",
           make=_file(".bin", lambda: _df_fmt_length(2)), outcome="error", match="at least 3 bytes"),
    Vector(name="df-fmt-length-0", reader="dataflash", what="FMT declaring a record length of 0",
           make=_file(".bin", lambda: _df_fmt_length(0)), outcome="error", match="at least 3 bytes"),
    Vector(name="df-fmt-length-mismatch", reader="dataflash", what="FMT length 20 for format 'Qff' (19 bytes)",
           make=_file(".bin", lambda: _df_fmt_length(20)), outcome="error", match="needs 19"),
    Vector(name="df-unknown-type", reader="dataflash", what="a record of a type no FMT defines, mid-file",
           make=_file(".bin", df_unknown_type_mid_file), outcome="partial", match="not records skipped"),
    Vector(name="df-fmt-redefined", reader="dataflash", what="a second FMT giving a type another layout, mid-file",
           make=_file(".bin", _df_fmt_redefined), outcome="partial", match="redefines type"),
    Vector(name="df-parm-layout", reader="dataflash", what="PARM's FMT making Value a string (same length)",
           make=_file(".bin", _df_parm_layout), outcome="read", match="PARM records ignored"),
    Vector(name="df-fmtu-nan-type", reader="dataflash", what="FMTU whose FmtType is a float holding NaN",
           make=_file(".bin", _df_fmtu_nan_type), outcome="read", match="dataflash"),
    Vector(name="df-float-instance", reader="dataflash", what="FMTU marking a float field (NaN) as the instance",
           make=_file(".bin", _df_float_instance), outcome="read", match="dataflash"),
    Vector(name="df-flipped-bit", reader="dataflash", what="one flipped bit inside a record (no checksums)",
           make=_file(".bin", lambda: _flip_payload("dataflash")), outcome="read", match="dataflash"),
    Vector(name="df-truncated", reader="dataflash", what="cut in the middle of a record",
           make=_file(".bin", lambda: _half("dataflash")), outcome="partial", match="cut after"),
    # tlog
    Vector(name="tlog-length-swallows-next", reader="tlog", what="a length byte that swallows the next packet",
           make=_file(".tlog", tlog_swallowing_length), outcome="partial", match="bad CRC"),
    Vector(name="tlog-length-255", reader="tlog", what="a length byte of 255 mid-file",
           make=_file(".tlog", _tlog_length_255), outcome="partial", match="not records skipped|bad CRC"),
    Vector(name="tlog-garbage", reader="tlog", what="512 bytes of garbage between two packets",
           make=_file(".tlog", _tlog_garbage), outcome="partial", match="not records skipped"),
    Vector(name="tlog-garbage-everywhere", reader="tlog", what="2 MB with a junk byte every 250 bytes",
           make=_file(".tlog", tlog_garbage_everywhere), outcome="partial", match="not records skipped"),
    Vector(name="tlog-bad-crc", reader="tlog", what="one flipped payload bit",
           make=_file(".tlog", _tlog_crc), outcome="partial", match="bad CRC"),
    Vector(name="tlog-truncated", reader="tlog", what="cut in the middle of a packet",
           make=_file(".tlog", lambda: _half("tlog")), outcome="partial", match="cut after"),
    # ULog
    Vector(name="ulog-float-3000000", reader="ulog", what="68-byte file declaring float[3000000]",
           make=_file(".ulg", lambda: ulog_crafted([b"big:uint64_t timestamp;float[3000000] x;"], b"big")),
           outcome="error", match="more than 65535 bytes"),
    Vector(name="ulog-self-reference", reader="ulog", what="a format containing itself",
           make=_file(".ulg", lambda: ulog_crafted([b"self:uint64_t timestamp;self[2] again;"], b"self")),
           outcome="error", match="refers to itself"),
    Vector(name="ulog-nested-huge-arrays", reader="ulog", what="float[65535] nested in [65535]",
           make=_file(".ulg", lambda: ulog_crafted([b"a:float[65535] x;", b"b:uint64_t timestamp;a[65535] y;"],
                                                    b"b")), outcome="error", match="more than 65535 bytes"),
    Vector(name="ulog-nested-empty-types", reader="ulog", what="empty types nested [65535] x [65535] (0 bytes)",
           make=_file(".ulg", lambda: ulog_crafted([b"e:", b"f:e[65535] x;", b"b:uint64_t timestamp;f[65535] y;"],
                                                    b"b")), outcome="error", match="more than 65536 fields"),
    Vector(name="ulog-count-6_5535", reader="ulog", what="an array count written a[6_5535] (int() reads 65535)",
           make=_file(".ulg", lambda: ulog_crafted([b"a:uint8_t[1000] x;", b"b:uint64_t timestamp;a[6_5535] y;"],
                                                    b"b")), outcome="error", match="more than 65535 bytes"),
    Vector(name="ulog-repeated-subscription", reader="ulog", what="200 subscriptions to a 65528-field format",
           make=_file(".ulg", lambda: ulog_crafted([b"b:uint64_t timestamp;uint8_t[65527] y;"], b"b", repeat=200)),
           outcome="error", match="subscriptions expand"),
    Vector(name="ulog-bad-header-near-end", reader="ulog", what="corrupt header near the end of the definitions",
           make=_file(".ulg", _ulog_bad_header_near_end), outcome="error", match="corrupt message header"),
    Vector(name="ulog-cut-in-definitions", reader="ulog", what="cut inside the definitions section",
           make=_file(".ulg", lambda: seed("ulog")[:100]), outcome="error", match="definitions section cut off"),
    Vector(name="ulog-header-plus-one-byte", reader="ulog", what="a ULog header and one more byte",
           make=_file(".ulg", lambda: seed("ulog")[:17]), outcome="error", match="definitions section cut off"),
    Vector(name="ulog-flipped-bit", reader="ulog", what="one flipped bit inside a data message (no checksums)",
           make=_file(".ulg", lambda: _flip_payload("ulog")), outcome="read", match="ulog"),
    Vector(name="ulog-truncated", reader="ulog", what="cut in the middle of a data message",
           make=_file(".ulg", lambda: _half("ulog")), outcome="partial", match="trailing bytes ignored"),
    # MCAP
    Vector(name="mcap-truncated", reader="mcap", what="cut in the middle (no summary, no footer)",
           make=_file(".mcap", lambda: _half("mcap-ros2")), outcome="partial", match="truncated"),
    Vector(name="mcap-cut-early", reader="mcap", what="cut before the first message",
           make=_file(".mcap", lambda: seed("mcap-ros2")[:120]), outcome="error", match="truncated"),
    Vector(name="mcap-huge-chunk", reader="mcap", what="a chunk declaring 2**62 uncompressed bytes",
           make=_file(".mcap", _mcap_huge_chunk), outcome="partial", match="more than the limit"),
    Vector(name="mcap-zstd-bomb", reader="mcap", what="33 KB whose one chunk inflates to 1 GiB of empty records",
           make=_file(".mcap", mcap_zstd_bomb), outcome="error", match="times the file size"),
    Vector(name="mcap-bad-crc", reader="mcap", what="one flipped bit in an uncompressed chunk (CRC checked)",
           make=_file(".mcap", _mcap_bad_crc), outcome="partial", match="CRC mismatch"),
    Vector(name="mcap-wrong-magic", reader="any", what="MCAP with a wrong leading magic",
           make=_file(".mcap", _mcap_wrong_magic), outcome="error", error=UnknownFormat,
           match="although its name ends in .mcap"),
    Vector(name="mcap-bad-trailing-magic", reader="mcap", what="MCAP whose trailing magic is zeros",
           make=_file(".mcap", _mcap_bad_trailing_magic), outcome="read", match="mcap"),
    *_all_formats(),
)


def damaged_copies(data: bytes, n: int, seed: int) -> list[bytes]:
    """Reproducible random damage: cuts, single bit flips, bursts of random bytes, zeroed runs."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        d = bytearray(data)
        i = int(rng.integers(len(d)))
        kind = rng.integers(4)
        if kind == 0:
            d = d[:i]
        elif kind == 1:
            d[i] ^= 1 << int(rng.integers(8))
        elif kind == 2:
            for j in rng.integers(len(d), size=20):
                d[j] = int(rng.integers(256))
        else:
            d[i:i + 64] = bytes(len(d[i:i + 64]))
        out.append(bytes(d))
    return out
