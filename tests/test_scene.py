"""Scene files for the simulator (backends/scene.py): every value checked, every mistake named."""

from __future__ import annotations

import os

import pytest

from mciscript.backends.scene import Box, SceneError, read_scene

GOOD = "[[boxes]]\nname = 'cube'\nsize = [40, 40, 40]\nposition = [500, 0, 20]\nyaw = 30\nmass = 0.5\ncolor = [0.1, 0.2, 0.3, 1]\nfixed = true\n"


def scene(tmp_path, text: str | bytes):
    path = tmp_path / "s.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return str(path)


def test_a_good_scene_is_read_with_every_value(tmp_path):
    assert read_scene(scene(tmp_path, GOOD)) == (
        Box("cube", (40.0, 40.0, 40.0), (500.0, 0.0, 20.0), 30.0, 0.5, (0.1, 0.2, 0.3, 1.0), True),)


BOX = "[[boxes]]\nsize = [40, 40, 40]\nposition = [500, 0, 20]\n"


@pytest.mark.parametrize("text, message", [
    ("[[boxs]]\nsize = [40, 40, 40]\n", "unknown key 'boxs' (did you mean 'boxes'?)"),
    (BOX + "colour = [1, 0, 0, 1]\n", "box 1: unknown key 'colour' (did you mean 'color'?)"),
    ("[boxes]\nsize = [40, 40, 40]\n", "'boxes' must be a list of [[boxes]] tables"),
    ("[[boxes]]\nposition = [500, 0, 20]\n", "box 1 needs size"),
    ("[[boxes]]\nsize = [nan, 40, 40]\nposition = [500, 0, 20]\n", "box 1: size must be a finite number (mm)"),
    ("[[boxes]]\nsize = [inf, 40, 40]\nposition = [500, 0, 20]\n", "box 1: size must be a finite number (mm)"),
    ("[[boxes]]\nsize = [4" + "0" * 400 + ", 40, 40]\nposition = [500, 0, 20]\n", "box 1: size must be a finite number (mm)"),
    ("[[boxes]]\nsize = ['40', 40, 40]\nposition = [500, 0, 20]\n", "box 1: size must be a number (mm), not '40'"),
    ("[[boxes]]\nsize = [40, 40]\nposition = [500, 0, 20]\n", "box 1: size must be a list of 3 numbers (mm)"),
    ("[[boxes]]\nsize = [0, 40, 40]\nposition = [500, 0, 20]\n", "box 1: every size must be above 0 mm"),
    ("[[boxes]]\nsize = [1e300, 40, 40]\nposition = [500, 0, 20]\n", "box 1: every size must be at most 100,000 mm"),
    ("[[boxes]]\nsize = [40, 40, 40]\nposition = [500, -1e6, 20]\n",
     "box 1: every coordinate of position must be within ±100,000 mm"),
    ("[[boxes]]\nsize = [40, 40, 40]\nposition = [nan, 0, 20]\n", "box 1: position must be a finite number (mm)"),
    (BOX + "fixed = 'false'\n", "box 1: fixed must be true or false, not 'false'"),
    (BOX + "mass = inf\n", "box 1: mass must be a finite number (kg)"),
    (BOX + "mass = 0\n", "box 1: mass must be above 0 kg"),
    (BOX + "color = '1234'\n", "box 1: color must be a list of 4 numbers"),
    (BOX + "color = [2, 0, 0, 1]\n", "box 1: each number of color (RGBA) must be 0..1"),
    (BOX + "yaw = 1979-05-27T07:32:00Z\n", "box 1: yaw must be a number (degrees), not 1979-05-27"),
    (BOX + "yaw = true\n", "box 1: yaw must be a number (degrees), not True"),
    (BOX + "name = {a = 1}\n", "box 1: name must be a string"),
    ("[[boxes]\n", "not a valid TOML file"),
    (b"\xff\xfe[[boxes]]\n", "not UTF-8 text (byte 0xff)"),
    (BOX + "mass = 1" + "1" * 5000 + "\n", "it has an integer of more than 4300 digits"),
    ("x = " + "[" * 3000 + "]" * 3000 + "\n", "nested too deeply"),
])
def test_a_bad_scene_is_refused_naming_the_box_and_the_key(tmp_path, text, message):
    path = scene(tmp_path, text)
    with pytest.raises(SceneError) as info:
        read_scene(path)
    assert message in str(info.value) and path in str(info.value)


def test_a_fifo_is_not_waited_for(tmp_path):
    path = str(tmp_path / "fifo.toml")
    os.mkfifo(path)
    with pytest.raises(SceneError, match="is not a regular file"):
        read_scene(path)


def test_mci_run_with_a_bad_scene_exits_2_before_anything_moves(tmp_path):
    import io

    from mciscript.cli import main

    program = tmp_path / "p.mci"
    program.write_text('print "started"\n')
    (tmp_path / "p.scene.toml").write_text("[[boxs]]\nsize = [40, 40, 40]\n")  # beside the program
    out, err = io.StringIO(), io.StringIO()
    assert main(["run", str(program)], out, err) == 2
    assert out.getvalue() == "" and "p.scene.toml: unknown key 'boxs' (did you mean 'boxes'?)" in err.getvalue()
