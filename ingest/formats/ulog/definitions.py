"""What a ULog file is, and the pre-check of its definitions section.

``check_definitions`` walks the definitions as pyulog will and rejects what would trap it:
declared sizes over a ULog message, formats that expand into too many fields, types that
refer to themselves or nest too deeply, and headers that run past the end of the file (all
of which make pyulog allocate gigabytes, recurse or loop).
"""

from __future__ import annotations

import mmap
import struct
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Final

from ...errors import DamagedLog

MAGIC: Final = b"ULog\x01\x12\x35"
SYNC: Final = b"\x2f\x73\x13\x20\x25\x0c\xbb\x12"
HEADER_SIZE: Final = 16
_MAX_NESTING: Final = 16  # deeper nesting than any PX4 message; guards pyulog's recursion
#: most fields (and nested-type visits) pyulog may expand for one format; its loop runs once for each
_MAX_FIELDS: Final = 1 << 16

#: ULog basic type -> size [bytes]
ULOG_SIZES: Final = MappingProxyType(
    {"int8_t": 1, "uint8_t": 1, "int16_t": 2, "uint16_t": 2, "int32_t": 4, "uint32_t": 4,
     "int64_t": 8, "uint64_t": 8, "float": 4, "double": 8, "bool": 1, "char": 1}
)


def sniff(head: bytes) -> bool:
    """True when ``head`` (the first bytes of a file, >= 7) starts like a ULog file."""
    return head[:7] == MAGIC


def parse_format(text: str) -> tuple[str, list[tuple[str, int]]] | None:
    """(name, [(type, count)]) of a format message as pyulog's ``MessageFormat`` reads it
    (count 1 for a scalar), None where pyulog rejects it.

    It must read what pyulog reads: pyulog takes ``int()`` of the text between the brackets
    (``a[6_5535]`` is 65535) of the UTF-8 text with bad bytes dropped, and a stricter parse
    here would let such a format past the size checks unseen.
    """
    parts = text.split(":")
    if len(parts) < 2:
        return None
    fields = []
    for decl in filter(None, parts[1].split(";")):
        words = decl.split(" ")
        if len(words) < 2:
            return None
        type_str = words[0]
        open_at = type_str.find("[")
        if open_at == -1:
            fields.append((type_str, 1))
            continue
        try:
            count = int(type_str[open_at + 1:type_str.find("]")])
        except ValueError:
            return None
        # pyulog reads [0] as a scalar; its newer versions reject counts over 65535, older
        # ones allocate them: either way a count the size check must see
        fields.append((type_str[:open_at], max(count, 1)))
    return parts[0], fields


def _check_formats(path: Path, formats: Mapping[str, list[tuple[str, int]]]) -> dict[str, int]:
    """Reject formats whose flattened size exceeds a ULog message, that expand into more
    than ``_MAX_FIELDS`` fields (types of no size nest for free), cycles and deep nesting.

    Returns the number of fields pyulog expands for each format (its work per subscription).
    """
    costs: dict[str, tuple[int, int]] = {}  # name -> (bytes, fields and nested visits)

    def cost(name: str, chain: tuple[str, ...]) -> tuple[int, int]:
        if name in ULOG_SIZES:
            return ULOG_SIZES[name], 1
        if name not in formats:
            return 0, 1  # unknown types: pyulog flags them as corruption and stops there
        if name in costs:
            return costs[name]
        if name in chain or len(chain) > _MAX_NESTING:
            raise DamagedLog(path, f"format {chain[0]!r} nests types too deeply or refers to itself ({name!r})")
        size, fields = 0, 1
        for type_name, count in formats[name]:
            s, f = cost(type_name, chain + (name,))
            size, fields = size + count * s, fields + count * f
            if size > 0xFFFF:
                raise DamagedLog(path, f"format {name!r} declares more than 65535 bytes, "
                                       "more than a ULog message holds")
            if fields > _MAX_FIELDS:
                raise DamagedLog(path, f"format {name!r} expands into more than {_MAX_FIELDS} fields")
        costs[name] = (size, fields)
        return size, fields

    return {name: cost(name, ())[1] for name in formats}


def check_definitions(path: Path, buf: mmap.mmap | bytes) -> dict[str, int]:
    """Walk the definitions section as pyulog will, rejecting what would trap pyulog.

    pyulog's definitions loop seeks backwards on a corrupt header and can loop forever near
    the end of the file; declared array sizes are trusted. Both are checked here first.
    Returns the fields each format expands into (``_check_formats``).
    """
    size = len(buf)
    if size <= HEADER_SIZE:
        raise DamagedLog(path, f"nothing but a ULog header ({size} bytes)")
    pos, formats = HEADER_SIZE, {}
    while pos + 3 <= size:
        msg_size, msg_type = struct.unpack_from("<HB", buf, pos)
        if chr(msg_type) in "ALC":
            break  # start of the data section
        if pos + 3 + msg_size > size:
            raise DamagedLog(path, "definitions section cut off by the end of the file", offset=pos)
        if chr(msg_type) not in "FIMPQB" and (msg_type == 0 or msg_size == 0 or msg_size > 10000):
            raise DamagedLog(path, f"corrupt message header in the definitions section (type {msg_type})", offset=pos)
        if chr(msg_type) == "F":
            parsed = parse_format(bytes(buf[pos + 3:pos + 3 + msg_size]).decode("utf-8", "ignore"))  # as pyulog
            if parsed is not None:
                formats[parsed[0]] = parsed[1]
        pos += 3 + msg_size
    if pos < size < pos + 3:
        raise DamagedLog(path, "definitions section cut off by the end of the file", offset=pos)
    return _check_formats(path, formats)
