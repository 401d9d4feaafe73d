"""Ctrl-C and SIGTERM while a command starts: its imports, before its own handlers are in
place, end with one line and the signal's exit status, never a traceback."""

import signal
import subprocess
import sys

import pytest

SIGNALS = [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")]


def _python(code):
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)


@pytest.mark.parametrize("sig, code, word", SIGNALS)
def test_a_signal_during_a_commands_imports_is_one_line_and_its_exit_status(sig, code, word):
    """As the console script ``rrr-lyapunov`` does: argv[0] names the command, then the
    import of the CLI module; the signal lands in the imports that follow (here: at once)."""
    r = _python("import os, signal, sys, time\n"
                "sys.argv[0] = '/some/venv/bin/rrr-lyapunov'\n"
                "import rrr_analysis.cli\n"
                f"os.kill(os.getpid(), {int(sig)})\n"
                "time.sleep(30)\n"
                "print('not reached')\n")
    assert r.returncode == code, r.stderr
    assert r.stderr == f"rrr-lyapunov: {word}; nothing was written\n"
    assert r.stdout == ""


def test_a_program_importing_the_cli_keeps_its_own_handlers():
    r = _python("import signal, rrr_analysis.cli\n"
                "print(signal.getsignal(signal.SIGINT) is signal.default_int_handler,\n"
                "      signal.getsignal(signal.SIGTERM) is signal.SIG_DFL)\n")
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["True", "True"]


def test_after_the_command_a_signal_has_its_default_effect_again():
    """Once a command has run, the start-up handler no longer ends the process with the
    start-up line: Ctrl-C raises KeyboardInterrupt as in any program, SIGTERM kills."""
    r = _python("import os, signal, sys\n"
                "sys.argv[0] = '/some/venv/bin/rrr-workspace'\n"
                "from rrr_analysis import cli\n"
                "assert cli.workspace_main(['--resolution', '1']) == 2\n"
                "try:\n"
                "    os.kill(os.getpid(), signal.SIGINT)\n"
                "except KeyboardInterrupt:\n"
                "    print('KeyboardInterrupt', flush=True)\n"
                "os.kill(os.getpid(), signal.SIGTERM)\n"
                "print('not reached')\n")
    assert r.stdout == "KeyboardInterrupt\n"
    assert r.returncode == -signal.SIGTERM
    assert "nothing was written" not in r.stderr
