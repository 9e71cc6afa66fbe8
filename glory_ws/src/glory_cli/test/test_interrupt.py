"""A Ctrl-C that surfaces as another error is still a Ctrl-C (ci26): numpy wraps a
KeyboardInterrupt raised while its C core is imported in an ImportError "from" it, which
escaped `ros2`'s handlers as a traceback and exit code 1."""

import signal

from glory_cli import cli, interrupted
import pytest


def _import_error_from_ctrl_c() -> ImportError:
    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as ki:
            raise ImportError('Error importing numpy: you should not try to import numpy') from ki
    except ImportError as exc:
        return exc


def test_the_chain_is_searched_and_a_plain_error_is_no_interrupt():
    assert interrupted(KeyboardInterrupt())
    assert interrupted(_import_error_from_ctrl_c())
    try:  # implicit chaining: an error raised while the Ctrl-C was being handled
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise RuntimeError('while shutting down')  # noqa: B904 - the case under test
    except RuntimeError as exc:
        assert interrupted(exc)
    assert not interrupted(ImportError('libfoo.so: cannot open shared object file'))
    assert not interrupted(None)


@pytest.mark.parametrize('where', ['parser', 'verb'])
def test_a_ctrl_c_inside_an_import_exits_as_a_ctrl_c_without_a_traceback(
    where, monkeypatch, capsys
):
    def boom(*_args, **_kw):
        raise _import_error_from_ctrl_c()

    if where == 'parser':  # while the verbs are registered (their modules imported)
        monkeypatch.setattr(cli, 'make_parser', boom)
        assert cli.main(['topic', 'list']) == int(signal.SIGINT)
    else:  # inside the verb (a lazy import of rclpy and numpy)
        parser = cli.make_parser()
        real = parser.parse_args

        def parse(argv=None):
            args = real(argv)
            args._main = boom
            return args

        monkeypatch.setattr(parser, 'parse_args', parse)
        monkeypatch.setattr(cli, 'make_parser', lambda: parser)
        assert cli.main(['topic', 'list']) == int(signal.SIGINT)
    err = capsys.readouterr().err
    assert 'Traceback' not in err and 'ImportError' not in err, err
    with pytest.raises(ImportError, match='cannot open'):  # a real import error still shows
        monkeypatch.setattr(
            cli, 'make_parser', lambda: (_ for _ in ()).throw(ImportError('cannot open'))
        )
        cli.main(['topic', 'list'])
