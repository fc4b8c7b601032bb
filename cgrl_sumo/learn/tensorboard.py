"""TensorBoard scalars without TensorBoard: a TFRecord event-file writer in pure Python.

TensorBoard reads a run folder's ``events.out.tfevents.*`` files: TFRecords (length,
masked CRC-32C of the length, data, masked CRC-32C of the data) of serialised ``Event``
protos. Scalars need three messages of that proto, so they are encoded here by hand:

    Event   { double wall_time = 1; int64 step = 2; string file_version = 3; Summary summary = 5; }
    Summary { repeated Value value = 1; }
    Value   { string tag = 1; float simple_value = 2; }

This keeps ``tensorboard`` (and its protobuf and grpc) out of the runtime dependencies;
``tensorboard --logdir RUNS`` reads the files (tests read them back with TensorBoard's own
``EventAccumulator``). It writes an episode's scalars with no protobuf encoder and no
background thread, which ``torch.utils.tensorboard.SummaryWriter`` needs.
"""

from __future__ import annotations

import os
import socket
import struct
import time
from pathlib import Path


def _crc32c_table() -> list[int]:
    table = []
    for n in range(256):
        crc = n
        for _ in range(8):
            crc = (crc >> 1) ^ 0x82F63B78 if crc & 1 else crc >> 1
        table.append(crc)
    return table


_TABLE = _crc32c_table()


def crc32c(data: bytes) -> int:
    """CRC-32C (Castagnoli), as TFRecord uses it."""
    crc = 0xFFFFFFFF
    for byte in data:
        crc = _TABLE[(crc ^ byte) & 0xFF] ^ (crc >> 8)
    return crc ^ 0xFFFFFFFF


def _masked_crc(data: bytes) -> bytes:
    crc = crc32c(data)
    return struct.pack("<I", (((crc >> 15) | (crc << 17)) + 0xA282EAD8) & 0xFFFFFFFF)


def _varint(value: int) -> bytes:
    out = bytearray()
    value &= (1 << 64) - 1  # int64 two's complement, as protobuf encodes negatives
    while True:
        byte = value & 0x7F
        value >>= 7
        if value:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def _field(number: int, payload: bytes) -> bytes:
    """A length-delimited field (wire type 2)."""
    return _varint(number << 3 | 2) + _varint(len(payload)) + payload


def _event(wall_time: float, step: int, body: bytes) -> bytes:
    return b"\x09" + struct.pack("<d", wall_time) + b"\x10" + _varint(step) + body


class EventWriter:
    """Appends scalars to a new event file in ``folder`` (one per writer, as TensorBoard's own
    writers do: a resumed run adds a file beside the earlier ones)."""

    _count = 0

    def __init__(self, folder: Path | str):
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        EventWriter._count += 1  # two writers of one process in one second get two files
        name = f"events.out.tfevents.{int(time.time())}.{socket.gethostname()}.{os.getpid()}.{EventWriter._count}"
        self.path = folder / name
        self._file = open(self.path, "ab")
        self._write(_event(time.time(), 0, _field(3, b"brain.Event:2")))

    def _write(self, record: bytes) -> None:
        length = struct.pack("<Q", len(record))
        self._file.write(length + _masked_crc(length) + record + _masked_crc(record))

    def add_scalars(self, step: int, scalars: dict[str, float], wall_time: float | None = None) -> None:
        """One event holding every scalar of ``scalars`` at ``step`` (NaN and None skipped)."""
        values = b"".join(
            _field(1, _field(1, tag.encode()) + b"\x15" + struct.pack("<f", float(value)))
            for tag, value in scalars.items()
            if value is not None and value == value
        )
        if values:
            self._write(_event(time.time() if wall_time is None else wall_time, step, _field(5, values)))

    def flush(self) -> None:
        self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()

    def __enter__(self) -> EventWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
