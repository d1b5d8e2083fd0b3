"""The backends (what moves the arm) and the shipped robot profiles (robots/*.toml).

`open_backend(name, profile, **options)` makes the backend a user names with
`--backend`; each one implements backends/base.py's Backend.
"""

from __future__ import annotations

from mciscript.backends.base import Backend, BackendError

NAMES = ("kinematic", "sim", "serial")
# A real arm's time is the wall clock's: it always runs under the control loop.
REAL_ARMS = frozenset({"serial"})


def open_backend(name: str, profile, **options) -> Backend:
    """The backend called name, started for the profile; BackendError when it cannot start."""
    if name == "kinematic":
        from mciscript.backends.kinematic import KinematicBackend

        return KinematicBackend(profile)
    if name == "sim":
        from mciscript.backends.sim import SimBackend, read_scene

        scene = options.get("scene") or ()
        if isinstance(scene, str):  # a path; a caller that read it already passes the boxes
            scene = read_scene(scene)
        return SimBackend(profile, gui=bool(options.get("gui")), scene=tuple(scene))
    if name == "serial":
        from mciscript.backends.serial import SerialBackend

        return SerialBackend(profile, options.get("port"))
    raise BackendError(f"unknown backend '{name}' (the backends are {', '.join(NAMES)})")


__all__ = ["Backend", "BackendError", "NAMES", "REAL_ARMS", "open_backend"]
