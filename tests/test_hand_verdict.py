"""The hand's verdict on a grasp (scene.motion._hand_verdict) from its readings, without the
physics: what the robot counts as a grasp that held, by what its fingers sensed and when."""

import pytest

from scene.motion import _hand_verdict


def reading(holding: bool) -> dict:
    return {"holding": holding, "fingers_rad": [0.5, 0.6, 0.6] if holding else [1.5, 1.5, 1.5]}


def test_a_wash_lost_while_lowering_into_the_dishwasher_held():
    """gen-5-006 (`dishbot scenes generate --count 12 --seed 5`): the hand held the cup through
    the carry, over the dishwasher, and its fingers had closed on nothing at the release height;
    the cup lay in the dishwasher (+5), and the robot had counted a failed grasp and the cup
    lost. Lost after the carry, it fell into the dishwasher below the hand."""
    hand = {"after_lift": reading(True), "after_carry": reading(True), "before_release": reading(False)}
    assert _hand_verdict("WASH", hand) is True


@pytest.mark.parametrize("lost", ["after_lift", "after_carry"])
def test_a_wash_lost_before_it_was_over_the_dishwasher_failed(lost):
    hand = {"after_lift": reading(True), "after_carry": reading(True)}
    hand[lost] = reading(False)
    if lost == "after_lift":
        del hand["after_carry"]                     # (the motion stops at the first loss)
    assert _hand_verdict("WASH", hand) is False


def test_a_lift_must_hold_through_the_hold():
    assert _hand_verdict("LIFT", {"after_lift": reading(True), "after_hold": reading(True)}) is True
    assert _hand_verdict("LIFT", {"after_lift": reading(True), "after_hold": reading(False)}) is False
    assert _hand_verdict("LIFT", {"after_lift": reading(True)}) is False
