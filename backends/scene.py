"""Scenes for the simulator: boxes on the floor, read from TOML and checked strictly.

A scene file holds `[[boxes]]` tables; a robot profile may hold the same as
`[[scene.boxes]]`. Every value is checked the way profile values are: the
right type (a number is not a string, `fixed` is true or false), finite,
in range, and an unknown key is refused with the closest known one, so that
a misspelt `[[boxs]]` is not a scene without boxes.
"""

from __future__ import annotations

import difflib
import os
import stat
import tomllib
from dataclasses import dataclass

from mciscript.backends.base import BackendError
from mciscript.mcitypes import is_finite_number

_DEFAULT_BOX_MASS = 0.1  # kg
_DEFAULT_COLOR = (0.9, 0.5, 0.1, 1.0)
# A box's sizes and its centre's coordinates (mm): a workcell, not a world.
MAX_EXTENT_MM = 100_000.0
_BOX_KEYS = ("name", "size", "position", "yaw", "mass", "color", "fixed")


class SceneError(BackendError):
    """A scene file or a profile's scene that cannot be used; the message names the file, box and key."""


@dataclass(frozen=True)
class Box:
    """A box on the floor: size and position of its centre in mm (arm base frame), yaw in degrees."""

    name: str
    size: tuple[float, float, float]
    position: tuple[float, float, float]
    yaw: float = 0.0
    mass: float = _DEFAULT_BOX_MASS
    color: tuple[float, float, float, float] = _DEFAULT_COLOR
    fixed: bool = False  # an obstacle: it does not move, and even the fingers must not touch it


def scene_boxes(profile, path: str | None = None) -> tuple[Box, ...]:
    """The boxes of a run: the profile's [[scene.boxes]], then those of the scene file (if any)."""
    return (*parse_boxes(list(profile.scene_boxes), profile.source), *(read_scene(path) if path else ()))


def read_scene(path: str) -> tuple[Box, ...]:
    """The boxes of a scene file (TOML with [[boxes]] tables); SceneError for a bad file."""
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):  # a FIFO would wait for a writer for ever
            raise SceneError(f"the scene {path} is not a regular file")
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except OSError as e:
        raise SceneError(f"cannot read the scene file {path}: {e.strerror or e}") from None
    except UnicodeDecodeError as e:
        raise SceneError(f"{path}: not UTF-8 text (byte 0x{e.object[e.start]:02x})") from None
    except tomllib.TOMLDecodeError as e:
        raise SceneError(f"{path}: not a valid TOML file: {e}") from None
    except ValueError:  # Python reads no decimal integer of more than 4300 digits
        raise SceneError(f"{path}: cannot be read: it has an integer of more than 4300 digits") from None
    except RecursionError:
        raise SceneError(f"{path}: cannot be read: its arrays or tables are nested too deeply") from None
    _refuse_unknown(data, ("boxes",), path)
    return parse_boxes(data.get("boxes", []), path)


def parse_boxes(entries, where: str) -> tuple[Box, ...]:
    if not isinstance(entries, list):
        raise SceneError(f"{where}: 'boxes' must be a list of [[boxes]] tables")
    return tuple(_box(entry, f"{where}: box {n}") for n, entry in enumerate(entries, start=1))


def _box(entry, where: str) -> Box:
    if not isinstance(entry, dict):
        raise SceneError(f"{where} must be a table")
    _refuse_unknown(entry, _BOX_KEYS, where)
    for key in ("size", "position"):
        if key not in entry:
            raise SceneError(f"{where} needs {key} (3 numbers, mm)")
    name = entry.get("name", where.rsplit(": ", 1)[-1])
    if not isinstance(name, str):
        raise SceneError(f"{where}: name must be a string")
    fixed = entry.get("fixed", False)
    if not isinstance(fixed, bool):
        raise SceneError(f"{where}: fixed must be true or false, not {fixed!r}")
    size = _numbers(entry["size"], 3, "size", where, "mm")
    if min(size) <= 0:
        raise SceneError(f"{where}: every size must be above 0 mm")
    if max(size) > MAX_EXTENT_MM:  # (beyond, the physics and the collision geometry lose their precision)
        raise SceneError(f"{where}: every size must be at most {MAX_EXTENT_MM:,.0f} mm")
    position = _numbers(entry["position"], 3, "position", where, "mm")
    if max(map(abs, position)) > MAX_EXTENT_MM:
        raise SceneError(f"{where}: every coordinate of position must be within ±{MAX_EXTENT_MM:,.0f} mm")
    mass = _number(entry.get("mass", _DEFAULT_BOX_MASS), "mass", where, "kg")
    if mass <= 0:
        raise SceneError(f"{where}: mass must be above 0 kg")
    color = _numbers(entry.get("color", _DEFAULT_COLOR), 4, "color", where, "RGBA, each 0..1")
    if not all(0.0 <= c <= 1.0 for c in color):
        raise SceneError(f"{where}: each number of color (RGBA) must be 0..1")
    return Box(name=name, size=size, position=position,
               yaw=_number(entry.get("yaw", 0.0), "yaw", where, "degrees"), mass=mass, color=color, fixed=fixed)


def _number(value, key: str, where: str, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        shown = repr(value) if isinstance(value, str) else str(value)
        raise SceneError(f"{where}: {key} must be a number ({unit}), not {shown}"[:300])
    if not is_finite_number(value):  # nan, inf, or a TOML integer of hundreds of digits
        raise SceneError(f"{where}: {key} must be a finite number ({unit})")
    return float(value)


def _numbers(value, count: int, key: str, where: str, unit: str) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != count:
        raise SceneError(f"{where}: {key} must be a list of {count} numbers ({unit})")
    return tuple(_number(v, key, where, unit) for v in value)


def _refuse_unknown(table: dict, known: tuple[str, ...], where: str) -> None:
    for key in table:
        if key not in known:
            close = difflib.get_close_matches(key, known, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else f" (known: {', '.join(known)})"
            raise SceneError(f"{where}: unknown key '{key}'{hint}")
