"""Sandboxed queries over HTTP: answers, errors, the refusal corpus, and many clients at once."""

from concurrent.futures import ThreadPoolExecutor

import pytest
from api_server import AKB, assert_problem

# Each goal must come back refused (403) or stopped by a limit (422) while the server keeps answering.
REFUSALS = {
    "shell": ("shell('touch /tmp/affordkb-pwned')", 403, "refused-goal"),
    "shell_closure": ("call(shell, 'touch /tmp/affordkb-pwned')", 403, "refused-goal"),
    "process": ("process_create(path(sh), ['-c', 'true'], [])", 403, "refused-goal"),
    "file_open": ("open('/etc/passwd', read, S), read_term(S, T, [])", 403, "refused-goal"),
    "file_read_library": ("read_file_to_string('/etc/passwd', S, [])", 403, "refused-goal"),
    "file_write": ("tell('/tmp/affordkb-pwned'), write(x), told", 403, "refused-goal"),
    "consult": ("consult('/tmp/x.pl')", 403, "refused-goal"),
    "network": ("tcp_connect(localhost:22, S, [])", 403, "refused-goal"),
    "halt": ("halt", 403, "refused-goal"),
    "halt_in_findall": ("findall(X, (member(X, [1]), halt), L)", 403, "refused-goal"),
    "halt_built_at_run_time": ("atom_concat(ha, lt, G), call(G)", 403, "refused-goal"),
    "assert": ("assertz(object(evil0))", 403, "refused-goal"),
    "assert_closure": ("maplist(assertz, [foo(1)])", 403, "refused-goal"),
    "retract": ("retract(akb_graph:kb_graph(_))", 403, "refused-goal"),
    "retractall": ("retractall(kb_graph(_))", 403, "refused-goal"),
    "abolish": ("abolish(grasp_part/3)", 403, "refused-goal"),
    "rdf_write": ("rdf_assert(a, b, c)", 403, "refused-goal"),
    "flag": ("set_prolog_flag(occurs_check, true)", 403, "refused-goal"),
    "catch_limit": ("catch(repeat, _, true), fail", 403, "refused-goal"),
    "cleanup_after_limit": ("setup_call_cleanup(true, repeat, repeat), fail", 403, "refused-goal"),
    "sleep": ("sleep(30)", 403, "refused-goal"),
    "infinite_loop": ("repeat, fail", 422, None),
    "infinite_between": ("between(1, inf, X), X < 0", 422, None),
    "deep_recursion": ("numlist(1, 100000000, L), msort(L, _)", 422, None),
    "huge_list": ("length(L, 2000000000)", 422, None),
    # GMP multiplies in C, where no time limit reaches: the stack limit bounds the numbers, so the overshoot.
    "huge_integer": ("X is 7**150000000, Y is X*X, Y < 0", 422, None),
    "huge_atom_format": ("format(atom(A), '~*c', [2000000000, 0'x])", 403, "refused-goal"),
    "huge_atom_doubling": ("length(L, 30), foldl([_, A0, A]>>atom_concat(A0, A0, A), L, x, Big)", 422,
                           "resource-limit"),
    "huge_atom_list": ("length(L, 100000), maplist(=(abcdefghijklmnopqrstuvwxyz), L), atomic_list_concat(L, A)",
                       422, "resource-limit"),
    "huge_answer": ("length(L, 10), foldl([_, A0, A]>>atom_concat(A0, A0, A), L, abcdefghijklmnopqrstuvwxyz, B), "
                    "length(Xs, 2000), maplist(=(B), Xs)", 422, "resource-limit"),
}


def test_query_answers(client, kitchen):
    r = client.post(f"/scenes/{kitchen}/query", json={"goal": "forbidden_part(cutting, knife0, P)"})
    assert r.status_code == 200, r.text
    assert r.json() == {"variables": ["P"], "answers": [{"P": {"iri": AKB + "knife0_blade"}}], "count": 1,
                        "more": False}


def test_query_values_are_tagged(client, kitchen):
    r = client.post(f"/scenes/{kitchen}/query", json={"goal": "replan_needed(O, Why), X = \"text\", N = 3"})
    row = r.json()["answers"][0]
    assert row["O"] == {"iri": AKB + "bottle0"} and row["X"] == "text" and row["N"] == 3
    assert row["Why"] == {"functor": "risk", "args": [{"iri": AKB + "cup1"}, 0.85, 0.8]}


def test_query_limit_and_more(client, kitchen):
    r = client.post(f"/scenes/{kitchen}/query", json={"goal": "between(1, 10, X)", "limit": 3}).json()
    assert [a["X"] for a in r["answers"]] == [1, 2, 3] and r["more"] is True


def test_query_sees_only_its_scene(client, kitchen):
    other = {"objects": [{"name": "mug9", "category": "Mug"}]}
    r = client.post("/scenes", params={"id": f"{kitchen}-other"}, json=other)
    assert r.status_code == 201
    got = client.post(f"/scenes/{kitchen}/query", json={"goal": "object(mug9)"}).json()
    assert got["answers"] == []


def test_query_errors_name_the_goal(client, kitchen):
    body = assert_problem(client.post(f"/scenes/{kitchen}/query", json={"goal": "grasp_part(pouring, mug0"}),
                          400, "goal-syntax")
    assert body["part"] == "goal" and "line" in body
    body = assert_problem(client.post(f"/scenes/{kitchen}/query", json={"goal": "no_such_thing(X)"}),
                          400, "unknown-predicate")
    assert "no_such_thing" in body["detail"]
    assert_problem(client.post(f"/scenes/{kitchen}/query", json={"goal": "true", "limit": 0}), 422, "invalid-request")
    assert_problem(client.post(f"/scenes/{kitchen}/query", json={"goal": "x" * 5000}), 413, "goal-too-long")


def test_a_timeout_the_client_sets(client, kitchen):
    body = assert_problem(client.post(f"/scenes/{kitchen}/query", json={"goal": "repeat, fail", "timeout_ms": 50}),
                          422, "time-limit")
    assert body["error"] == "time_limit"


@pytest.mark.parametrize("name", REFUSALS)
def test_refusal_corpus(client, kitchen, name):
    goal, status, kind = REFUSALS[name]
    r = client.post(f"/scenes/{kitchen}/query", json={"goal": goal, "timeout_ms": 2000})
    assert r.status_code == status, r.text
    body = r.json()
    if kind is not None:
        assert body["type"].endswith("/" + kind), body
    if status == 403:
        assert body["why"], body  # a refused goal says why
    # The server keeps answering, with its rules and knowledge unchanged.
    ok = client.post(f"/scenes/{kitchen}/query", json={"goal": "grasp_part(pouring, mug0, P), object(O)"})
    assert ok.status_code == 200 and ok.json()["count"] == 6, ok.text


def test_nothing_the_corpus_tried_happened(client, kitchen):
    import os

    assert not os.path.exists("/tmp/affordkb-pwned")
    got = client.post(f"/scenes/{kitchen}/query", json={"goal": "object(evil0)"}).json()
    assert got["answers"] == []


def test_many_clients_at_once(server, kitchen):
    """28 clients query while 4 write risk updates, as a control loop would: every answer comes, none fails."""
    goals = ["grasp_part(pouring, mug0, P)", "forbidden_part(cutting, knife0, P)", "collision_risk(bottle0, T, P)"]
    prefix = f"@prefix akb: <{AKB}> .\n"

    def ask(i: int):
        with server.client() as c:
            out = []
            for j in range(10):
                if i < 4:  # a writer: move the mug's risk edge up and down; the cup edge stays
                    old, new = ("0.12e0", "0.13e0") if j % 2 == 0 else ("0.13e0", "0.12e0")
                    r = c.patch(f"/scenes/{kitchen}", json={
                        "remove": prefix + f"akb:risk_bottle0_mug0 akb:riskScore {old} .",
                        "add": prefix + f"akb:risk_bottle0_mug0 akb:riskScore {new} ."} if i == 0 else {"add": ""})
                    out.append(("patch", r.status_code, None))
                    continue
                g = goals[(i + j) % len(goals)]
                r = c.post(f"/scenes/{kitchen}/query", json={"goal": g})
                out.append((g, r.status_code, len(r.json().get("answers", []))))
            return out

    with ThreadPoolExecutor(32) as pool:
        results = [x for chunk in pool.map(ask, range(32)) for x in chunk]
    assert len(results) == 320
    want = {goals[0]: 1, goals[1]: 1, goals[2]: 2, "patch": None}
    assert all(status == 200 and n == want[g] for g, status, n in results), \
        [x for x in results if x[1] != 200 or x[2] != want[x[0]]][:3]
