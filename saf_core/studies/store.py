"""Result stores of sweeps and basin runs: self-describing, verified, locked, atomic.

A store is a Parquet or CSV table plus a record of what produced it (its *identity*:
study and builder with their parameters, point names, saf_core version) and a
SHA-256 digest of its rows.

* CSV: the first line is ``# saf_core store {identity as JSON}``, the last
  ``# end rows=N sha256=HEX`` (digest of the CSV text between them).  A file cut
  anywhere misses or contradicts its last line.
* Parquet: the same record in the schema metadata (key ``saf_core.store``), data pages
  written with CRC checksums and verified when read.

Every write goes to a temporary file in the same folder which is flushed and
``fsync``-ed before :func:`os.replace` puts it in place (and the folder is synced), so
a crash at any moment leaves the previous or the new store, never a mixture.  Files
get the permissions of the process's umask, like any other file it creates.  A store
is locked (``fcntl.flock`` on a hidden ``.NAME.lock`` file beside it) while a sweep
writes it: a second writer is refused at once instead of silently losing rows.
"""
from __future__ import annotations

import hashlib
import io
import json
import math
import os
import re
import tempfile
from pathlib import Path

import numpy as np

from .._util.validation import ArgumentTypeError

try:  # POSIX only; elsewhere stores are not locked
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None

STORE_SUFFIXES = (".parquet", ".pq", ".csv")
#: Text columns of the built-in studies (kept as text when a CSV store is read back).
TEXT_COLUMNS = ("code", "modes_reached", "error")
FORMAT = "saf_core store v1"
_CSV_HEAD = "# " + FORMAT + " "
_CSV_END = re.compile(rb"^# end rows=(\d+) sha256=([0-9a-f]{64})\n?$")
_META_KEY = b"saf_core.store"


class StoreError(ValueError):
    """A store that cannot be used: damaged, from other settings, or locked."""


def store_path(store, name: str = "store", *, writing: bool = True) -> Path | None:
    """``store`` as a :class:`~pathlib.Path` with a known suffix (None stays None).

    When ``writing``, its folder must exist (no folder is created silently) and accept a
    new file (tried with a temporary one: ``/proc`` passes every permission test and takes
    none).
    """
    if store is None:
        return None
    if not isinstance(store, (str, os.PathLike)):
        raise ArgumentTypeError(f"`{name}` must be a file name (str or path) or None, "
                        f"got {type(store).__name__}")
    path = Path(store)
    if path.suffix.lower() not in STORE_SUFFIXES:
        raise ValueError(f"`{name}` must end in one of {STORE_SUFFIXES}, got {str(store)!r}")
    if writing:
        folder = path.parent
        if not folder.is_dir():
            raise ValueError(f"`{name}` folder {str(folder)!r} does not exist (create it first)")
        if not os.access(folder, os.W_OK | os.X_OK):
            raise ValueError(f"`{name}` folder {str(folder)!r} is not writable")
        if path.exists() and not path.is_file():
            raise ValueError(f"`{name}` {str(path)!r} exists and is not a file")
        try:
            with tempfile.NamedTemporaryFile(prefix=f".{path.name}.", suffix=".probe",
                                             dir=folder):
                pass
        except OSError as exc:
            raise ValueError(f"`{name}` folder {str(folder)!r} does not accept new files "
                             f"({exc.strerror})") from None
    return path


# -- verification ------------------------------------------------------------------------
def normalise(frame):
    """Text columns as text (empty for missing), so written and read frames agree."""
    frame = frame.copy()
    for c in TEXT_COLUMNS:
        if c in frame.columns:
            frame[c] = frame[c].astype(object).where(frame[c].notna(), "").astype(str)
    return frame


def _csv_text(frame) -> str:
    return frame.to_csv(index=False, lineterminator="\n")


def _digest(text: str | bytes) -> str:
    return hashlib.sha256(text.encode() if isinstance(text, str) else text).hexdigest()


def _damaged(path, why) -> StoreError:
    return StoreError(f"`store` {str(path)!r} is damaged ({why}); remove it or start afresh "
                      "with overwrite=True (CLI: --overwrite)")


def _read_csv_body(body: bytes):
    import pandas as pd

    if not body.strip():
        return pd.DataFrame()
    return pd.read_csv(io.BytesIO(body), dtype={c: str for c in TEXT_COLUMNS},
                       keep_default_na=False,
                       na_values=[""])


def read_store_with_identity(store):
    """``(frame, identity)`` of a store; ``identity`` is None for a plain table without
    a saf_core record.  A damaged store raises :class:`StoreError` naming the file."""
    import pandas as pd

    path = store_path(store, writing=False)
    if path is None or not path.exists():
        return pd.DataFrame(), None
    try:
        if path.suffix.lower() == ".csv":
            frame, identity = _read_csv(path)
        else:
            frame, identity = _read_parquet(path)
    except (StoreError, FileNotFoundError, PermissionError, IsADirectoryError, MemoryError):
        raise
    except Exception as exc:  # noqa: BLE001 - whatever a damaged file makes a reader raise
        raise _damaged(path, f"{type(exc).__name__}: {' '.join(str(exc).split())[:120]}") from None
    return normalise(frame), identity


def _read_csv(path: Path):
    raw = path.read_bytes()
    if not raw.startswith(b"#"):
        return _read_csv_body(raw), None                 # a plain CSV table
    if not raw.startswith(_CSV_HEAD.encode()):
        raise _damaged(path, "its first line is not a saf_core store header")
    head, sep, rest = raw.partition(b"\n")
    if not sep:
        raise _damaged(path, "cut inside its first line")
    identity = json.loads(head[len(_CSV_HEAD):].decode())
    body, _, last = rest[:-1].rpartition(b"\n") if rest.endswith(b"\n") else (rest, b"", b"")
    match = _CSV_END.match(last + b"\n") if last else None
    if match is None:
        raise _damaged(path, "cut short: its end line is missing")
    body = body + b"\n" if body else body
    rows, digest = int(match.group(1)), match.group(2).decode()
    if _digest(body) != digest:
        raise _damaged(path, "its rows do not match their checksum")
    frame = _read_csv_body(body)
    if len(frame) != rows:
        raise _damaged(path, f"{len(frame)} rows, {rows} recorded")
    return frame, identity


def _read_parquet(path: Path):
    import pyarrow.parquet as pq

    table = pq.read_table(path, page_checksum_verification=True)
    meta = (table.schema.metadata or {}).get(_META_KEY)
    frame = table.to_pandas()
    if meta is None:
        return frame, None
    record = json.loads(meta.decode())
    frame = normalise(frame)
    if len(frame) != record["rows"] or _digest(_csv_text(frame)) != record["sha256"]:
        raise _damaged(path, "its rows do not match their checksum")
    return frame, record["identity"]


def read_store(store):
    """The rows of a store as a DataFrame (empty if the file does not exist).

    The store is verified: a file cut short or with changed bytes raises
    :class:`StoreError` (a ``ValueError``) naming it.
    """
    return read_store_with_identity(store)[0]


# -- writing -----------------------------------------------------------------------------
def _umask() -> int:
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except OSError:  # pragma: no cover - not Linux
        pass
    mask = os.umask(0o022)  # pragma: no cover
    os.umask(mask)  # pragma: no cover
    return mask  # pragma: no cover


def _encode(frame, path: Path, identity) -> bytes:
    text = _csv_text(frame)
    digest = _digest(text)
    if path.suffix.lower() == ".csv":
        head = _CSV_HEAD + json.dumps(identity, sort_keys=True, allow_nan=False)
        return f"{head}\n{text}# end rows={len(frame)} sha256={digest}\n".encode()
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(frame, preserve_index=False)
    record = json.dumps({"identity": identity, "rows": len(frame), "sha256": digest},
                        sort_keys=True, allow_nan=False)
    table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                           _META_KEY: record.encode()})
    buffer = io.BytesIO()
    pq.write_table(table, buffer, write_page_checksum=True)
    return buffer.getvalue()


def write_store(frame, path: Path, identity: dict | None = None):
    """Write ``frame`` (with its ``identity`` record) atomically and durably."""
    frame = normalise(frame)
    data = _encode(frame, path, identity or {})
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
    try:
        dir_fd = os.open(path.parent, os.O_RDONLY)
    except OSError:  # pragma: no cover - folders that cannot be opened (some platforms)
        return
    try:
        os.fsync(dir_fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(dir_fd)


def remove_stale_temporaries(path: Path):
    """Temporary files a killed writer of ``path`` left behind (only under the lock)."""
    for tmp in path.parent.glob(f".{path.name}.*.tmp"):
        try:
            tmp.unlink()
        except OSError:
            pass


# -- identity ------------------------------------------------------------------------------
def jsonable(value):
    """``value`` as JSON data (tuples as lists, numpy scalars as numbers, others by repr)."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, np.integer)) and not isinstance(value, np.bool_):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else repr(float(value))
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (list, tuple, np.ndarray)):
        return [jsonable(v) for v in value]
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in sorted(value.items(), key=lambda kv: str(kv[0]))}
    return repr(value)


def _flatten(value, prefix=""):
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            out.update(_flatten(v, f"{prefix}.{k}" if prefix else k))
        return out
    return {prefix: value}


def identity_differences(stored: dict, current: dict) -> list[str]:
    """``"key: stored X, now Y"`` for every setting that differs."""
    a, b = _flatten(stored), _flatten(current)
    out = []
    for key in sorted(set(a) | set(b)):
        if a.get(key, "<absent>") != b.get(key, "<absent>"):
            out.append(f"{key}: stored {json.dumps(a.get(key, '<absent>'))}, "
                       f"now {json.dumps(b.get(key, '<absent>'))}")
    return out


# -- lock --------------------------------------------------------------------------------
class StoreLock:
    """Exclusive, non-blocking lock of a store for the duration of a ``with`` block."""

    def __init__(self, path: Path):
        self.path = path
        self.lock_path = path.with_name(f".{path.name}.lock")
        self.fd = None

    def __enter__(self):
        if fcntl is None:  # pragma: no cover
            return self
        while True:
            try:
                fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o666)
            except OSError as exc:
                raise StoreError(f"`store` {str(self.path)!r}: cannot create its lock file "
                                 f"({exc.strerror}); is the folder writable?") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                try:
                    holder = os.pread(fd, 32, 0).decode(errors="replace").strip()
                finally:
                    os.close(fd)
                raise StoreError(f"`store` {str(self.path)!r} is being written by another "
                                 f"sweep (process {holder or '?'}); wait for it or use "
                                 "another store") from None
            # the holder before us may have removed the file after we opened it
            try:
                same = os.fstat(fd).st_ino == os.stat(self.lock_path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, str(os.getpid()).encode(), 0)
        except OSError as exc:      # a full disk: leave no lock file behind
            os.unlink(self.lock_path)
            os.close(fd)
            raise OSError(exc.errno, f"`store` {str(self.path)!r}: its lock file could not be "
                                     f"written ({exc.strerror})") from None
        self.fd = fd
        return self

    def __exit__(self, *exc):
        if self.fd is not None:
            try:
                os.unlink(self.lock_path)
            except OSError:
                pass
            os.close(self.fd)
            self.fd = None
        return False
