"""TFRecord files and ``tf.train.Example`` messages, without TensorFlow.

Framing (TensorFlow's ``core/lib/io/record_writer``): each record is ::

    uint64  length                      (little endian)
    uint32  masked_crc32c(length bytes)
    byte    data[length]
    uint32  masked_crc32c(data)

with ``masked_crc(c) = ((c >> 15) | (c << 17)) + 0xa282ead8 (mod 2**32)``. Files may be GZIP
compressed as a whole (Android-in-the-Wild is); compression is detected from the magic bytes
(``1f 8b``), not the file name. Byte offsets in error messages are offsets in the decompressed
stream for compressed files.

``tf.train.Example`` is decoded with the ``protobuf`` runtime from descriptors built here
(``example.proto``/``feature.proto`` field numbers), in a private descriptor pool, so no
generated ``_pb2`` module and no TensorFlow are needed, and nothing clashes with a TensorFlow
that happens to be installed.
"""

from __future__ import annotations

import gzip
import os
import struct
import zlib
from typing import Any, BinaryIO, Iterable, Iterator, Mapping, NamedTuple, Optional

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message, message_factory

from .model import LogError

GZIP_MAGIC = b"\x1f\x8b"
_MASK_DELTA = 0xA282EAD8
_HEADER = 12   # uint64 length + uint32 crc
_FOOTER = 4    # uint32 crc


# ----------------------------------------------------------------------------------- framing

def masked_crc32c(data: bytes) -> int:
    """TFRecord's masked CRC32C of ``data``."""
    import google_crc32c   # here, not at the top: l2m_jax.logs (and all that imports it) loads
    #                        without it, e.g. the evaluation on the GPU host (docs/gpu.md)
    crc = google_crc32c.value(bytes(data))
    return ((((crc >> 15) | (crc << 17)) & 0xFFFFFFFF) + _MASK_DELTA) & 0xFFFFFFFF


def encode_record(data: bytes) -> bytes:
    """One framed TFRecord record."""
    data = bytes(data)
    length = struct.pack("<Q", len(data))
    return (length + struct.pack("<I", masked_crc32c(length)) + data
            + struct.pack("<I", masked_crc32c(data)))


def is_gzip(path: str | os.PathLike) -> bool:
    """Whether the file starts with the GZIP magic bytes."""
    with open(path, "rb") as f:
        return f.read(2) == GZIP_MAGIC


def _read_exact(f: BinaryIO, n: int, path, offset: int, record: int) -> bytes:
    try:
        return f.read(n)
    except (gzip.BadGzipFile, zlib.error, OSError) as e:
        raise LogError(f"corrupt GZIP stream: {e}", file=path, record=record,
                       offset=offset) from None
    except EOFError:
        raise LogError("truncated GZIP stream (the compressed file ends before its "
                       "end-of-stream marker)", file=path, record=record, offset=offset) from None


def iter_records(path: str | os.PathLike, *, check_crc: bool = True
                 ) -> Iterator[tuple[int, int, bytes]]:
    """Yield ``(record_index, byte_offset, data)`` for every record of a TFRecord file.

    GZIP-compressed files are recognised by their magic bytes. Raises :class:`LogError` for a
    missing or empty file, a truncated record or GZIP stream, and a CRC mismatch (naming the
    record and its byte offset).
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise LogError("no such file", file=path)
    if os.path.getsize(path) == 0:
        raise LogError("empty file (a TFRecord file holds at least one record)", file=path)
    compressed = is_gzip(path)
    where = " in the decompressed stream" if compressed else ""
    raw = open(path, "rb")
    f: BinaryIO = gzip.GzipFile(fileobj=raw, mode="rb") if compressed else raw  # type: ignore
    try:
        offset = 0
        index = 0
        while True:
            header = _read_exact(f, _HEADER, path, offset, index)
            if not header:
                break
            if len(header) < _HEADER:
                raise LogError(f"truncated record header{where}: {len(header)} of {_HEADER} "
                               "bytes", file=path, record=index, offset=offset)
            length_bytes, length_crc = header[:8], struct.unpack("<I", header[8:])[0]
            if check_crc and masked_crc32c(length_bytes) != length_crc:
                raise LogError(f"bad CRC of the record length{where} (stored {length_crc:#010x}, "
                               f"computed {masked_crc32c(length_bytes):#010x}): the file is "
                               "corrupt or not a TFRecord file", file=path, record=index,
                               offset=offset)
            (length,) = struct.unpack("<Q", length_bytes)
            body = _read_exact(f, length + _FOOTER, path, offset, index)
            if len(body) < length + _FOOTER:
                raise LogError(f"truncated record{where}: the header announces {length} data "
                               f"bytes + {_FOOTER} CRC bytes, only {len(body)} bytes follow",
                               file=path, record=index, offset=offset)
            data, data_crc = body[:length], struct.unpack("<I", body[length:])[0]
            if check_crc and masked_crc32c(data) != data_crc:
                raise LogError(f"bad CRC of the record data{where} ({length} bytes from byte "
                               f"offset {offset + _HEADER}; stored {data_crc:#010x}, computed "
                               f"{masked_crc32c(data):#010x})", file=path, record=index,
                               offset=offset)
            yield index, offset, data
            offset += _HEADER + length + _FOOTER
            index += 1
        if index == 0:
            raise LogError("empty file: no records" + (" (empty GZIP stream)" if compressed
                                                        else ""), file=path)
    finally:
        f.close()
        if f is not raw:
            raw.close()


def read_records(path: str | os.PathLike, *, check_crc: bool = True) -> list[bytes]:
    """All records of a TFRecord file (see :func:`iter_records`)."""
    return [data for _, _, data in iter_records(path, check_crc=check_crc)]


class TFRecordWriter:
    """Write a TFRecord file; ``compression`` is ``None``, ``"gzip"`` or ``"auto"`` (GZIP when
    the name ends in ``.gz``). GZIP output is deterministic (no time stamp, no file name)."""

    def __init__(self, path: str | os.PathLike, compression: Optional[str] = "auto"):
        path = os.fspath(path)
        if compression == "auto":
            compression = "gzip" if path.endswith(".gz") else None
        if compression not in (None, "gzip"):
            raise ValueError(f"compression must be None, 'gzip' or 'auto', not {compression!r}")
        self.path = path
        self._raw = open(path, "wb")
        self._f: BinaryIO = (gzip.GzipFile(filename="", mode="wb", fileobj=self._raw, mtime=0)
                             if compression == "gzip" else self._raw)  # type: ignore

    def write(self, data: bytes) -> None:
        self._f.write(encode_record(data))

    def close(self) -> None:
        if self._f is not self._raw:
            self._f.close()
        self._raw.close()

    def __enter__(self) -> "TFRecordWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def write_records(path: str | os.PathLike, records: Iterable[bytes],
                  compression: Optional[str] = "auto") -> None:
    """Write ``records`` to a TFRecord file (see :class:`TFRecordWriter`)."""
    with TFRecordWriter(path, compression) as w:
        for r in records:
            w.write(r)


# ------------------------------------------------------------------------ tf.train.Example

def _build_classes():
    d = descriptor_pb2
    F = d.FieldDescriptorProto
    fdp = d.FileDescriptorProto(name="l2m_jax/logs/tf_example.proto", package="tensorflow",
                                syntax="proto3")

    def scalar_list(name, ftype):
        m = fdp.message_type.add(name=name)
        fld = m.field.add(name="value", number=1, label=F.LABEL_REPEATED, type=ftype)
        if ftype != F.TYPE_BYTES:
            fld.options.packed = True

    scalar_list("BytesList", F.TYPE_BYTES)
    scalar_list("FloatList", F.TYPE_FLOAT)
    scalar_list("Int64List", F.TYPE_INT64)

    feat = fdp.message_type.add(name="Feature")
    feat.oneof_decl.add(name="kind")
    for name, num, typ in (("bytes_list", 1, ".tensorflow.BytesList"),
                           ("float_list", 2, ".tensorflow.FloatList"),
                           ("int64_list", 3, ".tensorflow.Int64List")):
        feat.field.add(name=name, number=num, label=F.LABEL_OPTIONAL, type=F.TYPE_MESSAGE,
                       type_name=typ, oneof_index=0)

    feats = fdp.message_type.add(name="Features")
    entry = feats.nested_type.add(name="FeatureEntry")
    entry.options.map_entry = True
    entry.field.add(name="key", number=1, label=F.LABEL_OPTIONAL, type=F.TYPE_STRING)
    entry.field.add(name="value", number=2, label=F.LABEL_OPTIONAL, type=F.TYPE_MESSAGE,
                    type_name=".tensorflow.Feature")
    feats.field.add(name="feature", number=1, label=F.LABEL_REPEATED, type=F.TYPE_MESSAGE,
                    type_name=".tensorflow.Features.FeatureEntry")

    ex = fdp.message_type.add(name="Example")
    ex.field.add(name="features", number=1, label=F.LABEL_OPTIONAL, type=F.TYPE_MESSAGE,
                 type_name=".tensorflow.Features")

    pool = descriptor_pool.DescriptorPool()
    pool.Add(fdp)
    return {n: message_factory.GetMessageClass(pool.FindMessageTypeByName(f"tensorflow.{n}"))
            for n in ("Example", "Features", "Feature", "BytesList", "FloatList", "Int64List")}


_CLASSES = _build_classes()
ExampleProto = _CLASSES["Example"]
FeatureProto = _CLASSES["Feature"]

_KIND_FIELD = {"bytes": "bytes_list", "float": "float_list", "int64": "int64_list"}
_FIELD_KIND = {v: k for k, v in _KIND_FIELD.items()}


class Feature(NamedTuple):
    """A decoded feature: ``kind`` is ``"bytes"``, ``"float"``, ``"int64"`` or ``None`` (a
    feature with no list set); ``values`` is a list of bytes, a float32 array or an int64
    array."""

    kind: Optional[str]
    values: Any


def bytes_feature(values) -> Feature:
    if isinstance(values, (bytes, str)):
        values = [values]
    return Feature("bytes", [v.encode() if isinstance(v, str) else bytes(v) for v in values])


def float_feature(values) -> Feature:
    return Feature("float", np.atleast_1d(np.asarray(values, np.float32)).ravel())


def int64_feature(values) -> Feature:
    return Feature("int64", np.atleast_1d(np.asarray(values, np.int64)).ravel())


def _as_feature(name: str, v) -> Feature:
    if isinstance(v, Feature):
        return {"bytes": bytes_feature, "float": float_feature,
                "int64": int64_feature}[v.kind](v.values)
    if isinstance(v, (bytes, bytearray, str)):
        return bytes_feature(v)
    if isinstance(v, (bool, int, np.integer)):
        return int64_feature(v)
    if isinstance(v, (float, np.floating)):
        return float_feature(v)
    if isinstance(v, np.ndarray):
        if v.dtype.kind in "iub":
            return int64_feature(v)
        if v.dtype.kind == "f":
            return float_feature(v)
        if v.dtype.kind in "SO":
            return bytes_feature(list(v.ravel()))
    if isinstance(v, (list, tuple)):
        if not v:
            raise ValueError(f"feature {name!r}: empty list, say its kind with "
                             "bytes_feature/float_feature/int64_feature")
        if all(isinstance(x, (bytes, bytearray, str)) for x in v):
            return bytes_feature(v)
        if all(isinstance(x, (bool, int, np.integer)) for x in v):
            return int64_feature(v)
        if all(isinstance(x, (int, float, np.integer, np.floating)) for x in v):
            return float_feature(v)
    raise ValueError(f"feature {name!r}: cannot encode a value of type {type(v).__name__}")


def encode_example(features: Mapping[str, Any]) -> bytes:
    """Serialise a ``tf.train.Example`` (deterministically: map keys sorted).

    Values are :class:`Feature` (use :func:`bytes_feature`, :func:`float_feature`,
    :func:`int64_feature` to be explicit) or are inferred: bytes/str (or lists of them) ->
    bytes, ints -> int64, floats -> float (float32 on the wire).
    """
    ex = ExampleProto()
    for name, v in features.items():
        feat = _as_feature(name, v)
        slot = ex.features.feature[name]
        lst = getattr(slot, _KIND_FIELD[feat.kind])
        lst.SetInParent()
        lst.value.extend(list(feat.values) if feat.kind == "bytes" else feat.values.tolist())
    return ex.SerializeToString(deterministic=True)


def decode_example(data: bytes, *, file: Any = None, record: Optional[int] = None,
                   offset: Optional[int] = None) -> dict[str, Feature]:
    """Parse a serialised ``tf.train.Example`` into ``{name: Feature}``."""
    ex = ExampleProto()
    try:
        ex.ParseFromString(bytes(data))
    except message.DecodeError as e:
        raise LogError(f"record is not a tf.train.Example: {e}", file=file, record=record,
                       offset=offset) from None
    out: dict[str, Feature] = {}
    for name, feat in ex.features.feature.items():
        which = feat.WhichOneof("kind")
        if which is None:
            out[name] = Feature(None, [])
            continue
        kind = _FIELD_KIND[which]
        vals = getattr(feat, which).value
        if kind == "bytes":
            out[name] = Feature(kind, list(vals))
        elif kind == "float":
            out[name] = Feature(kind, np.asarray(vals, np.float32))
        else:
            out[name] = Feature(kind, np.asarray(vals, np.int64))
    return out


def iter_examples(path: str | os.PathLike) -> Iterator[tuple[int, int, dict[str, Feature]]]:
    """Yield ``(record_index, byte_offset, features)`` for every Example of a TFRecord file."""
    for index, offset, data in iter_records(path):
        yield index, offset, decode_example(data, file=path, record=index, offset=offset)


__all__ = ["masked_crc32c", "encode_record", "is_gzip", "iter_records", "read_records",
           "TFRecordWriter", "write_records", "Feature", "bytes_feature", "float_feature",
           "int64_feature", "encode_example", "decode_example", "iter_examples",
           "ExampleProto", "GZIP_MAGIC"]
