"""The thesis ledger (smc_mj/data/ledger.toml): every reproduced cell has a verdict,
its ratio lies where the ledger says, and the thesis' orderings and figure cases hold or
fail in ours as recorded, on runs re-simulated here (tests/resim.py: every cell's and
claim's scenario, full length). The ``test_data_*`` checks read the ledger, the thesis'
tables and the golden records only (the golden suite holds the runs to those)."""

import dataclasses

import pytest
from resim import metrics as _resimulated

from smc_mj.errors import ConfigError
from smc_mj.harness.metrics import METRIC_NAMES
from smc_mj.scenario import list_scenarios, load_scenario
from smc_mj.studies import golden, ledger
from smc_mj.studies.reproduce import thesis_tables

CELLS, TRENDS = ledger.load()
TABLES = thesis_tables()
NAMES = {n for n, _ in list_scenarios()}


def _golden_metrics(name):
    return {k: v["value"] for k, v in golden.load(name)["metrics"].items()}


def _report_of_golden_runs(tmp_path, names) -> str:
    """The report page of run directories holding the scenarios' golden metrics."""
    import json

    from smc_mj.outputs.report import write_report

    dirs = []
    for name in names:
        d = tmp_path / name
        d.mkdir()
        (d / "metrics.json").write_text(
            json.dumps({"scenario": name, "description": name, "status": "ok", "metrics": _golden_metrics(name)})
        )
        dirs.append(d)
    return write_report(dirs, tmp_path / "r.html").read_text()


def test_data_every_cell_names_a_shipped_scenario_a_metric_and_a_thesis_number():
    assert len(CELLS) == 115
    for c in CELLS:
        assert c.scenario in NAMES and c.metric in METRIC_NAMES, c
        assert isinstance(ledger.thesis_value(TABLES, c.table, c.row, c.column), float), c
        assert c.definition and c.factor >= 1.0 and c.expect[0] < c.expect[1], c
        assert c.reason or not c.explained, c


def test_data_every_table_cell_a_scenario_claims_is_in_the_ledger():
    covered = {(c.table, c.row, c.column) for c in CELLS}
    for name in NAMES:
        mt = load_scenario(name)[0].metrics
        if mt.thesis_table:
            for col in mt.thesis_columns or {mt.thesis_column: None}:
                assert (mt.thesis_table, str(mt.thesis_row), col) in covered, (name, col)


def test_every_cell_is_where_the_ledger_says():
    rows = ledger.evaluate(CELLS, _resimulated, TABLES)
    off = [(r.cell.table, r.cell.row, r.cell.column, r.ratio) for r in rows if not r.expected]
    assert not off, off
    counts = {v: sum(r.verdict == v for r in rows) for v in ledger.VERDICTS}
    # ch. 2: explained by smc-mj fit table_2's evidence; ch. 4: within 2x at the settings
    # smc-mj fit table_4 recovered (sigma: another definition); ch. 5 at the settings of
    # smc-mj fit table_5: 19 within, u and the second-order DO's side slip explained, the
    # yaw-rate and output errors outside 2x by the loop's L2 bound (no setting reaches
    # both columns: tests/test_l2_bound.py), the DLC mu = 0.3 side slip by the amplitude
    assert counts == {"within factor": 54, "explained deviation": 61, "unexplained": 0}, counts
    # an explanation that no longer applies (ours came inside the factor) is stale
    assert all(not (1 / r.cell.factor <= r.ratio <= r.cell.factor) for r in rows if r.cell.explained)


def test_every_cell_scenario_re_simulated_is_inside_its_golden_bands():
    """The runs the ledger is checked against are the golden suite's: each re-simulated
    cell scenario lies inside every band of its golden record."""
    off = {}
    for name in sorted({c.scenario for c in CELLS}):
        rows = golden.compare({**_resimulated(name), "status": "ok"}, golden.load(name))
        off.update({(name, r[0]): r[1:] for r in rows if not r[3]})
    assert not off, off


def test_a_cell_that_moves_leaves_its_place():
    """The guard bites: a metric 30 % off today's value fails its cell."""
    c = min(
        (r for r in ledger.evaluate(CELLS, _golden_metrics, TABLES) if r.verdict == "explained deviation"),
        key=lambda r: r.ratio,
    ).cell  # far from the band
    ours = _golden_metrics(c.scenario)[c.metric]
    moved = ledger.evaluate([c], lambda _: {c.metric: 1.3 * ours}, TABLES)[0]
    assert not moved.expected
    inside = dataclasses.replace(c, factor=1e9)
    assert ledger.verdict(inside, moved.ratio) == "within factor"


@pytest.mark.parametrize("trend", TRENDS, ids=lambda t: f"{t.table}-{t.column}")
def test_the_thesis_orderings_hold_or_fail_as_recorded(trend):
    value = ledger.trend_value_of(CELLS, _resimulated, trend)
    assert ledger.trend_holds(trend, value) == trend.holds, [value(r) for r in trend.rows]
    assert trend.holds or trend.reason


def test_data_report_shows_the_ledger_for_the_runs_given(tmp_path):
    page = _report_of_golden_runs(tmp_path, [f"ch4_abs_case3_grade_{g}deg" for g in (10, 20, 30, 40, 50)])
    part = page.split("Thesis ledger</h2>")[1].split("<h2")[0]
    assert "15 within factor, 5 explained deviation, 0 unexplained" in part
    assert part.count("<tr><td>table_4_4</td>") == 20 + 3  # 20 cells, 3 orderings
    assert ">does not<" in part and "rises to 30 deg then falls" in part  # the slip error
    assert ">follows<" in part  # u falls with the gradient, as in the thesis


CLAIMS = ledger.claims()


def test_data_the_figure_cases_of_chapters_2_3_and_6_are_in_the_ledger():
    assert {c.figure for c in CLAIMS} == {
        "Fig. 2.7",
        "Sec. 2.7",
        "Fig. 3.5",
        "Fig. 3.8",
        "Sec. 3.8.2 case 3",
        "Fig. 6.4",
        "Fig. 6.5",
        "Sec. 6.8",
    }
    for c in CLAIMS:
        assert c.scenario in NAMES and c.versus in NAMES and c.metric in METRIC_NAMES, c
        assert c.holds or c.reason, c


@pytest.mark.parametrize("claim", CLAIMS, ids=lambda c: f"{c.figure}-{c.metric}-{c.scenario}")
def test_the_figure_cases_hold_or_fail_as_recorded(claim):
    ratio = ledger.claim_ratio(claim, _resimulated)
    assert ledger.claim_holds(claim, ratio) == claim.holds, ratio


def test_a_figure_case_bites():
    """The second-order filter's 5.8x improvement of the ch. 6 estimate would fail its
    claim if the two runs swapped; "consistent" fails at a 2.5x change."""
    c = next(c for c in CLAIMS if c.figure == "Fig. 6.5")
    a, b = _golden_metrics(c.scenario), _golden_metrics(c.versus)
    assert ledger.claim_holds(c, ledger.claim_ratio(c, {c.scenario: a, c.versus: b}.get))
    assert not ledger.claim_holds(c, ledger.claim_ratio(c, {c.scenario: b, c.versus: a}.get))
    w = next(c for c in CLAIMS if c.relation == "within")
    assert not ledger.claim_holds(w, 2.5) and not ledger.claim_holds(w, 0.4)
    with pytest.raises(ConfigError, match="claim.0.relation"):
        ledger.claims('[[claim]]\nrelation = "about"')


def test_data_the_report_shows_the_figure_cases(tmp_path):
    page = _report_of_golden_runs(tmp_path, ["ch6_ecp220_T10ms_order1", "ch6_ecp220_T10ms_order2"])
    part = page.split("Figure cases")[1].split("</table>")[0]
    assert "<td>Fig. 6.5</td>" in part and '<td class="pass">holds</td>' in part
    assert "0.1681" in part  # ub_e_tilde order 2 / order 1
