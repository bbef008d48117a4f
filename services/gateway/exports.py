"""A batch's results as JSON or CSV (``GET /v1/batches/{id}/results``): one row per manifest
item, sku -> status, error, the main artifacts' hrefs and the quality figures, for a shop's
catalog tooling or a spreadsheet."""

import csv
import io

from api_schemas.batches import BatchResult
from services.store.batches import Batch
from services.store.jobs import JobRecord, JobStore
from services.store.public import public

# The CSV names these artifacts in their own columns; JSON lists every artifact.
CSV_ARTIFACTS = {"atlas": "atlas.png", "garment_glb": "garment.glb", "outfit_glb": "outfit.glb"}
# A cell starting like a formula is taken as one by spreadsheets: quote it as text (OWASP).
FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")


def results(jobs: JobStore, batch: Batch, base_url: str) -> list[BatchResult]:
    """Each item's outcome, in manifest order (one pipelined read of the jobs)."""
    ids = [item["job_id"] for item in batch.items if item.get("job_id")]
    records = dict(zip(ids, jobs.get_many(ids), strict=True))
    return [_row(item, records.get(item.get("job_id") or ""), base_url) for item in batch.items]


def _row(item: dict, record: JobRecord | None, base_url: str) -> BatchResult:
    if not item.get("job_id"):
        return BatchResult(sku=item["sku"], status="rejected", error_code="rejected", error_detail=item.get("error"))
    if record is None:
        return BatchResult(sku=item["sku"], job_id=item["job_id"], status="expired")
    view = public(record, base_url)
    result = view.result
    return BatchResult(
        sku=item["sku"],
        job_id=record.id,
        status=record.status.value,
        garments=result.garments if result else [],
        error_code=record.error.code if record.error else None,
        error_detail=record.error.detail if record.error else None,
        warnings=result.warnings if result else [],
        artifacts={a.name: a.href for a in view.artifacts if not a.name.startswith("input_")},
        quality=result.quality if result else {},
    )


def _cell(value: object) -> str:
    text = "" if value is None else str(value)
    return "'" + text if text.startswith(FORMULA_STARTS) else text


def to_csv(rows: list[BatchResult]) -> str:
    """The rows as CSV: fixed columns, then ``<garment>.<figure>`` for every quality figure any
    row has (sorted)."""
    figures = sorted({f"{g}.{k}" for row in rows for g, q in row.quality.items() for k in q})
    head = ["sku", "job_id", "status", "garments", "error_code", "error_detail", "warnings", *CSV_ARTIFACTS, *figures]
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\r\n")
    writer.writerow(head)
    for row in rows:
        flat = {f"{g}.{k}": v for g, q in row.quality.items() for k, v in q.items()}
        text = [row.sku, row.job_id, row.status, " ".join(row.garments), row.error_code, row.error_detail]
        text += [" | ".join(row.warnings), *(row.artifacts.get(name) for name in CSV_ARTIFACTS.values())]
        writer.writerow([_cell(v) for v in text] + [flat.get(f, "") for f in figures])  # numbers as they are
    return out.getvalue()
