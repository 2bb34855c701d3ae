"""Reading the project's YAML files: data only (no tags evaluated), duplicated keys refused, one-line errors."""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any

import yaml

# The largest YAML file read (the vehicle file is ~20 kB, the largest spec ~3 kB): a larger one, or a device
# or pipe that never ends, is refused instead of read until memory runs out.
MAX_YAML_BYTES = 4 << 20


class YamlFileError(ValueError):
    """A file that cannot be read as YAML data; the message names the file (and the line where there is one)."""


# libyaml's parser where PyYAML was built with it (the same safe constructor, five to ten times faster: the vehicle
# file is parsed by every sweep plan and every worker); the pure-Python one otherwise.
_SAFE_BASE = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class StrictLoader(_SAFE_BASE):
    """PyYAML's SafeLoader (standard tags only, nothing constructed from a tag's name) that refuses a key given
    twice in one mapping: PyYAML keeps the last value silently, so a duplicated parameter or axis would be a
    setting nobody sees."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen = set()
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":  # '<<' merges are meant to be overridden
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    duplicate = key in seen
                    seen.add(key)
                except TypeError:  # an unhashable key: SafeLoader's own check reports it
                    continue
                if duplicate:
                    raise yaml.constructor.ConstructorError(
                        "while constructing a mapping", node.start_mark, f"duplicated key {key!r}",
                        key_node.start_mark)
        return super().construct_mapping(node, deep)


def read_yaml(path: Path | str, what: str = "YAML file") -> Any:
    """The data in a YAML file; YamlFileError (one line, naming the file) if it is missing, a directory,
    unreadable, not UTF-8 text, or not valid YAML (with the problem and its line)."""
    path = Path(path)
    try:
        data = _read_regular(path, what)
    except FileNotFoundError:
        raise YamlFileError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise YamlFileError(f"{path}: is a directory, expected a {what}") from None
    except OSError as exc:
        raise YamlFileError(f"{path}: cannot be read ({exc.strerror})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise YamlFileError(f"{path}: not a text file (byte {exc.start} is not UTF-8), expected a {what}") from None
    try:
        return yaml.load(text, Loader=StrictLoader)  # a SafeLoader: data only
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise YamlFileError(f"{path}: not valid YAML: {exc.problem or exc.context}{where}") from None
    except yaml.YAMLError as exc:  # e.g. a control character: the reader's error has no problem mark
        raise YamlFileError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None


def _read_regular(path: Path, what: str) -> bytes:
    """The bytes of a regular file of at most MAX_YAML_BYTES (opened without blocking: a FIFO would wait for a
    writer forever)."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    try:
        mode = os.fstat(fd).st_mode
        if stat.S_ISDIR(mode):
            raise IsADirectoryError(path)
        if not stat.S_ISREG(mode):
            raise YamlFileError(f"{path}: not a regular file (a device, pipe or socket), expected a {what}")
        with os.fdopen(fd, "rb", closefd=False) as f:
            data = f.read(MAX_YAML_BYTES + 1)
    finally:
        os.close(fd)
    if len(data) > MAX_YAML_BYTES:
        raise YamlFileError(f"{path}: larger than {MAX_YAML_BYTES >> 20} MiB, expected a {what}")
    return data
