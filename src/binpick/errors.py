"""The exceptions binpick raises for bad input.

Expected outcomes (a physics blow-up, "no grasp found") are never exceptions:
they are status values in result dataclasses.
"""


class BinPickError(Exception):
    """Base class: every error binpick raises on purpose derives from it."""


class ScenarioError(BinPickError, ValueError):
    """A scenario, CLI argument or public-function argument is invalid."""


class ModelError(BinPickError):
    """A model (drake_models package, mesh, SDF) cannot be found or parsed."""


class OutputError(BinPickError):
    """An output path cannot be written."""
