"""Strict YAML for scenario files: a loader that refuses duplicate keys and reads YAML 1.2
exponent floats, its errors as :class:`bcbs_ros.core.errors.ScenarioError` with line and
column, and the dumper that writes number lists in flow style. PyYAML (and numpy, through
:mod:`bcbs_ros.core.numbers`)."""
from __future__ import annotations

import re

import yaml

from .errors import ScenarioError
from .numbers import is_number


class _Loader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys and reads YAML 1.2 exponent floats."""


def _construct_mapping(loader, node, deep=False):
    seen = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            hash(key)
        except TypeError:
            raise yaml.constructor.ConstructorError(
                "while constructing a mapping", node.start_mark,
                f"found an unhashable key {key!r}", key_node.start_mark) from None
        if key in seen:
            raise yaml.constructor.ConstructorError(
                "while constructing a mapping", node.start_mark,
                f"found duplicate key {key!r} (first at line {seen[key] + 1})",
                key_node.start_mark)
        seen[key] = key_node.start_mark.line
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _construct_int(loader, node):
    # Python refuses int() of a string past its digit limit (4300); say where it was.
    try:
        return yaml.SafeLoader.construct_yaml_int(loader, node)
    except ValueError as exc:
        raise yaml.constructor.ConstructorError(
            None, None, f"integer out of range ({exc})", node.start_mark) from None


_Loader.add_constructor("tag:yaml.org,2002:int", _construct_int)
# PyYAML's float pattern needs a dot and a signed exponent (1.0e+3); YAML 1.2 and every
# person also write 1e3 and 1.5e3. Only exponent forms are added: plain ints stay ints.
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def parse_yaml(text: str, where: str):
    """The YAML document ``text`` with :class:`_Loader`; ScenarioError naming ``where``,
    the line and the column for anything it cannot read."""
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - _Loader is a SafeLoader
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        problem = exc.problem or exc.context or "invalid YAML"
        if mark is None:
            raise ScenarioError(where, None, f"YAML error: {problem}") from None
        lines = text.splitlines()
        line_text = lines[mark.line] if mark.line < len(lines) else ""
        raise ScenarioError(where, line_text.strip(),
                            f"YAML syntax error at line {mark.line + 1}, column {mark.column + 1}: "
                            f"{problem}") from None
    except yaml.YAMLError as exc:
        raise ScenarioError(where, None, f"YAML error: {exc}") from None
    except RecursionError:
        raise ScenarioError(where, None, "YAML nested too deeply to read") from None
    except ValueError as exc:
        # PyYAML's int() of a scalar past Python's int-string digit limit.
        raise ScenarioError(where, None, f"YAML value out of range: {exc}") from None


class ScenarioDumper(yaml.SafeDumper):
    """Block style for mappings, flow style for short number lists ([x, y, z])."""


def _represent_list(dumper, data):
    flow = all(is_number(x) for x in data)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


ScenarioDumper.add_representer(list, _represent_list)
