"""affordkb: affordance-aware manipulation driven by an RDF knowledge base mirrored into SWI-Prolog."""

__version__ = "0.1.0"
