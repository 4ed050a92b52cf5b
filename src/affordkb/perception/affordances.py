"""Affordances, eq. (1): affordance(o_i, a_j) = sigma(sim(phi_v(o_i), phi_t(a_j)) - tau_a).

phi_v is pluggable. The default encodes the text of the object's (or part's) label with the grounding
encoder (the sentence model, or its lexical fallback) and phi_t the affordance's label and description.
When CLIP weights are on disk (AFFORDKB_CLIP), objects are scored by CLIP on their image crop instead
(parts keep the text encoder: their crops are too small for CLIP to see).
The KB's category knowledge is a prior: the likelihood written is 1 - (1 - prior)(1 - eq1), with prior
= affordance_prior when kb/objects.ttl lists the affordance for the category (or the part in it), else 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rdflib import RDF, URIRef

from affordkb.kb.knowledge import CategoryKnowledge
from affordkb.kb.namespace import AKB
from affordkb.kb.params import param
from affordkb.perception.objects import PerceivedObject


@dataclass(frozen=True)
class AffordanceScore:
    subject: str          # object or part name
    affordance: URIRef
    similarity: float     # sim(phi_v, phi_t)
    eq1: float            # sigma(sim - tau_a)
    prior: float
    likelihood: float     # what is compared with affordance_min


def sigmoid(x: float) -> float:
    return 1.0 / (1.0 + math.exp(-x))


class TextAffordanceEncoder:
    """phi_v from the label text, phi_t from the affordance's label and comment, one encoder for both."""

    def __init__(self, encoder, know: CategoryKnowledge) -> None:
        self.encoder = encoder
        self.know = know
        self.affordances = sorted(know.kb.subjects(RDF.type, AKB.Affordance))
        self.texts = [f"{know.label(a)}: {know.comment(a)}".strip(": ") for a in self.affordances]

    def similarities(self, subject_text: str) -> dict[URIRef, float]:
        sims = self.encoder.similarity([subject_text], self.texts)[0]
        return dict(zip(self.affordances, map(float, sims)))


class VisualAffordanceEncoder(TextAffordanceEncoder):
    """phi_v from CLIP on the object's image crop, phi_t from CLIP on the affordance texts."""

    def __init__(self, clip, text_encoder, know: CategoryKnowledge) -> None:
        super().__init__(text_encoder, know)
        self.clip = clip

    def object_similarities(self, frame, box) -> dict[URIRef, float]:
        sims = self.clip.object_similarities(frame, box, self.texts)
        return dict(zip(self.affordances, map(float, sims)))


def make_affordance_encoder(text_encoder, know: CategoryKnowledge, visual: str = "auto") -> TextAffordanceEncoder:
    """The visual (CLIP) encoder when asked for or when its weights are on disk, else the text encoder."""
    if visual in ("auto", "clip"):
        from affordkb.perception.clip_encoder import ClipAffordanceEncoder, ClipUnavailable

        try:
            return VisualAffordanceEncoder(ClipAffordanceEncoder(), text_encoder, know)
        except ClipUnavailable:
            if visual == "clip":
                raise
    return TextAffordanceEncoder(text_encoder, know)


def score_affordances(objects: list[PerceivedObject], phi: TextAffordanceEncoder,
                      know: CategoryKnowledge, frame=None) -> list[AffordanceScore]:
    """Eq. (1) with the category prior, for every object and part against every affordance."""
    tau, prior_p = param("tau_a"), param("affordance_prior")
    out = []
    for o in objects:
        subjects = [(o.name, o.label, know.object_affordances(o.category))]
        for p in o.parts:
            part_word = know.label(p.cls)
            subjects.append((p.name, f"{o.label} {part_word}", know.part_affordances(o.category, p.cls)))
        for k, (name, text, prior_set) in enumerate(subjects):
            visual = k == 0 and frame is not None and isinstance(phi, VisualAffordanceEncoder)
            sims = phi.object_similarities(frame, o.box) if visual else phi.similarities(text)
            for a, sim in sims.items():
                eq1 = sigmoid(sim - tau)
                prior = prior_p if a in prior_set else 0.0
                out.append(AffordanceScore(name, a, sim, eq1, prior, 1 - (1 - prior) * (1 - eq1)))
    return out
