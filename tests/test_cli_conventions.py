"""The command line's conventions: exit statuses, `--json` on every verb that prints results, one JSON shape
for answers in the CLI and over HTTP with no NaN in it, and the heavy modules a query or the server never loads."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from affordkb.cli import build_parser, main
from affordkb.kb.answers_json import dumps, finite

ROOT = Path(__file__).resolve().parents[1]
KITCHEN = str(ROOT / "examples" / "kitchen.ttl")
HEAVY = ("torch", "transformers", "robosuite", "mujoco", "sentence_transformers")
ODD = "grasp_part(pouring, mug0, P), O = mug0, L = \"text\", T = f(P, [1, 2.5]), N is nan, I is inf, M is -inf"


def strict_json(text: str):
    """JSON as a strict parser reads it: NaN, Infinity and -Infinity are not JSON."""
    def refuse(name: str):
        raise ValueError(f"{name} is not JSON")

    return json.loads(text, parse_constant=refuse)


def cli(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


# -- exit statuses ---------------------------------------------------------------------------------------------
def test_the_help_documents_the_exit_statuses_and_json():
    text = build_parser().format_help()
    assert "exit status, every command:" in text
    for line in ("0  answered", "1  no answer", "2  your error", "3  an internal error"):
        assert line in text, line
    assert "affordkb --debug COMMAND" in text and '{"iri": ...}' in text and '"nan"' in text


@pytest.mark.parametrize("argv, status", [
    (["query", "--scene", KITCHEN, "grasp_part(pouring, mug0, P)"], 0),
    (["query", "--scene", KITCHEN, "grasp_part(pouring, knife0, P)"], 1),    # false.
    (["query", "--explain", "--scene", KITCHEN, "grasp_part(pouring, knife0, P)"], 1),
    (["query", "foo(X"], 2),                                                 # a syntax error in the goal
    (["query", "--scene", "/nowhere/k.ttl", "true"], 2),                     # a missing file
    (["load", "/nowhere/k.ttl"], 2),
    (["export", "/nowhere/k.ttl"], 2),                                       # neither a file nor a scene id
    (["query", "--in", "nosuch", "true"], 2),                                # an unknown scene
    (["run", "no_such_task"], 2),                                            # an unknown task
    (["run", "suite", "--method", "magic"], 2),
])
def test_exit_status(capsys, argv, status):
    rc, _out, err = cli(capsys, *argv)
    assert rc == status, err
    if status == 2:
        assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
        assert err.startswith(f"affordkb {argv[0]}: error: "), err


def test_a_bad_option_is_the_users_error(capsys):
    with pytest.raises(SystemExit) as e:
        main(["query", "--limit", "none", "true"])
    assert e.value.code == 2


def test_an_internal_error_is_one_line_with_status_3(capsys, monkeypatch):
    import affordkb.cli as cli_module

    def boom(args):
        raise ZeroDivisionError("a bug\nmore")

    monkeypatch.setattr(cli_module, "cmd_load", boom)
    rc, _out, err = cli(capsys, "load", KITCHEN)
    assert rc == 3 and err.strip() == ("affordkb load: internal error: ZeroDivisionError: a bug "
                                       "(run `affordkb --debug load ...` for the traceback)")
    rc, _out, err = cli(capsys, "--debug", "load", KITCHEN)
    assert rc == 3 and "Traceback" in err


def _rows(out: Path, errors: int) -> None:
    base = {"task": "pick_from_clutter", "method": "full", "seed": 7, "disturb": [], "perception": "perceived",
            "contact": "test", "code": "test", "success": True, "pick": True, "place": True, "collision": False,
            "stable": True, "grip_force": 12.0, "replans": 0, "reason": "success", "seconds": 1.5}
    failed = {"success": False, "pick": False, "place": False, "stable": False, "grip_force": None,
              "reason": "error: RuntimeError: boom", "error": "RuntimeError: boom", "seconds": 0.0}
    rows = [dict(base, trial=i, **(failed if i < errors else {})) for i in range(3)]
    out.mkdir(parents=True, exist_ok=True)
    (out / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))


def test_a_run_with_trials_that_errored_exits_1_and_says_how_many(capsys, tmp_path):
    _rows(tmp_path, errors=2)
    rc, out, err = cli(capsys, "run", "--report-only", "--out", str(tmp_path))
    assert rc == 1
    assert "affordkb run: 2 of 3 trials ended in an error" in err and "RuntimeError: boom" in err
    assert "# affordkb task run" in out and (tmp_path / "report.md").is_file()


def test_a_run_without_errors_exits_0(capsys, tmp_path):
    _rows(tmp_path, errors=0)
    rc, _out, err = cli(capsys, "run", "--report-only", "--out", str(tmp_path))
    assert rc == 0 and "ended in an error" not in err


# -- --json ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("verb", ["load", "scene", "plan", "query", "run", "pose", "pose-eval"])
def test_every_verb_that_prints_results_has_json(verb):
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    assert "--json" in sub.choices[verb].format_help()


def test_run_json_prints_the_summary_rows_and_still_writes_the_report(capsys, tmp_path):
    _rows(tmp_path, errors=1)
    rc, out, _err = cli(capsys, "run", "--report-only", "--json", "--out", str(tmp_path))
    data = strict_json(out)
    assert rc == 1 and data["trials"] == 3 and data["errors"] == 1
    by = {(r["perception"], r["task"], r["method"]): r for r in data["summary"]}
    assert set(by) == {("perceived", "pick_from_clutter", "full"), ("perceived", "all", "full")}
    row = by["perceived", "pick_from_clutter", "full"]
    assert row["n"] == 3 and math.isclose(row["success"], 200 / 3) and row["errors"] == 1
    assert len(row["success_ci"]) == 2
    assert "# affordkb task run" in (tmp_path / "report.md").read_text()


def test_run_list_json(capsys):
    rc, out, _err = cli(capsys, "run", "--list", "--json")
    data = strict_json(out)
    assert rc == 0 and len(data["tasks"]) == 16 and sum(t["reasoning"] for t in data["tasks"]) == 9
    assert {"geometry", "full", "full-no-monitor"} <= {m["name"] for m in data["methods"]}
    assert all(d["name"] and isinstance(d["settings"], dict) for d in data["disturbances"])


def test_load_json(capsys):
    rc, out, _err = cli(capsys, "load", "--json", KITCHEN)
    data = strict_json(out)
    assert rc == 0 and data["store"] is None
    (scene,) = data["loaded"]
    assert scene["scene"] == "kitchen" and scene["triples"] == 57 and scene["risks"] == 2
    assert scene["types"]["akb:Mug"] == 1 and scene["valid"]


def test_query_json_is_the_http_shape(capsys):
    rc, out, _err = cli(capsys, "query", "--json", "--scene", KITCHEN, "replan_needed(O, R)")
    data = strict_json(out)
    assert rc == 0 and set(data) == {"variables", "answers", "count", "more"}
    assert data["variables"] == ["O", "R"] and data["count"] == 1 and data["more"] is False
    (answer,) = data["answers"]
    assert answer["O"] == {"iri": "https://w3id.org/affordkb#bottle0"}
    assert answer["R"] == {"functor": "risk", "args": [{"iri": "https://w3id.org/affordkb#cup1"}, 0.85, 0.8]}


def test_query_json_has_no_nan(capsys):
    rc, out, _err = cli(capsys, "query", "--json", "X is nan, Y is inf, Z = [1.5, W], W is -inf")
    data = strict_json(out)
    assert rc == 0 and data["answers"] == [{"X": "nan", "Y": "inf", "Z": [1.5, "-inf"], "W": "-inf"}]


def test_query_explain_json_adds_the_proofs(capsys):
    rc, out, _err = cli(capsys, "query", "--json", "--explain", "--scene", KITCHEN, "grasp_part(cutting, knife0, P)")
    data = strict_json(out)
    assert rc == 0 and data["variables"] == ["P"] and len(data["proofs"]) == data["count"] == 1
    assert data["answers"] == [{"P": {"iri": "https://w3id.org/affordkb#knife0_handle"}}]
    assert "knife0_handle" in json.dumps(data["proofs"][0])


def test_the_cli_and_http_answer_in_the_same_json(capsys):
    """One serializer: the HTTP service's /query and `affordkb query --json` print the same document."""
    pytest.importorskip("fastapi")
    pytest.importorskip("httpx")
    from fastapi.testclient import TestClient

    import affordkb.api.answers as api_answers
    import affordkb.kb.answers_json as kb_answers
    from affordkb.api import Settings, create_app

    assert api_answers.answers_json is kb_answers.answers_json and api_answers.json_value is kb_answers.json_value
    with TestClient(create_app(Settings())) as client:
        r = client.post("/scenes", params={"id": "kitchen"}, content=Path(KITCHEN).read_text(),
                        headers={"Content-Type": "text/turtle"})
        assert r.status_code == 201, r.text
        r = client.post("/scenes/kitchen/query", json={"goal": ODD})
        assert r.status_code == 200, r.text
        http = strict_json(r.text)
    rc, out, _err = cli(capsys, "query", "--json", "--scene", KITCHEN, ODD)
    assert rc == 0 and strict_json(out) == http
    answer = http["answers"][0]
    assert answer["P"] == {"iri": "https://w3id.org/affordkb#mug0_handle"} and answer["N"] == "nan"
    assert answer["I"] == "inf" and answer["M"] == "-inf" and answer["O"] == "mug0" and answer["L"] == "text"
    assert answer["T"] == {"functor": "f", "args": [answer["P"], [1, 2.5]]}


@pytest.mark.slow
def test_scene_json_is_alone_on_stdout_and_posts_back_to_the_server(cli_env):
    """Progress and robosuite's import-time warnings go to standard error; the graph is what POST /scenes takes."""
    pytest.importorskip("robosuite")
    pytest.importorskip("fastapi")
    pytest.importorskip("httpx")
    from fastapi.testclient import TestClient

    from affordkb.api import Settings, create_app

    r = subprocess.run([sys.executable, "-m", "affordkb.cli", "scene", "mug-on-plate", "--json", "--encoder",
                        "lexical"], capture_output=True, text=True, env=cli_env, timeout=300, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-2000:]
    (scene,) = strict_json(r.stdout)["scenes"]
    assert scene["detected"] == 2 and {o["name"] for o in scene["graph"]["objects"]} == {"mug0", "plate0"}
    assert "settling" in r.stderr
    with TestClient(create_app(Settings())) as client:
        posted = client.post("/scenes", params={"id": "mp"}, json=scene["graph"])
        assert posted.status_code == 201, posted.text
        got = client.post("/scenes/mp/query", json={"goal": "has_part(mug0, P)"}).json()
    assert {"iri": "https://w3id.org/affordkb#mug0_handle"} in [a["P"] for a in got["answers"]]


def test_dumps_writes_no_nan_anywhere():
    np = pytest.importorskip("numpy")
    x = {"a": float("nan"), "b": (1.0, float("inf")), "c": [{"d": -math.inf}], "e": np.float32("nan"),
         "f": np.array([1.0, np.inf]), "g": np.int64(3), "h": None, "i": "nan"}
    assert strict_json(dumps(x)) == {"a": "nan", "b": [1.0, "inf"], "c": [{"d": "-inf"}], "e": "nan",
                                     "f": [1.0, "inf"], "g": 3, "h": None, "i": "nan"}
    assert finite(2.5) == 2.5


# -- heavy modules stay unloaded -------------------------------------------------------------------------------
QUERY_PROBE = """
import json, sys
from affordkb.cli import main
rc = main(["query", "--json", "--scene", sys.argv[1], "grasp_part(pouring, mug0, P)"])
print("MODULES " + json.dumps({"rc": rc, "modules": sorted(sys.modules)}))
"""

SERVE_PROBE = """
import json, os, sys, threading, time, urllib.request
from affordkb.cli import main

port, kitchen = sys.argv[1], sys.argv[2]
url = f"http://127.0.0.1:{port}"


def ask():
    try:
        for _ in range(600):
            try:
                urllib.request.urlopen(url + "/health", timeout=1)
                break
            except OSError:
                time.sleep(0.1)
        def post(path, body, kind):
            req = urllib.request.Request(url + path, data=body, headers={"Content-Type": kind}, method="POST")
            with urllib.request.urlopen(req, timeout=60) as r:
                return r.status, json.loads(r.read())
        post("/scenes?id=kitchen", open(kitchen, "rb").read(), "text/turtle")
        status, answer = post("/scenes/kitchen/query", json.dumps({"goal": "grasp_part(pouring, mug0, P)"}).encode(),
                              "application/json")
        print("MODULES " + json.dumps({"status": status, "answer": answer, "modules": sorted(sys.modules)}),
              flush=True)
    finally:
        os._exit(0)


threading.Thread(target=ask, daemon=True).start()
main(["serve", "--port", port])
"""


def _probe(code: str, *args: str, cli_env) -> dict:
    r = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, env=cli_env,
                       timeout=180, cwd=ROOT)
    lines = [line for line in r.stdout.splitlines() if line.startswith("MODULES ")]
    assert lines, r.stdout[-2000:] + r.stderr[-2000:]
    return json.loads(lines[-1].removeprefix("MODULES "))


def heavy(modules: list[str]) -> list[str]:
    return sorted(m for m in modules if m.split(".")[0] in HEAVY)


def test_a_query_imports_no_heavy_module(cli_env):
    got = _probe(QUERY_PROBE, KITCHEN, cli_env=cli_env)
    assert got["rc"] == 0 and "affordkb.kb.engine" in got["modules"]
    assert heavy(got["modules"]) == []


def test_serve_answers_a_query_over_http_without_heavy_modules(cli_env):
    pytest.importorskip("fastapi")
    pytest.importorskip("uvicorn")
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    got = _probe(SERVE_PROBE, str(port), KITCHEN, cli_env=cli_env)
    assert got["status"] == 200 and got["answer"]["answers"] == [{"P": {"iri": "https://w3id.org/affordkb#mug0_handle"}}]
    assert "uvicorn" in got["modules"] and "affordkb.api.app" in got["modules"]
    assert heavy(got["modules"]) == []
