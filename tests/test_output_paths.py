"""Output paths (DESIGN item 19): a regular file is written atomically; a path that exists and
is not a regular file (a FIFO, a device node, a directory, a link such as one to
/proc/self/fd/1) is refused with one line and exit 2, and is still what it was afterwards.

Special files are made only inside tmp_path; the real /dev is never touched."""

import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from workbench.atomic import (
    NotRegularFileError,
    OutputPathError,
    atomic_path,
    check_output_path,
    open_regular,
    write_json_atomic,
)

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "models" / "paper-feeder.toml"


def cli(*argv, timeout=60):
    return subprocess.run(
        [sys.executable, "-m", "workbench", *map(str, argv)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
        env=os.environ | {"OPENBLAS_NUM_THREADS": "1"},
    )


def _char_device(path: Path) -> Path:
    """A private null-like character device node inside tmp_path (root only)."""
    os.mknod(path, stat.S_IFCHR | 0o600, os.makedev(1, 3))
    return path


def _specials(tmp_path):
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    link = tmp_path / "stdout.json"
    link.symlink_to("/proc/self/fd/1")
    folder = tmp_path / "folder.json"
    folder.mkdir()
    out = {"fifo": fifo, "link": link, "folder": folder}
    if os.geteuid() == 0:
        out["device"] = _char_device(tmp_path / "null.json")
    return out


def test_regular_file_is_replaced_atomically_and_new_file_written(tmp_path):
    old = tmp_path / "a.json"
    old.write_text("old")
    write_json_atomic(old, {"x": 1})
    write_json_atomic(tmp_path / "sub" / "b.json", {"y": 2})
    assert json.loads(old.read_text()) == {"x": 1}
    assert json.loads((tmp_path / "sub" / "b.json").read_text()) == {"y": 2}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "sub"]  # no temp left


def test_every_special_path_is_refused_and_left_as_it_was(tmp_path):
    specials = _specials(tmp_path)
    before = {k: os.lstat(p).st_mode for k, p in specials.items()}
    for kind, path in specials.items():
        with pytest.raises(OutputPathError, match="refused"):
            write_json_atomic(path, {"x": 1})
        assert os.lstat(path).st_mode == before[kind], kind
    assert os.readlink(specials["link"]) == "/proc/self/fd/1"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp left


def test_a_fifo_swapped_in_during_the_write_is_not_renamed_over(tmp_path):
    target = tmp_path / "out.json"
    with pytest.raises(OutputPathError, match="FIFO"):
        with atomic_path(target) as tmp:
            tmp.write_text("{}")
            os.mkfifo(target)  # another process puts a FIFO at the name meanwhile
    assert stat.S_ISFIFO(os.lstat(target).st_mode)


def test_check_output_path_names_the_option_and_the_kind(tmp_path):
    fifo = tmp_path / "p"
    os.mkfifo(fifo)
    with pytest.raises(OutputPathError) as err:
        check_output_path(fifo, "--series")
    assert str(err.value).startswith(f"--series {fifo}: is a FIFO")
    assert check_output_path(tmp_path / "new.npz") == tmp_path / "new.npz"


def test_open_regular_refuses_fifo_link_and_folder_without_blocking(tmp_path):
    fifo = tmp_path / "manifest.json"
    os.mkfifo(fifo)  # no writer: a blocking open would hang forever
    (tmp_path / "real").write_bytes(b"abc")
    (tmp_path / "ln").symlink_to(tmp_path / "real")
    for p in (fifo, tmp_path / "ln", tmp_path):
        with pytest.raises(NotRegularFileError):
            open_regular(p)
    with open_regular(tmp_path / "real") as fh:
        assert fh.read() == b"abc"


@pytest.mark.parametrize("kind", ["fifo", "link", "folder", "device"])
def test_cli_json_to_a_special_path_exits_2_with_one_line(tmp_path, kind):
    specials = _specials(tmp_path)
    if kind not in specials:
        pytest.skip("a device node needs root")
    path = specials[kind]
    mode = os.lstat(path).st_mode
    r = cli("model", MODEL, "--json", path, timeout=30)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"workbench model: error: --json {path}: is ")
    assert r.stdout == ""  # refused before the model was even read
    assert os.lstat(path).st_mode == mode


def test_cli_other_outputs_are_checked_before_any_work(tmp_path):
    fifo = tmp_path / "series.npz"
    os.mkfifo(fifo)
    r = cli("solve", MODEL, "--series", fifo, timeout=30)
    assert r.returncode == 2 and "--series" in r.stderr and "FIFO" in r.stderr
    assert r.stdout == ""  # no solve ran
    link = tmp_path / "drive.csv"
    link.symlink_to("/proc/self/fd/1")
    r = cli("export-forces", MODEL, "--out", link, timeout=30)
    assert r.returncode == 2 and "--out" in r.stderr and "symbolic link" in r.stderr
    assert os.readlink(link) == "/proc/self/fd/1"


def test_sessions_export_refuses_a_name_that_is_not_zip(tmp_path):
    root = ROOT / "sessions"
    r = cli("sessions", "export", "paper-study", tmp_path / "secret.txt", "--sessions-root", root)
    assert r.returncode == 2 and "must be a .zip file name" in r.stderr
    assert list(tmp_path.iterdir()) == []  # neither secret.txt nor secret.zip
    fifo = tmp_path / "x.zip"
    os.mkfifo(fifo)
    r = cli("sessions", "export", "paper-study", fifo, "--sessions-root", root, timeout=30)
    assert r.returncode == 2 and "FIFO" in r.stderr and stat.S_ISFIFO(os.lstat(fifo).st_mode)
