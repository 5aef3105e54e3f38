"""/docs (Swagger UI) and /redoc work offline: every asset they load is served by the app."""

from __future__ import annotations

import re

import pytest

ASSET_RE = re.compile(r"""(?:src|href)\s*=\s*["']([^"']+)["']|url:\s*["']([^"']+)["']""")


def referenced(html: str) -> list[str]:
    return [a or b for a, b in ASSET_RE.findall(html)]


@pytest.mark.parametrize(
    ("page", "kinds"),
    [("/docs", {"javascript", "text/css", "image/png"}), ("/redoc", {"javascript"})],
)  # fmt: skip
def test_docs_pages_load_only_local_assets(client, page, kinds):
    r = client.get(page)
    assert r.status_code == 200
    urls = referenced(r.text)
    assert urls, "the page references no assets"
    for url in urls:
        assert url.startswith("/") and not url.startswith("//"), f"{page} loads {url} remotely"
    seen = set()
    for url in urls:
        asset = client.get(url)
        assert asset.status_code == 200, url
        kind = asset.headers["content-type"].split(";")[0]
        kind = "javascript" if kind.endswith("/javascript") else kind
        seen.add(kind)
        if kind == "javascript":
            assert len(asset.content) > 100_000, f"{url} is not the bundle"
    assert kinds <= seen | {"application/json"}


def test_docs_assets_are_confined(client):
    assert client.get("/docs/assets/../../pyproject.toml").status_code == 404
    assert client.get("/docs/assets/nothing.js").status_code == 404
