"""Domain exceptions of the LDP core.

Every error a user can cause (bad file, bad scene, bad model) is one of these,
with a message that says what was expected and what was found. Host layers
(CLI, Blender operators) catch ``LDPError`` and report it; anything else is a bug
and keeps its traceback.
"""


class LDPError(Exception):
    """Base class of every user-facing error of the project."""


class SkeletonMismatchError(LDPError):
    """A skeleton or BVH hierarchy is not the 22-joint FZJ skeleton."""


class SceneError(LDPError):
    """Scene input is invalid: NaN poses, non-positive masses, bad push timing, ..."""


class DataError(LDPError):
    """The FZJ Push data folder is missing or does not have the expected layout."""


class ModelError(LDPError):
    """A model file is missing, corrupt, tampered with or does not match its sidecar."""


class SimulationError(LDPError):
    """The physics left the finite numbers (a scene beyond what it can integrate)."""


def one_line_errors(prog: str):
    """Decorator of a command's ``main``: an ``LDPError`` it raises becomes one line
    ``<prog>: error: <message>`` on stderr and the return value 2 (as ``ldp`` reports it);
    anything else keeps its traceback."""
    import functools
    import sys

    def decorate(main):
        @functools.wraps(main)
        def run(*args, **kwargs):
            try:
                return main(*args, **kwargs)
            except LDPError as exc:
                print(f"{prog}: error: {exc}", file=sys.stderr)
                return 2

        return run

    return decorate
