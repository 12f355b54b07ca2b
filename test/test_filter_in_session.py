"""
The filter's cost in the node's session: the benchmark replays a bag and times what it says.

No timing is asserted (speed is the benchmark's to print); the oracle for what it timed is
the replay itself: every recorded command reproduced, every pose planned and filtered once.
"""

from pathlib import Path

from benchmarks.filter_in_session import measure

BAG = Path(__file__).resolve().parents[1] / 'bags' / 'ward_scan_ri_apf'


def test_the_session_replay_times_every_filter_call_and_cycle_and_still_matches():
    row = measure(str(BAG))
    assert row['replay_ok']
    assert row['filter_calls'] == row['cycle_calls'] > 1000
    assert row['filter_median_us'] > 0.0 and row['cycle_median_us'] > 0.0
    # between scans the tracks' velocities decay: nearly every pose brings a new set
    assert row['prepared_fraction'] > 0.5
    assert 20 <= row['obstacles_median'] <= 60
