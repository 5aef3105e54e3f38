"""/docs (Swagger UI) and /redoc served with their assets from the package, not a CDN.

FastAPI's default pages load Swagger UI's and ReDoc's JavaScript and CSS from a CDN, so
without internet they are blank. `install_docs(app)` serves the files vendored in
`server/static/docs/` (unmodified npm releases, see its README) at `/docs/assets/` and
builds both pages with FastAPI's `get_swagger_ui_html` / `get_redoc_html` pointing at
them (no Google fonts either). Create the app with `docs_url=None, redoc_url=None`.
"""

from __future__ import annotations

from pathlib import Path

from fastapi import FastAPI
from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles

ASSETS_DIR = Path(__file__).resolve().parent / "static" / "docs"
ASSETS_URL = "/docs/assets"


def install_docs(app: FastAPI) -> None:
    """Add /docs, /redoc and their assets to `app` (its openapi_url must be set)."""
    openapi_url = app.openapi_url or "/openapi.json"
    title = app.title
    app.mount(ASSETS_URL, StaticFiles(directory=ASSETS_DIR), name="docs-assets")

    @app.get("/docs", include_in_schema=False)
    def swagger_ui() -> HTMLResponse:
        return get_swagger_ui_html(
            openapi_url=openapi_url,
            title=f"{title} - Swagger UI",
            swagger_js_url=f"{ASSETS_URL}/swagger-ui-bundle.js",
            swagger_css_url=f"{ASSETS_URL}/swagger-ui.css",
            swagger_favicon_url=f"{ASSETS_URL}/favicon-32x32.png",
        )

    @app.get("/redoc", include_in_schema=False)
    def redoc() -> HTMLResponse:
        return get_redoc_html(
            openapi_url=openapi_url,
            title=f"{title} - ReDoc",
            redoc_js_url=f"{ASSETS_URL}/redoc.standalone.js",
            redoc_favicon_url=f"{ASSETS_URL}/favicon-32x32.png",
            with_google_fonts=False,
        )
