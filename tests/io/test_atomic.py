import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from fragdem.errors import ValidationError
from fragdem.io.atomic import atomic_path, atomic_write

SRC = str(Path(__file__).resolve().parents[2] / "src")


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".tmp" in p.name)


def test_text_write_replaces_file(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    with atomic_write(target) as handle:
        handle.write("new content")
        assert target.read_text() == "old"  # not visible before the block ends
    assert target.read_text() == "new content"
    assert leftovers(tmp_path) == []


def test_binary_write_creates_file(tmp_path):
    target = tmp_path / "out.bin"
    with atomic_write(target, "wb") as handle:
        handle.write(b"\x00\x01\x02")
    assert target.read_bytes() == b"\x00\x01\x02"


def test_exception_keeps_old_content(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old content")
    with pytest.raises(RuntimeError, match="boom"):
        with atomic_write(target) as handle:
            handle.write("half of the new")
            raise RuntimeError("boom")
    assert target.read_text() == "old content"
    assert leftovers(tmp_path) == []


def test_exception_without_old_file_creates_nothing(tmp_path):
    with pytest.raises(KeyError):
        with atomic_write(tmp_path / "new.txt") as handle:
            handle.write("x")
            raise KeyError("x")
    assert list(tmp_path.iterdir()) == []


def test_killed_process_leaves_old_file_readable(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old content")
    code = (
        "import os, sys\n"
        "from fragdem.io.atomic import atomic_write\n"
        "with atomic_write(sys.argv[1]) as handle:\n"
        "    handle.write('partial')\n"
        "    handle.flush()\n"
        "    os._exit(9)\n"
    )
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    result = subprocess.run([sys.executable, "-c", code, str(target)], env=env)
    assert result.returncode == 9
    assert target.read_text() == "old content"


def test_mode_is_kept_and_new_files_get_default_permissions(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    os.chmod(target, 0o640)
    with atomic_write(target) as handle:
        handle.write("new")
    assert stat.S_IMODE(os.stat(target).st_mode) == 0o640
    fresh = tmp_path / "fresh.txt"
    with atomic_write(fresh) as handle:
        handle.write("x")
    assert stat.S_IMODE(os.stat(fresh).st_mode) & 0o600 == 0o600


def test_bad_mode_and_missing_folder(tmp_path):
    with pytest.raises(ValidationError, match="mode"):
        with atomic_write(tmp_path / "x", "a"):
            pass
    with pytest.raises(ValidationError, match="does not exist"):
        with atomic_write(tmp_path / "missing" / "x"):
            pass


def test_atomic_path_keeps_suffix_and_old_file_on_error(tmp_path):
    target = tmp_path / "frame.vtu"
    target.write_text("old")
    with atomic_path(target) as temporary:
        assert temporary.suffix == ".vtu" and temporary.parent == tmp_path
        temporary.write_text("new")
    assert target.read_text() == "new"
    with pytest.raises(OSError):
        with atomic_path(target) as temporary:
            temporary.write_text("broken")
            raise OSError("disk full")
    assert target.read_text() == "new"
    assert leftovers(tmp_path) == []
