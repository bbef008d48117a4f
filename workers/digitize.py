"""One digitization job, stage by stage: the job record says where it is, and a cancel
request is honoured between stages.

Stages (progress when each starts): decode 0.05, landmarks 0.15, texture 0.45, store 0.9.
"""

import logging
import time
from dataclasses import dataclass

import numpy as np
import redis
from celery.exceptions import SoftTimeLimitExceeded

from api_schemas.jobs import (
    ArtifactEntry,
    InputArtifact,
    JobError,
    JobOptions,
    JobResult,
    JobStatus,
    output_content_type,
)
from services.photos import PhotoError, inspect_photo
from services.pipeline.digitize import Digitization, DigitizeError, DigitizeOptions
from services.pipeline.imageio import ImageError, decode_image
from services.pipeline.transfer import TransferOptions
from services.settings import Settings
from services.store.artifacts import ArtifactStore
from services.store.jobs import JobRecord, JobStore
from services.store.metrics import MetricsStore
from services.webhooks.addresses import parse_networks
from services.webhooks.fetch import FetchError, fetch_image
from workers import models

log = logging.getLogger(__name__)


def digitize_options(options: JobOptions) -> DigitizeOptions:
    """The pipeline's options for a job's."""
    return DigitizeOptions(
        transfer=TransferOptions(back=options.back),
        inpaint=options.inpaint,
        atlas_size=options.atlas_size,
        body=options.body,
    )


class Canceled(Exception):
    """The client asked to cancel; raised at a stage boundary."""


class JobFailed(Exception):
    def __init__(self, code: str, detail: str) -> None:
        super().__init__(detail)
        self.code = code
        self.detail = detail


@dataclass
class JobRunner:
    settings: Settings
    jobs: JobStore
    artifacts: ArtifactStore
    metrics: MetricsStore

    def run(self, job_id: str) -> JobStatus | None:
        """Run the job unless it has ended, was canceled or used up its attempts; returns the
        final status (None when the job no longer exists)."""
        record = self.jobs.start_attempt(job_id, self.settings.max_attempts)
        if record is None:
            log.warning("job %s has expired or never existed; dropping its task", job_id)
            return None
        if record.status != JobStatus.running:
            log.info("job %s is %s; not running it", job_id, record.status.value)
            return record.status
        log.info("job %s: attempt %d", job_id, record.attempts)
        try:
            return self._stages(record)
        except Canceled:
            self.jobs.finish(job_id, JobStatus.canceled)
            return JobStatus.canceled
        except JobFailed as exc:
            self._fail(job_id, exc.code, exc.detail)
        except SoftTimeLimitExceeded:
            self._fail(job_id, "timeout", f"the job took longer than {self.settings.task_soft_time_limit_s:g} s")
        except redis.RedisError:
            raise  # the job store is down: the task is retried, the job is not failed
        except Exception as exc:
            log.exception("job %s crashed", job_id)
            self._fail(job_id, "internal-error", f"an unexpected error stopped the job ({type(exc).__name__})")
        return JobStatus.failed

    def _fail(self, job_id: str, code: str, detail: str) -> None:
        log.info("job %s failed: %s: %s", job_id, code, detail)
        self.jobs.finish(job_id, JobStatus.failed, error=JobError(code=code, detail=detail))

    def _stage(self, job_id: str, stage: str, progress: float) -> None:
        record = self.jobs.set_stage(job_id, stage, progress)
        if record is None or record.cancel_requested or record.status != JobStatus.running:
            raise Canceled

    def _stages(self, record: JobRecord) -> JobStatus:
        job_id = record.id
        try:
            digitizer = models.digitizer(self.settings)
        except FileNotFoundError as exc:
            raise JobFailed("model-missing", f"the worker cannot digitize: {exc}") from None
        timings: dict[str, float] = {}

        self._stage(job_id, "decode", 0.05)
        t = time.perf_counter()
        fetched = False
        for kind, url in ((InputArtifact.image, record.image_url), (InputArtifact.back_image, record.back_image_url)):
            if url and kind not in {a.name for a in record.artifacts}:
                record, fetched = self._fetch(record, kind, url), True
        if fetched:
            timings["fetch"] = (time.perf_counter() - t) * 1e3
            t = time.perf_counter()
        names = {a.name for a in record.artifacts}
        image = self._decode(job_id, InputArtifact.image)
        back = self._decode(job_id, InputArtifact.back_image) if InputArtifact.back_image in names else None
        timings["decode"] = (time.perf_counter() - t) * 1e3

        self._stage(job_id, "landmarks", 0.15)
        t = time.perf_counter()
        try:
            prediction, back_input = digitizer.predict(image, record.garment, back)
        except DigitizeError as exc:
            raise JobFailed(exc.code, str(exc)) from None
        timings["landmarks"] = (time.perf_counter() - t) * 1e3

        self._stage(job_id, "texture", 0.45)
        try:
            result = digitizer.from_prediction(image, prediction, back_input, digitize_options(record.options), timings)
        except DigitizeError as exc:
            raise JobFailed(exc.code, str(exc)) from None

        self._stage(job_id, "store", 0.9)
        t = time.perf_counter()
        outputs = self._store(job_id, result)
        timings = dict(result.timings_ms, store=round((time.perf_counter() - t) * 1e3, 1))
        summary = JobResult.model_validate(result.result_json() | {"timings_ms": timings})
        self.jobs.finish(job_id, JobStatus.succeeded, result=summary, artifacts=record.artifacts + outputs)
        # After the finish: a retry of this task (the store failing here) cannot count the job twice.
        self.metrics.observe_stages({stage: ms for stage, ms in timings.items() if stage != "total"})
        log.info("job %s succeeded in %.0f ms", job_id, timings.get("total", 0))
        return JobStatus.succeeded

    def _fetch(self, record: JobRecord, kind: InputArtifact, url: str) -> JobRecord:
        """Fetch a photo by URL (the webhooks' address guard, the upload size limit, the webhook
        deadline), keep it as the job's ``kind`` input; the record after it."""
        field = "image_url" if kind is InputArtifact.image else "back_image_url"
        try:
            data = fetch_image(
                url,
                parse_networks(self.settings.webhook_allow_networks),
                self.settings.max_body_bytes,
                self.settings.webhook_deadline_s,
                self.settings.webhook_timeout_s,
            )
        except FetchError as exc:
            raise JobFailed(exc.code, str(exc).replace("image_url", field)) from None
        try:  # the upload checks: the format by content, a header that claims more pixels than its data holds
            info = inspect_photo(data, field, self.settings.max_pixels, self.settings.min_side)
        except PhotoError as exc:
            code = exc.kind if exc.kind == "unsupported-image-format" else "unreadable-image"
            raise JobFailed(code, exc.detail) from None
        self.artifacts.put(record.id, kind, data)
        entry = ArtifactEntry(name=kind, content_type=info.content_type, size=len(data))
        return self.jobs.update(record.id, lambda r: {"artifacts": [*r.artifacts, entry]}) or record

    def _decode(self, job_id: str, name: InputArtifact) -> np.ndarray:
        try:
            data = self.artifacts.read(job_id, name)
            return decode_image(data, max_pixels=self.settings.max_pixels, min_side=self.settings.min_side)
        except ImageError as exc:
            raise JobFailed("unreadable-image", f"{name}: {exc}") from None

    def _store(self, job_id: str, result: Digitization) -> list[ArtifactEntry]:
        """Store the outputs; their entries for the job record."""
        entries = []
        for name, data in result.artifacts().items():
            self.artifacts.put(job_id, name, data)
            entries.append(ArtifactEntry(name=name, content_type=output_content_type(name), size=len(data)))
        return entries
