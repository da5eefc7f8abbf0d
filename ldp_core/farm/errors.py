"""The farm's domain exception (a subclass of ``ldp_core.errors.LDPError``)."""

from ..errors import LDPError


class FarmError(LDPError):
    """A farm manager cannot be reached, refuses a job, or a bake task of the job failed."""
