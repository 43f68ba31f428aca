"""A timed sequence's steps in virtual time: every time is in one step, and a
step's end is the same float whenever it is asked for, so that a timer kept
from an earlier look (the fast engine's) is the one the reference looks up
again (both found by the differential tests, as float rounding)."""

from hypothesis import example, given, settings
from hypothesis import strategies as st

from trlang.runtime.reference import Choice, timed_step

durations = st.lists(st.sampled_from([0.0, 0.1, 0.2, 0.25, 0.3, 1.0, 1.5]), min_size=1, max_size=4)


def choice_of(fired_at: float, steps: list[float | None]) -> Choice:
    return Choice(
        rule=None,
        bindings=(),
        fired_at=fired_at,
        values=[],  # type: ignore[arg-type]
        steps=tuple(((("a", i),), d) for i, d in enumerate(steps)),
    )


@settings(max_examples=400, deadline=None)
@example(-1.5, [0.1], True, [1.4])  # (a round's end and the next one's start: 1.4e-16 and 0.0)
@given(
    st.sampled_from([-1.5, -0.1, 0.0, 0.3, 4.5, 46.5, 1e6]),
    durations,
    st.booleans(),
    st.lists(st.floats(0, 30), min_size=1, max_size=6),
)
def test_a_step_ends_at_one_time_however_it_is_looked_at(start, steps, repeats, offsets):
    if repeats and sum(steps) <= 0:
        steps = [*steps[:-1], 0.5]
    sequence = choice_of(start, steps if repeats else [*steps, None])
    for offset in sorted(offsets):
        now = start + offset
        index, end = timed_step(sequence, now)
        if end is None:
            assert not repeats and index == len(steps)
            continue
        assert end > now
        # anywhere before that end, the same step with the very same end
        middle = (now + end) / 2
        for t in (now, middle, round(middle, 1), end - (end - now) / 1e6):
            if now <= t < end:
                assert timed_step(sequence, t) == (index, end)
        # and at its end, the next step
        after = timed_step(sequence, end)
        assert after != (index, end) and (after[1] is None or after[1] > end)


def test_the_steps_of_a_repeating_sequence_go_round():
    sequence = choice_of(4.5, [0.3, 0.1])
    now, seen = 4.5, []
    for _ in range(8):
        index, end = timed_step(sequence, now)
        seen.append(index)
        now = end
    assert seen == [0, 1] * 4
    assert abs(now - (4.5 + 8 * 0.2)) < 1e-9
