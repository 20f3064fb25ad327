import pytest

from auv_common.stamps import sec_to_time, time_to_sec


def test_time_roundtrip_clamp_and_carry():
    for s in (0.0, 1.5, 1234567.999999999, 17.25):
        assert time_to_sec(sec_to_time(s)) == pytest.approx(s, abs=1e-9)
    assert (sec_to_time(-3.0).sec, sec_to_time(-3.0).nanosec) == (0, 0)      # a stamp has no sign
    t = sec_to_time(4.9999999999)                                             # rounds up to the next second
    assert (t.sec, t.nanosec) == (5, 0)
