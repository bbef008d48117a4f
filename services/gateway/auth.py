"""Bearer API keys: every /v1 request acts for the tenant of its key."""

from fastapi import Depends, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from starlette.concurrency import run_in_threadpool

from services.gateway.apikeys import KeyRegistry, Principal
from services.gateway.problems import ProblemError

bearer = HTTPBearer(auto_error=False, description="An API key: `Authorization: Bearer <key>`.")


async def authenticate(
    request: Request, credentials: HTTPAuthorizationCredentials | None = Depends(bearer)
) -> Principal:
    """The principal of the request's API key; 401 without a valid one. Async, so that a
    configured key costs no trip to the thread pool; a key kept in Redis is looked up there."""
    challenge = {"WWW-Authenticate": 'Bearer realm="garment-digitizer"'}
    if credentials is None:
        raise ProblemError(401, "unauthenticated", "send an API key as `Authorization: Bearer <key>`", challenge)
    registry: KeyRegistry = request.app.state.keys
    principal = registry.lookup_configured(credentials.credentials)
    if principal is None:
        principal = await run_in_threadpool(registry.lookup, credentials.credentials)
    if principal is None:
        raise ProblemError(
            401,
            "invalid-api-key",
            "the API key is not known (or was revoked)",
            {"WWW-Authenticate": challenge["WWW-Authenticate"] + ', error="invalid_token"'},
        )
    return principal
