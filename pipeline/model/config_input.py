"""Configuration input: the one-line error every bad input becomes, and a YAML reader that a
hostile file cannot make hang, exhaust memory or silently take the wrong value.

:class:`ConfigError` names the file (or flag), the key and the rule on one line of bounded
length. :func:`read_yaml_mapping` reads a regular file of bounded size with the safe loader,
refuses duplicate keys (with both line numbers) and bounds the values a document expands to
through its aliases and its depth before anything is built from it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml


#: Longest key, rule and source a message shows: a message is one line a person can read,
#: whatever the input was (an echoed value is cut, never expanded).
MAX_KEY_CHARS, MAX_RULE_CHARS, MAX_SOURCE_CHARS = 120, 240, 120


def one_line(text: str, limit: int) -> str:
    """``text`` on one line, cut to ``limit`` characters with an ellipsis."""
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def short_repr(value: Any, limit: int = 40) -> str:
    """``repr(value)`` cut to ``limit`` characters, for echoing an input in a message."""
    try:
        text = repr(value) if not isinstance(value, (list, dict, tuple)) or len(value) < 50 else \
            f"<{type(value).__name__} of {len(value)} items>"
    except Exception:  # a value whose repr fails is named by its type
        text = f"<{type(value).__name__}>"
    return one_line(text, limit)


class ConfigError(ValueError):
    """A configuration that cannot be simulated; the message names the file, the key and the rule,
    on one line of bounded length."""

    def __init__(self, key: str, rule: str, source: str | None = None):
        self.key = one_line(key, MAX_KEY_CHARS)
        self.rule = one_line(rule, MAX_RULE_CHARS)
        self.source = one_line(source, MAX_SOURCE_CHARS) if source else source
        where = f"{self.source}: " if self.source else ""
        super().__init__(f"{where}{self.key}: {self.rule}")


#: Largest configuration file read, bytes: a BHA or study file is a few kilobytes; anything
#: near a mebibyte is a mistake (or an attack), and refusing it keeps memory and time bounded.
MAX_CONFIG_BYTES = 1 << 20

#: Most values a YAML document may hold once its aliases are expanded, and the deepest nesting of
#: lists and mappings: a study has a few hundred values nested a few levels; an alias bomb
#: (a 1.5 kB file that expands to 10^10 values) is refused before anything is built from it.
MAX_YAML_VALUES = 100_000
MAX_YAML_DEPTH = 32


class _YamlRefused(Exception):
    """Raised while reading YAML: the key (or ``<file>``) and the rule."""

    def __init__(self, key: str, rule: str):
        super().__init__(rule)
        self.key, self.rule = key, rule


class _BoundedLoader(yaml.SafeLoader):
    """The safe loader, refusing duplicate keys (PyYAML silently keeps the last one)."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:  # an unhashable key: the constructor reports it
                    continue
                line = key_node.start_mark.line + 1
                if first is not None:
                    raise _YamlRefused(one_line(str(key), MAX_KEY_CHARS),
                                       f"duplicate key at lines {first} and {line} (YAML would silently keep "
                                       "the second)")
                seen[key] = line
        return super().construct_mapping(node, deep=deep)


def _yaml_weight(node, memo: dict[int, int], open_nodes: set[int], depth: int) -> int:
    """The number of values ``node`` expands to (aliases counted every time they are used),
    refusing deep, recursive or huge documents without expanding anything."""
    if depth > MAX_YAML_DEPTH:
        raise _YamlRefused("<file>", f"nests deeper than {MAX_YAML_DEPTH} levels of lists and mappings")
    ident = id(node)
    if ident in memo:
        return memo[ident]
    if ident in open_nodes:
        raise _YamlRefused("<file>", "holds a recursive YAML alias (a value that contains itself)")
    open_nodes.add(ident)
    if isinstance(node, yaml.SequenceNode):
        weight = 1 + sum(_yaml_weight(child, memo, open_nodes, depth + 1) for child in node.value)
    elif isinstance(node, yaml.MappingNode):
        weight = 1 + sum(_yaml_weight(k, memo, open_nodes, depth + 1) + _yaml_weight(v, memo, open_nodes, depth + 1)
                         for k, v in node.value)
    else:
        weight = 1
    open_nodes.discard(ident)
    if weight > MAX_YAML_VALUES:
        raise _YamlRefused("<file>", f"expands to more than {MAX_YAML_VALUES} values (YAML aliases repeat "
                           "their anchor's values): a configuration holds a few hundred")
    memo[ident] = weight
    return weight


def read_yaml_mapping(path: Path | str) -> dict:
    """Read a configuration file: a regular file of at most :data:`MAX_CONFIG_BYTES`, UTF-8, YAML
    read with the safe loader, no duplicate key, at most :data:`MAX_YAML_VALUES` values after
    alias expansion and :data:`MAX_YAML_DEPTH` levels; it must hold a mapping (or be empty)."""
    if "\0" in str(path):
        raise ConfigError("<file>", "the path holds a null byte", short_repr(str(path), 80))
    path = Path(path)
    source = str(path)
    if not path.exists():
        raise ConfigError("<file>", "does not exist", source)
    if not path.is_file():
        raise ConfigError("<file>", "is not a regular file", source)
    try:
        with open(path, "rb") as handle:
            raw = handle.read(MAX_CONFIG_BYTES + 1)
    except OSError as exc:
        raise ConfigError("<file>", f"cannot be read ({exc.strerror})", source) from None
    if len(raw) > MAX_CONFIG_BYTES:
        raise ConfigError("<file>", f"is larger than {MAX_CONFIG_BYTES >> 20} MiB: a configuration is a few kB", source)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError("<file>", "is not UTF-8 text", source) from None
    loader = None
    try:
        loader = _BoundedLoader(text)
        node = loader.get_single_node()
        if node is not None:
            _yaml_weight(node, {}, set(), 0)
        tree = loader.construct_document(node) if node is not None else None
    except _YamlRefused as exc:
        raise ConfigError(exc.key, exc.rule, source) from None
    except RecursionError:
        raise ConfigError("<file>", f"nests deeper than {MAX_YAML_DEPTH} levels of lists and mappings", source) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        if isinstance(exc, yaml.reader.ReaderError):
            where = f" (character #x{exc.character:04x} at position {exc.position})"
        raise ConfigError("<file>", f"is not valid YAML{where}", source) from None
    finally:
        if loader is not None:
            loader.dispose()
    if tree is None:
        return {}
    if not isinstance(tree, dict):
        raise ConfigError("<file>", "must hold a mapping of sections", source)
    return tree


