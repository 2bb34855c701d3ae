"""The store's refusals: one-line errors naming the file, raised as pipeline.errors.SpecError (exit status 2)."""

from __future__ import annotations


def refusal(message: str) -> Exception:
    """A refusal to raise: `raise refusal(f"{path}: ...")`.

    It is a pipeline.errors.SpecError (a model.params.ConfigError), which the CLI maps to exit status 2 and
    callers and tests catch. That class subclasses the model's ConfigError, so it is imported here only when a
    refusal is made: importing the store loads nothing of model/.
    """
    from pipeline.errors import SpecError

    return SpecError(message)
