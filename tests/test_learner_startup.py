"""benchmarks/learner_startup.py: one measuring process, the report, bad arguments."""

import pytest

from benchmarks import learner_startup

pytestmark = pytest.mark.timeout(300)


def test_a_fresh_process_times_two_models_with_two_learners():
    result = learner_startup._child(2, "forkserver")
    assert len(result["build_s"]) == len(result["learn_s"]) == 2
    assert all(0 < s < 120 for s in result["build_s"] + result["learn_s"])


def test_the_report_gives_every_row_its_overhead_over_one_learner():
    def runs(first, second):
        return [{"build_s": [1.0, 0.0], "learn_s": [first - 1.0, second]}]

    record = {
        "provenance": {"command": "python -m benchmarks.learner_startup", "commit": "abc"},
        "repeats": 1,
        "results": {"forkserver K=1": runs(2.0, 0.1), "forkserver K=2": runs(4.5, 0.6), "spawn K=2": runs(7.0, 5.1)},
    }
    text = learner_startup.report(record)
    assert "| forkserver | 2 | 1.00 | 3.50 | 4.50 | +2.50 | 0.60 | +0.50 |" in text
    assert "| spawn | 2 | 1.00 | 6.00 | 7.00 | +5.00 | 5.10 | +5.00 |" in text


def test_bad_arguments(capsys):
    with pytest.raises(SystemExit):
        learner_startup.main(["--repeats", "0"])
    assert "--repeats must be at least 1, got 0" in capsys.readouterr().err
