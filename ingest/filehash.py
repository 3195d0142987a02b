"""The SHA-256 of a file read, computed when it is first asked for and never of other bytes.

Why lazy: on a CPU without SHA instructions ``hashlib.sha256`` runs at ~0.27 GB/s, slower than
parsing the file (benchmarks/RESULTS.md, "Ingest"), and most reads never look at the hash. So a
reader takes, at read time, a cheap *fingerprint* of the bytes it consumed: xxHash's XXH3-128
(several GB/s) of the whole file in order, plus its size and modification time
(:class:`Fingerprint`). ``meta["sha256"]`` then holds a :class:`PendingSha256`, which
:class:`~ingest.recording.RecordingMeta` resolves on first access: the file is read again and
SHA-256 and XXH3-128 are computed in that same pass. If the size or the fingerprint differ, the
file changed since it was read and its SHA-256 would not describe the data: that is an
:class:`~ingest.recording.IngestError` naming the file, never a hash of other bytes.

XXH3 is not a cryptographic hash; it only has to notice an accidental change (a bench or a user
rewriting the file), for which a 128-bit non-cryptographic hash is ample. The SHA-256 itself
is always computed from the bytes.
"""

from __future__ import annotations

import hashlib
import io
import os
import threading
from pathlib import Path
from typing import Any

import xxhash

#: Name of the fingerprint algorithm, as written in ``meta["fingerprint"]``.
FINGERPRINT_ALGORITHM = "xxh3_128"
_BLOCK = 4 << 20  # bytes per read when hashing a file again


class Fingerprint:
    """XXH3-128 of a file's bytes fed in order, from offset 0 to the end.

    Readers feed it the bytes they actually used (``update``) and, for parts they skip, read
    those parts now (``update_range``), so that the digest is of the whole file as it was
    while it was being read.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._h = xxhash.xxh3_128()
        self.size = 0  # bytes fed so far = the next offset
        st = os.stat(self.path)
        self.mtime_ns = st.st_mtime_ns

    def restart(self) -> None:
        """Forget what was fed (a reader that reads the file again from the start)."""
        self._h = xxhash.xxh3_128()
        self.size = 0

    def update(self, data) -> None:
        """Feed the next bytes of the file (bytes, bytearray or memoryview)."""
        self._h.update(data)
        self.size += len(data) if not isinstance(data, memoryview) else data.nbytes

    def update_range(self, fd: int, end: int) -> None:
        """Read and feed the file's bytes from the current offset up to ``end``."""
        while self.size < end:
            block = os.pread(fd, min(_BLOCK, end - self.size), self.size)
            if not block:
                break  # the file is shorter than it was: the size check will tell
            self.update(block)

    def update_at(self, fd: int, offset: int, data) -> bool:
        """Feed the bytes up to ``offset`` (read now) and then ``data``, the file's bytes at
        ``offset``, already read. False, and nothing fed, if ``offset`` lies before what was
        fed already (index entries that overlap): the digest can then not be of the file in
        order, and the caller drops it."""
        if offset < self.size:
            return False
        self.update_range(fd, offset)
        self.update(data)
        return True

    def finish(self, fd: int | None = None) -> PendingSha256:
        """Feed the rest of the file (if ``fd`` is given) and return the pending SHA-256."""
        if fd is not None:
            self.update_range(fd, os.fstat(fd).st_size)
        return PendingSha256(self.path, self.size, self.mtime_ns, self._h.hexdigest())


def fingerprint_file(path: str | Path, since: os.stat_result | None = None) -> PendingSha256:
    """Fingerprint a whole file in one pass, for readers that cannot feed :class:`Fingerprint`
    the bytes they used (they read through a library).

    ``since`` is the file's stat when the reader opened it: if the size or modification time
    differ from it (or change during this pass), the file changed while it was read, and the
    pending SHA-256 is refused when asked for.
    """
    fp = Fingerprint(path)
    with open(path, "rb") as fh:
        fp.update_range(fh.fileno(), os.fstat(fh.fileno()).st_size)
        st = os.fstat(fh.fileno())
    pending = fp.finish()
    stats = [(st.st_size, st.st_mtime_ns)]
    if since is not None:
        stats.append((since.st_size, since.st_mtime_ns))
    if any(s != (fp.size, fp.mtime_ns) for s in stats):
        pending.error = "changed while it was being read"
    return pending


class HashingReader(io.RawIOBase):
    """A read-only file object that feeds every byte read to a :class:`Fingerprint`.

    Wraps an open binary file positioned at ``fingerprint.size``: what a parser reads through
    it (``pyarrow.PythonFile(HashingReader(...))``) is exactly what is fingerprinted.
    """

    def __init__(self, raw, fingerprint: Fingerprint):
        super().__init__()
        self._raw, self._fp = raw, fingerprint

    def readable(self) -> bool:
        return True

    def readinto(self, buffer) -> int:
        n = self._raw.readinto(buffer)
        if n:
            self._fp.update(memoryview(buffer)[:n])
        return n

    def read(self, size: int = -1) -> bytes:
        data = self._raw.read(size)
        if data:
            self._fp.update(data)
        return data


class PendingSha256:
    """The SHA-256 of ``path``, to be computed on first use and checked against a fingerprint.

    Parameters
    ----------
    path : Path
        The file (absolute, so that a change of working directory does not matter).
    size : int
        Bytes fingerprinted (the file's size when it was read).
    mtime_ns : int
        Modification time when it was read (reported in the error, not compared: a touched
        file with the same bytes has the same SHA-256).
    fingerprint : str
        XXH3-128 hex digest of those bytes.

    The result (or the error) is cached, and copies of a Recording's meta share this object,
    so the file is hashed at most once.
    """

    __slots__ = ("path", "size", "mtime_ns", "fingerprint", "error", "_digest", "_lock")

    def __init__(self, path: str | Path, size: int, mtime_ns: int, fingerprint: str):
        self.path = Path(path).absolute()
        self.size, self.mtime_ns, self.fingerprint = int(size), int(mtime_ns), fingerprint
        self.error: str | None = None
        self._digest: str | None = None
        self._lock = threading.Lock()

    @property
    def tagged_fingerprint(self) -> str:
        """``"xxh3_128:<hex>"``, the value of ``meta["fingerprint"]``."""
        return f"{FINGERPRINT_ALGORITHM}:{self.fingerprint}"

    def resolve(self) -> str:
        """The SHA-256 hex digest of the file, provided it still holds the bytes read.

        Raises
        ------
        IngestError
            The file changed (size or fingerprint), changed while it was read, or cannot be
            read again.
        """
        from ingest.recording import IngestError  # recording imports this module

        with self._lock:
            if self._digest is not None:
                return self._digest
            if self.error is None:
                self.error = self._compute()
            if self.error is not None:
                raise IngestError(self.path, f"{self.error}; its SHA-256 would not describe "
                                  "the data read (read the file again to get a Recording "
                                  "and a hash of the same bytes)")
            return self._digest

    def _compute(self) -> str | None:
        sha, xxh = hashlib.sha256(), xxhash.xxh3_128()
        buf = bytearray(_BLOCK)
        view = memoryview(buf)
        total = 0
        try:
            with open(self.path, "rb", buffering=0) as fh:
                st = os.fstat(fh.fileno())
                if st.st_size != self.size:
                    return (f"changed since it was read ({st.st_size} bytes now, "
                            f"{self.size} then)")
                while True:
                    n = fh.readinto(buf)
                    if not n:
                        break
                    chunk = view[:n]
                    sha.update(chunk)  # releases the GIL
                    xxh.update(chunk)
                    total += n
        except OSError as exc:
            return f"cannot be read again to compute its SHA-256 ({exc.strerror or exc})"
        if total != self.size or xxh.hexdigest() != self.fingerprint:
            changed = "" if st.st_mtime_ns == self.mtime_ns else ", modified after the read"
            return f"changed since it was read (its content differs{changed})"
        self._digest = sha.hexdigest()
        return None

    @property
    def done(self) -> bool:
        return self._digest is not None

    # the lock cannot be pickled or copied; the rest can
    def __getstate__(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in ("path", "size", "mtime_ns", "fingerprint",
                                               "error", "_digest")}

    def __setstate__(self, state: dict[str, Any]) -> None:
        for k, v in state.items():
            setattr(self, k, v)
        self._lock = threading.Lock()

    def __copy__(self) -> PendingSha256:
        return self  # shared: one hash for every copy of the meta

    def __deepcopy__(self, memo) -> PendingSha256:
        return self

    def __repr__(self) -> str:
        state = self._digest or self.error or "not computed yet"
        return (f"<PendingSha256 {self.path} ({self.size} bytes, "
                f"{self.tagged_fingerprint}): {state}>")


__all__ = ["FINGERPRINT_ALGORITHM", "Fingerprint", "HashingReader", "PendingSha256",
           "fingerprint_file"]
