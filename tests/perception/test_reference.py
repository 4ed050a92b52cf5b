"""Reading which object an instruction means: the words after its noun, as rules/reference.pl takes them."""

from __future__ import annotations

import pytest

from affordkb.perception.reference import Where, phrase_after, side_of, where


@pytest.mark.parametrize("phrase, expected", [
    ("between the plate and the ramekin", Where("between", ("plate", "ramekin"))),
    ("next to the cookies box", Where("next_to", ("cookies box",))),
    ("from table center", Where("centre")),
    ("on the cookies box", Where("on", ("cookies box",))),
    ("on top of the wooden cabinet", Where("on", ("wooden cabinet",))),
    ("in the top layer of the wooden cabinet", Where("in", ("wooden cabinet",))),
    ("in the basket", Where("in", ("basket",))),
    ("on the stove", Where("on", ("stove",))),
    ("on the left", Where("side", ("left",))),
    ("at the front", Where("side", ("front",))),
    ("on the left plate", Where("on", ("left plate",))),
])
def test_a_phrase_is_read_as_a_place(phrase, expected):
    assert where(phrase) == expected


def test_words_that_describe_no_place_are_none():
    assert where("") is None
    assert where("with the red lid") is None


def test_the_phrase_is_what_follows_the_noun_up_to_the_next_action():
    text = "Pick the akita black bowl between the plate and the ramekin and place it on the plate"
    assert phrase_after(text, "akita black bowl") == "between the plate and the ramekin"
    assert phrase_after("pick up the black bowl on the stove and put it in the basket", "black bowl") == "on the stove"
    assert phrase_after("pick the mug", "bowl") == ""


def test_a_landmark_s_side_word_is_read_off_its_noun():
    assert side_of("left plate") == ("left", "plate")
    assert side_of("plate") == (None, "plate")
    assert side_of("left") == (None, "left")
