"""Which simulated object each perceived one is (sim.identity): the judge's reading of perception's names."""

import numpy as np
import pytest

from affordkb.sim.env import make_env
from affordkb.sim.identity import identify
from affordkb.sim.oracle import OracleRead, outside
from affordkb.sim.scene import SceneBuilder


@pytest.fixture(scope="module")
def env():
    b = SceneBuilder(seed=0)
    b.add("Mug", "mug0", xy=(-0.1, -0.15), yaw=0.0)
    b.add("Mug", "mug1", xy=(0.1, 0.15), yaw=0.0)
    b.add("Knife", "knife0", xy=(0.1, -0.15), yaw=0.0)
    e = make_env(b.build())
    e.settle()
    yield e
    e.close()


def at(env, name, dx=0.0):
    with outside("the test: where the object is"):
        return env.object_pose(name)[0] + (dx, 0.0, 0.0)


def test_perceptions_names_are_paired_with_the_objects_where_they_were_seen(env):
    """Perception called the far mug mug0: the judge measures its mug0 on the simulator's mug1."""
    seen = [("mug0", "Mug", at(env, "mug1", 0.02)), ("mug1", "Mug", at(env, "mug0", -0.02)),
            ("knife3", "Knife", at(env, "knife0")), ("cup0", "Cup", np.zeros(3))]
    with outside("the judge: which object each perceived one is"):
        names = identify(env, seen)
    assert names == {"mug0": "mug1", "mug1": "mug0", "knife3": "knife0"}  # no cup in the scene: none for cup0
    env.judged_names = names
    try:
        assert env.true_name("mug0") == "mug1" and env.true_name("bowl0") == "bowl0"
    finally:
        env.judged_names = {}


def test_a_detection_far_from_every_object_of_its_category_is_none_of_them(env):
    with outside("the judge"):
        assert identify(env, [("mug0", "Mug", np.array([0.25, 0.0, 0.85]))]) == {}  # 21 cm from mug1


def test_a_false_detection_far_away_does_not_take_a_real_objects_pair(env):
    """Nearest first would pair the far detection with nothing; the least sum of distances alone would give the
    mug seen 8 cm off mug1 to mug0 (0.41 m away), so that the false one 0.3 m off mug1 could have mug1."""
    ghost = at(env, "mug1") + (0.0, 0.3, 0.0)
    seen = [("mug0", "Mug", at(env, "mug1", 0.08)), ("mug7", "Mug", ghost)]
    with outside("the judge"):
        assert identify(env, seen) == {"mug0": "mug1"}


def test_identifying_is_an_oracle_read_in_a_perceived_run(env):
    env.perceived_run = True
    try:
        with pytest.raises(OracleRead):
            identify(env, [("mug0", "Mug", np.zeros(3))])
    finally:
        env.perceived_run = False
