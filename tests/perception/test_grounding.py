"""Language grounding onto ontology terms, with the sentence model from the wheel and the lexical fallback."""

import pytest

from affordkb.kb.namespace import AKB
from affordkb.kb.store import knowledge_graph


@pytest.fixture(scope="module", params=["sentence", "lexical"])
def grounder(request):
    from affordkb.perception.grounding import Grounder

    return Grounder(knowledge_graph(), encoder=request.param)


def test_the_sentence_model_is_the_one_in_the_wheel():
    from affordkb.perception.grounding import Grounder

    g = Grounder(knowledge_graph(), encoder="sentence")
    assert g.encoder_name == "all-MiniLM-L6-v2"
    sims = g.encoder.similarity(["coffee mug"], ["cup", "hammer"])[0]
    assert sims[0] > sims[1] + 0.2  # a real embedding, not a string match


@pytest.mark.parametrize("text, task, category, part", [
    ("grasp the coffee cup by its handle to pour", AKB.PouringTask, AKB.Cup, AKB.Handle),
    ("cut the bread with the knife", AKB.CuttingTask, AKB.Knife, None),
    ("put the wine bottle on the rack", AKB.PlaceInTask, AKB.WineBottle, None),
    ("pour with the mug", AKB.PouringTask, AKB.Mug, None),
    ("give me the mug", AKB.HandoverTask, AKB.Mug, None),
])
def test_instruction(grounder, text, task, category, part):
    i = grounder.instruction(text)
    assert (i.task and i.task.term) == task
    assert (i.category and i.category.term) == category
    assert (i.part.term if i.part else None) == part


@pytest.mark.parametrize("label, category", [
    ("coffee mug", AKB.Mug), ("wine bottle", AKB.WineBottle), ("butter", AKB.Butter), ("spatula", AKB.Spatula),
    ("cookie box", AKB.CookieBox), ("microwave", AKB.Microwave),
])
def test_detector_labels(grounder, label, category):
    assert grounder.best(label, "category").term == category


def test_nonsense_grounds_onto_nothing(grounder):
    assert grounder.best("xqzv", "category") is None


def test_sentence_model_knows_synonyms_the_lexicon_lacks():
    from affordkb.perception.grounding import Grounder

    kb = knowledge_graph()
    assert Grounder(kb, "sentence").best("tin can", "category").term == AKB.Can
    assert Grounder(kb, "lexical").best("tin can", "category") is None
