"""The one atomic writer (kiel_drake.io): PNG, text, JSON, bytes; folder checks; clean-up."""

import json
import os
import stat
import time

import cv2
import numpy as np
import pytest

from kiel_drake import io
from kiel_drake.io import WriteError

ROOT = os.geteuid() == 0  # root ignores permission bits: those checks cannot fail for root


def _names(folder):
    return sorted(p.name for p in folder.iterdir())


def test_text_json_bytes_round_trip_mode_and_no_leftovers(tmp_path):
    assert io.write_text(tmp_path / "a.txt", "grüße\n") == tmp_path / "a.txt"
    assert (tmp_path / "a.txt").read_text(encoding="utf-8") == "grüße\n"
    io.write_json(tmp_path / "b.json", {"x": [1, 2.5], "y": "z"})
    assert json.loads((tmp_path / "b.json").read_text()) == {"x": [1, 2.5], "y": "z"}
    io.write_bytes(tmp_path / "c.bin", b"\x00\x01")
    assert (tmp_path / "c.bin").read_bytes() == b"\x00\x01"
    for name in ("a.txt", "b.json", "c.bin"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o644
    assert _names(tmp_path) == ["a.txt", "b.json", "c.bin"]  # no temporary file left


def test_png_round_trip_grey_and_colour(tmp_path):
    grey = (np.arange(12 * 16) % 256).astype(np.uint8).reshape(12, 16)
    io.write_png(tmp_path / "g.png", grey)
    assert np.array_equal(cv2.imread(str(tmp_path / "g.png"), cv2.IMREAD_UNCHANGED), grey)
    colour = np.dstack([grey, 255 - grey, grey // 2])
    io.write_png(tmp_path / "sub" / "c.png", colour)  # parents are made
    assert np.array_equal(cv2.imread(str(tmp_path / "sub" / "c.png")), colour)


@pytest.mark.parametrize("image, match", [
    (np.zeros((4, 4), np.float32), "uint8 or uint16"),
    (np.zeros((4, 4, 2), np.uint8), "shape"),
    (np.zeros((0, 4), np.uint8), "empty"),
    (np.zeros((2, 2, 2, 2), np.uint8), "shape"),
])
def test_png_refuses_bad_images(tmp_path, image, match):
    with pytest.raises(ValueError, match=match):
        io.write_png(tmp_path / "x.png", image)
    assert _names(tmp_path) == []


def test_png_refuses_non_array(tmp_path):
    with pytest.raises(TypeError, match="numpy array"):
        io.write_png(tmp_path / "x.png", [[0, 1]])


def test_json_refuses_nan_and_objects_and_keeps_old_file(tmp_path):
    path = tmp_path / "r.json"
    io.write_json(path, {"ok": 1})
    with pytest.raises(ValueError, match=r"r\.json.*JSON"):
        io.write_json(path, {"x": float("nan")})
    with pytest.raises(TypeError, match=r"r\.json"):
        io.write_json(path, {"x": object()})
    assert json.loads(path.read_text()) == {"ok": 1}
    assert _names(tmp_path) == ["r.json"]


def test_text_refuses_bytes(tmp_path):
    with pytest.raises(TypeError, match="str"):
        io.write_text(tmp_path / "t", b"x")
    with pytest.raises(TypeError, match="bytes"):
        io.write_bytes(tmp_path / "t", "x")


def test_write_errors_name_the_path_and_are_oserrors(tmp_path):
    (tmp_path / "dir").mkdir()
    with pytest.raises(WriteError, match=r"dir: is a folder") as info:
        io.write_text(tmp_path / "dir", "x")
    assert isinstance(info.value, OSError) and "\n" not in str(info.value)
    (tmp_path / "file").write_text("x")
    with pytest.raises(OSError, match=r"file/out\.txt: cannot write"):
        io.write_text(tmp_path / "file" / "out.txt", "x")  # parent is a file
    with pytest.raises(WriteError, match="does not exist"):
        io.write_text(tmp_path / "missing" / "a.txt", "x", make_parents=False)
    assert not (tmp_path / "missing").exists()


@pytest.mark.skipif(ROOT, reason="root may write into a read-only folder")
def test_read_only_folder_gives_write_error(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        with pytest.raises(WriteError, match="Permission denied"):
            io.write_text(folder / "a.txt", "x")
    finally:
        folder.chmod(0o755)


def test_failure_during_write_keeps_previous_file_and_removes_temp(tmp_path, monkeypatch):
    path = tmp_path / "keep.txt"
    io.write_text(path, "old")

    def broken_replace(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(io.os, "replace", broken_replace)
    with pytest.raises(WriteError, match="keep.txt: cannot write: No space left"):
        io.write_text(path, "new")
    assert path.read_text() == "old"
    assert _names(tmp_path) == ["keep.txt"]


def test_keyboard_interrupt_during_write_cleans_up(tmp_path, monkeypatch):
    path = tmp_path / "k.txt"

    def interrupted(fd):
        raise KeyboardInterrupt

    monkeypatch.setattr(io.os, "fsync", interrupted)
    with pytest.raises(KeyboardInterrupt):
        io.write_text(path, "x")
    assert _names(tmp_path) == []


def _orphan(folder, name, age):
    path = folder / name
    path.write_text("half")
    then = time.time() - age
    os.utime(path, (then, then))
    return path


def test_stale_temp_files_removed_only_when_old_and_ours(tmp_path):
    old = _orphan(tmp_path, ".rel.json.ab12cd_9.tmp", 3600)
    young = _orphan(tmp_path, ".rel.json.zz34xy_0.tmp", 5)
    other_target = _orphan(tmp_path, ".cal.json.qwertyui.tmp", 3600)
    not_ours = [
        _orphan(tmp_path, "rel.json.ab12cd_9.tmp", 3600),   # no leading dot
        _orphan(tmp_path, ".rel.json.AB12CD_9.tmp", 3600),  # capitals: mkstemp never makes
        _orphan(tmp_path, ".rel.json.abc.tmp", 3600),       # 3 random characters, not 8
        _orphan(tmp_path, ".rel.json.ab12cd_9.temp", 3600),  # other suffix
        _orphan(tmp_path, "notes.tmp", 3600),
    ]
    (tmp_path / ".dir.abcdefgh.tmp").mkdir()  # a folder with the pattern is left alone
    assert io.is_temp_file(old) and not any(io.is_temp_file(p) for p in not_ours)
    removed = io.remove_stale_temp_files(tmp_path, target="rel.json")
    assert removed == [old]
    assert young.exists() and other_target.exists() and all(p.exists() for p in not_ours)
    assert io.remove_stale_temp_files(tmp_path) == [other_target]
    assert io.remove_stale_temp_files(tmp_path, older_than=0.0) == [young]
    assert (tmp_path / ".dir.abcdefgh.tmp").is_dir()
    assert io.remove_stale_temp_files(tmp_path / "nowhere") == []
    with pytest.raises(ValueError, match="older_than"):
        io.remove_stale_temp_files(tmp_path, older_than=float("nan"))


def test_check_writable_dir_existing_created_and_refused(tmp_path):
    messages = []
    assert io.check_writable_dir(tmp_path, report=messages.append) == tmp_path
    assert messages == []  # existed: nothing to say
    new = tmp_path / "out"
    assert io.check_writable_dir(new, what="--out", report=messages.append) == new
    assert new.is_dir() and messages == [f"created folder {new} for --out"]
    assert _names(new) == []  # the probe file is gone
    with pytest.raises(WriteError, match=r"^--knowledge .*/nonexistent/dir: its parent folder"):
        io.check_writable_dir(tmp_path / "nonexistent" / "dir", what="--knowledge")
    assert not (tmp_path / "nonexistent").exists()
    with pytest.raises(WriteError, match="no such folder"):
        io.check_writable_dir(tmp_path / "absent", create=False)
    assert not (tmp_path / "absent").exists()
    (tmp_path / "f").write_text("x")
    with pytest.raises(WriteError, match="exists and is not a folder"):
        io.check_writable_dir(tmp_path / "f")
    with pytest.raises(WriteError, match="empty path"):
        io.check_writable_dir("")


@pytest.mark.skipif(ROOT, reason="root may write into a read-only folder")
def test_check_writable_dir_read_only(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        with pytest.raises(WriteError, match="--out .*ro: is not writable"):
            io.check_writable_dir(folder)
        with pytest.raises(WriteError, match="cannot create the folder"):
            io.check_writable_dir(folder / "sub")
    finally:
        folder.chmod(0o755)


def test_store_uses_the_writer_and_cleans_its_orphans(tmp_path):
    from kiel_drake import store

    orphan = _orphan(tmp_path, ".rel.json.k1ll3d_x.tmp", 3600)
    store.save(tmp_path / "rel.json", "relation_set", {"relations": []})
    assert not orphan.exists()
    assert stat.S_IMODE((tmp_path / "rel.json").stat().st_mode) == 0o644
    orphan = _orphan(tmp_path, ".rel.json.k1ll3d_y.tmp", 3600)
    store.load(tmp_path / "rel.json", "relation_set")
    assert not orphan.exists()
    assert _names(tmp_path) == ["rel.json"]


def test_unwritable_folder_reported_even_as_root(tmp_path, monkeypatch):
    """The probe's failure (as a read-only mount gives it, also to root) is reported."""

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(io.tempfile, "mkstemp", refuse)
    with pytest.raises(WriteError, match=r"^--out .*: is not writable: Permission denied$"):
        io.check_writable_dir(tmp_path)
    with pytest.raises(WriteError, match=r"a\.png: cannot write: Permission denied"):
        io.write_png(tmp_path / "a.png", np.zeros((2, 2), np.uint8))
