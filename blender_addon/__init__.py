"""LDP Push: bake how characters react to unexpected pushes (Blender extension).

Registration is explicit and reversible: properties, preferences, operators, panel, the
viewport overlay and the command line ``blender -b --command ldp_bake …`` (``command.py``),
unregistered in reverse order.
"""

from __future__ import annotations

from . import command, operators, overlay, panel, properties, runtime

_MODULES = (properties, runtime, operators, panel, overlay, command)


def register() -> None:
    for module in _MODULES:
        module.register()


def unregister() -> None:
    for module in reversed(_MODULES):
        module.unregister()
