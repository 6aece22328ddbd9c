"""Run ids do not drift: every run of the committed paper bundles is the run its spec plans.

A run's id hashes everything it depends on (:func:`ugvbench.experiment.spec.run_id`): the
resolved environment, the method's resolved config, the seed, the budget and the package
version. A refactor of how configs are declared or resolved that changed one default, one
field's type or one key's name would change the ids, and the bundles' runs would no longer be
found, skipped or verified under them. This test plans each bundled experiment from its spec
(``experiments/`` for ``results/paper``, the version-1 specs kept beside ``results/paper-v1``)
and asks that every bundled run's id is the one planned for its (variant, method, seed).
"""

from pathlib import Path

import pytest

from ugvbench.evidence.bundle import BUNDLE_FILE, read_bundle, read_bundle_experiment
from ugvbench.experiment.spec import load_spec, plan_runs

ROOT = Path(__file__).resolve().parents[2]
#: each bundle and the folder of the specs its runs were planned from
SPECS = {
    "results/paper": ROOT / "experiments",
    "results/paper-v1": ROOT / "results/paper-v1/experiments",
}
CASES = [
    (bundle, name)
    for bundle in SPECS
    if (ROOT / bundle / BUNDLE_FILE).is_file()
    for name in read_bundle(ROOT / bundle)["experiments"]
]


@pytest.mark.parametrize(("bundle", "name"), CASES, ids=[f"{b}:{n}" for b, n in CASES])
def test_every_bundled_run_id_is_the_one_its_spec_plans(bundle: str, name: str) -> None:
    part = read_bundle_experiment(ROOT / bundle, name, tables=())  # manifests alone
    runs = part.runs + part.superseded
    assert runs, f"{bundle}: {name} holds no runs"
    spec = load_spec(str(SPECS[bundle] / f"{name}.toml"))
    seeds = 1 + max(int(m["seed"]) for m in runs)
    planned = {
        (r.variant, r.algorithm, r.seed, r.config.episodes): r.run_id
        for r in plan_runs(spec, "paper", seeds=seeds)
    }
    drifted = [
        f"{m['scenario']}/{m['algorithm']} seed {m['seed']}: stored {m['run_id']}, planned "
        f"{planned.get(key)}"
        for m in runs
        if planned.get(
            key := (m["scenario"], m["algorithm"], int(m["seed"]), m["run_config"]["episodes"])
        )
        != m["run_id"]
    ]
    assert not drifted, (
        f"{bundle}: {name}: {len(drifted)} of {len(runs)} ids drifted: {drifted[:3]}"
    )


def test_the_check_sees_a_changed_default() -> None:
    """The ids move with a method's resolved config: the test above would see a default
    changed by a refactor."""
    spec = load_spec(str(ROOT / "experiments/main-comparison.toml"))
    (before,) = plan_runs(spec, "paper", seeds=1, algorithms=["maddpg"])
    tweaked = spec.model_copy(deep=True)
    tweaked.scales["paper"].method_overrides["maddpg"] = {"gamma": 0.9501}
    (after,) = plan_runs(tweaked, "paper", seeds=1, algorithms=["maddpg"])
    assert before.run_id != after.run_id
