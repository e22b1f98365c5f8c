"""``kiel-drake model add|list`` and ``kiel-drake recognise`` on image files drawn here."""

from __future__ import annotations

import subprocess
import sys

import cv2
import numpy as np
import pytest
from drawn_parts import PENTAGON, RECTANGLE, TRIANGLE, draw_parts, place

from kiel_drake import store
from kiel_drake.cli import main
from kiel_drake.vision.image_files import read_image

SIZE = (360, 480)


def write(path, image) -> str:
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    assert cv2.imwrite(str(path), image)
    return str(path)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("images")
    pentagon = [place(PENTAGON, (240, 180), 0.3, 1.4)]
    f = {
        "pentagon": write(d / "pentagon.png", draw_parts(pentagon, size=SIZE)),
        "triangle": write(d / "triangle.jpg", draw_parts(
            [place(TRIANGLE, (220, 170), 0.0, 1.4)], size=SIZE, seed=2, colour=True)),
        "plate": write(d / "plate.png", draw_parts(
            [place(RECTANGLE, (240, 180), 0.4, 1.3)], size=SIZE, dark_on_light=False, seed=3)),
        "scene": write(d / "scene.png", draw_parts(
            [place(PENTAGON, (110, 100), 1.3, 1.4), place(PENTAGON, (360, 260), -2.0, 1.4,
                                                          mirrored=True),
             place(TRIANGLE, (370, 90), 2.5, 1.4), place(RECTANGLE, (120, 270), 0.0, 1.0)],
            size=SIZE, seed=4)),
        "colour_scene": write(d / "scene2.jpg", draw_parts(
            [place(TRIANGLE, (150, 150), -1.0, 1.4)], size=SIZE, seed=5, colour=True)),
        "twin": write(d / "twin.png", draw_parts([place(PENTAGON, (200, 150), 2.0, 1.42)],
                                                  size=SIZE, seed=6)),
        "two": write(d / "two.png", draw_parts(
            [place(PENTAGON, (120, 180), 0.0), place(TRIANGLE, (350, 180), 0.0)], size=SIZE)),
        "cut": write(d / "cut.png", draw_parts([place(PENTAGON, (10, 180), 0.0)], size=SIZE)),
        "uniform": write(d / "uniform.png", np.full((50, 60), 170, np.uint8)),
    }
    (d / "text.png").write_text("this is not an image")
    (d / "empty.jpg").write_bytes(b"")
    f["text"], f["empty"] = str(d / "text.png"), str(d / "empty.jpg")
    return f


@pytest.fixture(scope="module")
def library(files, tmp_path_factory):
    """A library made with the command: a pentagon (grey PNG), a triangle (colour JPEG)."""
    folder = tmp_path_factory.mktemp("library")
    assert main(["model", "add", "pentagon", files["pentagon"], "--library", str(folder)]) == 0
    assert main(["model", "add", "triangle", files["triangle"], "--library", str(folder),
                 "--polarity", "dark-on-light"]) == 0
    return folder


def test_model_add_saves_the_library_and_a_picture(library, capsys):
    assert (library / "models.json").is_file()
    for name in ("pentagon", "triangle"):
        picture = read_image(library / f"{name}.png")
        assert picture.ndim == 3 and picture.shape[1] > 600
    assert main(["model", "list", "--library", str(library)]) == 0
    out = capsys.readouterr().out
    assert "2 model(s) in" in out
    pentagon_row = next(line for line in out.splitlines() if line.strip().startswith("pentagon"))
    assert "negative" in pentagon_row and "its mirror" in pentagon_row
    assert max(len(line) for line in out.splitlines()) <= 120  # fits a terminal


def test_model_add_light_part_with_a_given_threshold(files, tmp_path, capsys):
    lib = tmp_path / "lib"
    assert main(["model", "add", "plate", files["plate"], "--library", str(lib),
                 "--threshold", "150", "--polarity", "light-on-dark"]) == 0
    out = capsys.readouterr().out
    assert "model 'plate' added: 1 model(s)" in out
    row = next(line for line in out.splitlines() if line.strip().startswith("plate"))
    assert "symmetric" in row and "0.330" in row and "cap" in row


def test_recognise_prints_one_row_per_object_and_writes_images(files, library, tmp_path,
                                                              capsys):
    out_dir = tmp_path / "out"
    assert main(["recognise", files["scene"], files["colour_scene"], "--library",
                 str(library), "--out", str(out_dir)]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = [line.split() for line in lines if line.strip().startswith(("scene.png",
                                                                       "scene2.jpg"))]
    assert len(rows) == 5
    header = next(line for line in lines if line.startswith("image")).split()
    assert header == ["image", "object", "model", "d_O", "rotation_deg", "u_px", "v_px",
                      "result"]
    by_place = {(round(float(r[5]) / 10), round(float(r[6]) / 10)): r for r in rows}
    genuine = by_place[(11, 10)]
    assert genuine[2] == "pentagon" and genuine[7] == "accepted"
    assert abs(float(genuine[4]) - np.degrees(1.3 - 0.3)) < 1.0
    mirrored = by_place[(36, 26)]
    assert mirrored[2] == "pentagon" and " ".join(mirrored[7:]).startswith(
        "refused: nearer its mirror image")
    triangle = by_place[(37, 9)]
    assert triangle[2] == "triangle" and triangle[7] == "accepted"
    assert abs(float(triangle[4]) - np.degrees(2.5)) < 1.0
    plate = by_place[(12, 27)]
    assert plate[7] == "refused:"  # no model like the plate in the library
    colour = next(r for r in rows if r[0] == "scene2.jpg")
    assert colour[2] == "triangle" and colour[7] == "accepted"
    for name in ("scene_recognised.png", "scene2_recognised.png"):
        assert read_image(out_dir / name).shape == SIZE + (3,)


def test_adding_a_part_the_camera_cannot_tell_apart_warns(files, library, tmp_path, capsys):
    lib = tmp_path / "lib"
    (lib).mkdir()
    (lib / "models.json").write_bytes((library / "models.json").read_bytes())
    assert main(["model", "add", "pentagon_b", files["twin"], "--library", str(lib)]) == 0
    err = capsys.readouterr().err
    assert ("kiel-drake: warning: models 'pentagon_b' and 'pentagon' cannot be told apart at "
            "this camera resolution") in err
    assert main(["model", "list", "--library", str(lib)]) == 0
    assert "note: models 'pentagon' and 'pentagon_b' cannot be told apart" in \
        capsys.readouterr().err


def _bad_library(tmp_path, kind="model_library", version=2, payload=None):
    folder = tmp_path / "bad"
    folder.mkdir(parents=True, exist_ok=True)
    store.save(folder / "models.json", kind, payload or {"n_models": 0, "models": []},
               version=version)
    return str(folder)


@pytest.mark.parametrize("command, message", [
    (["model", "add", "x", "{text}"], "not an image file"),
    (["model", "add", "x", "{empty}"], "empty file, not an image"),
    (["model", "add", "x", "{uniform}"], "no object found: the image is uniform"),
    (["model", "add", "x", "{two}"], "2 objects found where one is expected"),
    (["model", "add", "x", "{cut}"], "touches the image border"),
    (["model", "add", "x", "{pentagon}", "--threshold", "15"], "no object found"),
    (["model", "add", "x", "{pentagon}", "--threshold", "300"], "between 0 and 255"),
    (["model", "add", "x", "/nonexistent/part.png"], "no such file"),
    (["model", "add", "pentagon", "{pentagon}", "--library", "{library}"], "already in"),
    (["model", "add", "x", "{pentagon}", "--library", "{newer}"], "is newer than"),
    (["model", "add", "x", "{pentagon}", "--library", "{other}"], "holds a 'relation_set'"),
    (["model", "list", "--library", "{broken}"], "field 'n_models'"),
    (["model", "list", "--library", "/nonexistent"], "no such file"),
    (["recognise", "{scene}", "{text}", "--library", "{library}"], "not an image file"),
    (["recognise", "{scene}", "--library", "/nonexistent"], "no such file"),
    (["recognise", "{scene}", "--library", "{newer}"], "is newer than"),
])
def test_bad_input_is_one_line_and_exit_2(files, library, tmp_path, capsys, command, message):
    names = {**files, "library": str(library),
             "newer": _bad_library(tmp_path / "n", version=3),
             "other": _bad_library(tmp_path / "o", kind="relation_set", version=1),
             "broken": _bad_library(tmp_path / "b", payload={"n_models": 4, "models": []})}
    args = [a.format(**names) for a in command]
    if args[:2] == ["model", "add"] and "--library" not in args:
        args += ["--library", str(tmp_path / "fresh")]
    if args[0] == "recognise":
        args += ["--out", str(tmp_path / "out")]
    before = (library / "models.json").read_bytes()
    assert main(args) == 2
    captured = capsys.readouterr()
    assert message in captured.err
    assert len(captured.err.strip().splitlines()) == 1 and "Traceback" not in captured.err
    assert not (tmp_path / "fresh").exists() and not (tmp_path / "out").exists()
    assert (library / "models.json").read_bytes() == before  # nothing half-written


def test_the_installed_command_line(files, tmp_path):
    """The same as a user runs it: a subprocess, exit codes, the help text."""
    lib = tmp_path / "lib"

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "kiel_drake.cli", *args],
                              capture_output=True, text=True, timeout=300)

    # (the top-level help lists both commands: tests/test_cli.py)
    proc = cli("recognise", "--help")
    assert proc.returncode == 0 and "--library" in proc.stdout and "IMAGE" in proc.stdout
    proc = cli("model", "add", "pentagon", files["pentagon"], "--library", str(lib))
    assert proc.returncode == 0, proc.stderr
    proc = cli("recognise", files["text"], "--library", str(lib))
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1
    proc = cli("recognise", files["scene"], "--library", str(lib / "models.json"), "--out",
               str(tmp_path / "o"))
    assert proc.returncode == 0 and "accepted" in proc.stdout


def test_the_image_commands_start_without_drake(files, tmp_path):
    """``model`` and ``recognise`` parse without the behaviours' registry (which imports
    Drake): a user's recognition starts in about a second."""
    lib = tmp_path / "lib"
    code = ("import sys; from kiel_drake.cli import main; "
            f"a = main(['model', 'add', 'pentagon', {str(files['pentagon'])!r}, '--library', "
            f"{str(lib)!r}]); "
            f"b = main(['recognise', {str(files['scene'])!r}, '--library', {str(lib)!r}, "
            f"'--out', {str(tmp_path / 'o')!r}]); "
            "print(a, b, any(m.split('.')[0] == 'pydrake' for m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "0 0 False"
