"""The store's refusals: one-line errors naming the file, raised as the sweep's SpecError (exit status 2)."""

from __future__ import annotations


def refusal(message: str) -> Exception:
    """A refusal to raise: `raise refusal(f"{path}: ...")`.

    It is a pipeline.sweep.spec.SpecError (a model.params.ConfigError), which the CLI maps to exit status 2 and
    callers and tests catch. That class lives above the store and subclasses the model's ConfigError, so it is
    imported here only when a refusal is made: importing the store loads nothing of model/ or the sweep.
    """
    from pipeline.sweep.spec import SpecError

    return SpecError(message)
