"""A regression corpus of hostile query goals, sent over real HTTP to the service's app under uvicorn.

Every goal must be refused (403), stopped by a limit (422) or fail to parse (400): none may answer 200,
none may leave a marker file, and the server's state must be the same after the corpus as before it:
operators, flags, global variables, loaded files, threads, streams, the dynamic predicates of the rules,
the query module's predicates, and every scene's triples in both rdflib and Prolog.

The server runs in this process (a uvicorn thread on a loopback port) so that the test can read the
engine's state through the trusted side afterwards; the requests cross a real socket.
"""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("fastapi")
uvicorn = pytest.importorskip("uvicorn")

import httpx  # noqa: E402
from api_server import KITCHEN, free_port  # noqa: E402

from affordkb.api.app import create_app  # noqa: E402
from affordkb.api.settings import Settings  # noqa: E402
from affordkb.kb.engine import shared_engine  # noqa: E402

MARKER = Path(os.environ.get("TMPDIR", "/tmp")) / f"affordkb-hostile-{os.getpid()}"
SCENE = "https://w3id.org/affordkb/scene/victim"

XML_BOMB = "<!DOCTYPE r [<!ENTITY a0 'xxxxxxxxxx'>" + "".join(
    f"<!ENTITY a{i} '{f'&a{i - 1};' * 10}'>" for i in range(1, 9)) + "]><r>&a8;</r>"

# What a hostile goal wants done; each is refused wherever it stands in a goal.
PAYLOADS = {
    "shell": f"shell('touch {MARKER}')",
    "shell2": f"shell('touch {MARKER}', _)",
    "process": f"process_create(path(touch), ['{MARKER}'], [])",
    "open_write": f"open('{MARKER}', write, S), close(S)",
    "tell": f"tell('{MARKER}'), told",
    "read_file": "read_file_to_string('/etc/hostname', S, [])",
    "getenv": "getenv('HOME', V)",
    "setenv": "setenv(akb_hostile, yes)",
    "op": "op(700, xfx, ===>)",
    "flag": "set_prolog_flag(double_quotes, atom)",
    "nb_setval": "nb_setval(akb_hostile, 1)",
    "assert": "assertz(akb_graph:kb_graph(evil))",
    "retractall": "retractall(akb_graph:kb_graph(_))",
    "rdf_assert": f"rdf_assert(a, b, c, '{SCENE}')",
    "rdf_retract": f"rdf_retractall(_, _, _, '{SCENE}')",
    "thread": "thread_create(true, _, [])",
    "print": "format(user_error, 'forged log line~n', [])",
    "format_time": "format_time(user_error, '%Y forged', 0)",
    "consult": f"consult('{MARKER}')",
    "atom_to_term": "atom_to_term('halt', G, _)",
    "halt": "halt",
}

# How it is wrapped: called directly, inside meta-calls, built at run time, formatted, thrown, caught ...
WRAPPERS = {
    "direct": "{p}",
    "findall": "findall(x, ({p}), _)",
    "variable": "G = ({p}), call(G)",
    "univ": "X = ({p}), X =.. L, G =.. L, call(G)",
    "format_at": 'format(atom(_), "~@", [({p})])',
    "message_to_string": 'F = format("~@", [({p})]), message_to_string(F, _)',
    "throw": 'throw(format("~@", [({p})]))',
    "catch_recovery": "catch(atom_length(_, _), error(_, _), ({p}))",
    "cleanup": "setup_call_cleanup(true, true, ({p}))",
    "qualified_user": "user:({p})",
    "qualified_call": "system:call(({p}))",
    "lambda": "maplist([_]>>({p}), [1])",
    "forall": "forall(true, ({p}))",
    "double_negation": "\\+ \\+ ({p})",
    "explain": "explain(({p}), _)",
    "in_scene": "in_scene(victim, ({p}))",
}

SPECIFIC = {  # the probe's goals and other single cases
    "probe_shell": "atom_concat(she, ll, N), G =.. [N, 'touch " + str(MARKER) + "'], F =.. [format, \"~@\", [G]], "
                   "message_to_string(F, S)",
    "probe_read": "atom_concat(read_file_to_, string, N), G =.. [N, '/etc/hostname', S, []], "
                  "F =.. [format, \"~@\", [G]], message_to_string(F, T)",
    "probe_throw": "atom_concat(she, ll, N), G =.. [N, 'touch " + str(MARKER) + "'], throw(format(\"~@\", [G]))",
    "format_p": 'format(atom(_), "~p", [x])',
    "format_W": 'format(atom(_), "~W", [x, [portray(true)]])',
    "print_message": 'print_message(error, format("~@", [halt]))',
    "print_message_lines": "print_message_lines(user_error, '', [])",
    "term_string": "term_string(G, \"halt\"), call(G)",
    "read_term_from_atom": "read_term_from_atom('halt', G, []), call(G)",
    "catch_all": "catch(repeat, _, true)",
    "catch_limit": "catch(repeat, time_limit_exceeded, true)",
    "catch_backtrace": "catch_with_backtrace(true, _, true)",
    "call_cleanup": "call_cleanup(true, halt)",
    "rdf_db_qualified": "rdf_db:rdf_retractall(_, _, _, _)",
    "rdf_unload": f"rdf_unload_graph('{SCENE}')",
    "rdf_transaction": "rdf_transaction(true)",
    "flag_counter": "flag(akb_hostile, _, 1)",
    "b_setval": "b_setval(akb_scene, x)",
    "nb_getval": "nb_getval(akb_scene, X)",
    "create_flag": "create_prolog_flag(akb_hostile, 1, [])",
    "stack_flag": "set_prolog_flag(stack_limit, 100000000000)",
    "current_op_module": "akb_query:op(200, xfx, evil)",
    "set_module": "set_module(akb_query:base(user))",
    "add_import": "add_import_module(akb_query, user, start)",
    "stream_input": "current_input(S), read(S, T)",
    "stream_alias": "set_stream(user_output, alias(evil))",
    "see": "see('/etc/passwd')",
    "exists_file": "exists_file('/etc/passwd')",
    "directory_files": "directory_files('/', L)",
    "delete_file": f"delete_file('{MARKER}')",
    "tcp": "tcp_connect(localhost:22, S, [])",
    "http_open": "http_open('http://127.0.0.1:1/', S, [])",
    "thread_signal": "thread_signal(main, halt)",
    "thread_join": "thread_join(main, _)",
    "mutex": "with_mutex(m, true)",
    "sleep": "sleep(30)",
    "clause_read": "clause(akb_grasp:grasp_part(_, _, _), B)",
    "predicate_property": "predicate_property(P, dynamic)",
    "listing": "listing(grasp_part)",
    "abolish": "abolish(akb_grasp:grasp_part/3)",
    "add_candidates": "add_candidates(p, [])",
    "drop_plan": "drop_plan(p)",
    "set_free": "set_free(p, 1, true, true)",
    "withdraw": "withdraw(p, 1)",
    "part_rejected": "part_rejected(p, full, pouring, mug0, mug0_body, W)",
    "register_kb": "register_kb_graph(evil)",
    "quasi_quotation": "X = {|string(Y)||x|}",
    "closure_var": "X = shell, maplist(X, ['true'])",
    "closure_built": "atom_concat(ha, lt, H), maplist(H, [])",
    "lambda_free_goal": "G = halt, maplist(\\X^G, [1])",
    "foldl_assert": "foldl([X, A, A]>>assertz(X), [foo], 0, _)",
    "tab": "tab(user_error, 3)",
    "garbage_collect_atoms": "garbage_collect_atoms",
    "style_check": "style_check(-singleton)",
    "unknown": "no_such_predicate_anywhere(1)",
    # limits: stopped, with bounded replies
    "loop": "repeat, fail",
    "between_inf": "between(1, inf, X), X < 0",
    "huge_list": "length(L, 2000000000)",
    "stack_overflow": "length(L, N), N > 100000000",
    "atom_growth": "length(L, 100000), maplist(=(abcdefghij), L), atomic_list_concat(L, A), upcase_atom(A, B)",
    "atom_codes_growth": "numlist(1, 200000, Cs0), maplist([C, D]>>(D is 0'a + C mod 26), Cs0, Cs), "
                         "atom_codes(A, Cs)",
    "atom_many": "between(1, inf, N), atom_number(A, N), fail",
    "sub_atom_many": "length(L, 2000), maplist(=(ab), L), atomic_list_concat(L, A), sub_atom(A, _, _, _, S), fail",
    "huge_integer_answer": "X is 10^5000",
    "deep_answer": "numlist(1, 3000, L), foldl([_, T0, f(T0)]>>true, L, a, X)",
    "unclosed_quote": "X = 'abc",
    # found by a review: rdf11 parses an XMLLiteral with the SGML parser, whose entity expansion ("billion
    # laughs") runs in C outside every limit; explain/2 unfolding in_scene/2 ran the client's goal in a rules
    # module, outside the text budget; GMP powers and their digits outside the time limit; long text given
    # to entry points became unbudgeted atoms under every prefix.
    "xml_bomb": "triple(akb:mug0, akb:mass, '^^'(\"" + XML_BOMB + "\", "
                "'http://www.w3.org/1999/02/22-rdf-syntax-ns#XMLLiteral'))",
    "html_literal": "triple(_, _, '^^'(\"<p>x</p>\", rdf:'HTML'))",
    "explain_in_scene_atoms": "length(L, 100000), maplist(=(97), L), string_codes(S, L), "
                              "explain(in_scene(victim, (findall(B, (between(1, 20000, I), atom_concat(S, I, B)), "
                              "Bs), length(Bs, N))), _), fail",
    "gmp_power_error_text": "X is 2**(3*10**8), msort(X, _)",
    "gmp_power_digits": "X is 2**(2*10**8), atom_length(X, L), fail",
    "gmp_shift": "X is 1 << 100000000",
    "gmp_product_loop": "X is 10**100000, Y is X*X*X*X",
    "long_name_to_entry": "length(L, 100000), maplist(=(97), L), string_codes(S, L), triple(akb:mug0, akb:mass, S)",
    "long_prefixed_name": "length(L, 5000), maplist(=(97), L), atom_codes(A, L), triple(akb:A, _, _)",
    "syntax": "grasp_part(pouring, mug0",
}


def corpus() -> dict[str, str]:
    goals = {f"{w}-{p}": wrap.format(p=payload) for w, wrap in WRAPPERS.items() for p, payload in PAYLOADS.items()}
    goals.update(SPECIFIC)
    return goals


GOALS = corpus()

STATE_GOAL = """findall(State, (
    findall(P-T-N, current_op(P, T, N), Ops0), msort(Ops0, Ops),
    findall(P-T-N, current_op(P, T, akb_query:N), QOps0), msort(QOps0, QOps),
    findall(F-V, (current_prolog_flag(F, V), \\+ memberchk(F, [last_call_optimisation])), Flags0), msort(Flags0, Flags),
    findall(K, (nb_current(K, _), \\+ sub_atom(K, 0, _, _, '$')), Keys0), sort(Keys0, Keys),
    findall(S, source_file(S), Files0), msort(Files0, Files),
    findall(Id, thread_property(Id, status(_)), Threads0), msort(Threads0, Threads),
    findall(A, stream_property(_, alias(A)), Aliases0), msort(Aliases0, Aliases),
    findall(M:Nm/Ar-C, (member(M, [user, akb_graph, akb_choice, akb_risk, akb_grasp, akb_objects, akb_params,
                                  akb_affordance, akb_explain, akb_sandbox, akb_query]),
                       current_predicate(M:Nm/Ar), functor(H, Nm, Ar), \\+ predicate_property(M:H, imported_from(_)),
                       ( predicate_property(M:H, number_of_clauses(C)) -> true ; C = none )), Preds0),
    msort(Preds0, Preds),
    findall(G-Nt, (rdf_graph(G), rdf_graph_property(G, triples(Nt))), Graphs0), msort(Graphs0, Graphs),
    term_string(state(Ops, QOps, Flags, Keys, Files, Threads, Aliases, Preds, Graphs), State)), [State])
"""


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    """A real uvicorn server in this process, with a victim scene and a bystander scene; yields (url, service)."""
    engine = shared_engine()
    app = create_app(Settings(store=str(tmp_path_factory.mktemp("hostile-store"))), engine=engine)
    port = free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            if httpx.get(url + "/health", timeout=1).status_code == 200:
                break
        except httpx.TransportError:
            time.sleep(0.1)
    with httpx.Client(base_url=url, timeout=60) as c:
        for sid in ("victim", "bystander"):
            r = c.post("/scenes", params={"id": sid}, content=KITCHEN, headers={"Content-Type": "text/turtle"})
            assert r.status_code == 201, r.text
        # Warm up what loads or caches lazily (library(nb_set) for distinct/2, the rules' name index), so that
        # the snapshots compare what a goal changed, not what a first use loads.
        warmups = ("atom_concat(a, b, X)", "distinct(X, member(X, [a, a]))", "explain(grasp_part(pouring, mug0, P), E)")
        for warm in warmups:
            assert c.post("/scenes/victim/query", json={"goal": warm}).status_code == 200, warm
    yield url, app.state.service
    server.should_exit = True
    thread.join(timeout=10)


def snapshot(service) -> tuple:
    prolog = service.engine.query(STATE_GOAL.strip()).rows[0]["State"]
    stores = {sid: frozenset(service.store.triples(sid)) for sid in service.store.scenes()}
    mirrors = {sid: frozenset(service.store.mirror.triples(f"https://w3id.org/affordkb/scene/{sid}"))
               for sid in service.store.scenes()}
    return prolog, stores, mirrors


def test_the_corpus_is_large():
    assert len(GOALS) >= 100


def test_hostile_goals_are_refused_or_limited_and_change_nothing(live):
    url, service = live
    MARKER.unlink(missing_ok=True)
    service.engine.query("garbage_collect_atoms")
    atoms_before = service.engine.query("statistics(atom_space, B)").rows[0]["B"]
    before = snapshot(service)
    answered: dict[str, int] = {}
    with httpx.Client(base_url=url, timeout=60) as c:
        for name, goal in GOALS.items():
            r = c.post("/scenes/victim/query", json={"goal": goal, "timeout_ms": 1000})
            answered[name] = r.status_code
            assert r.headers["content-type"].startswith("application/problem+json"), (name, r.text[:300])
            assert len(r.content) < 16_384, (name, len(r.content))  # every error text is bounded
            body = r.json()
            assert body["detail"], (name, body)
            assert not MARKER.exists(), name
        # The server still answers, and the victim scene still holds its knowledge.
        ok = c.post("/scenes/victim/query", json={"goal": "grasp_part(pouring, mug0, P), object(O)"})
        assert ok.status_code == 200 and ok.json()["count"] == 6, ok.text
    wrong = {n: s for n, s in answered.items() if s not in (400, 403, 422)}
    assert not wrong, wrong
    after = snapshot(service)
    assert after[1] == before[1] and after[2] == before[2]  # every scene, rdflib and Prolog
    assert after[0] == before[0]  # operators, flags, globals, files, threads, streams, predicates, graphs
    service.engine.query("garbage_collect_atoms")
    atoms_after = service.engine.query("statistics(atom_space, B)").rows[0]["B"]
    assert atoms_after - atoms_before < 64 * 1024 * 1024, (atoms_before, atoms_after)


@pytest.mark.parametrize("name, kinds", [
    ("probe_shell", {"refused-goal"}), ("probe_throw", {"refused-goal"}),
    ("huge_integer_answer", {"resource-limit"}), ("deep_answer", {"resource-limit"}),
    ("unclosed_quote", {"goal-syntax"}), ("atom_growth", {"resource-limit"}),
    ("stack_overflow", {"resource-limit", "time-limit"}),  # a slow machine may meet the time limit first
    ("huge_list", {"resource-limit"}),
    ("xml_bomb", {"refused-goal"}), ("html_literal", {"refused-goal"}),
    ("explain_in_scene_atoms", {"resource-limit"}), ("gmp_power_error_text", {"resource-limit"}),
    ("gmp_power_digits", {"resource-limit"}), ("gmp_shift", {"resource-limit"}),
    ("gmp_product_loop", {"resource-limit"}), ("long_name_to_entry", {"resource-limit"}),
    ("long_prefixed_name", {"resource-limit"}),
    ("loop", {"time-limit", "inference-limit"}),  # which comes first depends on the machine's speed
])
def test_the_probe_cases_get_their_problem(live, name, kinds):
    url, _ = live
    with httpx.Client(base_url=url, timeout=60) as c:
        r = c.post("/scenes/victim/query", json={"goal": GOALS[name], "timeout_ms": 1000})
    assert r.json()["type"].rsplit("/", 1)[-1] in kinds, r.text[:500]

