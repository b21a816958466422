"""The bad-input matrix (tests/bad_inputs.py): every case ends cleanly, as a user would want.

One test per case: a bad photo, map, mask, model, shard or option is refused in one line
naming it (usage errors exit 2 before any work, bad inputs exit 1 with the rest of the batch
finished); unusual but good inputs give their outputs; nothing ends in a traceback.
"""

import pytest

from relief.logs import third_party_quiet

from bad_inputs import all_cases, judge

pytestmark = pytest.mark.slow
CASES = all_cases()


@pytest.mark.parametrize("case", CASES, ids=[case.id for case in CASES])
def test_case_ends_cleanly(case, tmp_path):
    with third_party_quiet(verbose=False):
        outcome, seen = judge(case, tmp_path)
    assert outcome == "clean", f"{case.id}: {outcome}\n{seen}"
