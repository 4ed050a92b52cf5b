"""Hostile input over HTTP (issue 11): each gets a 4xx problem naming what was wrong (503 when the engine is
full), answers fast, fetches nothing, and leaves the store as it was. Against a real `affordkb serve`."""

from __future__ import annotations

import json
import time
from concurrent.futures import ThreadPoolExecutor

import pytest
from api_server import AKB, KITCHEN, Server, assert_problem

XSD = "http://www.w3.org/2001/XMLSchema#"
CTX = {"akb": AKB, "xsd": XSD}
SECRET = "s3cret-f1le-c0ntent-4711"
PREFIXES = f"@prefix akb: <{AKB}> .\n@prefix xsd: <{XSD}> .\n"


def scene_text(client, sid: str) -> str:
    r = client.get(f"/scenes/{sid}", headers={"Accept": "application/n-triples"})
    assert r.status_code == 200, r.text
    return "".join(sorted(r.text.splitlines(keepends=True)))


@pytest.fixture
def secret_file(tmp_path):
    f = tmp_path / "context.jsonld"
    f.write_text(json.dumps({"@context": {"akb": AKB}, "marker": SECRET}))
    return f


def remote(where: str, secret: str) -> dict:
    url = f"http://{where}/context.jsonld"
    return {
        "top": ({"@context": url, "@id": "akb:mug9", "@type": "akb:Mug"}, url),
        "https": ({"@context": f"https://{where}/c", "@id": "akb:mug9"}, f"https://{where}/c"),
        "in_array": ({"@context": [CTX, url], "@id": "akb:mug9", "@type": "akb:Mug"}, url),
        "nested": ({"@context": CTX, "@id": "akb:mug9", "akb:hasPart": {"@context": url, "@id": "akb:h9"}}, url),
        "import": ({"@context": {"@import": url, **CTX}, "@id": "akb:mug9"}, url),
        "scoped": ({"@context": {**CTX, "p": {"@id": "akb:hasPart", "@context": url}}, "@id": "akb:mug9",
                    "p": {"@id": "akb:h9"}}, url),
        "file": ({"@context": f"file://{secret}", "@id": "akb:mug9"}, f"file://{secret}"),
    }


CASES = sorted(remote("h", "/f"))


# ---------------------------------------------------------------------- 1. JSON-LD contexts, dropped data
@pytest.mark.parametrize("case", CASES)
def test_remote_context_in_a_new_scene_is_refused_at_once(client, listener, secret_file, case):
    where, seen = listener
    doc, iri = remote(where, str(secret_file))[case]
    sid = f"ctx-post-{case}"
    t0 = time.monotonic()
    r = client.post("/scenes", params={"id": sid}, content=json.dumps(doc),
                    headers={"Content-Type": "application/ld+json"})
    assert time.monotonic() - t0 < 5
    body = assert_problem(r, 400, "rdf-syntax")
    assert iri in body["detail"] and SECRET not in r.text
    assert_problem(client.get(f"/scenes/{sid}"), 404, "scene-not-found")
    assert seen == []


@pytest.mark.parametrize("case", CASES)
def test_remote_context_in_a_patch_is_refused_at_once(client, kitchen, listener, secret_file, case):
    where, seen = listener
    doc, iri = remote(where, str(secret_file))[case]
    before = scene_text(client, kitchen)
    t0 = time.monotonic()
    r = client.patch(f"/scenes/{kitchen}", json={"add": json.dumps(doc), "format": "json-ld"})
    assert time.monotonic() - t0 < 5
    body = assert_problem(r, 400, "rdf-syntax")
    assert iri in body["detail"] and SECRET not in r.text
    assert scene_text(client, kitchen) == before
    assert seen == []


def test_inline_context_still_works(client):
    doc = {"@context": [CTX, {"Mug": "akb:Mug"}],
           "@graph": [{"@id": "akb:mug5", "@type": "Mug", "akb:hasPart": {"@id": "akb:mug5_h", "@type": "akb:Handle"}}]}
    r = client.post("/scenes", params={"id": "inline-ctx"}, content=json.dumps(doc),
                    headers={"Content-Type": "application/ld+json"})
    assert r.status_code == 201 and r.json()["triples"] == 3, r.text


@pytest.mark.parametrize("doc, named", [
    ({"@context": CTX, "@id": "akb:mug 0", "@type": "akb:Mug"}, "akb:mug 0"),
    ({"@context": CTX, "@id": "akb:mug0", "akb:hasPart": {"@id": "akb:a handle"}}, "akb:a handle"),
    ({"@context": CTX, "@id": "akb:mug0", "colour": "red"}, "colour"),
    ({"@context": CTX, "@id": "akb:elsewhere", "@graph": [{"@id": "akb:mug0", "@type": "akb:Mug"}]},
     "named graph https://w3id.org/affordkb#elsewhere"),
], ids=["id_space", "object_space", "undefined_key", "named_graph"])
def test_jsonld_that_would_be_dropped_is_an_error_naming_it(client, kitchen, doc, named):
    r = client.post("/scenes", params={"id": "dropped"}, content=json.dumps(doc),
                    headers={"Content-Type": "application/ld+json"})
    assert named in assert_problem(r, 400, "rdf-syntax")["detail"]
    assert_problem(client.get("/scenes/dropped"), 404, "scene-not-found")
    before = scene_text(client, kitchen)
    r = client.patch(f"/scenes/{kitchen}", json={"add": json.dumps(doc), "format": "json-ld"})
    assert named in assert_problem(r, 400, "rdf-syntax")["detail"]
    assert scene_text(client, kitchen) == before


# ---------------------------------------------------------------------- 2. N-Triples
def test_a_long_ntriples_literal_is_stored_whole(client):
    big = "x" * 2_000_000
    nt = f'<{AKB}mug7> <http://www.w3.org/2000/01/rdf-schema#comment> "{big}" .\n<{AKB}mug7> a <{AKB}Mug> .\n'
    nt = nt.replace(" a ", " <http://www.w3.org/1999/02/22-rdf-syntax-ns#type> ")
    r = client.post("/scenes", params={"id": "long-nt"}, content=nt, headers={"Content-Type": "application/n-triples"})
    assert r.status_code == 201 and r.json()["triples"] == 2, r.text[:300]
    assert big in client.get("/scenes/long-nt", headers={"Accept": "application/n-triples"}).text


def test_bad_ntriples_names_the_line(client, kitchen):
    before = scene_text(client, kitchen)
    bad = f'<{AKB}mug0> <{AKB}mass> "1.0"^^<{XSD}double> .\n<{AKB}mug0> <{AKB}mass> "2.0 .\n'
    r = client.patch(f"/scenes/{kitchen}", json={"add": bad, "format": "nt"})
    assert ":2: N-Triples syntax error" in assert_problem(r, 400, "rdf-syntax")["detail"]
    assert scene_text(client, kitchen) == before


# ---------------------------------------------------------------------- 3. non-finite numbers
@pytest.mark.parametrize("value", ['"INF"^^xsd:double', '"-INF"^^xsd:double', "1e400", '"NaN"^^xsd:double',
                                   '"INF"^^xsd:decimal', '"1e400"^^xsd:float'])
def test_non_finite_risk_is_422_and_the_rules_keep_answering(client, kitchen, value):
    before = scene_text(client, kitchen)
    r = client.patch(f"/scenes/{kitchen}", json={
        "remove": PREFIXES + "akb:risk_bottle0_cup1 akb:riskScore 0.85e0 .",
        "add": PREFIXES + f"akb:risk_bottle0_cup1 akb:riskScore {value} ."})
    body = assert_problem(r, 422, "invalid-triples")
    assert any(v["focus"] == "akb:risk_bottle0_cup1" and v["path"] == "akb:riskScore"
               and "not a finite number" in v["message"] for v in body["violations"]), body
    assert scene_text(client, kitchen) == before
    assert client.get(f"/scenes/{kitchen}/risk").status_code == 200
    assert client.get(f"/scenes/{kitchen}/replan").json()["replan"] is True


def test_non_finite_jsonld_value_is_refused(client):
    doc = {"@context": CTX, "@id": "akb:mug8", "@type": "akb:Mug", "akb:mass": {"@value": "INF", "@type": "xsd:double"}}
    r = client.post("/scenes", params={"id": "inf-ld"}, content=json.dumps(doc),
                    headers={"Content-Type": "application/ld+json"})
    assert_problem(r, 422, "invalid-triples")
    r = client.post("/scenes", params={"id": "inf-ld"}, content=json.dumps(doc).replace('"INF"', "Infinity"),
                    headers={"Content-Type": "application/ld+json"})
    assert "Infinity is not JSON" in assert_problem(r, 400, "rdf-syntax")["detail"]
    assert_problem(client.get("/scenes/inf-ld"), 404, "scene-not-found")


@pytest.mark.parametrize("field, value", [("mass", "Infinity"), ("mass", "NaN"), ("mass", "1e400"),
                                          ("position", "[0, 0, -Infinity]"), ("confidence", "NaN")])
def test_non_finite_json_scene_graph_is_422(client, field, value):
    body = '{"objects": [{"name": "mug0", "category": "Mug", "' + field + '": ' + value + "}]}"
    r = client.post("/scenes", params={"id": "inf-json"}, content=body, headers={"Content-Type": "application/json"})
    problem = assert_problem(r, 422, "invalid-request")
    assert f"objects.0.{field}" in problem["detail"] and "finite" in problem["detail"]
    assert_problem(client.get("/scenes/inf-json"), 404, "scene-not-found")


# ---------------------------------------------------------------------- 4. never a plain 500
DEEP = "[" * 3000 + "]" * 3000


def test_deep_json_bodies_are_400_naming_the_nesting(client, kitchen):
    before = scene_text(client, kitchen)
    for r in (client.post("/scenes", params={"id": "deep"}, content=DEEP, headers={"Content-Type": "application/json"}),
              client.patch(f"/scenes/{kitchen}", content=DEEP, headers={"Content-Type": "application/json"}),
              client.post(f"/scenes/{kitchen}/query", content=DEEP, headers={"Content-Type": "application/json"})):
        assert "nests" in assert_problem(r, 400, "nested-too-deep")["detail"]
    assert_problem(client.get("/scenes/deep"), 404, "scene-not-found")
    assert scene_text(client, kitchen) == before


def jsonld_nesting(inner: str) -> str:
    return json.dumps({"@context": {"akb": AKB}, "@id": "akb:m"})[:-1] + ', "akb:p": ' + inner + "}"


@pytest.mark.parametrize("media, body", [
    ("application/ld+json", jsonld_nesting(DEEP)),
    ("application/ld+json", jsonld_nesting("[" * 100 + "]" * 100)),
    ("text/turtle", PREFIXES + "akb:x akb:p " + "[ akb:p " * 3000 + "1" + " ]" * 3000 + " ."),
], ids=["jsonld_3000", "jsonld_100", "turtle_3000"])
def test_deep_rdf_is_400_naming_the_nesting(client, media, body):
    r = client.post("/scenes", params={"id": "deep-rdf"}, content=body, headers={"Content-Type": media})
    assert "nested too deeply" in assert_problem(r, 400, "rdf-syntax")["detail"]
    assert_problem(client.get("/scenes/deep-rdf"), 404, "scene-not-found")


def test_an_answer_past_the_integer_digit_limit_is_422(client, kitchen):
    r = client.post(f"/scenes/{kitchen}/query", json={"goal": "X is 10^5000"})
    assert_problem(r, 422, "resource-limit")
    assert client.post(f"/scenes/{kitchen}/query", json={"goal": "X is 10^3"}).json()["answers"] == [{"X": 1000}]


def test_only_a_bug_is_a_500_problem_and_input_nested_too_deep_is_400():
    """The catch-all handlers, on an app of their own (a real server has no route that fails on purpose)."""
    from fastapi import FastAPI
    from fastapi.testclient import TestClient

    from affordkb.api import problems

    app = FastAPI()
    problems.install(app)

    @app.get("/bug")
    def bug():
        raise RuntimeError("kaboom-4711")

    @app.get("/deep")
    def deep():
        return json.loads(DEEP)

    with TestClient(app, raise_server_exceptions=False) as c:
        r = c.get("/bug")
        assert_problem(r, 500, "internal-error")
        assert "kaboom" not in r.text  # the traceback goes to the log, not to the client
        assert_problem(c.get("/deep"), 400, "nested-too-deep")


# ---------------------------------------------------------------------- 5. Host allow-list
@pytest.mark.parametrize("host", ["localhost", "localhost:{port}", "127.0.0.1", "127.0.0.1:{port}", "[::1]:{port}"])
def test_the_default_hosts_are_served(server, host):
    with server.client() as c:
        assert c.get("/health", headers={"Host": host.format(port=server.port)}).status_code == 200


@pytest.mark.parametrize("host", ["evil.example", "evil.example:{port}", "localhost:1", "127.0.0.1.evil.example", ""])
def test_another_host_is_400_and_changes_nothing(server, client, host):
    with server.client() as c:
        r = c.post("/scenes", params={"id": "rebound"}, content=KITCHEN,
                   headers={"Host": host.format(port=server.port), "Content-Type": "text/turtle"})
    assert "--allowed-host" in assert_problem(r, 400, "host-not-allowed")["detail"]
    assert_problem(client.get("/scenes/rebound"), 404, "scene-not-found")


# ---------------------------------------------------------------------- 6. a bounded engine queue
@pytest.fixture(scope="module")
def small_queue(tmp_path_factory):
    """A server of its own: two waiting queries at most, and a Host allow-list given by hand."""
    s = Server(None, None)
    s.args = ("--engine-queue-max", "2", "--allowed-host", "robot.local", "--allowed-host", f"127.0.0.1:{s.port}")
    s.start()
    with s.client() as c:
        assert c.post("/scenes", params={"id": "kitchen"}, content=KITCHEN,
                      headers={"Content-Type": "text/turtle"}).status_code == 201
    yield s
    s.stop()


def test_allowed_hosts_given_by_hand_replace_the_defaults(small_queue):
    with small_queue.client() as c:
        assert c.get("/health", headers={"Host": f"robot.local:{small_queue.port}"}).status_code == 200
        assert c.get("/health", headers={"Host": "robot.local"}).status_code == 200
        assert_problem(c.get("/health", headers={"Host": "localhost"}), 400, "host-not-allowed")


def test_a_burst_of_slow_goals_gets_503_and_the_server_recovers(small_queue):
    slow = {"goal": "between(1, inf, X), X < 0", "timeout_ms": 2000}

    def ask(_):
        with small_queue.client(timeout=60) as c:
            return c.post("/scenes/kitchen/query", json=slow)

    with ThreadPoolExecutor(12) as pool:
        burst = [pool.submit(ask, i) for i in range(12)]
        time.sleep(0.5)  # the engine is busy with the burst now
        with small_queue.client(timeout=60) as c:  # a write goes through the mirror: never refused
            patch = c.patch("/scenes/kitchen", json={
                "remove": PREFIXES + "akb:risk_bottle0_cup1 akb:riskScore 0.85e0 .",
                "add": PREFIXES + "akb:risk_bottle0_cup1 akb:riskScore 0.5e0 ."})
        replies = [f.result() for f in burst]
    assert patch.status_code == 200, patch.text
    busy = [r for r in replies if r.status_code == 503]
    assert busy, [r.status_code for r in replies]
    for r in busy:
        assert_problem(r, 503, "engine-busy")
        assert int(r.headers["Retry-After"]) >= 1
    assert {r.status_code for r in replies} <= {422, 503, 504}, [r.text for r in replies]
    with small_queue.client() as c:
        r = c.post("/scenes/kitchen/query", json={"goal": "collision_risk(bottle0, cup1, R)"})
    assert r.status_code == 200 and r.json()["answers"] == [{"R": 0.5}], r.text
