"""Liveness and readiness probes (no authentication)."""

from fastapi import APIRouter

from services.gateway.deps import ArtifactsDep, RedisDep
from services.gateway.problems import ProblemError

router = APIRouter(tags=["health"])


@router.get("/healthz", operation_id="healthz", summary="Liveness")
def healthz() -> dict[str, str]:
    """The process answers."""
    return {"status": "ok"}


@router.get(
    "/readyz", operation_id="readyz", summary="Readiness", responses={503: {"description": "A dependency is down."}}
)
def readyz(client: RedisDep, artifacts: ArtifactsDep) -> dict[str, str]:
    """The job store answers and the artifact store takes writes."""
    failing = []
    try:
        client.ping()
    except Exception as exc:  # any failure of the client means "not ready"
        failing.append(f"redis: {exc}")
    if not artifacts.writable():
        failing.append("artifact storage is not writable")
    if failing:
        raise ProblemError(503, "not-ready", "; ".join(failing), {"Retry-After": "5"})
    return {"status": "ready"}
