"""The registry of the paper's studies: which experiments are the paper's, the figures' order,
the claims' numbers and slots."""

from ugvbench.experiment.spec import experiment_names
from ugvbench.report.studies import FIGURES, PAPER_EXPERIMENTS, SLOTS, STUDIES, is_paper


def test_every_project_spec_has_a_paper_study_and_others_the_generic_one():
    assert set(experiment_names()) == PAPER_EXPERIMENTS
    assert not is_paper("my-exp")


def test_the_figures_come_in_the_report_s_order_each_once():
    stems = [f.stem for f in FIGURES]
    assert stems == [
        "fig05-training-metrics",
        "fig06-return-all-methods",
        "fig07-critic-loss",
        "fig08-ugv-paths",
        "fig09-generalisation-1",
        "fig10-generalisation-2",
        "fig11-mobile-vs-fixed-bs",
        "extra-ga-hyperparameters",
        "extra-final-performance",
        "extra-validation-spread",
        "extra-ga-ablation",
        "extra-reward-sensitivity",
        "extra-ugv-scaling",
    ]
    # the paper's figures are the studies' figures, those beyond it their extras
    assert all(f.stem.startswith("fig") for s in STUDIES for f in s.figures)
    assert all(f.stem.startswith("extra-") for s in STUDIES for f in s.extras)


def test_each_claim_is_one_study_s_and_the_slots_number_them_in_turn():
    assert len({s.name for s in STUDIES}) == len(STUDIES)
    assert all(s.slot in SLOTS for s in STUDIES)
    numbers = {
        slot: sorted(c.number for s in STUDIES if s.slot == slot for c in s.claims)
        for slot in SLOTS
    }
    assert numbers == {"paper": list(range(1, 9)), "beyond": [9, 10, 11], "validation": []}
    # a claim names an experiment its study reads
    assert all(c.experiment in s.experiments for s in STUDIES for c in s.claims)
    # blocks are written from findings
    assert all(s.findings is not None for s in STUDIES if s.blocks or s.headline)
