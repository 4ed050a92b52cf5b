"""Plans over HTTP, in a scene made from a built-in simulated scene (perception wrote its graph)."""

import pytest
from api_server import Server, assert_problem

pytest.importorskip("robosuite")
pytest.importorskip("fcl")


@pytest.fixture(scope="module")
def mug_scene(server):
    with server.client(timeout=300) as c:
        r = c.post("/scenes", params={"id": "simmug"}, json={"builtin": "mug", "seed": 0})
        assert r.status_code == 201, r.text
        assert r.json()["plannable"] is True and r.json()["triples"] > 0
    return "simmug"


@pytest.mark.slow
def test_plan_for_pouring_takes_the_handle(client, mug_scene):
    r = client.post(f"/scenes/{mug_scene}/plan", json={"task": "pouring", "object": "mug0", "method": "full"})
    assert r.status_code == 200, r.text
    plan = r.json()
    assert plan["ranked"] and all(c["part"] == "handle" for c in plan["ranked"])
    assert plan["grasp_parts"] == ["akb:mug0_handle"] and plan["explanation"]
    assert len(plan["ranked"][0]["pose"]) == 4


@pytest.mark.slow
def test_plan_from_an_instruction(client, mug_scene):
    r = client.post(f"/scenes/{mug_scene}/plan", json={"instruction": "pour with the mug"})
    assert r.status_code == 200, r.text
    assert r.json()["object"] == "mug0" and r.json()["task"].endswith("PouringTask")


@pytest.mark.slow
def test_plan_errors_name_the_field(client, mug_scene):
    body = assert_problem(client.post(f"/scenes/{mug_scene}/plan", json={"task": "juggling", "object": "mug0"}),
                          422, "unknown-task")
    assert body["part"] == "task" and "PouringTask" in body["detail"]
    body = assert_problem(client.post(f"/scenes/{mug_scene}/plan", json={"task": "pouring", "object": "cup9"}),
                          422, "object-not-found")
    assert "mug0" in body["detail"]
    assert_problem(client.post(f"/scenes/{mug_scene}/plan", json={"object": "mug0"}), 422, "invalid-request")
    assert_problem(client.post(f"/scenes/{mug_scene}/plan", json={"task": "pouring", "method": "magic"}),
                   422, "invalid-request")


@pytest.mark.slow
def test_a_restarted_server_simulates_the_scene_again_to_plan(tmp_path):
    """The simulator is not on disk: the first plan after a restart rebuilds it from the recorded (builtin, seed)."""
    first = Server(tmp_path / "store", "restart").start()
    try:
        with first.client(timeout=300) as c:
            assert c.post("/scenes", params={"id": "m"}, json={"builtin": "mug", "seed": 0}).status_code == 201
            before = c.post("/scenes/m/plan", json={"task": "pouring", "object": "mug0"}).json()
    finally:
        first.kill9()
    second = Server(tmp_path / "store", "restart").start()
    try:
        with second.client(timeout=300) as c:
            assert [(x["id"], x["plannable"]) for x in c.get("/scenes").json()] == [("m", True)]
            r = c.post("/scenes/m/plan", json={"task": "pouring", "object": "mug0"})
            assert r.status_code == 200, r.text
            assert [g["part"] for g in r.json()["ranked"]] == [g["part"] for g in before["ranked"]]
            assert c.delete("/scenes/m").status_code == 204
            assert_problem(c.post("/scenes/m/plan", json={"task": "pouring"}), 404, "scene-not-found")
    finally:
        second.stop()
