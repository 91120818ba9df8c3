"""Every file the command line reads, fed whatever hypothesis makes of it: any bytes, other
encodings, truncations, deep nesting, a huge file, valid JSON of another shape, a real
record with a field removed or replaced. The command exits 0 (the content happened to be
valid) or 2 with one line naming the file, never with a traceback, and a refused input
writes nothing."""

import contextlib
import io
import json
import shutil
import sqlite3
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from smc_mj.cli import main
from smc_mj.errors import ConfigError
from smc_mj.scenario import SCENARIOS_DIR

FUZZ = settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
)
SHORT = ["--set", "duration=0.2", "--set", "metrics.window=[0.1,0.2]"]


def _cli(*argv) -> tuple[int, str]:
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        rc = main(["-q", *map(str, argv)])
    return rc, err.getvalue()


def _refused(rc: int, err: str, path: Path) -> None:
    """Exit 2, one line on stderr that names ``path``, no traceback."""
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and "Traceback" not in err, (rc, err)
    assert lines[0].startswith("smc-mj: ") and str(path) in lines[0], lines[0]


json_values = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=False) | st.integers() | st.text(max_size=8),
    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=8), kids, max_size=4),
    max_leaves=12,
)


def _damaged(text: str):
    """Strategies that damage ``text``: truncated, bytes flipped, another encoding."""
    data = text.encode()
    return st.one_of(
        st.integers(0, len(data) - 1).map(lambda i: data[:i]),
        st.tuples(st.integers(0, len(data) - 1), st.binary(min_size=1, max_size=4)).map(
            lambda t: data[: t[0]] + t[1] + data[t[0] + len(t[1]) :]
        ),
        st.sampled_from(["utf-16", "utf-32", "cp1252"]).map(lambda enc: ("# é\n" + text).encode(enc)),
        st.binary(max_size=600),
    )


def _deep(depth: int, kind: str) -> bytes:
    return ("x = " + "[" * depth + "]" * depth if kind == "toml" else "[" * depth + "]" * depth).encode()


# ---- the scenario file and the project file ----------------------------------------------------

SCENARIO = (SCENARIOS_DIR / "ch2_ude1_sin_tau1ms.toml").read_text()


@FUZZ
@given(data=_damaged(SCENARIO))
def test_a_damaged_scenario_file_is_one_line(tmp_path, data):
    f = tmp_path / "mine.toml"
    f.write_bytes(data)
    out = tmp_path / "out"
    shutil.rmtree(out, ignore_errors=True)
    rc, err = _cli("run", f, "--out", out, *SHORT)
    if rc not in (0, 1):  # a valid scenario ran (1: a check or its bound failed)
        _refused(rc, err, f)
        assert not out.exists()  # nothing written


@pytest.mark.parametrize(
    "data",
    [
        pytest.param(_deep(100_000, "toml"), id="nested-100000"),
        pytest.param(b"a = 1\n" + b"# " + b"x" * 20_000_000 + b"\n", id="huge-20MB"),
        pytest.param(b"\xff\xfe" + "duration = 1".encode("utf-16-le"), id="utf-16-bom"),
        pytest.param(b"", id="empty"),
    ],
)
def test_an_extreme_scenario_file_is_one_line(tmp_path, data):
    f = tmp_path / "mine.toml"
    f.write_bytes(data)
    _refused(*_cli("run", f, "--out", tmp_path / "out"), f)
    assert not (tmp_path / "out").exists()


@FUZZ
@given(data=_damaged('[tool.smc-mj]\nscenarios = ["scenarios"]\ngolden_dir = "golden"\nseeds = [1, 2]\n'))
def test_a_damaged_project_file_is_one_line(tmp_path, data, monkeypatch):
    (tmp_path / "pyproject.toml").write_bytes(data)
    monkeypatch.chdir(tmp_path)
    rc, err = _cli("golden", "--golden-dir", tmp_path / "nowhere", "ch2_ude1_sin_tau1ms")
    _refused(rc, err, Path("nowhere") if "no golden record" in err else Path("pyproject.toml"))


# ---- the records smc-mj wrote: report, golden, tune ---------------------------------------------


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """One run directory and one sweep directory, as smc-mj writes them."""
    root = tmp_path_factory.mktemp("written")
    assert _cli("run", "ch2_ude1_sin_tau1ms", "--out", root / "run", *SHORT)[0] == 0
    argv = ("sweep", "ch2_ude1_sin_tau1ms", "--vary", "controller.k=4.0,6.0", "--workers", "1")
    assert _cli(*argv, "--out", root / "sweep", *SHORT)[0] == 0
    return root


def _record_variants(path: Path):
    """Damaged bytes of the file, other JSON, or the real record with one field changed."""
    text = path.read_text()
    rec = json.loads(text)
    keys = sorted(rec) if isinstance(rec, dict) else []

    def replaced(kv):
        k, v = kv
        return json.dumps({**rec, k: v}).encode()

    variants = [_damaged(text), json_values.map(lambda v: json.dumps(v).encode())]
    if keys:
        variants += [
            st.sampled_from(keys).map(lambda k: json.dumps({x: y for x, y in rec.items() if x != k}).encode()),
            st.tuples(st.sampled_from(keys), json_values).map(replaced),
        ]
    return st.one_of(*variants)


def _report_of(tmp_path: Path, src: Path, name: str, data: bytes) -> None:
    d = tmp_path / "d"
    shutil.rmtree(d, ignore_errors=True)
    shutil.copytree(src, d)
    (d / name).write_bytes(data)
    page = tmp_path / "r.html"
    page.unlink(missing_ok=True)
    rc, err = _cli("report", d, "--out", page)
    if rc != 0:
        _refused(rc, err, d)
        assert not page.exists()


@FUZZ
@given(data=st.data())
def test_a_damaged_metrics_json_is_one_line_in_the_report(tmp_path, written, data):
    blob = data.draw(_record_variants(written / "run" / "metrics.json"))
    _report_of(tmp_path, written / "run", "metrics.json", blob)


@FUZZ
@given(name=st.sampled_from(["results.csv", "sweep.json", "units.json"]), data=st.data())
def test_a_damaged_sweep_directory_is_one_line_in_the_report(tmp_path, written, name, data):
    src = written / "sweep" / name
    if name == "results.csv":
        blob = data.draw(_damaged(src.read_text()) | st.text(max_size=300).map(str.encode))
    else:
        blob = data.draw(_record_variants(src))
    _report_of(tmp_path, written / "sweep", name, blob)


@FUZZ
@given(
    name=st.sampled_from(["margin.json", "tune.json", "compare.json"]),
    blob=json_values.map(lambda v: json.dumps(v).encode()) | st.binary(max_size=300),
)
def test_a_damaged_search_record_is_one_line_in_the_report(tmp_path, name, blob):
    d = tmp_path / "s"
    shutil.rmtree(d, ignore_errors=True)
    d.mkdir()
    (d / name).write_bytes(blob)
    _report_of(tmp_path, d, name, blob)


@settings(FUZZ, max_examples=15)
@given(data=st.data())
def test_a_damaged_golden_record_is_one_line_before_any_run(tmp_path, data):
    from smc_mj.studies import golden

    name = "ch2_ude1_sin_tau1ms"
    blob = data.draw(_record_variants(golden.record_path(name, golden.FAST_DIR)))
    d = tmp_path / "g"
    d.mkdir(exist_ok=True)
    (d / f"{name}.json").write_bytes(blob)
    rc, err = _cli("golden", "--fast", name, "--golden-dir", d)
    if rc not in (0, 1):  # a record that still reads: compared (in band, or out of it)
        _refused(rc, err, d / f"{name}.json")


def test_a_damaged_study_db_is_one_line(tmp_path):
    out = tmp_path / "t"

    def tune(trials: int) -> tuple[int, str]:
        argv = ["tune", "ch2_ude1_sin_tau1ms", *SHORT, "--param", "controller.k=2,8", "--objective", "rms_sigma"]
        return _cli(*argv, "--trials", trials, "--workers", "1", "--out", out)

    assert tune(1)[0] == 0
    db = out / "study.db"
    good = db.read_bytes()
    for blob in (b"garbage" * 100, b"SQLite format 3\x00" + b"\x00" * 500, good[:1000]):
        db.write_bytes(blob)
        _refused(*tune(2), db)
    db.unlink()
    with sqlite3.connect(db) as con:  # a database of something else
        con.execute("CREATE TABLE studies (x TEXT)")
    _refused(*tune(2), db)


@settings(max_examples=60, deadline=None)
@given(text=_damaged((Path(__file__).parents[1] / "smc_mj" / "data" / "ledger.toml").read_text()))
def test_a_damaged_ledger_is_a_config_error(text):
    from smc_mj.studies import ledger

    try:
        ledger._load(text.decode("utf-8", "replace"))
    except ConfigError as err:
        assert "\n" not in str(err)


def test_a_bug_shows_its_traceback_after_one_line_saying_so(monkeypatch):
    from smc_mj.cli import INTERNAL_ERROR, study

    def broken(args):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(study, "cmd_golden", broken)
    monkeypatch.setattr("smc_mj.cli.parser.cmd_golden", broken)
    rc, err = _cli("golden", "--fast")
    lines = err.splitlines()
    assert rc == INTERNAL_ERROR and "a bug in smc_mj" in lines[0] and "please report it" in lines[0]
    assert "Traceback" in lines[1] and "ZeroDivisionError: a bug" in err


def test_a_latin_1_scenario_and_a_truncated_metrics_json_are_one_line_each(tmp_path, written):
    f = tmp_path / "latin.toml"
    f.write_bytes(("# Regelung mit Störung\n" + SCENARIO).encode("cp1252"))
    rc, err = _cli("run", f, "--out", tmp_path / "o")
    _refused(rc, err, f)
    assert "is not UTF-8 text (byte 0xf6 at offset 17)" in err
    text = (written / "run" / "metrics.json").read_text()
    _report_of(tmp_path, written / "run", "metrics.json", text[: len(text) // 2].encode())
    rc, err = _cli("report", tmp_path / "d", "--out", tmp_path / "r.html")
    assert rc == 2 and "metrics.json: the run record is not valid JSON (" in err and "truncated?" in err
