"""Touch-log readers: Android-in-the-Wild TFRecords, our JSON/CSV touch logs, the reference
implementation's sample episode. :func:`read_log` picks the reader; everything comes back as
:class:`Episode` objects (see :mod:`l2m_jax.logs.model`) and every problem as a
:class:`LogError` naming the file, episode and step. Schemas and conventions: ``docs/logs.md``.

Numpy/protobuf only: importing this package does not import JAX or MuJoCo.
"""

from __future__ import annotations

import gzip
import os
import zlib
from pathlib import Path

from .aitw import read_aitw
from .model import EVENT_KINDS, POSTURES, STYLES, Episode, Event, LogError, Step
from .tfrecord import GZIP_MAGIC
from .touchlog import decode_text, read_csv, read_json, write_csv, write_json

SUFFIXES = (".tfrecord", ".tfrecord.gz", ".gz", ".json", ".csv")


def log_kind(path: str | os.PathLike) -> tuple[str, bool]:
    """``(kind, gzipped)`` of a log file, kind in ``"aitw"``, ``"json"``, ``"csv"``.

    GZIP is detected from the magic bytes: a GZIP file is a TFRecord (AitW) unless its name
    without ``.gz`` ends in ``.json`` or ``.csv`` (``clock.json.gz``). Uncompressed files are
    recognised by extension: ``.tfrecord``, ``.json``, ``.csv``. Anything else raises
    :class:`LogError`.
    """
    p = Path(path)
    if not p.exists():
        raise LogError("no such file or directory", file=path)
    if not p.is_file():
        raise LogError("not a regular file", file=path)
    if p.stat().st_size == 0:
        raise LogError("empty file", file=path)
    with open(p, "rb") as f:
        gz = f.read(2) == GZIP_MAGIC
    name = p.name.lower()
    if gz:
        inner = name[:-3] if name.endswith(".gz") else name
        if inner.endswith(".json"):
            return "json", True
        if inner.endswith(".csv"):
            return "csv", True
        return "aitw", True
    if name.endswith(".gz"):
        raise LogError("named .gz but not GZIP-compressed (no 1f 8b magic bytes)", file=path)
    if name.endswith(".tfrecord"):
        return "aitw", False
    if name.endswith(".json"):
        return "json", False
    if name.endswith(".csv"):
        return "csv", False
    raise LogError(f"unsupported log file type {p.suffix or '(no extension)'!r}: expected "
                   ".tfrecord, .tfrecord.gz, .gz (or any GZIP-compressed TFRecord), .json, "
                   ".csv, or a directory of such files", file=path)


def _read_file(path: str) -> list[Episode]:
    kind, gz = log_kind(path)
    if kind == "aitw":
        return read_aitw(path)
    text = None
    if gz:
        try:
            with open(path, "rb") as f:
                raw = gzip.decompress(f.read())
        except EOFError:
            raise LogError("truncated GZIP stream", file=path) from None
        except (gzip.BadGzipFile, zlib.error, OSError) as e:
            raise LogError(f"corrupt GZIP stream: {e}", file=path) from None
        text = decode_text(raw, path)
    return read_json(path, text) if kind == "json" else read_csv(path, text)


def read_log(path: str | os.PathLike) -> list[Episode]:
    """Read a touch log (file or directory) into episodes.

    Files: ``.tfrecord``/``.tfrecord.gz``/``.gz`` or any GZIP-compressed file (AitW TFRecord of
    ``tf.train.Example``), ``.json`` (l2m-touchlog v1 or the reference sample episode), ``.csv``
    (l2m-touchlog CSV); ``.json.gz``/``.csv.gz`` too. A directory: every file in it (not
    recursive; hidden files are skipped), in name order; other files or sub-directories in it
    raise, and episode ids must be unique across its files.
    """
    p = Path(path)
    if p.is_dir():
        entries = sorted(e for e in p.iterdir() if not e.name.startswith("."))
        subdirs = [e.name for e in entries if e.is_dir()]
        if subdirs:
            raise LogError(f"sub-directories are not read (not recursive): "
                           f"{', '.join(subdirs)}", file=path)
        if not entries:
            raise LogError("empty directory: no log files", file=path)
        for e in entries:   # check every file type before reading any
            log_kind(e)
        out: list[Episode] = []
        seen: dict[str, str] = {}
        for e in entries:
            for ep in _read_file(str(e)):
                if ep.episode_id in seen:
                    raise LogError(f"episode id also in {seen[ep.episode_id]}", file=e,
                                   episode=ep.episode_id)
                seen[ep.episode_id] = str(e)
                out.append(ep)
        return out
    return _read_file(os.fspath(path))


__all__ = ["read_log", "log_kind", "read_aitw", "read_json", "read_csv", "write_json",
           "write_csv", "Episode", "Event", "Step", "LogError", "EVENT_KINDS", "STYLES",
           "POSTURES"]
