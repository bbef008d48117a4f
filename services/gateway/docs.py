"""``/docs`` (Swagger UI) and ``/redoc`` with their scripts served from ``node_modules``
(``swagger-ui-dist``, ``redoc``, pinned by ``package-lock.json``), not from a CDN: the pages
work on a machine without internet, and load nothing from a third party."""

from fastapi import APIRouter
from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html
from fastapi.responses import FileResponse, HTMLResponse

from services.gateway.problems import ProblemError
from services.settings import ROOT

NODE = ROOT / "node_modules"
ASSETS = {
    "swagger-ui-bundle.js": NODE / "swagger-ui-dist" / "swagger-ui-bundle.js",
    "swagger-ui.css": NODE / "swagger-ui-dist" / "swagger-ui.css",
    "favicon-32x32.png": NODE / "swagger-ui-dist" / "favicon-32x32.png",
    "redoc.standalone.js": NODE / "redoc" / "bundles" / "redoc.standalone.js",
}
TITLE = "Garment digitizer API"
router = APIRouter(include_in_schema=False)


@router.get("/docs")
def swagger_ui() -> HTMLResponse:
    return get_swagger_ui_html(
        openapi_url="/openapi.json",
        title=TITLE,
        swagger_js_url="/docs/assets/swagger-ui-bundle.js",
        swagger_css_url="/docs/assets/swagger-ui.css",
        swagger_favicon_url="/docs/assets/favicon-32x32.png",
    )


@router.get("/redoc")
def redoc() -> HTMLResponse:
    return get_redoc_html(
        openapi_url="/openapi.json",
        title=TITLE,
        redoc_js_url="/docs/assets/redoc.standalone.js",
        redoc_favicon_url="/docs/assets/favicon-32x32.png",
        with_google_fonts=False,
    )


@router.get("/docs/assets/{name}")
def asset(name: str) -> FileResponse:
    path = ASSETS.get(name)
    if path is None or not path.is_file():
        raise ProblemError(404, "docs-asset-not-found", f"no docs asset {name!r} (installed by `npm ci`)")
    return FileResponse(path, headers={"Cache-Control": "public, max-age=86400"})
