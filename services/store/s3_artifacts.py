"""Artifacts in an S3-compatible bucket (MinIO, AWS S3, ...), through boto3.

Each job is a key prefix: ``<prefix><job id>/<artifact name>``. A PUT replaces an object
whole, so a reader never sees a half-written artifact, as with the local store's renames.
Since job ids sort by creation time, the purge lists the bucket in key order and stops at the
first job created after the cutoff: it reads only what it deletes (plus one page). Failures
of the bucket are ``ArtifactStoreError`` (an ``OSError``, as a failing disk is for the local
store), naming the bucket and the key.
"""

import uuid
from collections.abc import Iterator
from contextlib import contextmanager

import boto3
from botocore.client import BaseClient
from botocore.config import Config
from botocore.exceptions import BotoCoreError, ClientError

from services.settings import Settings
from services.store.artifacts import CHUNK, ArtifactNotFound, ArtifactStore, check_name
from services.store.ids import is_job_id, lowest_id

MISSING = {"NoSuchKey", "404", "NotFound"}
PROBE_DIR = ".probe/"  # sorts before every job id, so the purge never lists it as a job


class ArtifactStoreError(OSError):
    """The bucket could not be reached or refused an operation."""


@contextmanager
def failures(bucket: str, what: str) -> Iterator[None]:
    """Turn boto3's errors into ``ArtifactStoreError`` saying what was being done where."""
    try:
        yield
    except (BotoCoreError, ClientError) as exc:
        raise ArtifactStoreError(f"bucket {bucket!r}: {what} failed: {exc}") from exc


def s3_client(settings: Settings) -> BaseClient:
    """A boto3 S3 client for the settings' endpoint, region and credentials."""
    secret = settings.s3_secret_access_key.get_secret_value() if settings.s3_secret_access_key else None
    config = Config(
        s3={"addressing_style": settings.s3_addressing_style},
        connect_timeout=settings.s3_timeout_s,
        read_timeout=settings.s3_timeout_s,
        retries={"mode": "standard", "max_attempts": 3},
    )
    return boto3.session.Session().client(
        "s3",
        endpoint_url=settings.s3_endpoint_url,
        region_name=settings.s3_region,
        aws_access_key_id=settings.s3_access_key_id,
        aws_secret_access_key=secret,
        config=config,
    )


class S3ArtifactStore(ArtifactStore):
    """Artifacts as objects ``<prefix><job id>/<name>`` of ``bucket``; ``page_size`` is the
    listing page and delete batch of the purge (S3 deletes at most 1000 keys per request)."""

    def __init__(self, client: BaseClient, bucket: str, prefix: str = "", page_size: int = 1000) -> None:
        if not 1 <= page_size <= 1000:
            raise ValueError(f"page_size must be within 1..1000, not {page_size}")
        self.client, self.bucket, self.prefix, self.page_size = client, bucket, prefix, page_size

    def key(self, job_id: str, name: str) -> str:
        """The object key of an artifact; raises ``ArtifactNotFound`` for a bad id or name."""
        if not is_job_id(job_id):
            raise ArtifactNotFound(f"no job {job_id!r}")
        return f"{self.prefix}{job_id}/{check_name(name)}"

    def put(self, job_id: str, name: str, data: bytes) -> None:
        key = self.key(job_id, name)
        with failures(self.bucket, f"writing {key!r}"):
            self.client.put_object(Bucket=self.bucket, Key=key, Body=data)

    def _get(self, job_id: str, name: str, byte_range: str | None = None) -> tuple[str, dict]:
        key = self.key(job_id, name)
        with failures(self.bucket, f"reading {key!r}"):
            try:
                extra = {"Range": byte_range} if byte_range else {}
                return key, self.client.get_object(Bucket=self.bucket, Key=key, **extra)
            except ClientError as exc:
                if exc.response.get("Error", {}).get("Code") in MISSING:
                    raise ArtifactNotFound(f"job {job_id} has no artifact {name!r}") from None
                raise

    def open(self, job_id: str, name: str, first: int = 0, last: int | None = None) -> tuple[int, Iterator[bytes]]:
        ranged = first > 0 or last is not None
        key, response = self._get(job_id, name, f"bytes={first}-{'' if last is None else last}" if ranged else None)
        body = response["Body"]
        # A ranged answer's Content-Length is the part's; the whole size ends its Content-Range.
        size = int(response["ContentRange"].rsplit("/", 1)[1]) if ranged else response["ContentLength"]

        def chunks() -> Iterator[bytes]:
            try:
                with failures(self.bucket, f"reading {key!r}"):
                    yield from body.iter_chunks(CHUNK)
            finally:
                body.close()  # also when the reader stops early (a client that went away)

        return size, chunks()

    def read(self, job_id: str, name: str) -> bytes:
        key, response = self._get(job_id, name)
        body = response["Body"]
        try:
            with failures(self.bucket, f"reading {key!r}"):
                return body.read()
        finally:
            body.close()

    def purge_before(self, cutoff_ms: int) -> int:
        bound = lowest_id(cutoff_ms)  # every id below it was created before the cutoff
        jobs: set[str] = set()
        batch: list[str] = []
        pages = self.client.get_paginator("list_objects_v2").paginate(
            Bucket=self.bucket, Prefix=self.prefix, PaginationConfig={"PageSize": self.page_size}
        )
        with failures(self.bucket, f"purging the jobs under {self.prefix!r} before {bound}"):
            for page in pages:
                for entry in page.get("Contents", []):
                    job_id = entry["Key"][len(self.prefix) :].split("/", 1)[0]
                    if job_id >= bound:
                        self._delete(batch)
                        return len(jobs)
                    if is_job_id(job_id):
                        jobs.add(job_id)
                        batch.append(entry["Key"])
                        if len(batch) == self.page_size:
                            self._delete(batch)
            self._delete(batch)
        return len(jobs)

    def delete_job(self, job_id: str) -> None:
        if not is_job_id(job_id):
            raise ArtifactNotFound(f"no job {job_id!r}")
        prefix = f"{self.prefix}{job_id}/"
        with failures(self.bucket, f"deleting the files under {prefix!r}"):
            listing = self.client.list_objects_v2(Bucket=self.bucket, Prefix=prefix)
            self._delete([entry["Key"] for entry in listing.get("Contents", [])])

    def _delete(self, keys: list[str]) -> None:
        """Delete ``keys`` (emptying the list); raises ``ArtifactStoreError`` naming a key
        that the bucket would not delete."""
        if not keys:
            return
        answer = self.client.delete_objects(
            Bucket=self.bucket, Delete={"Objects": [{"Key": key} for key in keys], "Quiet": True}
        )
        keys.clear()
        if errors := answer.get("Errors"):
            first = errors[0]
            raise ArtifactStoreError(
                f"bucket {self.bucket!r} did not delete {first.get('Key')!r}: "
                f"{first.get('Code')} {first.get('Message')} ({len(errors)} keys failed)"
            )

    def writable(self) -> bool:
        """Writes and deletes a small probe object: credentials, bucket and policy all work."""
        key = f"{self.prefix}{PROBE_DIR}{uuid.uuid4().hex}"
        try:
            self.client.put_object(Bucket=self.bucket, Key=key, Body=b"")
            self.client.delete_object(Bucket=self.bucket, Key=key)
            return True
        except (BotoCoreError, ClientError):
            return False
