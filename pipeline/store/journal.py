"""The writer's journal: the record format (framing, header, raw payload, CRC-32), encoding, decoding, reading.

A record holds every per-point variable the writer sets (trims are written directly); the sensitivity variables
where the store has them. The journal is data only: per result a JSON header naming each variable's dtype and
shape, the raw bytes, and a CRC-32, checked against the store's own layout before any of it is written.
"""

from __future__ import annotations

import json
import logging
import math
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

import numpy as np

from pipeline.store.errors import refusal
from pipeline.store.integrity import MAX_FILE_BYTES, read_regular
from pipeline.store.schema import (
    FLAGS,
    HASHES,
    IPOPT_FLAGS,
    SCALARS,
    SENSITIVITY_FLAGS,
    SENSITIVITY_VARS,
    START_KINDS,
    TRAJECTORY,
    WARM,
)

log = logging.getLogger(__name__)

JOURNAL = "_journal.bin"
# Journals of earlier versions were pickles: never read (unpickling runs code), only reported.
LEGACY_JOURNAL = "_journal.pkl"

SENSITIVITY_JOURNALLED = (*SENSITIVITY_VARS, "sensitivity_status", "active_set")
JOURNALLED = (*SCALARS, "status", "ipopt_status", "start", *TRAJECTORY, *WARM, *SENSITIVITY_JOURNALLED)
# Codes a replayed flag variable may hold: anything else would be a value no flag_meanings entry explains.
_FLAG_RANGE = {"status": len(FLAGS), "ipopt_status": len(IPOPT_FLAGS), "start": len(START_KINDS),
               "sensitivity_status": len(SENSITIVITY_FLAGS)}
# A record: magic, header and payload lengths, the JSON header, the payload, CRC-32 of header and payload.
# Raw bytes rather than JSON numbers or base64 text: a point with warm-start vectors of a few thousand floats
# appends in about 0.1 ms this way, against 1-2 ms through json.dumps of base64 strings.
_MAGIC = b"HVJ1"
_FRAME = struct.Struct("<4sIQ")
_CRC = struct.Struct("<I")
_MAX_HEADER = 1 << 20  # a real header is ~2 kB; a larger claim is not a record of ours
_MAX_REASON = 160


@dataclass(frozen=True)
class JournalLayout:
    """The shape of the point grid and, per journalled variable, its dtype string and per-point shape, taken
    from the store's own arrays: a record is accepted only if it matches them exactly."""

    grid: tuple[int, ...]
    variables: dict[str, tuple[str, tuple[int, ...]]]

    @property
    def payload_bytes(self) -> int:
        return sum(math.prod(shape) * np.dtype(dtype).itemsize for dtype, shape in self.variables.values())


def journal_layout(arrays: dict) -> JournalLayout:
    grid = tuple(arrays["status"].shape)
    # Hashes are journalled as the integers they are (raw bytes like every other value); the flush stores hex.
    return JournalLayout(grid, {name: ("<u8" if name in HASHES else np.dtype(arrays[name].dtype).str,
                                       tuple(arrays[name].shape[len(grid):])) for name in JOURNALLED
                                if name in arrays or name not in SENSITIVITY_JOURNALLED})


def encode_record(index: tuple[int, ...], values: dict, layout: JournalLayout) -> bytes:
    """One journal record: a JSON header (the point's index; each variable's name, dtype and shape) and the
    variables' raw bytes in that order (little-endian, as the dtype strings say), so every float round-trips
    exactly, NaN included."""
    names, parts = [], []
    for name, (dtype, shape) in layout.variables.items():
        a = np.asarray(values[name], dtype=dtype)
        if a.shape != shape:  # a writer bug: fail now, not when the journal is replayed after a crash
            raise ValueError(f"{name}: shape {a.shape}, the store holds {shape} per point")
        names.append([name, dtype, list(shape)])
        parts.append(a.tobytes())
    header = json.dumps({"index": [int(i) for i in index], "variables": names}, separators=(",", ":")).encode()
    body = header + b"".join(parts)
    return _FRAME.pack(_MAGIC, len(header), len(body) - len(header)) + body + _CRC.pack(zlib.crc32(body))


def decode_record(header: bytes | memoryview, payload: bytes | memoryview,
                  layout: JournalLayout) -> tuple[tuple[int, ...], dict]:
    """A record's header and payload back into (index, values); ValueError (its reason) unless it is exactly a
    record of this layout. Only JSON and the raw bytes of the store's own numeric dtypes are read."""
    try:
        record = json.loads(bytes(header))
    except RecursionError:  # absurdly nested JSON: not ours
        raise ValueError("header nested too deeply") from None
    if not isinstance(record, dict) or set(record) != {"index", "variables"}:
        raise ValueError("expected a header with 'index' and 'variables'")
    index, variables = record["index"], record["variables"]
    if (not isinstance(index, list) or len(index) != len(layout.grid)
            or not all(type(i) is int and 0 <= i < n for i, n in zip(index, layout.grid))):
        raise ValueError(f"index is not a point of the {'x'.join(map(str, layout.grid))} grid")
    if not isinstance(variables, list) or not all(isinstance(v, list) and len(v) == 3 and isinstance(v[0], str)
                                                  for v in variables):
        raise ValueError("expected variables as [name, dtype, shape]")
    names = [v[0] for v in variables]
    if len(set(names)) != len(names) or set(names) != set(layout.variables):
        odd = sorted(set(names) - set(layout.variables)) or sorted(set(layout.variables) - set(names)) or names
        raise ValueError(f"variables differ from the store's (e.g. '{odd[0][:40]}')")
    values, offset = {}, 0
    for name, dtype, shape in variables:
        want_dtype, want_shape = layout.variables[name]
        if dtype != want_dtype or shape != list(want_shape):
            raise ValueError(f"{name}: expected {want_dtype} of shape {list(want_shape)}")
        count = math.prod(want_shape)
        values[name] = np.frombuffer(payload, dtype=want_dtype, count=count, offset=offset).reshape(want_shape)
        offset += count * np.dtype(want_dtype).itemsize
    for name, n in _FLAG_RANGE.items():
        if name in values and not 0 <= int(values[name]) < n:
            raise ValueError(f"{name}: code {int(values[name])} is not a flag value")
    return tuple(index), values


def read_journal(path: Path, layout: JournalLayout) -> list[tuple[tuple[int, ...], dict]]:
    """The results journalled at `path` (none if there is no journal), in order.

    A last record that ends early (the file stops inside it) was cut short by a crash mid-write: dropped.
    Anything else that is not exactly a record of this store's layout (no magic, a bad checksum, other names,
    dtypes or shapes, an index off the grid) refuses the whole journal with a SpecError naming the file and
    the record, before anything of it reaches the arrays; the file is left as it is for inspection.
    """
    try:
        data = memoryview(read_regular(path, MAX_FILE_BYTES))
    except FileNotFoundError:
        return []
    except OSError as exc:  # a FIFO, a device or a link in its place
        raise refusal(f"{path}: not a journal this tool writes ({exc}); nothing was replayed") from None
    expected = layout.payload_bytes
    out: list = []
    pos = 0
    while pos < len(data):
        n = len(out) + 1
        if len(data) - pos < _FRAME.size:
            log.warning("%s: dropped a last record cut short (%d bytes)", path, len(data) - pos)
            break
        magic, n_header, n_payload = _FRAME.unpack_from(data, pos)
        if magic != _MAGIC or n_header > _MAX_HEADER or n_payload != expected:
            _refuse(path, n, "not a record of this store's journal")
        body = pos + _FRAME.size
        end = body + n_header + n_payload + _CRC.size
        if end > len(data):
            # A crash cuts only the last record; a length that reaches past records still to come is damage.
            if _record_after(data, body, expected):
                _refuse(path, n, "its length field reaches past the records that follow it")
            log.warning("%s: dropped a last record cut short (%d of %d bytes)", path, len(data) - pos, end - pos)
            break
        if zlib.crc32(data[body:end - _CRC.size]) != _CRC.unpack_from(data, end - _CRC.size)[0]:
            _refuse(path, n, "checksum mismatch")
        try:
            out.append(decode_record(data[body:body + n_header], data[body + n_header:end - _CRC.size], layout))
        except (ValueError, TypeError) as exc:  # also json.JSONDecodeError and UnicodeDecodeError
            _refuse(path, n, " ".join(str(exc).split())[:_MAX_REASON])
        pos = end
    return out


def _record_after(data: memoryview, start: int, payload_bytes: int) -> bool:
    """Whether a record frame of this layout begins anywhere at or after `start` (its magic, a plausible header
    length and exactly the layout's payload length)."""
    tail = bytes(data[start:])
    at = tail.find(_MAGIC)
    while at >= 0 and at + _FRAME.size <= len(tail):
        _magic, n_header, n_payload = _FRAME.unpack_from(tail, at)
        if n_header <= _MAX_HEADER and n_payload == payload_bytes:
            return True
        at = tail.find(_MAGIC, at + 1)
    return False


def _refuse(path: Path, record: int, reason: str) -> NoReturn:
    raise refusal(f"{path}: record {record} is not a result of this store ({reason}); nothing was replayed:"
                  f" move the file out of the store to resume it without those results")
