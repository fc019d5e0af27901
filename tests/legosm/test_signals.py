"""A signal that reaches Python inside a C extension's callback (numba unpickling a cached kernel while a CLI
starts) surfaces as a SystemError whose cause is the interruption: the CLIs still exit 143 / 130 in one line."""
import signal

import pytest

from legosm import signals


def _wrapped(exc):
    try:
        try:
            raise exc
        except KeyboardInterrupt as inner:
            raise SystemError("<function _numba_unpickle> returned a result with an exception set") from inner
    except SystemError as outer:
        return outer


def test_interruption_is_found_behind_a_system_error():
    e = _wrapped(signals.Interrupted(signal.SIGTERM))
    assert isinstance(signals.interruption(e), signals.Interrupted)
    assert signals.exit_code(signals.interruption(e)) == 143
    assert signals.interruption(SystemError("a real one")) is None


@pytest.mark.parametrize("prog", ["legosm", "legosm-bench"])
def test_the_clis_exit_cleanly_on_a_wrapped_interruption(monkeypatch, capsys, prog, tmp_path):
    def interrupted(args):
        raise _wrapped(signals.Interrupted(signal.SIGTERM))

    if prog == "legosm":
        import legosm.cli as cli

        monkeypatch.setattr(cli, "_info", interrupted, raising=True)
        argv = ["info", str(tmp_path)]
    else:
        import sim.bench.cli as cli

        monkeypatch.setattr(cli, "_cmd_worlds", interrupted, raising=True)
        argv = ["worlds"]
    assert cli.main(argv) == 143
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "interrupted by SIGTERM" in err[0]
    with pytest.raises(SystemError):  # a SystemError that is no interruption is not swallowed
        monkeypatch.setattr(cli, "_info" if prog == "legosm" else "_cmd_worlds",
                            lambda args: (_ for _ in ()).throw(SystemError("real")))
        cli.main(argv)
