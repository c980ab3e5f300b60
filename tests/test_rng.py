"""Random streams: stable, independent per purpose, made by our own code from raw bits."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from usdgaze.synth.rng import Stream, Streams, stream_key


def test_the_same_key_gives_the_same_numbers_however_they_are_asked_for():
    a = Stream(stream_key(7, "sh010", "hero", "states"))
    b = Stream(stream_key(7, "sh010", "hero", "states"))
    one_by_one = [a.uniform() for _ in range(600)]
    in_blocks = np.concatenate([b.uniforms(1), b.uniforms(299), b.uniforms(300)])
    np.testing.assert_array_equal(one_by_one, in_blocks)


def test_uniforms_are_the_top_53_bits_of_pcg64_raw_output():
    key = stream_key(1, "s", "c", "x")
    raw = np.random.PCG64(np.random.SeedSequence(key)).random_raw(8)
    expected = (raw >> np.uint64(11)).astype(float) / 2.0**53
    np.testing.assert_array_equal(Stream(key).uniforms(8), expected)


def test_every_name_in_the_key_changes_the_stream():
    base = Stream(stream_key(7, "sh010", "hero", "states")).uniforms(4)
    for key in [(8, "sh010", "hero", "states"), (7, "sh020", "hero", "states"),
                (7, "sh010", "villain", "states"), (7, "sh010", "hero", "drift")]:
        assert not np.array_equal(Stream(stream_key(*key)).uniforms(4), base)


def test_names_cannot_run_into_each_other():
    assert stream_key(1, "ab", "c", "s") != stream_key(1, "a", "bc", "s")


def test_streams_of_one_character_do_not_depend_on_use_of_the_others():
    quiet = Streams(3, "sh", "hero")
    busy = Streams(3, "sh", "hero")
    busy["drift"].uniforms(1000)
    np.testing.assert_array_equal(quiet["states"].uniforms(10), busy["states"].uniforms(10))


def test_normals_look_standard():
    x = Stream(stream_key(0, "s", "c", "n")).normals(20001)
    assert x.size == 20001
    assert abs(x.mean()) < 0.03 and abs(x.std() - 1.0) < 0.03


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=12), st.integers(0, 2**31 - 1))
def test_choice_never_picks_a_zero_probability_entry(weights, seed):
    p = np.asarray(weights)
    if p.sum() <= 0:
        p[0] = 1.0
    p = p / p.sum()
    s = Stream(stream_key(seed, "s", "c", "choice"))
    for _ in range(50):
        assert p[s.choice(p)] > 0
