from auv_common.throttle import KindThrottle


def test_one_line_per_kind_per_period_with_the_count_held_back():
    lines, t = [], [0.0]
    th = KindThrottle(lines.append, period=5.0, clock=lambda: t[0])
    assert th("stale", "a") and th("future", "b")          # one kind does not hide another
    assert not th("stale", "c") and not th("stale", "d")
    t[0] = 5.0
    assert th("stale", "e") and th("future", "f")
    assert lines == ["a", "b", "e (and 2 more like it since the last such warning)", "f"]
