"""Artifact storage behind one interface: a job's input photos and its output files.

``LocalArtifactStore`` keeps them in a folder (``./var/artifacts`` by default), one
sub-folder per job; writes are atomic (temporary file, then rename) so a reader never sees a
half-written file. ``services.store.s3_artifacts`` implements the same methods on an
S3-compatible bucket; ``services.store.artifact_store`` picks one from the settings.
"""

import os
import re
import shutil
import tempfile
from abc import ABC, abstractmethod
from collections.abc import Iterator
from pathlib import Path

from services.store.ids import id_time_ms, is_job_id

NAME_PATTERN = re.compile(r"^[a-z0-9][a-z0-9_.-]{0,100}$")
CHUNK = 256 * 1024


class ArtifactNotFound(LookupError):
    pass


def check_name(name: str) -> str:
    """Artifact names are flat, lower-case file names: nothing that could leave the job."""
    if not NAME_PATTERN.match(name) or ".." in name:
        raise ArtifactNotFound(f"no artifact named {name!r}")
    return name


class ArtifactStore(ABC):
    """A job's files by name. Every method raises ``ArtifactNotFound`` for a bad job id or name
    and an ``OSError`` when the storage itself fails (a disk, a bucket out of reach)."""

    @abstractmethod
    def put(self, job_id: str, name: str, data: bytes) -> None:
        """Store ``data`` as ``name`` of ``job_id`` (replacing any earlier one)."""

    @abstractmethod
    def open(self, job_id: str, name: str, first: int = 0, last: int | None = None) -> tuple[int, Iterator[bytes]]:
        """The size of an artifact and the chunks of its bytes ``first`` to ``last`` (inclusive;
        None: to the end); raises ``ArtifactNotFound``."""

    @abstractmethod
    def read(self, job_id: str, name: str) -> bytes:
        """The whole artifact; raises ``ArtifactNotFound``."""

    @abstractmethod
    def purge_before(self, cutoff_ms: int) -> int:
        """Delete every job created before ``cutoff_ms``; returns how many."""

    @abstractmethod
    def delete_job(self, job_id: str) -> None:
        """Delete every file of ``job_id`` (none is fine)."""

    @abstractmethod
    def writable(self) -> bool:
        """Whether the store accepts writes now (for readiness checks)."""


class LocalArtifactStore(ArtifactStore):
    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    def _path(self, job_id: str, name: str) -> Path:
        if not is_job_id(job_id):
            raise ArtifactNotFound(f"no job {job_id!r}")
        return self.root / job_id / check_name(name)

    def put(self, job_id: str, name: str, data: bytes) -> None:
        path = self._path(job_id, name)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            os.replace(tmp, path)
        except BaseException:
            os.unlink(tmp)
            raise

    def open(self, job_id: str, name: str, first: int = 0, last: int | None = None) -> tuple[int, Iterator[bytes]]:
        path = self._path(job_id, name)
        try:
            f = path.open("rb")
        except FileNotFoundError:
            raise ArtifactNotFound(f"job {job_id} has no artifact {name!r}") from None
        size = os.fstat(f.fileno()).st_size
        left = (size - 1 if last is None else min(last, size - 1)) - first + 1

        def chunks() -> Iterator[bytes]:
            nonlocal left
            with f:
                f.seek(first)
                while left > 0 and (block := f.read(min(CHUNK, left))):
                    left -= len(block)
                    yield block

        return size, chunks()

    def read(self, job_id: str, name: str) -> bytes:
        try:
            return self._path(job_id, name).read_bytes()
        except FileNotFoundError:
            raise ArtifactNotFound(f"job {job_id} has no artifact {name!r}") from None

    def purge_before(self, cutoff_ms: int) -> int:
        count = 0
        if not self.root.is_dir():
            return 0
        for entry in self.root.iterdir():
            if entry.is_dir() and is_job_id(entry.name) and id_time_ms(entry.name) < cutoff_ms:
                shutil.rmtree(entry, ignore_errors=True)
                count += 1
        return count

    def delete_job(self, job_id: str) -> None:
        if not is_job_id(job_id):
            raise ArtifactNotFound(f"no job {job_id!r}")
        shutil.rmtree(self.root / job_id, ignore_errors=True)

    def writable(self) -> bool:
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryFile(dir=self.root):
                return True
        except OSError:
            return False
