"""Scenes over HTTP against a real server: create in each format, read by Accept, patch, delete; bad input."""

import rdflib
import rdflib.compare
from api_server import AKB, KITCHEN, assert_problem

from affordkb.api.settings import Limits


def triples_of(text: str, fmt: str) -> set:
    return set(rdflib.Graph().parse(data=text, format=fmt))


def test_health(server):
    with server.client(token=None) as c:  # no token needed to ask whether the server lives
        r = c.get("/health")
    assert r.status_code == 200
    assert r.json()["prolog"] is True and r.json()["persistent"] is True


def test_openapi_lists_every_endpoint(client):
    paths = client.get("/openapi.json").json()["paths"]
    assert {"/health", "/scenes", "/scenes/{scene}", "/scenes/{scene}/plan", "/scenes/{scene}/query",
            "/scenes/{scene}/risk", "/scenes/{scene}/replan"} <= set(paths)
    assert set(paths["/scenes/{scene}"]) == {"get", "patch", "delete"}
    assert client.get("/docs").status_code == 200


def test_openapi_documents_the_errors_every_scene_route_can_give(client):
    # With a shared store (--store-url) any scene route can find the store down: 503 with Retry-After.
    doc = client.get("/openapi.json").json()
    for path, ops in doc["paths"].items():
        for method, op in ops.items():
            if path.startswith("/scenes"):
                assert "503" in op["responses"], f"{method.upper()} {path} does not document 503"
            if method in ("post", "patch", "delete") and path.startswith("/scenes"):
                assert "401" in op["responses"], f"{method.upper()} {path} does not document 401"
            for status, answer in op["responses"].items():
                assert answer.get("description"), f"{method.upper()} {path} {status} has no description"


def test_turtle_in_turtle_and_jsonld_out(client, kitchen):
    want = triples_of(KITCHEN, "turtle")
    ttl = client.get(f"/scenes/{kitchen}", headers={"Accept": "text/turtle"})
    assert ttl.headers["content-type"].startswith("text/turtle")
    jsonld = client.get(f"/scenes/{kitchen}", headers={"Accept": "application/ld+json"})
    assert jsonld.headers["content-type"].startswith("application/ld+json")
    assert rdflib.compare.isomorphic(rdflib.Graph().parse(data=ttl.text, format="turtle"),
                                     rdflib.Graph().parse(data=KITCHEN, format="turtle"))
    assert len(triples_of(jsonld.text, "json-ld")) == len(want)


def test_jsonld_in(client, kitchen):
    doc = client.get(f"/scenes/{kitchen}", headers={"Accept": "application/ld+json"}).text
    r = client.post("/scenes", content=doc, headers={"Content-Type": "application/ld+json"})
    assert r.status_code == 201, r.text
    new = r.json()["id"]
    assert r.headers["location"] == f"/scenes/{new}"
    assert r.json()["triples"] == len(triples_of(KITCHEN, "turtle"))


def test_json_scene_graph_in_and_queried(client):
    graph = {"objects": [{"name": "mug7", "category": "Mug", "position": [0.1, 0.0, 0.85],
                          "parts": [{"name": "mug7_handle", "category": "Handle"},
                                    {"name": "mug7_body", "category": "Body"}]},
                         {"name": "cup7", "category": "Cup"}],
             "relations": [["mug7", "beside", "cup7"]],
             "risks": [{"source": "mug7", "target": "cup7", "risk": 0.9, "time": 1.0}], "held": "mug7"}
    r = client.post("/scenes", json=graph)
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    q = client.post(f"/scenes/{sid}/query", json={"goal": "grasp_part(pouring, mug7, P)"})
    assert q.json()["answers"] == [{"P": {"iri": AKB + "mug7_handle"}}]
    assert client.get(f"/scenes/{sid}/replan").json()["replan"] is True


def test_unknown_accept_is_406(client, kitchen):
    assert_problem(client.get(f"/scenes/{kitchen}", headers={"Accept": "image/png"}), 406, "not-acceptable")


def test_bad_turtle_names_the_line_and_stores_nothing(client):
    bad = "@prefix akb: <https://w3id.org/affordkb#> .\nakb:mug0 a akb:Mug .\nakb:mug0 akb:hasPart ."
    body = assert_problem(client.post("/scenes", params={"id": "badttl"}, content=bad,
                                      headers={"Content-Type": "text/turtle"}), 400, "rdf-syntax")
    assert ":3:" in body["detail"] and body["part"] == "body"
    assert_problem(client.get("/scenes/badttl"), 404, "scene-not-found")


def test_unknown_class_is_422_with_violations_and_stores_nothing(client):
    bad = "@prefix akb: <https://w3id.org/affordkb#> .\nakb:x a akb:Mugg ."
    body = assert_problem(client.post("/scenes", params={"id": "badclass"}, content=bad,
                                      headers={"Content-Type": "text/turtle"}), 422, "invalid-triples")
    assert body["violations"][0]["value"].endswith("Mugg") and "akb:Mug" in body["detail"]
    assert_problem(client.get("/scenes/badclass"), 404, "scene-not-found")


def test_bad_json_scene_graph_names_the_field(client):
    body = assert_problem(client.post("/scenes", json={"objects": [{"name": "m 0", "category": "Mug"}]}),
                          422, "invalid-request")
    assert "objects.0.name" in body["detail"]
    body = assert_problem(client.post("/scenes", content=b"{not json", headers={"Content-Type": "application/json"}),
                          400, "json-syntax")


def test_unsupported_media_type(client):
    assert_problem(client.post("/scenes", content=b"x", headers={"Content-Type": "image/png"}),
                   415, "unsupported-media-type")


def test_existing_id_is_409(client, kitchen):
    r = client.post("/scenes", params={"id": kitchen}, content=KITCHEN, headers={"Content-Type": "text/turtle"})
    assert_problem(r, 409, "scene-exists")


def test_patch_updates_risk_and_the_replan_check_follows(client, kitchen):
    assert client.get(f"/scenes/{kitchen}/replan").json()["replan"] is True
    risk = {e["target"]: e["risk"] for e in client.get(f"/scenes/{kitchen}/risk").json()["edges"]}
    assert risk["akb:cup1"] == 0.85
    prefix = f"@prefix akb: <{AKB}> .\n"
    r = client.patch(f"/scenes/{kitchen}", json={"remove": prefix + "akb:risk_bottle0_cup1 akb:riskScore 0.85e0 .",
                                                 "add": prefix + "akb:risk_bottle0_cup1 akb:riskScore 0.3e0 ."})
    assert r.status_code == 200 and r.json()["added"] == 1 and r.json()["removed"] == 1, r.text
    assert client.get(f"/scenes/{kitchen}/replan").json() == {"id": kitchen, "replan": False, "reasons": []}


def test_bad_patch_changes_nothing(client, kitchen):
    before = client.get(f"/scenes/{kitchen}").text
    prefix = f"@prefix akb: <{AKB}> .\n"
    r = client.patch(f"/scenes/{kitchen}", json={"remove": prefix + "akb:risk_bottle0_cup1 akb:riskScore 0.85e0 .",
                                                 "add": prefix + 'akb:risk_bottle0_cup1 akb:riskScore "high" .'})
    body = assert_problem(r, 422, "invalid-triples")
    assert "riskScore" in body["detail"]
    assert_problem(client.patch(f"/scenes/{kitchen}", json={"add": "akb:x akb:y"}), 400, "rdf-syntax")
    assert client.get(f"/scenes/{kitchen}").text == before


def test_delete(client, kitchen):
    assert client.delete(f"/scenes/{kitchen}").status_code == 204
    assert_problem(client.get(f"/scenes/{kitchen}"), 404, "scene-not-found")
    assert_problem(client.delete(f"/scenes/{kitchen}"), 404, "scene-not-found")
    assert kitchen not in [s["id"] for s in client.get("/scenes").json()]


def test_token_needed_for_writes_and_queries(server, kitchen):
    for token in (None, "wrong"):
        with server.client(token=token) as c:
            assert_problem(c.post("/scenes", content=KITCHEN, headers={"Content-Type": "text/turtle"}),
                           401, "unauthorized")
            assert_problem(c.patch(f"/scenes/{kitchen}", json={"add": ""}), 401, "unauthorized")
            assert_problem(c.delete(f"/scenes/{kitchen}"), 401, "unauthorized")
            assert_problem(c.post(f"/scenes/{kitchen}/query", json={"goal": "true"}), 401, "unauthorized")
            assert_problem(c.post(f"/scenes/{kitchen}/plan", json={"task": "pouring"}), 401, "unauthorized")
    with server.client() as c:
        assert c.get(f"/scenes/{kitchen}").status_code == 200


def test_body_size_limit(client):
    limit = Limits.load().max_body_bytes
    body = assert_problem(client.post("/scenes", content=b"#" * (limit + 1), headers={"Content-Type": "text/turtle"}),
                          413, "body-too-large")
    assert body["limit"] == limit


def test_plan_in_an_rdf_only_scene_says_geometry_is_needed(client, kitchen):
    body = assert_problem(client.post(f"/scenes/{kitchen}/plan", json={"task": "pouring", "object": "mug0"}),
                          409, "geometry-needed")
    assert "builtin" in body["detail"]


def test_missing_scene_is_404_everywhere(client):
    for r in (client.get("/scenes/nope"), client.get("/scenes/nope/risk"), client.get("/scenes/nope/replan"),
              client.post("/scenes/nope/query", json={"goal": "true"}), client.patch("/scenes/nope", json={}),
              client.post("/scenes/nope/plan", json={"task": "pouring"})):
        assert_problem(r, 404, "scene-not-found")
