"""/docs (Swagger UI) and /redoc from files on this machine: the pages work without internet.

The scripts, CSS and favicon are the ones the `fastapi-offline` package ships (Swagger UI 5, Redoc 2), served at
ASSETS. The pages' Content-Security-Policy lets them load from this server only: Redoc's sidebar asks
cdn.redoc.ly for its logo whatever its options say, and the browser refuses that instead of sending it (Redoc
then leaves the logo out).
"""

from __future__ import annotations

from fastapi import FastAPI
from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles

ASSETS = "/docs-assets"
CSP = "; ".join([
    "default-src 'self'",
    "script-src 'self' 'unsafe-inline'",  # Swagger UI starts from an inline script
    "style-src 'self' 'unsafe-inline'",  # both inject their styles
    "img-src 'self' data:",
    "worker-src 'self' blob:",  # Redoc's search index
])


def install(app: FastAPI, docs_url: str = "/docs", redoc_url: str = "/redoc") -> None:
    """Serve Swagger UI at docs_url and Redoc at redoc_url; the app is made with docs_url=redoc_url=None."""
    app.mount(ASSETS, StaticFiles(packages=[("fastapi_offline", "static")]), name="docs-assets")

    @app.get(docs_url, include_in_schema=False)
    async def swagger_ui() -> HTMLResponse:
        return _local(get_swagger_ui_html(
            openapi_url=app.openapi_url, title=f"{app.title} - Swagger UI",
            swagger_js_url=f"{ASSETS}/swagger-ui-bundle.js", swagger_css_url=f"{ASSETS}/swagger-ui.css",
            swagger_favicon_url=f"{ASSETS}/favicon.png", swagger_ui_parameters=app.swagger_ui_parameters))

    @app.get(redoc_url, include_in_schema=False)
    async def redoc() -> HTMLResponse:
        return _local(get_redoc_html(
            openapi_url=app.openapi_url, title=f"{app.title} - ReDoc", redoc_js_url=f"{ASSETS}/redoc.standalone.js",
            redoc_favicon_url=f"{ASSETS}/favicon.png", with_google_fonts=False))


def _local(page: HTMLResponse) -> HTMLResponse:
    page.headers["Content-Security-Policy"] = CSP
    return page
