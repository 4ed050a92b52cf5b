"""`affordkb serve --workers N --store-url URL`: what the command refuses (exit status 2, saying why) before it
starts anything, and the settings its worker processes are built from."""

from __future__ import annotations

import pytest
from api_server import free_port

from affordkb.api.settings import Limits, Settings
from affordkb.cli import main


@pytest.mark.parametrize("argv, says", [
    (["serve", "--workers", "2"], "--workers 2 needs --store-url URL"),
    (["serve", "--workers", "3", "--store", "/tmp/x"], "--workers 3 needs --store-url URL"),
    (["serve", "--store", "/tmp/x", "--store-url", "http://127.0.0.1:1"], "give one"),
    (["serve", "--store-url", "ftp://127.0.0.1:7878"], "must start with http://"),
    (["serve", "--store-url", "http://127.0.0.1:{port}"], "Start the store first"),  # nothing listens there
])
def test_serve_refuses_what_cannot_work(capsys, argv, says):
    argv = [a.format(port=free_port()) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert says in err and "affordkb serve: error:" in err, err


def test_workers_must_be_a_positive_number(capsys):
    with pytest.raises(SystemExit) as e:
        main(["serve", "--workers", "0"])
    assert e.value.code == 2 and "--workers" in capsys.readouterr().err


def test_the_workers_settings_cross_the_environment_whole():
    s = Settings(store_url="http://127.0.0.1:7878", token="t", allowed_hosts=frozenset({"localhost:8000", "h"}),
                 limits=Limits.load(max_body_bytes=1234))
    assert Settings.from_json(s.to_json()) == s
    assert Settings.from_json(Settings().to_json()) == Settings()
    with pytest.raises(ValueError, match="unknown settings stroe"):
        Settings.from_json('{"stroe": "x"}')
