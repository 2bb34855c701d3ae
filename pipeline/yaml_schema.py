"""The base of every YAML file's schema (sweep specs, the reproduce plan, the calibration study), and loading one
into its pydantic model with every problem as one line naming the file and the key."""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, ValidationError

from model.yamlfile import YamlFileError, read_yaml
from pipeline.errors import SpecError


class Strict(BaseModel):
    """Unknown keys refused, no coercion between types (a quoted number is not a number), values frozen."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


def load_validated(path: Path | str, model: type[BaseModel], what: str, expected: str):
    """A YAML file (strict loader) validated by a pydantic model; every problem raises SpecError naming the
    file and the offending key."""
    path = Path(path)
    try:
        raw = read_yaml(path, what)
    except YamlFileError as exc:
        raise SpecError(str(exc)) from None
    if not isinstance(raw, dict):
        raise SpecError(f"{path}: expected {expected}")
    try:
        return model.model_validate(raw)
    except ValidationError as exc:
        # In a union (a list or a range) pydantic reports every branch; the branch that matched the input's
        # type fails on a value, which is the message worth showing.
        err = min(exc.errors(), key=lambda e: (e["type"].endswith("_type"), -len(e["loc"])))
        where = ".".join(str(x) for x in err["loc"] if not _is_type_tag(x)) or "spec"
        message = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            message = "unknown key"
        raise SpecError(f"{path}: {where}: {message}") from None


def _is_type_tag(loc) -> bool:
    # pydantic puts the union member tried ('list[...]', 'Range', 'float') into the error location.
    return isinstance(loc, str) and ("[" in loc or loc in _TYPE_TAGS)


_TYPE_TAGS = {"Range", "Distribution", "StopWhenStable", "float", "int", "str", "bool", "list", "dict",
              "constrained-float"}
