"""How a component of the stack gives up on a link."""


class LinkTimeoutError(RuntimeError):
    """A peer did not send what lockstep waits for in time (the component exits with status 3)."""
