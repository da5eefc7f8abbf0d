"""LDP Push: bake how characters react to unexpected pushes (Blender extension).

Registration is explicit and reversible: properties, preferences, operators, panel, and the
viewport overlay, unregistered in reverse order.
"""

from __future__ import annotations

from . import operators, overlay, panel, properties, runtime

_MODULES = (properties, runtime, operators, panel, overlay)


def register() -> None:
    for module in _MODULES:
        module.register()


def unregister() -> None:
    for module in reversed(_MODULES):
        module.unregister()
