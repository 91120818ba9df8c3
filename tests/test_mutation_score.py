"""The mutation score of the default suite (tests/mutation/score.py) in the slow job:
every curated mutation must make the default suite fail."""

import importlib.util
import sys
from pathlib import Path

import pytest

SCORE = Path(__file__).with_name("mutation") / "score.py"


def _score_module():
    spec = importlib.util.spec_from_file_location("mutation_score", SCORE)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # its dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def test_the_mutation_list_is_curated_as_the_issue_asks():
    """At least 25 mutations, across control/, plants/, harness/ and models/*.xml, the
    compiled laws among them; each applies exactly once (checked by ``load``)."""
    muts = _score_module().load()
    assert len(muts) >= 25
    places = {m.file.split("/")[1] if m.file.startswith("smc_mj/") else m.file.split("/")[0] for m in muts}
    assert {"control", "plants", "harness", "models"} <= places, places
    compiled = ("super_twisting.py", "friction.py")  # the compiled twins of a law and a plant's law
    assert all(any(m.file.endswith(f) for m in muts) for f in compiled) and any(m.file.endswith(".xml") for m in muts)


@pytest.mark.slow
def test_every_curated_mutation_fails_the_default_suite(capsys):
    rc = _score_module().main([])
    out = capsys.readouterr().out
    print(out)
    assert rc == 0 and "= 100 % killed" in out, out[-4000:]
