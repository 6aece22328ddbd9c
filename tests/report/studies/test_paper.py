"""The context of the paper's claims: the reference policies per experiment and what the
policies do per comparison, as typed findings."""

from ugvbench.evidence.results import load_results
from ugvbench.report.studies import paper

from ..conftest import FIVE, REFERENCES


def test_the_findings_give_the_references_and_a_behaviour_table_per_variant(write_results):
    root = write_results("main-comparison", {**FIVE, **REFERENCES}, seeds=3)
    write_results("mobile-vs-fixed-bs", {"ga-maddpg": 5.0}, seeds=3)
    found = paper.findings(load_results(root, ["main-comparison", "mobile-vs-fixed-bs"]))
    (refs,) = found.references.values()  # mobile-vs-fixed-bs has no reference policy
    assert list(found.references) == ["main-comparison"]
    scores = {r.method: r for r in refs}
    assert set(scores) == set(REFERENCES) and all(r.score.n == 3 for r in refs)
    assert scores["scripted"].score.estimate > scores["zero"].score.estimate
    assert all(r.final_distance is not None for r in refs)
    labels = [t.label for t in found.behaviour]
    assert labels == [
        "main-comparison",
        "mobile-vs-fixed-bs (fixed-bs)",
        "mobile-vs-fixed-bs (mobile-bs)",
    ]
    main = found.behaviour[0]
    assert {b.method for b in main.rows} == set(FIVE) | set(REFERENCES)
    assert main.sources in (["evaluations"], ["paths"], ["evaluations", "paths"])
    # the blocks: the references' list, then a heading, table and note per behaviour table
    blocks = paper.blocks(found)
    assert len(blocks) == 2 + 3 * len(found.behaviour)
