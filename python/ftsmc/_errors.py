"""The exceptions ftsmc raises (defined in the Rust binding, re-exported here)."""

from ftsmc._core import ParameterError, SimulationError

__all__ = ["ParameterError", "SimulationError"]


def parameter_error(name: str, value: object, allowed: str) -> ParameterError:
    """A :class:`ParameterError` for ``name`` with the same attributes the engine sets."""
    err = ParameterError(f"parameter `{name}` = {value!r} is out of range: allowed {allowed}")
    err.parameter = name  # type: ignore[attr-defined]
    err.value = value  # type: ignore[attr-defined]
    err.allowed = allowed  # type: ignore[attr-defined]
    return err
