"""Flight modes: one file per mode, each a ``base.Mode`` subclass (see base.py).

``REGISTRY`` maps the ArduCopter mode number to the mode class and is built from the files
of this package: every module except ``base`` is imported and its ``Mode`` subclasses with a
number are registered. ``IMPLEMENTED`` is the tuple of numbers the emulator can fly (a subset
of ``mavlink_defs.modes.MODES``). Adding a mode is adding one file.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil

from quad_sitl.fc.modes.base import Mode


def _discover() -> dict[int, type[Mode]]:
    found: dict[int, type[Mode]] = {}
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name == "base":
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        for _, cls in inspect.getmembers(module, inspect.isclass):
            if issubclass(cls, Mode) and cls is not Mode and cls.__module__ == module.__name__ \
                    and cls.number >= 0:
                if cls.number in found and found[cls.number] is not cls:
                    raise ValueError(f"mode number {cls.number} defined twice: "
                                     f"{found[cls.number].__name__}, {cls.__name__}")
                found[cls.number] = cls
    return dict(sorted(found.items()))


REGISTRY: dict[int, type[Mode]] = _discover()
IMPLEMENTED: tuple[int, ...] = tuple(REGISTRY)

__all__ = ["Mode", "REGISTRY", "IMPLEMENTED"]
