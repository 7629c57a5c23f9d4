"""The one YAML loader of biped_gym's files: aliases of scalars only (no expansion bombs), no
duplicate keys, bounded nesting
and numbers, UTF-8 only; every error is a :class:`~biped_gym.errors.ConfigError` naming the
file (and the line)."""

from __future__ import annotations

import os
from typing import Any

import yaml

from biped_gym.errors import ConfigError

MAX_DEPTH = 32  #: deepest nesting of mappings and sequences accepted
MAX_INT_DIGITS = 20  #: longest integer literal accepted (beyond int64 is no config value)
MAX_BYTES = 1 << 20  #: largest file accepted [bytes]


class _Loader(yaml.SafeLoader):
    """SafeLoader refusing aliases of collections, duplicate keys, deep nesting, huge ints."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):  # only of a scalar: nothing to expand
            ev = self.peek_event()
            if not isinstance(self.anchors.get(ev.anchor), yaml.ScalarNode):
                raise yaml.constructor.ConstructorError(
                    None, None, "aliases (*name) of a mapping or list are not allowed",
                    ev.start_mark,
                )  # fmt: skip
        self._depth += 1
        if self._depth > MAX_DEPTH:
            raise yaml.constructor.ConstructorError(
                None, None, f"nesting deeper than {MAX_DEPTH} levels", self.peek_event().start_mark
            )
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            try:
                dup = key in seen
            except TypeError:  # an unhashable key: SafeLoader reports it below
                dup = False
            if dup:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r}", key_node.start_mark
                )
            if not isinstance(key, (list, dict)):
                seen.add(key)
        return super().construct_mapping(node, deep=deep)


def _construct_int(loader: _Loader, node: Any) -> int:
    digits = sum(c.isdigit() for c in str(node.value))
    if digits > MAX_INT_DIGITS:
        raise yaml.constructor.ConstructorError(
            None, None, f"an integer of {digits} digits (at most {MAX_INT_DIGITS})",
            node.start_mark,
        )  # fmt: skip
    return int(yaml.SafeLoader.construct_yaml_int(loader, node))


_Loader.add_constructor("tag:yaml.org,2002:int", _construct_int)


def load_yaml_text(text: str, source: str = "<string>") -> Any:
    """Parse YAML ``text`` (from ``source``, named in errors) with the rules above."""
    try:
        loader = _Loader(text)
        try:
            return loader.get_single_data()
        finally:
            loader.dispose()
    except yaml.YAMLError as exc:
        raise ConfigError(f"{source}: not valid YAML here: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{source}: nested too deeply") from None


def load_yaml(path: str | os.PathLike[str]) -> Any:
    """Parse the YAML file ``path`` (UTF-8, at most 1 MiB) with the rules above."""
    name = os.fspath(path)
    try:
        with open(name, "rb") as fh:
            raw = fh.read(MAX_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"{name}: cannot read: {exc.strerror or exc}") from None
    if len(raw) > MAX_BYTES:
        raise ConfigError(f"{name}: larger than {MAX_BYTES} bytes; not a config file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{name}: not UTF-8 text (byte {exc.start}); save it as UTF-8") from None
    return load_yaml_text(text, name)
