"""The knowledge base: an RDF store (rdflib) whose every commit is mirrored into SWI-Prolog's rdf_db."""

from affordkb.kb.errors import KBError, LoadError, QueryError, ValidationError
from affordkb.kb.namespace import AKB, scene_graph_iri

__all__ = ["AKB", "KBError", "LoadError", "QueryError", "ValidationError", "scene_graph_iri"]
