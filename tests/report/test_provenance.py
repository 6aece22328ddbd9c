"""What a report says it was made from."""

from ugvbench.report.provenance import locks


def test_the_lock_list_tells_matched_differing_and_unrecorded_runs():
    ok = {"file": "requirements.lock", "sha256": "a" * 64, "matches": True, "differs": []}
    off = {**ok, "sha256": "b" * 64, "matches": False, "differs": ["numpy: 2 installed", "x"]}
    line = locks([{"lock": ok}, {"lock": ok}, {"lock": off}, {}, {"lock": None}])
    assert line == (
        "no lock recorded (not run from a locked checkout) (2 runs); "
        "requirements.lock sha256 aaaaaaaaaaaa (2 runs); "
        "requirements.lock sha256 bbbbbbbbbbbb, but the installed packages differed "
        "(numpy: 2 installed, ...) (1 run)"
    )
    assert locks([]) == "-"
