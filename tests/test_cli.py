"""The `affordkb` command as a user runs it: real processes, real swipl toplevel."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
KITCHEN = str(ROOT / "examples" / "kitchen.ttl")


def run(*args, env, input=None):
    return subprocess.run([sys.executable, "-m", "affordkb.cli", *args], capture_output=True, text=True,
                          env=env, input=input, timeout=180, cwd=ROOT)


@pytest.mark.parametrize("command", ["demo", "load", "query", "repl", "export", "scene", "plan", "serve", "run",
                                     "bench"])
def test_help_shows_an_example(command, cli_env):
    r = run(command, "--help", env=cli_env)
    assert r.returncode == 0 and "example:" in r.stdout and f"affordkb {command}" in r.stdout


def test_load_prints_summary(cli_env):
    r = run("load", KITCHEN, env=cli_env)
    assert r.returncode == 0, r.stderr
    assert "valid" in r.stdout and "2 collision-risk edges" in r.stdout and "1 akb:Mug" in r.stdout


def test_query_table_and_json(cli_env):
    r = run("query", "--scene", KITCHEN, "grasp_part(pouring, mug0, P)", env=cli_env)
    assert r.returncode == 0, r.stderr
    assert "akb:mug0_handle" in r.stdout and "1 answer(s)" in r.stdout
    r = run("query", "--json", "--scene", KITCHEN, "replan_needed(O, R)", env=cli_env)
    data = json.loads(r.stdout)
    assert data["answers"][0]["O"] == {"iri": "https://w3id.org/affordkb#bottle0"}  # the HTTP /query shape
    assert data["answers"][0]["R"]["functor"] == "risk" and data["count"] == 1
    r = run("query", "--scene", KITCHEN, "grasp_part(pouring, knife0, P)", env=cli_env)
    assert r.returncode == 1 and "false." in r.stdout


def test_query_explain(cli_env):
    r = run("query", "--explain", "--scene", KITCHEN, "grasp_part(cutting, knife0, P)", env=cli_env)
    assert r.returncode == 0, r.stderr
    assert "P = akb:knife0_handle" in r.stdout and "[triple] akb:CuttingTask akb:prefersPart akb:Handle" in r.stdout
    assert "\\+ forbidden_part(akb:CuttingTask, akb:knife0, akb:knife0_handle)" in r.stdout


def test_export_json_ld(cli_env, tmp_path):
    out = tmp_path / "k.jsonld"
    r = run("export", "--format", "json-ld", "--out", str(out), KITCHEN, env=cli_env)
    assert r.returncode == 0, r.stderr
    assert "mug0_handle" in out.read_text()
    assert run("load", str(out), env=cli_env).returncode == 0


def test_repl_is_the_swipl_toplevel(cli_env):
    r = run("repl", "--scene", KITCHEN, env=cli_env,
            input="once(grasp_part(pouring, mug0, P)).\nonce(forbidden_part(cutting, knife0, B)).\nhalt.\n")
    assert r.returncode == 0, r.stderr
    assert "P = akb:mug0_handle" in r.stdout and "B = akb:knife0_blade" in r.stdout


def test_repl_make_picks_up_edited_rules(cli_env, tmp_path):
    mine = tmp_path / "mine.pl"
    mine.write_text("answer(1).\n")
    script = (f"consult('{mine}').\nanswer(X).\n"
              f"open('{mine}', write, S), write(S, 'answer(2).\\n'), close(S).\n"
              "make.\nanswer(Y).\nhalt.\n")
    r = run("repl", env=cli_env, input=script)
    assert "X = 1" in r.stdout and "Y = 2" in r.stdout, r.stdout + r.stderr


def test_kb_demo(cli_env):
    r = run("demo", "--kb-only", env=cli_env)
    assert r.returncode == 0, r.stderr
    assert "Part = akb:mug0_handle" in r.stdout and "Reason = risk(akb:cup1, 0.85, 0.8)" in r.stdout


@pytest.mark.slow
def test_demo_main_job(cli_env, tmp_path):
    """`make demo`: perception, scene graph, knowledge, plan and the Panda's pick, with a run folder."""
    cli_env.setdefault("MUJOCO_GL", "egl")
    r = run("demo", "--out", str(tmp_path), env=cli_env)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "task akb:PouringTask" in r.stdout and "P = akb:mug0_handle" in r.stdout
    assert "success: held by the handle" in r.stdout
    (run_dir,) = tmp_path.iterdir()
    assert {"scene.ttl", "scene_graph.png", "grasps.png", "plan.json", "outcome.json"} <= \
        {f.name for f in run_dir.iterdir()}
    back = run("query", "--scene", str(run_dir / "scene.ttl"), "grasp_part(pouring, mug0, P)", env=cli_env)
    assert "akb:mug0_handle" in back.stdout


def test_run_lists_tasks_and_methods_and_names_what_is_wrong(cli_env):
    r = run("run", "--list", env=cli_env)
    assert r.returncode == 0, r.stderr
    assert "put_mug_in_microwave" in r.stdout and "full-no-monitor" in r.stdout
    assert r.stdout.count("(reasoning)") == 9
    r = run("run", "no_such_task", env=cli_env)
    assert r.returncode == 2 and "no suite task 'no_such_task'; tasks: put_mug_in_microwave" in r.stderr
    r = run("run", "suite", "--method", "magic", env=cli_env)
    assert r.returncode == 2 and "unknown method 'magic'" in r.stderr
    r = run("run", "suite", "--disturb", "wind", env=cli_env)
    assert r.returncode == 2 and "unknown disturbance 'wind'" in r.stderr


def test_bench_lists_the_benchmarks(cli_env):
    r = run("bench", env=cli_env)
    assert r.returncode == 0 and "bench/task_runs.py" in r.stdout and "bench/http_service.py" in r.stdout


def one_line_error(r, command: str = "query") -> str:
    """The stderr of a refused command: one line naming the command, no traceback."""
    err = r.stderr.strip()
    assert "Traceback" not in r.stderr and len(err.splitlines()) == 1, r.stderr
    assert err.startswith(f"affordkb {command}: error: "), err
    return err


def test_query_help_says_it_is_not_sandboxed(cli_env):
    r = run("query", "--help", env=cli_env)
    assert r.returncode == 0 and "Not sandboxed" in r.stdout


@pytest.mark.parametrize("goal, says", [
    ("X is 10^5000", "digits"),                           # past Python's int string limit
    ("X = " + "f(" * 3000 + "a" + ")" * 3000, "nest"),    # deeper than json.loads recurses
    ("X = 'abc", "quoted"),                               # an unclosed quote
    ('X = "abc', "quoted"),
])
def test_a_bad_goal_is_the_users_error(cli_env, goal, says):
    r = run("query", goal, env=cli_env)
    assert r.returncode == 2, r.stderr[-2000:]
    assert says in one_line_error(r)


@pytest.mark.parametrize("option, value", [("--timeout", "-1"), ("--timeout", "0"), ("--timeout", "nan"),
                                           ("--timeout", "soon"), ("--limit", "0"), ("--limit", "-2"),
                                           ("--limit", "1.5")])
def test_query_refuses_limits_that_mean_nothing(cli_env, option, value):
    r = run("query", option, value, "true", env=cli_env)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert f"affordkb query: error: argument {option}: " in r.stderr.splitlines()[-1], r.stderr


def test_a_store_that_is_a_file_is_the_users_error(cli_env, tmp_path):
    path = tmp_path / "not-a-dir"
    path.write_text("")
    r = run("load", "--store", str(path), KITCHEN, env=cli_env)
    assert r.returncode == 2
    assert f"--store {path} is a file" in one_line_error(r, "load")


def test_an_internal_error_exits_3_in_one_line_and_shows_its_traceback_with_debug(cli_env):
    boom = ("import sys, affordkb.cli as cli\n"
            "def boom(args):\n    raise RuntimeError('a bug\\nsecond line')\n"
            "cli.cmd_export = boom\nsys.exit(cli.main(sys.argv[1:]))\n")
    r = subprocess.run([sys.executable, "-c", boom, "export", KITCHEN], capture_output=True, text=True,
                       env=cli_env, timeout=60, cwd=ROOT)
    assert r.returncode == 3 and r.stderr.strip() == \
        "affordkb export: internal error: RuntimeError: a bug (run `affordkb --debug export ...` for the traceback)"
    r = subprocess.run([sys.executable, "-c", boom, "--debug", "export", KITCHEN], capture_output=True, text=True,
                       env=cli_env, timeout=60, cwd=ROOT)
    assert r.returncode == 3 and "Traceback" in r.stderr and "RuntimeError: a bug" in r.stderr
