"""Exceptions shared by every method of the suite.

Library code raises these; only the CLI turns them into messages and exit codes.
"""


class SloshError(Exception):
    """Base class for every error the suite reports to a user."""


class CaseError(SloshError, ValueError):
    """A case file (or an override) is invalid.

    The message always names the key, the offending value and what is allowed.
    """

    def __init__(self, key: str, value, allowed: str):
        self.key, self.value, self.allowed = key, value, allowed
        super().__init__(f"{key} = {value!r}: {allowed}")


class NumericalFailure(SloshError, RuntimeError):
    """A run diverged (NaN, particles leaving the tank, a solver not converging).

    ``time`` and ``step`` say when; the message says where and what. What was
    written before the failure is kept on disk.
    """

    def __init__(self, message: str, time: float = float("nan"), step: int = -1):
        self.time, self.step = time, step
        super().__init__(f"step {step}, t = {time:.6g} s: {message}")


class MissingDependency(SloshError, RuntimeError):
    """An external program or optional package a method needs is not installed."""
