"""benchmarks.voice_stt: its argument parsing and its "object heard" check (the
whisper runs themselves are covered by the speech tests)."""

from __future__ import annotations

import pytest

from benchmarks import voice_stt


def test_the_target_counts_as_heard_under_any_of_its_aliases() -> None:
    assert voice_stt.heard_target("Could you hand me the roll of tape?", "tape")
    assert voice_stt.heard_target("Pass me the Screw driver.", "screwdriver")
    assert not voice_stt.heard_target("Could you give me the combination range?", "wrench")
    assert not voice_stt.heard_target("Give me the tapestry.", "tape")  # whole words only


def test_seeds_and_prompt_sizes_are_comma_separated_integers() -> None:
    args = voice_stt.parse_args(["--seeds", "4,5", "--max-words", "150,190"])
    assert args.seeds == [4, 5] and args.max_words == [150, 190]
    with pytest.raises(SystemExit):
        voice_stt.parse_args(["--seeds", "four"])
