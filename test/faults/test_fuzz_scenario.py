"""Hostile scenario files against the YAML loader (issue 5, item 5): only ScenarioError.

``test/test_scenario.py`` already fuzzes the loader with edits of case 1 as a *mapping*
(JSON-like values, integers within 1e6) and with random text (which is almost never a
mapping). What it lacks, added here:

- YAML *text* hostility on the case-1 file: tags (``!!binary``, ``!!set``,
  ``!!python/...``, timestamps), YAML 1.1 scalars (``yes``, ``0x1F``, ``1:30``), anchors,
  aliases, self-referencing nodes, merge keys, directives, several documents, tabs,
  broken indentation, truncation, BOM, NUL, CRLF;
- mappings holding what PyYAML can construct beyond JSON (dates, bytes, sets, huge ints
  within the float range, keys of any type) and numpy scalars, plus key insertion and
  renaming;
- each hole found, now a regression test: integers beyond the float range, integers beyond
  Python's int-string limit, deep nesting, and alias expansion in error messages.
"""
import collections
import copy
import datetime
import math
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from bcbs_ros.core.errors import ScenarioError
from bcbs_ros.core.problem import Problem
from bcbs_ros.core.scenario import _packaged_dir, load_scenario, scenario_from_dict, scenario_to_dict

EXAMPLES = 600
FUZZ = settings(max_examples=EXAMPLES, derandomize=True, database=None, deadline=None,
                phases=[Phase.generate], suppress_health_check=list(HealthCheck))
CASE1_TEXT = (_packaged_dir() / "case1.yaml").read_text(encoding="utf-8")

#: YAML scalars and flow nodes that mean something surprising, or nothing.
HOSTILE_SCALARS = (
    ".nan", ".NaN", ".inf", "-.inf", "~", "null", "", "yes", "no", "on", "off", "true", "0x1F", "0o17", "0b101",
    "017", "1_000", "1e400", "-1e400", "1e3", "1.5e-3", "1:30", "190:20:30", "2001-12-14",
    "2001-12-14t21:59:43.10-05:00", "!!binary aGVsbG8=", "!!str 25", "!!int '3'", "!!float 'nan'", "!!null ''",
    "!!bool yes", "!!set {a, b}", "!!omap [a: 1]", "!!pairs [a: 1]", "!!python/object/apply:os.system ['true']",
    "!!python/name:os.system", "!custom 1", "*undefined", "&x 1", "[1, 2]", "[]", "{}", "{a: 1}", "'25'", '"25"',
    '"\\x00"', '"\\ud800"', "=", "<<", "?", "-", "|", ">", "@", "`", "%", "1" + "0" * 300, "-" + "9" * 308,
    "1.0" + "0" * 1000, "9" * 200 + ".5", "0." + "0" * 400 + "1", "25 # comment", "25 25", "&a [*a]",
    "{a: &b [*b]}", "[[[[[[[[1]]]]]]]]", "1e-400", "+25", "-0.0", "0e0", "25.", ".5")
#: Whole lines to insert.
HOSTILE_LINES = (
    "---", "...", "%YAML 1.2", "%YAML 1.1", "%TAG !e! tag:example.com,2000:", "? [a, b]\n: 1", "<<: {nodes: 50}",
    "<<: *nope", "uavs: []", "uavs: *a", "x: &a [*a]", "vehicle: !!python/object:os.system {}",
    "a: !!binary |\n  aGVsbG8=", "\t", "- - -", "{", "}", "[", "'", '"', "&", "*", "|", "!", "#", "key: [1, 2",
    "separation_m: 300.0", "nodes: 2001-12-14", "degree: [6, 6]", "degree: [6, 6, 6, 6]", "name: &n case1",
    "description: *n", "\ufeffname: x", "? !!set {a}\n: 1", "!!null : 1", "1: 2", "[a]: 1", "null: 1")
# A value position: after "key: ", "[", or ", " up to the next separator.
_VALUE = re.compile(r"(?:(?<=: )|(?<=\[)|(?<=, ))[^,\]\}\n]+")


@st.composite
def hostile_yaml(draw):
    lines = CASE1_TEXT.split("\n")
    for _ in range(draw(st.sampled_from([1, 1, 2, 2, 3]))):
        op = draw(st.sampled_from(["scalar", "scalar", "scalar", "insert", "delete", "duplicate", "swap",
                                   "indent", "colon", "anchor"]))
        i = draw(st.integers(0, len(lines) - 1))
        if op == "scalar":
            spans = [m.span() for m in _VALUE.finditer(lines[i])]
            if spans:
                a, b = draw(st.sampled_from(spans))
                lines[i] = lines[i][:a] + draw(st.sampled_from(HOSTILE_SCALARS)) + lines[i][b:]
        elif op == "insert":
            indent = draw(st.sampled_from(["", "  ", "    ", "\t"]))
            lines.insert(i, indent + draw(st.sampled_from(HOSTILE_LINES)))
        elif op == "delete":
            del lines[i]
        elif op == "duplicate":
            lines.insert(i, lines[i])
        elif op == "swap" and i + 1 < len(lines):
            lines[i], lines[i + 1] = lines[i + 1], lines[i]
        elif op == "indent":
            lines[i] = draw(st.sampled_from([" ", "\t", "  ", ""])) + lines[i].lstrip(draw(st.sampled_from(["", " "])))
        elif op == "colon":
            lines[i] = lines[i].replace(": ", draw(st.sampled_from([":", " : ", "::", ": : "])), 1)
        elif op == "anchor":
            # An anchor on one value and an alias to it elsewhere (valid YAML, odd meaning).
            spans = [m.span() for m in _VALUE.finditer(lines[i])]
            j = draw(st.integers(0, len(lines) - 1))
            targets = [m.span() for m in _VALUE.finditer(lines[j])]
            if spans and targets:
                a, _ = draw(st.sampled_from(spans))
                lines[i] = lines[i][:a] + "&z " + lines[i][a:]
                c, d = draw(st.sampled_from(targets))
                lines[j] = lines[j][:c] + "*z" + lines[j][d:]
    text = "\n".join(lines)
    ending = draw(st.sampled_from(["keep", "keep", "keep", "crlf", "cr", "bom", "nul", "truncate"]))
    if ending == "crlf":
        text = text.replace("\n", "\r\n")
    elif ending == "cr":
        text = text.replace("\n", "\r")
    elif ending == "bom":
        text = "\ufeff" + text
    elif ending == "nul":
        k = draw(st.integers(0, len(text)))
        text = text[:k] + "\x00" + text[k:]
    elif ending == "truncate":
        text = text[:draw(st.integers(0, len(text)))]
    return text


def test_hostile_yaml_text_loads_or_raises_scenario_error(tmp_path):
    path = tmp_path / "hostile.yaml"
    outcomes = collections.Counter()

    @FUZZ
    @given(text=hostile_yaml())
    def one(text):
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
        try:
            problem = load_scenario(path)
        except ScenarioError as exc:
            assert exc.field and isinstance(exc.reason, str) and exc.reason
            outcomes["syntax" if "YAML" in exc.reason else "content"] += 1
            return
        assert isinstance(problem, Problem) and problem.uavs
        outcomes["loaded"] += 1

    one()
    print("hostile YAML text:", dict(outcomes))
    assert sum(outcomes.values()) >= 500, outcomes
    assert min(outcomes["syntax"], outcomes["content"], outcomes["loaded"]) >= 30, outcomes


# ------------------------------------------------------------------- mappings

def _recursive_list():
    a = []
    a.append(a)
    return a


def _recursive_dict():
    d = {}
    d["x"] = d
    return d


#: Values a YAML document (or a Python caller) can hand over that JSON cannot.
EXOTIC = st.one_of(
    st.sampled_from([datetime.date(2001, 12, 14), datetime.datetime(2001, 12, 14, 21, 59), b"\x00\xff", b"",
                     frozenset({1}), {1, 2}, (1.0, 2.0, 3.0), (), 10**300, -(10**300), 2**63, 2**64 + 1,
                     np.float64(np.nan), np.float64(25.0), np.float32(25.0), np.int64(6), np.bool_(True),
                     np.array([0.0, 1.0, 2.0]), np.array(25.0), complex(1, 1), float("-0.0"), 5e-324, Ellipsis,
                     math.pi, "25", "  ", "\x00", "uav1", object()]),
    st.builds(_recursive_list), st.builds(_recursive_dict),
    st.integers(-(10**300), 10**300), st.floats(), st.text(max_size=4))
ODD_KEYS = st.sampled_from([None, True, 0, 1.5, (1, 2), frozenset(), b"uavs", "", "uavs ", "Uavs", "vehicle.mass_kg",
                            "uavs[0]", "__class__", "nodes\x00"])


def _containers(d, seen=None):
    """Every dict and list inside ``d`` once (an earlier edit may have made a cycle)."""
    seen = set() if seen is None else seen
    if id(d) in seen:
        return
    seen.add(id(d))
    yield d
    items = d.items() if isinstance(d, dict) else enumerate(d) if isinstance(d, list) else ()
    for _, v in items:
        if isinstance(v, (dict, list)):
            yield from _containers(v, seen)


@st.composite
def hostile_mapping(draw):
    d = copy.deepcopy(scenario_to_dict(load_scenario("case1")))
    for _ in range(draw(st.sampled_from([1, 1, 2, 3]))):
        containers = list(_containers(d))
        c = draw(st.sampled_from(containers))
        op = draw(st.sampled_from(["value", "value", "add_key", "rename", "replace"]))
        keys = list(c.keys()) if isinstance(c, dict) else list(range(len(c)))
        if op == "value" and keys:
            c[draw(st.sampled_from(keys))] = draw(EXOTIC)
        elif op == "add_key" and isinstance(c, dict):
            c[draw(ODD_KEYS)] = draw(EXOTIC)
        elif op == "rename" and isinstance(c, dict) and keys:
            k = draw(st.sampled_from(keys))
            c[draw(ODD_KEYS)] = c.pop(k)
        elif op == "replace" and keys:
            k = draw(st.sampled_from(keys))
            c[k] = draw(st.sampled_from([[c[k]], {"x": c[k]}, [], {}, None, _recursive_list(), (c[k],)]))
    return d


def test_hostile_mappings_build_or_raise_scenario_error():
    outcomes = collections.Counter()

    @FUZZ
    @given(data=hostile_mapping())
    def one(data):
        try:
            problem = scenario_from_dict(data)
        except ScenarioError as exc:
            assert exc.field and exc.reason
            assert len(str(exc)) < 100_000  # the value shown stays readable
            outcomes["refused"] += 1
            return
        assert isinstance(problem, Problem)
        outcomes["built"] += 1

    one()
    print("hostile mappings:", dict(outcomes))
    assert sum(outcomes.values()) >= 500 and outcomes["refused"] >= 300 and outcomes["built"] >= 10, outcomes


# ------------------------------------------------------------- holes found by the fuzz
# Regression tests: each was a hostile input the loader let escape as something other
# than ScenarioError (or turned into an unbounded message), fixed in scenario.py,
# errors.py and boundary.py.

def _load_text(tmp_path, text):
    path = tmp_path / "s.yaml"
    path.write_text(text, encoding="utf-8")
    return load_scenario(path)


def test_integer_beyond_float_range_is_a_scenario_error(tmp_path):
    with pytest.raises(ScenarioError, match="separation_m"):
        _load_text(tmp_path, CASE1_TEXT.replace("separation_m: 300.0", "separation_m: " + "9" * 400))


def test_integer_beyond_python_digit_limit_is_a_scenario_error(tmp_path):
    with pytest.raises(ScenarioError, match="name"):
        _load_text(tmp_path, CASE1_TEXT.replace("name: case1", "name: " + "9" * 5000))


def test_deeply_nested_yaml_is_a_scenario_error(tmp_path):
    with pytest.raises(ScenarioError, match="nested too deeply"):
        _load_text(tmp_path, "uavs: " + "[" * 500 + "]" * 500 + "\n")


def _alias_bomb(levels: int) -> str:
    """``levels`` anchors, each a list of ten aliases of the previous: 10**levels leaves
    in a file of about 50 * levels bytes."""
    items = ["&l0 [x, x, x, x, x, x, x, x, x, x]"]
    items += [f"&l{i} [" + ", ".join([f"*l{i - 1}"] * 10) + "]" for i in range(1, levels)]
    return "uavs: [[" + ", ".join(items) + "]]\n"


def test_alias_bomb_does_not_blow_up_the_error_message(tmp_path):
    text = _alias_bomb(6)
    assert len(text) < 400
    with pytest.raises(ScenarioError) as info:
        _load_text(tmp_path, text)
    assert len(str(info.value)) < 10_000, len(str(info.value))


def test_coordinates_beyond_the_codec_bound_are_refused(tmp_path):
    text = CASE1_TEXT.replace("position_m: [0.0, 3000.0, 3000.0]", "position_m: [0.0, 3000.0, 1.0e300]")
    with pytest.raises(ScenarioError, match=r"uavs\[0\]\.start\.position_m"):
        _load_text(tmp_path, text)
