"""Bring-up's error."""


class BringupError(RuntimeError):
    """The graph could not be run: a node died, did not start or stalled; the text says which."""
