"""What the plan-reasoning functions answer is pinned: the verb table must not change it.

The digest is of `tests.verb_behaviour`'s cases over a sample (20 plans of each family, spread
over the test split, and 300 random plans), computed from the code as it was before the verb
table. A change that is meant to change behaviour pins a new digest; to see
which cases changed, run the script against a checkout of the old code and this one and compare
the two files (its docstring says how).
"""

from planner.cache import dataset_dir
from tests.verb_behaviour import case_lines, digest

PINNED = "9a846db0add50c3db45ccdd20aaf7856312839562912361713c4f5a5abf300d5"


def test_scheduling_recovery_resume_goals_and_learned_names_answer_as_before():
    rows = case_lines([dataset_dir(0) / "test.jsonl"], per_family=20, random_count=300, runs_every=3)
    assert digest(rows) == PINNED
