"""The files `mci run` and `mci repl` are asked to write, checked before anything runs.

A record, plot, snapshot or movie that cannot be written is found out after a
program has moved the arm for minutes, unless it is checked first: each
output must have a file name the writer understands, a folder that exists,
and must not be a folder, the program or a file it includes, the robot
profile, the scene, or another output of the same run (which would overwrite it),
nor lie among mciscript's own files.
"""

from __future__ import annotations

import os

# The extensions each writer takes (matplotlib's savefig and imsave choose the format by it).
EXTENSIONS = {
    "record": None,  # any name: the file is CSV
    "plot": (".png", ".pdf", ".svg"),
    "snapshot": (".png",),
    "movie": (".gif",),
}


class OutputPathError(Exception):
    """An output option that cannot be honoured; the message says which and why."""


def check_output_paths(options, inputs: list[str]) -> None:
    """Raise OutputPathError for the first output option of `options` that cannot be written.
    `inputs` are the files the run reads (program, profile, scene, model, includes): no output may
    replace one, nor lie among mciscript's own files."""
    seen: dict[str, str] = {os.path.realpath(p): f"the {what}" for what, p in _named_inputs(inputs)}
    for flag, extensions in EXTENSIONS.items():
        path = getattr(options, flag, None)
        if path is None:
            continue
        key = os.path.realpath(path)
        for folder in _own_folders():  # (before _check_one's probe would write there)
            if path and key.startswith(folder + os.sep) and key not in seen:
                raise OutputPathError(f"mci: --{flag} {path} is inside mciscript's own folder {folder}: write it elsewhere")
        _check_one(flag, path, extensions)
        if key in seen:
            raise OutputPathError(f"mci: --{flag} {path} would overwrite {seen[key]}")
        seen[key] = f"the file of --{flag}"


def _own_folders() -> list[str]:
    """The installed package's folders (its code and the shipped profiles): never an output's."""
    import mciscript
    import mciscript.backends

    return [os.path.realpath(os.path.dirname(module.__file__)) for module in (mciscript, mciscript.backends)]


def _named_inputs(inputs: list[str]):
    """(what, path) of the inputs: the program, the robot profile, the scene and the robot's model,
    then included files."""
    names = ("program", "robot profile", "scene", "robot's model (its URDF)")
    named = [(names[i] if i < len(names) else "included file " + os.path.basename(path), path)
             for i, path in enumerate(inputs)]
    return [(name, path) for name, path in named if path]


def _check_one(flag: str, path: str, extensions: tuple[str, ...] | None) -> None:
    if not path:
        raise OutputPathError(f"mci: --{flag} needs a file name")
    if extensions and os.path.splitext(path)[1].lower() not in extensions:
        raise OutputPathError(f"mci: --{flag} writes {_either(extensions)} files; '{path}' has another ending")
    if os.path.isdir(path):
        raise OutputPathError(f"mci: cannot write '{path}': it is a folder")
    folder = os.path.dirname(path) or "."
    if not os.path.isdir(folder):
        raise OutputPathError(f"mci: cannot write '{path}': the folder '{folder}' does not exist")
    _try_writing(path)


def _either(extensions: tuple[str, ...]) -> str:
    return extensions[0] if len(extensions) == 1 else ", ".join(extensions[:-1]) + " or " + extensions[-1]


def _try_writing(path: str) -> None:
    """Open the file for appending (and remove it again if this made it): the one test that also
    catches read-only file systems, /proc, and permissions that os.access misjudges for root.
    A FIFO, a device or a symbolic link to nothing is left alone: opening a FIFO to test it would
    end its reader, and a probe through a dangling link would create its target."""
    existed = os.path.lexists(path)
    if existed and not os.path.isfile(path):  # isfile follows links: False for a dangling one
        return
    try:
        with open(path, "ab"):
            pass
    except OSError as e:
        raise OutputPathError(f"mci: cannot write '{path}': {e.strerror or e}") from None
    if not existed:
        try:
            os.remove(path)
        except OSError:
            pass
