"""`gasswarm report` and `replay` on what is not a run: one line naming it, exit code 2."""

from gasswarm.cli import main


def test_report_on_a_directory_that_is_not_a_run(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert f"run directory {str(tmp_path)!r}: no config.json, summary.json in it" in err
    assert "Traceback" not in err


def test_replay_without_tlogs(tmp_path, capsys):
    assert main(["replay", str(tmp_path), "--to", "udpout:127.0.0.1:9"]) == 2
    assert f"replay: no .tlog at {str(tmp_path)!r}" in capsys.readouterr().err


def test_replay_speed_must_be_positive(tmp_path, capsys):
    (tmp_path / "a.tlog").write_bytes(b"")
    assert main(["replay", str(tmp_path), "--speed", "0"]) == 2
    assert "replay --speed 0.0: must be greater than 0" in capsys.readouterr().err


def test_replay_to_something_that_cannot_be_opened(tmp_path, capsys):
    from tests.mavlink.helpers import encoder, heartbeat
    from gasswarm.mavlink.tlog import TlogWriter

    w = TlogWriter(tmp_path / "a.tlog")
    w.write(heartbeat(encoder(1)))
    w.close()
    assert main(["replay", str(tmp_path), "--to", str(tmp_path / "no-such-serial-port")]) == 2
    err = capsys.readouterr().err
    assert "replay --to" in err and "cannot open it" in err and "Traceback" not in err
