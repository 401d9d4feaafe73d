"""``atomic_output`` with real files: a second run replaces its own entries and nothing
else, and a failure, a Ctrl-C or a refused entry leaves the folder byte for byte as it was,
without a temporary folder left behind."""

import json
import os
import signal
from pathlib import Path

import pytest

from rrr_analysis.errors import OutputError
from rrr_analysis.report import output as O
from rrr_analysis.report.output import atomic_output, check_entries

#: bytes no text writer would produce: a foreign binary file kept byte for byte
FOREIGN = bytes(range(256)) * 3


def snapshot(folder):
    """Every entry under ``folder``: its bytes (files), its target (links) or None
    (folders)."""
    out = {}
    for p in sorted(Path(folder).rglob("*")):
        key = str(p.relative_to(folder))
        if p.is_symlink():
            out[key] = ("link", os.readlink(p))
        else:
            out[key] = p.read_bytes() if p.is_file() else None
    return out


def litter(folder):
    return [p.name for p in Path(folder).rglob("*")
            if p.name.startswith((O._TMP_PREFIX, O._OLD_PREFIX))]


def first_run(out):
    """A previous run of "rrr-x": a.txt, stale.txt and sub/b.txt, then a user's file."""
    with atomic_output(out, "rrr-x", ["a.txt", "stale.txt", "sub"]) as tmp:
        (tmp / "a.txt").write_text("a, first run")
        (tmp / "stale.txt").write_text("written by the first run only")
        (tmp / "sub").mkdir()
        (tmp / "sub" / "b.txt").write_text("b, first run")
    (out / "users.bin").write_bytes(FOREIGN)


def test_a_second_run_replaces_its_own_entries_removes_its_stale_ones_and_keeps_the_users(
        tmp_path):
    out = tmp_path / "out"
    first_run(out)
    with atomic_output(out, "rrr-x", ["a.txt", "sub", "new.txt"]) as tmp:
        (tmp / "a.txt").write_text("a, second run")
        (tmp / "sub").mkdir()
        (tmp / "sub" / "c.txt").write_text("c, second run")
        (tmp / "new.txt").write_text("new")
    assert snapshot(out) == {
        ".rrr_analysis-rrr-x.json": (out / ".rrr_analysis-rrr-x.json").read_bytes(),
        "a.txt": b"a, second run", "new.txt": b"new",
        "sub": None, "sub/c.txt": b"c, second run",  # the folder replaced whole: no b.txt
        "users.bin": FOREIGN}
    # the manifest records what this run wrote, with each entry's identity now
    manifest = json.loads((out / ".rrr_analysis-rrr-x.json").read_text())
    assert manifest["command"] == "rrr-x"
    assert manifest["entries"] == {
        name: [os.lstat(out / name).st_ino,
               0 if name == "sub" else os.lstat(out / name).st_size,
               os.lstat(out / name).st_mtime_ns] for name in ("a.txt", "new.txt", "sub")}


def test_another_commands_entries_are_neither_replaced_nor_removed(tmp_path):
    out = tmp_path / "out"
    first_run(out)
    with atomic_output(out, "rrr-y") as tmp:
        (tmp / "y.txt").write_text("y")
    with atomic_output(out, "rrr-x", ["a.txt"]) as tmp:  # x no longer writes stale.txt, sub
        (tmp / "a.txt").write_text("a, again")
    assert (out / "y.txt").read_text() == "y"  # rrr-y's, not in rrr-x's manifest
    assert sorted(p.name for p in out.iterdir()) == [
        ".rrr_analysis-rrr-x.json", ".rrr_analysis-rrr-y.json", "a.txt", "users.bin", "y.txt"]
    # and rrr-y cannot replace rrr-x's file
    with pytest.raises(OutputError, match="a.txt exists and is not the one rrr-y wrote"):
        with atomic_output(out, "rrr-y", ["a.txt"]):
            pytest.fail("the block must not run")
    assert (out / "a.txt").read_text() == "a, again"


class Boom(Exception):
    pass


@pytest.mark.parametrize("exc", [Boom("disk full"), KeyboardInterrupt(),
                                 O._interrupt.Terminated()])
def test_an_exception_in_the_block_leaves_the_previous_output_intact_and_no_litter(
        tmp_path, exc):
    out = tmp_path / "out"
    first_run(out)
    before = snapshot(out)
    with pytest.raises(type(exc)):
        with atomic_output(out, "rrr-x", ["a.txt", "sub"]) as tmp:
            (tmp / "a.txt").write_text("half a second run")
            (tmp / "sub").mkdir()
            raise exc
    assert snapshot(out) == before
    assert litter(out) == []


def test_a_failure_in_a_new_folder_removes_every_folder_it_created(tmp_path):
    out = tmp_path / "new" / "deeper" / "out"
    with pytest.raises(KeyboardInterrupt):
        with atomic_output(out, "rrr-x") as tmp:
            assert tmp.parent == out and tmp.name.startswith(O._TMP_PREFIX)
            (tmp / "a.txt").write_text("x")
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_a_folder_the_user_fills_meanwhile_is_kept(tmp_path):
    """A created folder is removed only if still empty: a file a user put there stays."""
    out = tmp_path / "new" / "out"
    with pytest.raises(Boom):
        with atomic_output(out, "rrr-x"):
            (tmp_path / "new" / "mine.txt").write_text("mine")
            raise Boom
    assert snapshot(tmp_path) == {"new": None, "new/mine.txt": b"mine"}


def test_an_entry_the_run_did_not_announce_is_checked_before_the_swap(tmp_path):
    """A user's file of the same name as an entry the block writes (names not given up
    front): refused at the end, nothing replaced, no litter."""
    out = tmp_path / "out"
    first_run(out)
    before = snapshot(out)
    with pytest.raises(OutputError, match="users.bin exists and is not the one rrr-x"):
        with atomic_output(out, "rrr-x") as tmp:
            (tmp / "a.txt").write_text("a, second run")
            (tmp / "users.bin").write_text("would replace the user's file")
    assert snapshot(out) == before
    assert litter(out) == []


def test_a_changed_entry_is_no_longer_the_commands(tmp_path):
    """Same name, same inode, but rewritten by someone else since (size or time changed):
    not replaced, and not removed as stale."""
    out = tmp_path / "out"
    first_run(out)
    with open(out / "stale.txt", "a") as f:  # the same inode, appended to
        f.write(" and edited by the user")
    with pytest.raises(OutputError, match="stale.txt exists"):
        check_entries(out, "rrr-x", ["stale.txt"])
    with atomic_output(out, "rrr-x", ["a.txt"]) as tmp:  # stale.txt no longer written
        (tmp / "a.txt").write_text("a")
    assert (out / "stale.txt").read_text() == ("written by the first run only and edited "
                                               "by the user")
    assert not (out / "sub").exists()  # unchanged, and stale: removed


def test_check_entries_accepts_the_commands_own_and_missing_entries(tmp_path):
    out = tmp_path / "out"
    check_entries(out, "rrr-x", ["a.txt"])  # a folder that does not exist yet
    assert not out.exists()
    first_run(out)
    check_entries(out, "rrr-x", ["a.txt", "sub", "missing.txt"])
    with pytest.raises(OutputError, match="users.bin exists"):
        check_entries(out, "rrr-x", ["a.txt", "users.bin"])


@pytest.mark.parametrize("text", ["not json", "[1, 2]", '{"entries": {"a.txt": "xyz"}}'])
def test_an_unreadable_manifest_makes_nothing_the_commands(tmp_path, text):
    """Without a record, no entry is known to be the command's: none is replaced."""
    out = tmp_path / "out"
    first_run(out)
    (out / ".rrr_analysis-rrr-x.json").write_text(text)
    before = snapshot(out)
    with pytest.raises(OutputError, match="a.txt exists"):
        with atomic_output(out, "rrr-x", ["a.txt"]):
            pass
    assert snapshot(out) == before


def test_a_symlink_of_the_users_is_an_entry_and_is_kept(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.txt").symlink_to(tmp_path / "nowhere")  # dangling: exists() is False
    with pytest.raises(OutputError, match="a.txt exists"):
        check_entries(out, "rrr-x", ["a.txt"])
    assert os.readlink(out / "a.txt") == str(tmp_path / "nowhere")


@pytest.mark.parametrize("sig, raised", [(signal.SIGINT, KeyboardInterrupt),
                                         (signal.SIGTERM, O._interrupt.Terminated)])
def test_a_signal_during_the_swap_comes_after_it(tmp_path, monkeypatch, sig, raised):
    """SIGINT sent while the entries are being renamed is held until the swap is done: the
    new output is whole, the interrupt is raised after, and nothing is left over.  With
    another thread running, as numpy's and CasADi's do in every command: the kernel gives
    a signal sent to the process to a thread that does not block it."""
    import threading

    stop = threading.Event()
    other = threading.Thread(target=stop.wait, daemon=True)
    other.start()
    out = tmp_path / "out"
    first_run(out)
    rename = Path.rename
    sent = []

    def rename_then_signal(self, target):
        result = rename(self, target)
        if not sent:
            sent.append(True)
            os.kill(os.getpid(), sig)
        return result

    monkeypatch.setattr(Path, "rename", rename_then_signal)
    # the command-line tools' handler: record the signal, raise its exception
    def handler(signum, frame):
        O._interrupt.request(signum)

    old = signal.signal(sig, handler)
    try:
        with pytest.raises(raised):
            with atomic_output(out, "rrr-x", ["a.txt", "sub"]) as tmp:
                (tmp / "a.txt").write_text("a, second run")
                (tmp / "sub").mkdir()
        assert signal.getsignal(sig) is handler  # given back after the swap
    finally:
        signal.signal(sig, old)
        O._interrupt.reset()
        stop.set()
    assert sent
    assert snapshot(out) == {
        ".rrr_analysis-rrr-x.json": (out / ".rrr_analysis-rrr-x.json").read_bytes(),
        "a.txt": b"a, second run", "sub": None, "users.bin": FOREIGN}
    assert set(json.loads((out / ".rrr_analysis-rrr-x.json").read_text())["entries"]) == {
        "a.txt", "sub"}


def test_the_swap_works_without_posix_signal_masks(tmp_path, monkeypatch):
    monkeypatch.delattr(signal, "pthread_sigmask")
    out = tmp_path / "out"
    with atomic_output(out, "rrr-x") as tmp:
        (tmp / "a.txt").write_text("a")
    assert snapshot(out)["a.txt"] == b"a" and litter(out) == []


def test_the_swap_works_outside_the_main_thread(tmp_path):
    """Where no Python handler can be set (a worker thread): the output is swapped in,
    and the main thread's handlers are left as they were."""
    import threading

    out = tmp_path / "out"
    first_run(out)
    before = signal.getsignal(signal.SIGINT)
    errors = []

    def work():
        try:
            with atomic_output(out, "rrr-x", ["a.txt"]) as tmp:
                (tmp / "a.txt").write_text("from a thread")
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    t = threading.Thread(target=work)
    t.start()
    t.join(30)
    assert errors == []
    assert (out / "a.txt").read_text() == "from a thread" and litter(out) == []
    assert signal.getsignal(signal.SIGINT) is before


def test_an_interrupt_swallowed_by_c_code_stops_the_swap(tmp_path):
    """A signal recorded (but its exception lost in C code) inside the block: the output
    is not swapped in."""
    out = tmp_path / "out"
    first_run(out)
    before = snapshot(out)
    O._interrupt.reset()
    try:
        with pytest.raises(KeyboardInterrupt):
            with atomic_output(out, "rrr-x", ["a.txt"]) as tmp:
                (tmp / "a.txt").write_text("a, second run")
                try:
                    O._interrupt.request(signal.SIGINT)
                except KeyboardInterrupt:
                    pass
    finally:
        O._interrupt.reset()
    assert snapshot(out) == before and litter(out) == []


def test_the_output_gets_the_users_umask(tmp_path):
    old = os.umask(0o027)
    try:
        with atomic_output(tmp_path / "new" / "out", "rrr-x") as tmp:
            (tmp / "sub").mkdir()
    finally:
        os.umask(old)
    for d in (tmp_path / "new", tmp_path / "new" / "out", tmp_path / "new" / "out" / "sub"):
        assert d.stat().st_mode & 0o777 == 0o750, d


@pytest.mark.parametrize("where, fragment", [
    ("", "empty path"), (None, "empty path"), ("a_file", "is an existing file"),
    ("a_file/below", "is a file, not a folder")])
def test_an_unusable_out_is_refused_before_the_block(tmp_path, where, fragment):
    (tmp_path / "a_file").write_text("precious")
    out = where if where in ("", None) else tmp_path / where
    with pytest.raises(OutputError, match=fragment):
        with atomic_output(out, "rrr-x"):
            pytest.fail("the block must not run")
    assert snapshot(tmp_path) == {"a_file": b"precious"}


def test_a_folder_that_cannot_be_created_or_written_is_an_output_error(tmp_path, monkeypatch):
    with pytest.raises(OutputError, match="cannot create"):
        with atomic_output("/proc/rrr_no_such/out", "rrr-x"):
            pytest.fail("the block must not run")

    def no_space(*args, **kwargs):
        raise OSError(28, "No space left on device")

    out = tmp_path / "new" / "out"
    monkeypatch.setattr(O.tempfile, "mkdtemp", no_space)
    with pytest.raises(OutputError, match=r"cannot write there \(No space left on device\)"):
        with atomic_output(out, "rrr-x"):
            pytest.fail("the block must not run")
    assert list(tmp_path.iterdir()) == []  # the folders it made are gone again


def test_a_read_only_parent_is_refused(tmp_path, monkeypatch):
    """(os.access is asked, as root would write there anyway.)"""
    (tmp_path / "ro").mkdir()
    monkeypatch.setattr(O.os, "access", lambda path, mode: Path(path) != tmp_path / "ro")
    with pytest.raises(OutputError, match="'ro' is not writable|ro' is not writable"):
        O.check_output_folder(tmp_path / "ro" / "out")
    O.check_output_folder(tmp_path / "elsewhere")
