"""/docs (Swagger UI) and /redoc work offline: served from local files, tried in a real headless Chromium.

The browser's every request to a host other than the server is aborted and recorded, and none may be made.
With AFFORDKB_DOCS_SCREENSHOT=docs/img/api-docs.png the /docs test also saves the README's screenshot.
"""

from __future__ import annotations

import json
import os
import re
import shutil
from html.parser import HTMLParser
from urllib.parse import urljoin, urlsplit

import pytest
from api_server import KITCHEN, TOKEN

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")
SCENE = "docs-kitchen"
GOAL = "grasp_part(pouring, mug0, P)"
WAIT_MS = 30_000


class _Links(HTMLParser):
    """The src and href attributes of a page."""

    def __init__(self) -> None:
        super().__init__()
        self.urls: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.urls += [v for k, v in attrs if k in ("src", "href") and v]


@pytest.mark.parametrize("path", ["/docs", "/redoc"])
def test_page_names_only_its_own_server(client, path):
    r = client.get(path)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    parser = _Links()
    parser.feed(r.text)
    assert parser.urls, r.text  # the script, its CSS and the favicon
    for url in parser.urls:
        assert not urlsplit(url).netloc, f"{path} names another host: {url}"
        asset = client.get(urljoin(path, url))
        assert asset.status_code == 200 and asset.content, url
    assert "fonts.googleapis" not in r.text and "cdn." not in r.text
    assert "default-src 'self'" in r.headers["content-security-policy"]


@pytest.fixture(scope="module")
def browser():
    if CHROMIUM is None:
        pytest.skip("no chromium on PATH: Debian's `chromium` package runs this test (apt-get install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api", reason="the `playwright` package drives chromium here")
    with sync_api.sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, headless=True)
        yield b
        b.close()


@pytest.fixture
def page(browser):
    """A page whose requests to any host but the server's are aborted; `page.blocked` lists them, `page.errors`
    the errors its console showed."""
    context = browser.new_context(viewport={"width": 1280, "height": 900})
    blocked: list[str] = []
    errors: list[str] = []

    def only_local(route):
        url = route.request.url
        if urlsplit(url).hostname in LOCAL_HOSTS:
            route.continue_()
        else:
            blocked.append(url)
            route.abort()

    context.route("**/*", only_local)
    p = context.new_page()
    p.set_default_timeout(WAIT_MS)
    p.on("console", lambda m: m.type == "error" and errors.append(m.text))
    p.blocked, p.errors = blocked, errors
    yield p
    context.close()


@pytest.fixture
def scene(client):
    """examples/kitchen.ttl as the scene SCENE."""
    client.delete(f"/scenes/{SCENE}")
    r = client.post("/scenes", params={"id": SCENE}, content=KITCHEN, headers={"Content-Type": "text/turtle"})
    assert r.status_code == 201, r.text
    return SCENE


@pytest.mark.slow
def test_docs_try_it_out_answers_a_query(server, scene, page):
    page.goto(server.url + "/docs")
    op = page.locator(".opblock").filter(has=page.locator('[data-path="/scenes/{scene}/query"]'))
    op.wait_for()  # the operations list rendered from /openapi.json
    assert page.locator(".opblock").count() >= 10

    page.locator("button.authorize").first.click()  # the server runs with --token
    page.locator(".auth-container input").first.fill(TOKEN)
    page.locator(".auth-container button.authorize").first.click()
    page.locator("button.btn-done").first.click()

    op.locator(".opblock-summary").first.click()
    op.locator("button.try-out__btn").click()
    op.locator('tr[data-param-name="scene"] input').fill(scene)
    op.locator("textarea.body-param__text").fill(json.dumps({"goal": GOAL}))
    op.locator("button.execute").click()

    live = op.locator(".live-responses-table")
    live.locator(".response-col_status").filter(has_text="200").wait_for()
    body = live.locator(".response-col_description .microlight, .response-col_description pre").first.inner_text()
    answer = json.loads(body)
    assert answer["count"] == 1 and answer["answers"] == [{"P": {"iri": "https://w3id.org/affordkb#mug0_handle"}}]
    if shot := os.environ.get("AFFORDKB_DOCS_SCREENSHOT"):  # the README's picture: the operation and its answer
        op.locator("textarea.body-param__text").evaluate("t => { t.style.minHeight = '0'; t.style.height = '3em' }")
        page.evaluate("window.scrollTo(0, 0)")  # the boxes in page coordinates
        top, bottom = op.bounding_box(), live.locator(".response-col_description .microlight").first.bounding_box()
        page.screenshot(path=shot, full_page=True, clip={"x": top["x"], "y": top["y"], "width": top["width"],
                                                          "height": bottom["y"] + bottom["height"] - top["y"] + 8})
    assert page.blocked == [] and page.errors == []


@pytest.mark.slow
def test_redoc_renders(server, page):
    page.goto(server.url + "/redoc")
    page.locator("h1", has_text=re.compile(r"^affordkb")).wait_for()
    page.locator("h2", has_text="Prove a goal in the scene (sandboxed)").wait_for()  # an operation's section
    assert page.blocked == []
    # Redoc's logo from cdn.redoc.ly, refused by the page's Content-Security-Policy before any request is made
    assert all("Content Security Policy" in e and "blocked" in e for e in page.errors), page.errors
