"""The README and docs/ against the code: the tables that come from it, the links between pages.

The tables stay written by hand, to read; each test parses one and compares it with what the
code declares (dataclass fields and their ``param(...)`` metadata, the parser's subcommands,
the presets), so a change on either side that the other does not follow fails here. The Zenoh
command table is compared whole with its generator in tests/test_commands.py, and the limits
of docs/zenoh.md in tests/test_command_guard.py.
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import typing
from pathlib import Path
from typing import Any

import pytest

from teleop_live.controllers import REGISTRY
from teleop_live.core.errors import ConfigError
from teleop_live.core.params import params
from teleop_live.spec.scenario import SECTIONS, list_presets, load_scenario, scenario_from_dict

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
README = ROOT / "README.md"
PENDING: set[str] = set()
"""Pages the README links to that are still being written; their links are checked once
they exist."""


# The dataclasses of a delay and of an envelope bound, found through the sections' hints (the
# modules that define them may move).
DelaySpec = typing.get_type_hints(SECTIONS["channel"])["T_m"]
EnvelopeBound = next(
    a
    for a in typing.get_args(typing.get_type_hints(SECTIONS["envelope"])["master_a"])
    if a is not type(None)
)


def field_docs(cls: type) -> dict[str, str]:
    """The docstring under each field of dataclass ``cls``, read from its source."""
    import ast
    import inspect
    import textwrap

    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for a, b in zip(body, body[1:], strict=False):
        if isinstance(a, ast.AnnAssign) and isinstance(a.target, ast.Name):
            if isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant):
                docs[a.target.id] = str(b.value.value)
    return docs


def _text(path: Path) -> str:
    return path.read_text(encoding="utf-8")


def _section(text: str, heading: str) -> str:
    """From the line ``heading`` to the next heading of the same or a higher level."""
    start = text.index(f"\n{heading}\n") + 1
    body = start + len(heading) + 1
    level = len(heading.split(" ", 1)[0])
    end = re.search(rf"^#{{1,{level}}} ", text[body:], re.M)
    return text[start : body + end.start()] if end else text[start:]


def _table(text: str) -> list[dict[str, str]]:
    """The first markdown table in ``text``: one dict per row, by header."""
    lines = [ln for ln in text.splitlines() if ln.startswith("|")]
    assert lines, "no table"
    first = text.splitlines().index(lines[0])
    block = []
    for ln in text.splitlines()[first:]:
        if not ln.startswith("|"):
            break
        block.append(ln)
    split = lambda ln: [c.strip() for c in re.split(r"(?<!\\)\|", ln.strip())[1:-1]]  # noqa: E731
    header = split(block[0])
    return [dict(zip(header, split(ln), strict=True)) for ln in block[2:]]


def _code(cell: str) -> str:
    """The text between the backticks of a cell such as `` `K1` ``."""
    m = re.fullmatch(r"`([^`]*)`", cell)
    assert m, f"not a code cell: {cell!r}"
    return m.group(1)


# --- bounds written as "> 0", "in (0, 1]" ---------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Bounds:
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False


def _bounds(cell: str) -> Bounds | None:
    """The interval a bounds cell states (None for "-" or a list of choices)."""
    if cell == "-" or cell.startswith("`"):
        return None
    m = re.fullmatch(r"in ([\[(])([-\d.e+]+), ([-\d.e+]+)([\])])", cell)
    if m:
        return Bounds(float(m[2]), float(m[3]), m[1] == "(", m[4] == ")")
    m = re.fullmatch(r"(>=|>|<=|<) ([-\d.e+]+)", cell)
    assert m, f"bounds not understood: {cell!r}"
    x = float(m[2])
    return Bounds(lo=x, lo_open=m[1] == ">") if ">" in m[1] else Bounds(hi=x, hi_open=m[1] == "<")


def _choices(cell: str) -> list[str]:
    return re.findall(r'`"([^"`]*)"`', cell)


def _same_bounds(written: Bounds | None, lo, hi, lo_open, hi_open) -> bool:
    if written is None:
        return lo is None and hi is None
    return (written.lo, written.hi) == (lo, hi) and (
        (written.lo_open if lo is not None else False, written.hi_open if hi is not None else False)
        == (lo_open if lo is not None else False, hi_open if hi is not None else False)
    )


# --- the scenario schema --------------------------------------------------------------------
SCENARIO = DOCS / "scenario.md"
DELAY_TABLE = "A **delay table**"
# Keys whose bounds the loader checks only in some context: the context to try them in.
CONTEXT: dict[tuple[str, str], dict[str, Any]] = {
    ("human", "kp"): {"kind": "operator"},
    ("human", "kd"): {"kind": "operator", "kp": 1.0},
    ("channel.T_m", "delays"): {"kind": "trace", "times": [0.0]},
}
# Choices that need other keys to load: (section, choice) -> those keys.
CHOICE_CONTEXT: dict[tuple[str, str], dict[str, Any]] = {
    ("human", "profile"): {"times": [0.0], "forces": [[0.0]]},
    ("human", "operator"): {"kp": 1.0},
    ("human", "cartesian"): {"force": [1.0, 0.0, 0.0]},
    ("human", "cartesian_sine"): {"force": [1.0, 0.0, 0.0], "frequency": 0.5},
    ("human", "cartesian_profile"): {"times": [0.0], "forces": [[1.0, 0.0, 0.0]]},
    ("human", "multisine"): {"force": [1.0]},
    ("channel.T_m", "trace"): {"times": [0.0], "delays": [0.1]},
}


def _type_word(hint: Any) -> str:
    if typing.get_origin(hint) in (typing.Union, __import__("types").UnionType):
        hint = next(a for a in typing.get_args(hint) if a is not type(None))
    if typing.get_origin(hint) is tuple:
        inner = typing.get_args(hint)[0]
        return "list of lists" if typing.get_origin(inner) is tuple else "list"
    words = {float: "number", int: "integer", str: "string", bool: "boolean"}
    words |= {DelaySpec: "delay", EnvelopeBound: "table"}
    return words[hint]


def _toml(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, tuple):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, DelaySpec):
        assert value == DelaySpec("constant", value.value), "a default delay is a number"
        return repr(value.value)
    return repr(value)


def _default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    return f.default_factory()  # type: ignore[misc]


def _schema_tables() -> list[tuple[str, type, list[dict[str, str]]]]:
    """(section, dataclass, rows) for every section table of docs/scenario.md."""
    text = _text(SCENARIO)
    out = [(name, cls, _table(_section(text, f"### `[{name}]`"))) for name, cls in SECTIONS.items()]
    channel = _section(text, "### `[channel]`")
    out.append(("channel.T_m", DelaySpec, _table(channel[channel.index(DELAY_TABLE) :])))
    return out


SCHEMA = _schema_tables()
SCHEMA_ROWS = [(name, cls, row) for name, cls, rows in SCHEMA for row in rows]
ROW_IDS = [f"{name}.{_code(row['key'])}" for name, _, row in SCHEMA_ROWS]


@pytest.mark.parametrize(("section", "cls", "rows"), SCHEMA, ids=[s[0] for s in SCHEMA])
def test_each_section_table_lists_the_keys_of_its_dataclass_in_order(section, cls, rows):
    keys = [f.name for f in dataclasses.fields(cls) if f.init]
    assert [_code(r["key"]) for r in rows] == keys


@pytest.mark.parametrize(("section", "cls", "row"), SCHEMA_ROWS, ids=ROW_IDS)
def test_each_key_has_its_type_default_and_unit(section, cls, row):
    key = _code(row["key"])
    f = next(f for f in dataclasses.fields(cls) if f.name == key)
    assert row["type"] == _type_word(typing.get_type_hints(cls)[key])
    assert row["default"] == ("-" if _default(f) is None else f"`{_toml(_default(f))}`")
    spec = params(cls)[key]
    if spec.unit:
        assert row["unit"] == spec.unit
    elif row["unit"] != "-":  # the unit the field's docstring (or doc=) names
        said = f"{field_docs(cls).get(key, '')} {spec.doc}"
        assert re.search(rf"(?<![\w/^]){re.escape(row['unit'])}(?![\w/^])", said), (
            f"{section}.{key}: unit {row['unit']!r} is not what the code says: {said!r}"
        )


def _loads(section: str, key: str, value: Any) -> bool:
    """Whether the loader takes ``value`` at ``section.key`` (in the key's context)."""
    name, _, sub = section.partition(".")
    context = CONTEXT.get((section, key), {})
    if isinstance(value, str):
        context = CHOICE_CONTEXT.get((section, value), {})
    table: dict[str, Any] = {**context, key: value}
    if sub:  # a delay table: [channel] T_m = {...}
        table = {sub: table}
    try:
        scenario_from_dict({name: table})
    except ConfigError:
        return False
    return True


@pytest.mark.parametrize(("section", "cls", "row"), SCHEMA_ROWS, ids=ROW_IDS)
def test_each_bound_is_the_one_the_loader_applies(section, cls, row):
    key = _code(row["key"])
    kind = row["type"]
    spec = params(cls)[key]
    written = _bounds(row["bounds"])
    if spec.interval():  # declared with param(...): the same interval
        assert _same_bounds(written, spec.lo, spec.hi, spec.lo_open, spec.hi_open), row
    choices = _choices(row["bounds"])
    if spec.choices:  # declared with param(choices=...): the same ones
        assert set(choices) == set(spec.choices), row
    if choices:
        for choice in choices:
            assert _loads(section, key, choice), f"{section}.{key} refuses {choice!r}"
        assert not _loads(section, key, "no such choice")
    if written is None:
        return
    integer = kind == "integer"
    wrap = (lambda x: [x]) if kind == "list" else (lambda x: x)

    def near(x: float, sign: int) -> float | int:
        if integer:
            return int(x) + sign
        return x + sign * max(1e-9, abs(x) * 1e-6)

    def at(x: float) -> float | int:
        return int(x) if integer else x

    for end, is_open, inward in (
        (written.lo, written.lo_open, 1),
        (written.hi, written.hi_open, -1),
    ):
        if end is None:
            continue
        where = f"{section}.{key} at {end}"
        if is_open:
            assert not _loads(section, key, wrap(at(end))), f"{where}: taken, but written open"
            assert _loads(section, key, wrap(near(end, inward))), f"{where}: refused just inside"
        else:
            assert _loads(section, key, wrap(at(end))), f"{where}: refused, but written closed"
            assert not _loads(section, key, wrap(near(end, -inward))), f"{where}: taken outside"


def test_the_choices_are_all_there():
    rows = {(name, _code(r["key"])): r for name, _, r in SCHEMA_ROWS}
    from teleop_live.maths.recovery import METHODS
    from teleop_live.spec.scenario import HUMAN_KINDS

    assert set(_choices(rows["human", "kind"]["bounds"])) == set(HUMAN_KINDS)
    assert set(_choices(rows["controller", "recovery"]["bounds"])) == set(METHODS)
    assert set(_choices(rows["controller", "name"]["bounds"])) == set(REGISTRY)


# --- the gains of each law --------------------------------------------------------------------
def _gains_tables() -> dict[str, list[dict[str, str]]]:
    """Law name -> the rows of its gains table (a heading may name several laws)."""
    text = _text(SCENARIO)
    out: dict[str, list[dict[str, str]]] = {}
    for m in re.finditer(r"^### (`\[gains\.[^\n]*)$", text, re.M):
        rows = _table(_section(text, f"### {m[1]}"))
        for name in re.findall(r"`\[gains\.([^\]]+)\]`", m[1]):
            out[name] = rows
    return out


GAINS = _gains_tables()


@pytest.mark.parametrize("law", list(REGISTRY))
def test_each_law_has_a_gains_table_equal_to_its_dataclass(law):
    cls = REGISTRY[law].Gains
    assert law in GAINS, f"docs/scenario.md has no table for [gains.{law}]"
    rows = GAINS[law]
    fields = [f for f in dataclasses.fields(cls) if f.init]
    assert [_code(r["gain"]) for r in rows] == [f.name for f in fields]
    for row, f in zip(rows, fields, strict=True):
        spec = params(cls)[f.name]
        assert row["default"] == f"`{_default(f)!r}`", f.name
        assert row["unit"] == (spec.unit or "-"), f.name
        assert _same_bounds(_bounds(row["bounds"]), spec.lo, spec.hi, spec.lo_open, spec.hi_open), (
            f"{law}.{f.name}: bounds {row['bounds']!r}, the code says {spec.interval()!r}"
        )


def test_every_gains_table_is_a_registered_law():
    assert set(GAINS) <= set(REGISTRY)


# --- the presets ------------------------------------------------------------------------------
def _readme_presets() -> list[dict[str, str]]:
    return _table(_section(_text(README), "## Presets"))


def test_the_presets_table_lists_every_preset():
    assert sorted(_code(r["preset"]) for r in _readme_presets()) == list_presets()


@pytest.mark.parametrize("row", _readme_presets(), ids=lambda r: r["preset"].strip("`"))
def test_each_preset_row_is_what_the_preset_loads(row):
    s = load_scenario(_code(row["preset"]))
    assert _code(row["arms"]) == Path(s.robot.urdf).stem
    assert not s.robot.urdf_slave or Path(s.robot.urdf_slave).stem == Path(s.robot.urdf).stem
    assert s.channel.T_m.kind == s.channel.T_s.kind == "constant"
    assert row["T_m / T_s"] == f"{s.channel.T_m.value:g} / {s.channel.T_s.value:g} s"
    assert row["law, recovery"] == f"`{s.controller.name}`, `{s.controller.recovery}`"
    limit = s.controller.torque_limit
    assert row["torque limit"] == (f"{limit:g} N m" if limit > 0 else "effort limits")
    assert row["F_h"] == s.human.kind
    assert row["duration"] == f"{s.sim.duration:g} s"


# --- the commands -----------------------------------------------------------------------------
def _subcommands() -> dict[str, argparse.ArgumentParser]:
    from teleop_live.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def _readme_command_lines() -> list[str]:
    section = _section(_text(README), "## Commands")
    return [ln.strip() for ln in section.splitlines() if ln.startswith("    teleop-live ")]


def test_the_readme_lists_every_command():
    named: set[str] = set()
    for line in _readme_command_lines():
        for m in re.finditer(r"teleop-live ([a-z0-9|]+)", line):
            named |= set(m[1].split("|"))
    assert named == set(_subcommands())


def test_the_readme_shows_the_bench_choices():
    bench = _subcommands()["bench"]
    what = next(a for a in bench._actions if a.dest == "what")
    line = next(ln for ln in _readme_command_lines() if ln.startswith("teleop-live bench"))
    assert f"[{'|'.join(what.choices)}]" in line


# --- docs/recordings.md -----------------------------------------------------------------------
RECORDINGS = DOCS / "recordings.md"


def test_the_arrays_table_is_the_recorded_arrays():
    from teleop_live.spec.row import RECORDED, SCALARS

    rows = _table(_section(_text(RECORDINGS), "## Arrays (`.npz`, `.csv`)"))
    names: list[str] = []
    for row in rows:
        arrays = _code(row["arrays"]).split()
        if arrays == ["meta"]:
            continue
        shape = "(N,)" if all(a in SCALARS for a in arrays) else "(N, n)"
        assert row["shape"] == shape, arrays
        names += arrays
    assert sorted(names) == sorted(RECORDED) and len(names) == len(RECORDED)


def test_the_ports_table_is_the_port_arrays():
    from teleop_live.spec.row import PORT_RECORDED

    section = _section(_text(RECORDINGS), "### A law with ports")
    names: list[str] = []
    for row in _table(section):
        arrays = _code(row["arrays"]).split()
        ee = all(a.endswith("_ee_sensed") for a in arrays)
        shape = "(N, 3)" if ee else "(N, n)" if arrays[0].startswith("f") else "(N, p)"
        assert row["shape"] == shape, arrays
        names += arrays
    assert sorted(names) == sorted(PORT_RECORDED) and len(names) == len(PORT_RECORDED)


def test_the_mcap_table_is_the_recorded_topics():
    from teleop_live.run.recordings.mcap import (
        CHANNELS,
        DELAYS_SCHEMA,
        JOINT_FIELDS,
        PORT,
        PORT_SCHEMA,
        topics,
    )

    rows = _table(_section(_text(RECORDINGS), "## MCAP (`--out run.mcap`), for Foxglove and Rerun"))
    written: list[str] = []
    for row in rows:
        for topic in re.findall(r"`([^`]+)`", row["topic"]):
            written += (
                [topic.replace("<side>", s) for s in ("master", "slave")]
                if ("<side>" in topic)
                else [topic]
            )
        name = re.fullmatch(r"`/<side>/(\w+)`", row["topic"])
        schema = (
            (PORT_SCHEMA if name[1] == PORT else CHANNELS[name[1]][0])
            if name
            else DELAYS_SCHEMA
            if "/delays" in row["topic"]
            else None
        )
        if schema is None:  # the joint states: Foxglove's schema
            assert row["schema"] == "`foxglove.JointStates`"
            for field in JOINT_FIELDS:
                assert f"`{field}`" in row["fields"], field
            continue
        assert row["schema"] == f"`{schema['title']}`"
        for field in set(schema["properties"]) - {"t", "timestamp"}:  # (said under the table)
            assert f"`{field}`" in row["fields"], (row["topic"], field)
    assert sorted(written) == sorted(topics(ports=True))


# --- docs/zenoh.md --------------------------------------------------------------------------
ZENOH = DOCS / "zenoh.md"


def test_the_state_fields_are_the_schemas():
    from teleop_live.wire import schema

    state = _section(_text(ZENOH), "## state")
    vectors = state[state.rindex("n floats each") :]
    assert re.findall(r"`([^`]+)`\.?\s*$", vectors.strip())[-1].split() == list(
        schema.STATE_VECTORS
    )
    for name in schema.STATE_SCALARS:
        assert f"`{name}`" in state, name


def test_the_event_kinds_are_the_schemas():
    from teleop_live.wire import schema

    keys = _table(_section(_text(ZENOH), "## Keys"))
    event = next(r for r in keys if r["key"] == "`teleop/event`")
    kinds = re.search(r'"kind":(\S+?),"message"', event["payload"])
    assert kinds, event
    assert re.findall(r'"(\w+)"', kinds[1]) == list(schema.EVENT_KINDS)


def test_the_heavy_command_budgets_are_said_once():
    """The budgets live in the command table (derived from the declarations); the limits
    table points there instead of keeping a copy."""
    from teleop_live.wire.commands import COMMAND_TYPES

    limits = _section(_text(ZENOH), "## Limits and budget")
    heavy = next(r for r in _table(limits) if r["step"] == "heavy commands")["limit (default)"]
    assert "budget column" in heavy and not re.search(r"\d", heavy), heavy
    assert any(cls.budget for cls in COMMAND_TYPES.values())


# --- docs/benchmarks.md -------------------------------------------------------------------
def test_the_bench_live_targets_are_the_benchs():
    from teleop_live.bench.live import TARGETS

    text = _text(DOCS / "benchmarks.md")
    rows = _table(text[text.index("<!-- bench live targets:") :])
    assert [(r["what"], r["target"]) for r in rows] == list(TARGETS.values())


def test_the_bench_core_ratios_are_the_benchs():
    from teleop_live.bench import core as bench

    section = _section(_text(DOCS / "benchmarks.md"), "## bench core")
    assert f"a ratio of {bench.TARGET_RATIO:.1f}" in section
    assert f"of {bench.EVERY_RATIO:.1f} for every shipped law" in section


# --- links ----------------------------------------------------------------------------------
def _slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def _anchors(text: str) -> set[str]:
    seen: dict[str, int] = {}
    out = set()
    for m in re.finditer(r"^#{1,6} (.+)$", text, re.M):
        slug = _slug(m[1])
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        out.add(slug if n == 0 else f"{slug}-{n}")
    return out


PAGES = [README, *sorted(DOCS.glob("*.md"))]


@pytest.mark.parametrize("page", PAGES, ids=[p.name for p in PAGES])
def test_every_link_to_a_page_or_a_heading_resolves(page):
    text = _text(page)
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+:", target):
            continue  # http(s), mailto
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        rel = dest.relative_to(ROOT).as_posix()
        if not dest.exists():
            assert rel in PENDING, f"{page.name} links to {target}: no such file"
            continue
        if anchor:
            assert anchor in _anchors(_text(dest)), f"{page.name} links to {target}: no heading"


def test_the_readme_is_a_front_page():
    lines = _text(README).splitlines()
    assert len(lines) <= 300
    ci = _text(ROOT / ".ci" / "run")
    assert lines[1].strip() in ci  # the test command, kept in step with .ci/run
    assert lines[0].strip().endswith("teleop-live serve")


@pytest.mark.parametrize("page", PAGES, ids=[p.name for p in PAGES])
def test_every_table_row_has_its_headers_cells(page):
    cells = lambda ln: len(re.split(r"(?<!\\)\|", ln.strip())) - 2  # noqa: E731
    width = None
    for ln in _text(page).splitlines():
        if not ln.startswith("|"):
            width = None
            continue
        if width is None:
            width = cells(ln)
        assert cells(ln) == width, f"{page.name}: {ln[:80]}"


# --- what the code cites --------------------------------------------------------------------
EXTERNAL = {"docs/design.md"}
"""Documents of other projects the code cites by their own path (ros2/rmw_zenoh's design)."""
CITING = [
    *sorted((ROOT / "teleop_live").rglob("*.py")),
    *sorted((ROOT / "tests").glob("*.py")),
    *sorted((ROOT / "web_config").rglob("*.toml")),
]


def _headings(path: Path) -> list[str]:
    return [m[1].replace("`", "") for m in re.finditer(r"^#{1,6} (.+)$", _text(path), re.M)]


@pytest.mark.parametrize("source", CITING, ids=[p.relative_to(ROOT).as_posix() for p in CITING])
def test_every_document_the_code_cites_exists(source):
    text = _text(source)
    if source.name == "test_docs.py":
        return
    assert "product.md" not in text, "product.md is not in the repository: cite docs/"
    for doc in set(re.findall(r"\bdocs/[\w-]+\.md\b", text)) - EXTERNAL:
        assert (ROOT / doc).is_file() or doc in PENDING, f"{doc} does not exist"
    for doc, section in re.findall(r"\b(docs/[\w-]+\.md),\s+#?\s*\"([^\"]+)\"", text):
        if (ROOT / doc).is_file():
            assert any(h.startswith(section) for h in _headings(ROOT / doc)), (
                f'{doc} has no section "{section}"'
            )
    for section in re.findall(r"README's\s+\"([^\"]+)\"|README,\s+\"([^\"]+)\"", text):
        name = next(s for s in section if s)
        assert any(h.startswith(name) for h in _headings(README)), f'README has no "{name}"'


def test_the_scatter_example_s_code_is_the_file_s():
    """docs/controllers.md shows docs/examples/scatter.py in blocks: each is in the file as
    written (a change to either side that the other does not follow fails here)."""
    text = _text(DOCS / "controllers.md")  # (_section would stop at a "# " comment in a block)
    start = text.index("\n## A second law, with a payload: scattering\n")
    section = text[start : text.index("\n## ", start + 1)]
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    source = _text(DOCS / "examples" / "scatter.py")
    assert len(blocks) == 2
    for block in blocks:
        assert block in source, block[:200]


def test_the_plain_python_client_compiles():
    section = _section(_text(ZENOH), "## A plain Python client")
    code = "\n".join(ln[4:] for ln in section.splitlines() if ln.startswith("    "))
    compile(code, "docs/zenoh.md", "exec")
    assert "zenoh.open" in code and "teleop/cmd" in code


# --- docs/split.md and docs/ros2.md: the keys and the topics ----------------------------------
def _side_names(*names: str) -> set[str]:
    return {n.format(side=s) for n in names for s in ("master", "slave")}


def test_the_split_keys_are_the_nodes():
    from teleop_live.nodes import node
    from teleop_live.wire import schema

    rows = _table(_section(_text(DOCS / "split.md"), "## Keys"))
    written = {k for r in rows for k in re.findall(r"`teleop/([^`]+)`", r["key"])}
    keys = {*node.CHANNEL_OUT.values(), node.CLOCK, node.PING, node.HELLO, node.ROWS}
    keys |= _side_names(node.NODE_STATE, node.ALIVE)
    assert keys <= written, keys - written
    assert written - keys <= {schema.STATE, schema.INFO, schema.EVENT, schema.CMD}


def test_the_ros2_topics_are_the_bridges():
    from teleop_live.ros2 import topics as t

    text = _text(DOCS / "ros2.md")
    section = _section(text, "## Topics")
    published = _table(section[section.index("**Published**") :])
    subscribed = _table(section[section.index("**Subscribed**") :])
    absolute = lambda name: name if name.startswith("/") else f"/{name}"  # noqa: E731 (namespace /)
    named = lambda rows: {x for r in rows for x in re.findall(r"`(/[^`]+)`", r["topic"])}  # noqa: E731
    out = _side_names(t.JOINT_STATES, t.CONSTRAINT, t.ROBOT_DESCRIPTION)
    out |= {*t.WRENCH_OUT.values(), t.DELAYS, t.CLOCK, t.TF, t.TF_STATIC, t.DESCRIPTION}
    assert named(published) == {absolute(x) for x in out}
    inputs = {t.IN_WRENCH, t.IN_EFFORT, t.IN_DELAYS, t.IN_PAUSE}
    assert named(subscribed) == {absolute(x) for x in inputs}


def test_the_rosbag2_port_topics_are_the_bags():
    from teleop_live.ros2 import types as rt
    from teleop_live.ros2.messages import port_topics

    section = _section(_text(DOCS / "ros2.md"), "## rosbag2 recordings")
    rows = _table(section[section.index("A law with ports") :])
    written = {
        topic: _code(r["type"]) for r in rows for topic in re.findall(r"`(/[^`]+)`", r["topic"])
    }
    expected = {f"/{topic}": kind for topic, kind, _ in port_topics(("master", "slave"))}
    assert written == expected
    assert set(expected.values()) == {rt.FLOAT64_MULTI_ARRAY, rt.WRENCH_STAMPED}


def _command_lines(text: str) -> list[str]:
    """Every ``teleop-live ...`` a page shows: inline code, and indented lines with their
    indented continuations (comments after ``#`` dropped)."""
    out = re.findall(r"`(teleop-live [^`]+)`", text)
    for ln in text.splitlines():
        if ln.startswith("    teleop-live "):
            out.append(ln.split(" #")[0].strip())
        elif out and re.match(r" {8,}\[", ln):
            out[-1] += " " + ln.strip()
    return out


@pytest.mark.parametrize("page", PAGES, ids=[p.name for p in PAGES])
def test_every_command_a_page_shows_exists_with_its_options(page):
    parsers = _subcommands()
    for line in _command_lines(_text(page)):
        for part in re.split(r"(?=teleop-live )", line):
            m = re.match(r"teleop-live ([a-z0-9|]+)", part)
            if not m:
                continue  # teleop-live COMMAND --help
            for name in m[1].split("|"):
                assert name in parsers, f"{page.name}: no command {name}: {line}"
                options = {o for a in parsers[name]._actions for o in a.option_strings}
                for flag in re.findall(r"(?<![\w-])--[a-z0-9-]+", part):
                    assert flag in options, f"{page.name}: teleop-live {name} has no {flag}"
