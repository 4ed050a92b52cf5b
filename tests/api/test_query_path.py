"""The short path of POST /scenes/{id}/query (api/query_path.py) answers exactly as the app's route does.

Each request is sent twice to one app: with the short path, and with it switched off (every request through
FastAPI's middleware, routing and dependencies). Status, media type, extra headers and body must be the same,
for plain requests and for every kind the short path hands on (a Host not answered, no or a wrong token, a body
too large or not JSON, an unknown scene, a goal refused or too long ...).
"""

from __future__ import annotations

import pytest

pytest.importorskip("fastapi")

from api_server import KITCHEN  # noqa: E402
from fastapi.testclient import TestClient  # noqa: E402

from affordkb.api.app import create_app  # noqa: E402
from affordkb.api.query_path import QueryShortPath  # noqa: E402
from affordkb.api.settings import Limits, Settings  # noqa: E402
from affordkb.kb.engine import shared_engine  # noqa: E402

TOKEN = "short-path-token"
HOST = "testserver"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
JSON = {"Content-Type": "application/json"}


@pytest.fixture(scope="module")
def app():
    settings = Settings(token=TOKEN, allowed_hosts=frozenset({HOST}), limits=Limits.load(max_body_bytes=4096))
    app = create_app(settings, engine=shared_engine())
    # Not `with TestClient(...)`: its lifespan's end would close the service (and its store) after each client.
    r = TestClient(app, base_url=f"http://{HOST}").post("/scenes", params={"id": "sp-kitchen"}, content=KITCHEN,
                                                        headers={"Content-Type": "text/turtle", **AUTH})
    assert r.status_code == 201, r.text
    return app


def both(app, path: str, content: bytes | str, headers: dict[str, str]):
    """The response with the short path, and without."""
    short = app.short_path
    assert isinstance(short, QueryShortPath)
    host = headers.pop("_host", HOST)
    out = []
    for on in (True, False):
        app.short_path = short if on else None
        try:
            out.append(TestClient(app, base_url=f"http://{host}").post(path, content=content, headers=headers))
        finally:
            app.short_path = short
    return out


def same(a, b) -> None:
    assert a.status_code == b.status_code, (a.text, b.text)
    for h in ("content-type", "retry-after", "www-authenticate"):
        assert a.headers.get(h) == b.headers.get(h), h
    assert a.content == b.content


CASES = {
    "plain": ("/scenes/sp-kitchen/query", '{"goal": "grasp_part(pouring, mug0, P)"}', {**JSON, **AUTH}),
    "charset": ("/scenes/sp-kitchen/query", '{"goal": "has_part(mug0, P)", "limit": 1}',
                {"Content-Type": "application/json; charset=utf-8", **AUTH}),
    "limit_and_more": ("/scenes/sp-kitchen/query", '{"goal": "between(1, 10, X)", "limit": 3, "timeout_ms": 500}',
                       {**JSON, **AUTH}),
    "compound_answer": ("/scenes/sp-kitchen/query", '{"goal": "replan_needed(O, R)"}', {**JSON, **AUTH}),
    "full_stop": ("/scenes/sp-kitchen/query", '{"goal": "object(O)."}', {**JSON, **AUTH}),
    "no_answer": ("/scenes/sp-kitchen/query", '{"goal": "fail"}', {**JSON, **AUTH}),
    "refused": ("/scenes/sp-kitchen/query", '{"goal": "shell(ls)"}', {**JSON, **AUTH}),
    "syntax": ("/scenes/sp-kitchen/query", '{"goal": "grasp_part(("}', {**JSON, **AUTH}),
    "unknown_predicate": ("/scenes/sp-kitchen/query", '{"goal": "no_such_thing(X)"}', {**JSON, **AUTH}),
    "inference_limit": ("/scenes/sp-kitchen/query", '{"goal": "repeat, fail", "timeout_ms": 10000}', {**JSON, **AUTH}),
    "goal_too_long": ("/scenes/sp-kitchen/query", '{"goal": "' + "a" * 4001 + '"}', {**JSON, **AUTH}),
    "no_token": ("/scenes/sp-kitchen/query", '{"goal": "true"}', {**JSON}),
    "wrong_token": ("/scenes/sp-kitchen/query", '{"goal": "true"}', {**JSON, "Authorization": "Bearer nope"}),
    "lower_case_scheme": ("/scenes/sp-kitchen/query", '{"goal": "true"}', {**JSON, "Authorization": f"bearer {TOKEN}"}),
    "host_not_answered": ("/scenes/sp-kitchen/query", '{"goal": "true"}', {**JSON, **AUTH, "_host": "evil.example"}),
    "unknown_scene": ("/scenes/sp-nowhere/query", '{"goal": "true"}', {**JSON, **AUTH}),
    "bad_scene_id": ("/scenes/-bad/query", '{"goal": "true"}', {**JSON, **AUTH}),
    "not_json": ("/scenes/sp-kitchen/query", "goal=true", {**JSON, **AUTH}),
    "text_plain": ("/scenes/sp-kitchen/query", '{"goal": "true"}', {"Content-Type": "text/plain", **AUTH}),
    "no_content_type": ("/scenes/sp-kitchen/query", '{"goal": "true"}', {**AUTH}),
    "a_list": ("/scenes/sp-kitchen/query", '["true"]', {**JSON, **AUTH}),
    "extra_field": ("/scenes/sp-kitchen/query", '{"goal": "true", "evil": 1}', {**JSON, **AUTH}),
    "empty_goal": ("/scenes/sp-kitchen/query", '{"goal": ""}', {**JSON, **AUTH}),
    "zero_limit": ("/scenes/sp-kitchen/query", '{"goal": "true", "limit": 0}', {**JSON, **AUTH}),
    "string_limit": ("/scenes/sp-kitchen/query", '{"goal": "true", "limit": "2"}', {**JSON, **AUTH}),
    "nan": ("/scenes/sp-kitchen/query", '{"goal": "true", "limit": NaN}', {**JSON, **AUTH}),
    "too_deep": ("/scenes/sp-kitchen/query", '{"goal": ' + "[" * 5000 + "]" * 5000 + "}", {**JSON, **AUTH}),
    "body_too_large": ("/scenes/sp-kitchen/query", '{"goal": "' + "a" * 5000 + '"}', {**JSON, **AUTH}),
    "not_utf8": ("/scenes/sp-kitchen/query", b'{"goal": "\xff"}', {**JSON, **AUTH}),
}


@pytest.mark.parametrize("case", list(CASES))
def test_short_path_answers_as_the_route(app, case):
    path, body, headers = CASES[case]
    short, routed = both(app, path, body, dict(headers))
    same(short, routed)
    if case == "plain":
        assert short.json()["answers"] == [{"P": {"iri": "https://w3id.org/affordkb#mug0_handle"}}]


def test_plain_query_takes_the_short_path(app, monkeypatch):
    """The plain request is answered without the app's stack (which is what makes it fast); others are not."""
    calls = []

    async def stack(scope, receive, send):  # noqa: ANN001
        calls.append(scope["path"])
        await routed(scope, receive, send)

    routed = app.short_path.app
    monkeypatch.setattr(app.short_path, "app", stack)
    c = TestClient(app, base_url=f"http://{HOST}")
    r = c.post("/scenes/sp-kitchen/query", json={"goal": "grasp_part(pouring, mug0, P)"}, headers=AUTH)
    assert r.status_code == 200 and "mug0_handle" in r.text and calls == []
    r = c.post("/scenes/sp-kitchen/query", json={"goal": "true"})  # no token: the route's 401
    assert r.status_code == 401 and calls == ["/scenes/sp-kitchen/query"]
