"""A small on-disk cache of JSON results keyed by their arguments and the code that made them.

Used for inverse designs (:mod:`saf_core.design`): a design costs 0.2-1 s of CPU and the same
``(q, options)`` comes back in every notebook session and every sweep worker.  Entries
are keyed by a SHA-256 of the arguments *and* of the source files of the modules that
compute them, so editing the design code never serves a stale result.  Files are
written atomically (temporary file + :func:`os.replace`).  Each file is a record of the
code fingerprint, the key and the value, and is verified when read: a file that is not
such a record, was written by other code or for other arguments, or whose value fails
the caller's own check (a design's chain recomputed against its targets) is dropped with
one :class:`DiskCacheWarning` and the value recomputed -- never trusted.

Location: ``$SAF_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/saf_core`` (default
``~/.cache/saf_core``).  ``SAF_CACHE_DIR=off`` (or ``0``, ``none``) disables it.
"""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
import warnings
from pathlib import Path

_DISABLED = {"", "0", "off", "none", "false"}
_RECORD_KEYS = {"fingerprint", "key", "value"}


class DiskCacheWarning(UserWarning):
    """A disk-cache entry failed its check when read: it was dropped and recomputed."""


def _canonical(value) -> str:
    """JSON text of ``value`` as it reads back (tuples as lists), keys sorted."""
    return json.dumps(json.loads(json.dumps(value, default=repr)), sort_keys=True)


def cache_root() -> Path | None:
    """The cache folder, or None when disabled by ``SAF_CACHE_DIR``."""
    value = os.environ.get("SAF_CACHE_DIR")
    if value is not None:
        return None if value.strip().lower() in _DISABLED else Path(value)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "saf_core"


def source_fingerprint(*parts) -> str:
    """SHA-256 over source files (paths ending in ``.py``) and version strings: the code a
    cached value depends on."""
    digest = hashlib.sha256()
    for part in parts:
        part = str(part)
        digest.update(Path(part).read_bytes() if part.endswith(".py") else part.encode())
    return digest.hexdigest()


class DiskCache:
    """JSON values in ``<root>/<namespace>/<key hash>.json``."""

    def __init__(self, namespace: str, fingerprint: str):
        self.namespace = namespace
        self.fingerprint = fingerprint

    def path(self, key) -> Path | None:
        """The file of ``key`` (None when the cache is disabled)."""
        return self._path(key)

    def _path(self, key) -> Path | None:
        root = cache_root()
        if root is None:
            return None
        text = json.dumps([self.fingerprint, key], sort_keys=True, default=repr)
        return root / self.namespace / (hashlib.sha256(text.encode()).hexdigest() + ".json")

    def get(self, key, check=None):
        """The stored value, or None (missing or disabled, or dropped: see the module notes).

        ``check(value)`` returns None for a value that may be served, else the reason why not.
        """
        path = self._path(key)
        if path is None or not path.is_file():
            return None
        try:
            record = json.loads(path.read_text())
        except OSError:
            return None
        except ValueError:
            return self._drop(path, "it is not JSON")
        if not isinstance(record, dict) or set(record) != _RECORD_KEYS:
            return self._drop(path, "it is not a cache record")
        if record["fingerprint"] != self.fingerprint:
            return self._drop(path, "it was written by another code version")
        if _canonical(record["key"]) != _canonical(key):
            return self._drop(path, "it was made for other arguments")
        reason = None if check is None else check(record["value"])
        if reason is not None:
            return self._drop(path, reason)
        return record["value"]

    @staticmethod
    def _drop(path: Path, reason: str):
        warnings.warn(f"disk cache entry {path} dropped and recomputed: {reason}",
                      DiskCacheWarning, stacklevel=3)
        try:
            path.unlink()
        except OSError:
            pass
        return None

    def put(self, key, value) -> None:
        """Store ``value`` (JSON-serialisable); a read-only or full disk is not an error."""
        path = self._path(key)
        if path is None:
            return
        tmp = None
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=".tmp", suffix=".json", dir=path.parent)
            with os.fdopen(fd, "w") as fh:
                json.dump({"fingerprint": self.fingerprint, "key": key, "value": value}, fh,
                          default=repr)
            os.replace(tmp, path)
        except OSError:
            if tmp is not None and os.path.exists(tmp):
                os.remove(tmp)
