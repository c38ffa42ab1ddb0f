"""The mutated-file corpus and malformed invocations (issue 25): every packaged scenario file,
the example campaign and the example studies, each mutated into files that are invalid by
construction (a value of the wrong type, NaN, a negative step or count, an unknown key, a
deleted required key, a duplicated key, an unterminated string, a wrong encoding), must make
the in-process CLI (``timebound.cli.main``) exit 2 with a message naming the field (or the
file, for a file that is not TOML), no traceback, and nothing written.

The corpus is deterministic (it enumerates every mutation of every file; a seeded sample of
it runs by default, the whole corpus with ``-m slow``)."""

from __future__ import annotations

import random
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest

from timebound.cli import main

ROOT = Path(__file__).parents[1]
SCENARIOS = sorted((ROOT / "src" / "timebound" / "scenarios" / "data").glob("*/*.toml"))
CAMPAIGNS = [ROOT / "examples" / "falsify" / "campaign.toml", *sorted((ROOT / "tests" / "data" / "campaigns").glob("*.toml"))]
STUDIES = sorted((ROOT / "examples" / "tune").glob("*.toml"))
# a `key = value` assignment, top level or inside an inline table; the value stops at , } or a newline
ASSIGN = re.compile(r"(?m)(\b([A-Za-z_][A-Za-z0-9_]*)\s*=\s*)([^,}\n\[{]+|\[[^\[\]\n]*\])")
HEADER = re.compile(r"(?m)^\[\[?([A-Za-z0-9_.]+)\]\]?[ \t]*$")
NUMBER = re.compile(r"^[+-]?(\d[\d_]*(\.\d+)?([eE][+-]?\d+)?|inf|nan)$")
# fields that must be positive wherever they appear in these files (steps, horizons, counts, bands)
POSITIVE = {"dt", "Ts", "t1", "band", "runs", "chunk_size", "trials", "n_tones", "save_every"}
UNKNOWN = "no_such_key_zz"


@dataclass(frozen=True)
class Mutant:
    kind: str  # what was done
    family: str  # "scenario", "campaign" or "study"
    source: Path
    data: bytes
    names: tuple[str, ...]  # any of these in the message names the field (or the file)
    case: str | None = None  # the scenario case the mutation lies in (the command runs that case)

    def __repr__(self) -> str:
        return f"{self.family}:{self.source.name}:{self.kind}" + (f" (case {self.case})" if self.case else "")


def _invalid_values(raw: str) -> list[str]:
    """Replacements of a value (as written in the file) that no field of its type accepts."""
    v = raw.strip()
    if v in ("true", "false"):
        return ['"yes"', "1", "nan"]
    if v.startswith('"') or v.startswith("'"):
        return ["true", "{ x = 1 }"]
    if v.startswith("["):
        items = [x.strip() for x in v.strip("[]").split(",") if x.strip()]
        if items and all(NUMBER.match(x) for x in items):
            return ['["a", "b"]', "[nan, 1.0]", "[true]"]
        return ["[1.0, 2.0]"] if items and all(x.startswith('"') for x in items) else []
    if NUMBER.match(v):
        return ['"abc"', "true", "nan", "{ x = 1 }"]
    return []


def _parses(data: bytes) -> bool:
    try:
        tomllib.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False
    return True


def mutants(path: Path, family: str, limit: int | None = None) -> list[Mutant]:
    """The invalid-by-construction mutations of the file ``path`` (a seeded sample of at most
    ``limit`` of them)."""
    text = path.read_text(encoding="utf-8")
    todo = []  # (kind, make the bytes, names, must the result parse as TOML)

    cases = [(h.start(), re.search(r'(?m)^name\s*=\s*"([^"]*)"', text[h.end():]))
             for h in HEADER.finditer(text) if h.group(0).startswith("[[cases]]")]
    headers = [(h.start(), h.group(1)) for h in HEADER.finditer(text)]

    def case_at(pos: int) -> str | None:
        """The case whose ``[[cases]]`` block holds ``pos`` (its ``[cases.*]`` tables included)."""
        last = [name for start, name in headers if start < pos]
        if not last or not (last[-1] == "cases" or last[-1].startswith("cases.")):
            return None
        start = max(c for c, _ in cases if c < pos)
        found = dict(cases)[start]
        return found.group(1) if found else None

    def add(kind, make, names, parse=False, pos=None):
        todo.append((kind, make, tuple(names), parse, None if pos is None else case_at(pos)))

    def put(a, b, value):
        return lambda: (text[:a] + value + text[b:]).encode()

    for m in ASSIGN.finditer(text):
        key, raw = m.group(2), m.group(3)
        before = text[text.rfind("\n", 0, m.start()) + 1 : m.start()]
        if "#" in before or raw.strip().startswith("#") or before.count('"') % 2 or before.lstrip().startswith("value"):
            continue  # inside a comment, inside a string, or a key of a free-form record (a claim's or choice's value)
        if key == "value" and [n for st, n in headers if st < m.start()][-1:] == ["flags"]:
            continue  # a flag's value is free-form (any TOML value)
        for value in _invalid_values(raw):
            add(f"{key} = {value}", put(m.start(3), m.end(3), value), (key,), parse=True, pos=m.start())
        if key in POSITIVE and NUMBER.match(raw.strip()):
            add(f"{key} = -1", put(m.start(3), m.end(3), "-1"), (key,), pos=m.start())
        if key == "type" or (family == "campaign" and key in ("scenario", "band")) or (family == "study" and key == "scenario"):
            line_start = text.rfind("\n", 0, m.start()) + 1
            line_end = text.find("\n", m.end())
            if text[line_start:line_end].strip().startswith(f"{key} ="):  # the key alone on its line: delete the line
                add(f"delete {key}", put(line_start, line_end + 1, ""), (key, "required", "missing"), pos=m.start())
        if raw.strip().startswith('"') and len(raw.strip()) > 2:
            cut = m.start(3) + raw.index('"') + 1
            add(f"truncated in {key}", lambda cut=cut: text[:cut].encode(), ("mutant.toml", "line"))
    add("unknown key at the top", lambda: (f"{UNKNOWN} = 1\n" + text).encode(), (UNKNOWN,))
    for h in HEADER.finditer(text):
        add(f"unknown key in [{h.group(1)}]", put(h.end(), h.end(), f"\n{UNKNOWN} = 1"), (UNKNOWN,), parse=True, pos=h.end())
    first = next(ASSIGN.finditer(text), None)
    if first is not None:
        line_end = text.find("\n", first.end())
        add("duplicated key", put(line_end + 1, line_end + 1, text[first.start(): line_end + 1]), ("mutant.toml", "line"))
    add("utf-16", lambda: text.encode("utf-16"), ("mutant.toml", "UTF-8", "utf-8"))
    add("latin-1 byte", lambda: b"# caf\xe9\n" + text.encode("utf-8"), ("mutant.toml", "UTF-8", "utf-8"))
    add("empty file", lambda: b"", ("scenario", "required", "missing", "empty", "mutant.toml"))
    if limit is not None and len(todo) > limit:
        todo = random.Random(f"{path.parent.name}/{path.name}").sample(todo, limit)
    out = []
    for kind, make, names, parse, case in todo:
        data = make()
        if not parse or _parses(data):
            out.append(Mutant(kind, family, path, data, names, case))
    return out


PER_SCENARIO_FILE = 55  # a scenario file has hundreds of assignments (claims, notes): a seeded sample of each


def corpus() -> list[Mutant]:
    out = []
    for family, files in (("scenario", SCENARIOS), ("campaign", CAMPAIGNS), ("study", STUDIES)):
        for f in files:
            out += mutants(f, family, PER_SCENARIO_FILE if family == "scenario" else None)
    return out


CORPUS = corpus()
SAMPLE = random.Random(25).sample(CORPUS, 90)


def _argv(m: Mutant, path: Path, out: Path) -> list[str]:
    if m.family == "scenario":
        case = ["--case", m.case] if m.case else []
        return ["simulate", str(path), *case, "--out", str(out / "run.nc")]
    if m.family == "campaign":
        return ["verify", str(path), "--out", str(out), "--no-progress"]
    return ["tune", str(path), "--out", str(out), "--no-progress"]


def _accepted(m: Mutant, path: Path) -> bool:
    """Whether the library takes the mutant (so the command would compute: a silent accept)."""
    from timebound.scenarios import ScenarioError, load_scenario
    from timebound.tune import TuneSpecError, load_tune_spec
    from timebound.verify.spec import VerifySpecError, load_verify_spec

    try:
        if m.family == "scenario":
            scen = load_scenario(path)
            scen.build()
            for c in scen.case_names():
                scen.case(c).build()
        elif m.family == "campaign":
            load_verify_spec(path)
            return False  # the scenario and the loop are checked by the command (before computing)
        else:
            load_tune_spec(path)
            return False
    except (ScenarioError, VerifySpecError, TuneSpecError):
        return False
    return True


def check_mutant(m: Mutant, tmp: Path, capsys) -> None:
    path = tmp / "mutant.toml"
    path.write_bytes(m.data)
    assert not _accepted(m, path), f"{m!r}: accepted"
    out = tmp / "out"
    rc = main(_argv(m, path, out))
    cap = capsys.readouterr()
    text = cap.out + cap.err
    assert rc == 2, f"{m!r}: exit {rc}\n{text[-2000:]}"
    assert "Traceback" not in text, f"{m!r}: traceback\n{text[-2000:]}"
    assert any(n in text for n in m.names), f"{m!r}: the message names none of {m.names}\n{text[-2000:]}"
    assert not out.exists() or not any(out.rglob("*")), f"{m!r}: wrote {sorted(out.rglob('*'))}"


def test_the_corpus_is_large_and_every_mutant_is_invalid_toml_or_changed():
    assert len(CORPUS) >= 800, len(CORPUS)
    assert {m.family for m in CORPUS} == {"scenario", "campaign", "study"}
    assert len({m.data for m in CORPUS}) == len(CORPUS) or len({m.data for m in CORPUS}) >= 800
    sources = {f: f.read_bytes() for f in SCENARIOS + CAMPAIGNS + STUDIES}
    assert all(m.data != sources[m.source] for m in CORPUS)


@pytest.mark.parametrize("mutant", SAMPLE, ids=repr)
def test_mutated_file_exits_2_naming_the_field(mutant, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)  # the example campaign names its scenario relative to the repository
    check_mutant(mutant, tmp_path, capsys)


@pytest.mark.slow
def test_the_whole_corpus_exits_2_naming_the_field(tmp_path_factory, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    failures = []
    for m in CORPUS:
        try:
            check_mutant(m, tmp_path_factory.mktemp("m"), capsys)
        except AssertionError as exc:
            failures.append(str(exc).splitlines()[0])
    assert not failures, f"{len(failures)} of {len(CORPUS)}:\n" + "\n".join(failures[:40])


# ------------------------------------------------------------------ malformed invocations

STUDY = str(ROOT / "examples" / "tune" / "wang2024_ftdo.toml")
CAMPAIGN_FILE = str(ROOT / "tests" / "data" / "campaigns" / "computed_torque_gains.toml")
SCENARIO_FILE = str(ROOT / "src" / "timebound" / "scenarios" / "data" / "demo" / "computed_torque.toml")


def _files(tmp: Path) -> dict[str, str]:
    tmp.mkdir()
    (tmp / "empty.toml").write_bytes(b"")
    (tmp / "broken.toml").write_text('scenario = "demo/computed_torque\nruns = 4\n')
    (tmp / "utf16.toml").write_bytes('scenario = "demo/computed_torque"\nruns = 4\nband = 0.01\n'.encode("utf-16"))
    (tmp / "adir").mkdir()
    return {"EMPTY": str(tmp / "empty.toml"), "BROKEN": str(tmp / "broken.toml"), "UTF16": str(tmp / "utf16.toml"),
            "DIR": str(tmp / "adir"), "MISSING": str(tmp / "missing.toml")}


V = "zhao2010-rftsc"
INVOCATIONS = {
    "verify": [
        [], ["--runs", "10"], ["no_such_campaign_zz"], [V, "--runs", "abc"], [V, "--runs", "0"], [V, "--runs", "-5"],
        [V, "--runs", "1.5"], [V, "--seed", "-1"], [V, "--chunk-size", "0"], [V, "--band", "0"], [V, "--band", "nan"],
        [V, "--band", "-1"], [V, "--band", "inf"], [V, "--band", ""], [V, "--replay", "-1"], [V, "--replay", "100000"],
        [V, V, "--replay", "0"], [V, "--executor", "nope"], [V, "--no-such-option"], [V, "--plugin", "no_such_module_zz"],
        ["EMPTY"], ["BROKEN"], ["UTF16"], ["DIR"], ["MISSING"], [STUDY],
    ],
    "falsify": [
        [], ["no_such_zz"], ["corner-1d", "--budget", "0"], ["corner-1d", "--budget", "-1"], ["corner-1d", "--budget", "abc"],
        ["corner-1d", "--budget", "1.5"], ["corner-1d", "--batch", "0"], ["corner-1d", "--batch", "-3"],
        ["corner-1d", "--seed", "-1"], ["corner-1d", "--seed", "abc"], ["corner-1d", "--band", "nan"],
        ["corner-1d", "--band", "-1"], ["corner-1d", "--band", "0"], ["corner-1d", "--band", "inf"],
        ["corner-1d", "--searcher", "nope"], ["corner-1d", "--assume", "no such hypothesis"], ["corner-1d", "--replay", "-1"],
        ["corner-1d", "--replay", "5"], ["corner-1d", "--no-such-option"], ["corner-1d", "extra"],
        ["corner-1d", "--executor", "nope"], ["corner-1d", "--plugin", "no_such_module_zz"],
        ["EMPTY"], ["BROKEN"], ["UTF16"], ["DIR"], ["MISSING"],
    ],
    "tune": [
        [], ["MISSING"], ["DIR"], ["EMPTY"], ["BROKEN"], ["UTF16"], [CAMPAIGN_FILE], [SCENARIO_FILE],
        [STUDY, "--trials", "0"], [STUDY, "--trials", "-1"], [STUDY, "--trials", "abc"], [STUDY, "--trials", "1.5"],
        [STUDY, "--seed", "-1"], [STUDY, "--seed", "abc"], [STUDY, "--seed", "1e3"], [STUDY, "--executor", "nope"],
        [STUDY, "--no-such-option"], [STUDY, "extra"], [STUDY, "--plugin", "no_such_module_zz"], ["wang2024_ftdo"],
    ],
    "export": [
        [], ["demo/computed_torque"], ["no_such_zz", "--out", "OUT"], ["demo/computed_torque", "--out", "OUT", "--params", "nope"],
        ["demo/computed_torque", "--out", "OUT", "--case", "no_such_case"], ["demo/computed_torque", "--out", "OUT", "--name", "1bad"],
        ["demo/computed_torque", "--out", "OUT", "--name", ""], ["demo/computed_torque", "--out", "OUT", "--name", "a-b"],
        ["demo/computed_torque", "--out", "OUT", "--name", "a b"], ["demo/computed_torque", "--out", "OUT", "--no-such-option"],
        ["demo/computed_torque", "extra", "--out", "OUT"], ["demo/computed_torque", "--out", "OUT", "--plugin", "no_such_module_zz"],
        ["EMPTY", "--out", "OUT"], ["BROKEN", "--out", "OUT"], ["UTF16", "--out", "OUT"], ["DIR", "--out", "OUT"],
        ["MISSING", "--out", "OUT"], [CAMPAIGN_FILE, "--out", "OUT"], [STUDY, "--out", "OUT"],
        ["demo/computed_torque", "--out", "OUT", "--case", ""],
    ],
}
CASES = [(cmd, argv) for cmd, lists in INVOCATIONS.items() for argv in lists]


def test_at_least_twenty_malformed_invocations_of_each_command():
    assert {cmd: len(v) >= 20 for cmd, v in INVOCATIONS.items()} == dict.fromkeys(INVOCATIONS, True)


@pytest.mark.parametrize("cmd, argv", CASES, ids=[f"{c}:{' '.join(a) or '<none>'}" for c, a in CASES])
def test_malformed_invocation_exits_2_without_traceback_or_output(cmd, argv, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a default --out (out/...) lands here, where the test sees it
    files = _files(tmp_path / "in")
    out = tmp_path / "out"
    args = [files.get(a, str(out) if a == "OUT" else a) for a in argv]
    if cmd != "export" and "--out" not in args:
        args += ["--out", str(out)]
    if cmd in ("verify", "falsify", "tune") and "--no-such-option" not in args:
        args += ["--no-progress"]
    try:
        rc = main([cmd, *args])
    except SystemExit as exc:  # argparse's usage errors
        rc = exc.code
    cap = capsys.readouterr()
    text = cap.out + cap.err
    assert rc == 2, f"exit {rc}\n{text[-1500:]}"
    assert "Traceback" not in text and "error" in text.lower(), text[-1500:]
    written = [p for p in tmp_path.rglob("*") if not p.is_relative_to(tmp_path / "in")]
    assert not written, written


def test_tune_refuses_a_waive_naming_no_hypothesis_before_creating_its_folder(tmp_path, capsys):
    """A defect the corpus found: the study was checked only after the folder lock was taken,
    so a refused study left ``OUT/.lock`` behind."""
    text = Path(STUDY).read_text().replace('name = "mu4 >= sup|varpi|"', 'name = "no such hypothesis"')
    path = tmp_path / "study.toml"
    path.write_text(text)
    rc = main(["tune", str(path), "--out", str(tmp_path / "out"), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and "no such hypothesis" in err and "mu4 >= sup|varpi|" in err
    assert not (tmp_path / "out").exists()


def test_an_input_error_is_one_plain_line_on_stderr(tmp_path, capsys):
    """An error message is printed as it is: no console markup (``[/...]`` in a message would be
    a markup error, ``[x]`` would vanish), no wrapping (a long path stays whole), on stderr."""
    deep = tmp_path / ("d" * 60) / ("e" * 60)
    deep.mkdir(parents=True)
    path = deep / "study [bold] [x].toml"
    path.write_text('name = "s"\nscenario = \n')
    rc = main(["tune", str(path), "--out", str(tmp_path / "out"), "--no-progress"])
    cap = capsys.readouterr()
    assert rc == 2 and cap.out == ""
    assert str(path) in cap.err.splitlines()[0]
