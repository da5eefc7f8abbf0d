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
