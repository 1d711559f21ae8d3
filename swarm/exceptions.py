"""Errors raised at swarm's edges: each message says what was wrong and what to do."""


class SwarmError(Exception):
    """Base of swarm's own errors."""


class ScenarioError(SwarmError, ValueError):
    """A scenario file, name or option is invalid."""


class ConditionError(SwarmError, ValueError):
    """A configuration breaks a theorem's condition (and the user did not allow it)."""
