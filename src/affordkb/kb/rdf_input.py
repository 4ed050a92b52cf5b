"""RDF text and files into triples: Turtle, N-Triples and JSON-LD, each either whole or a LoadError.

Input may come from an untrusted client, so parsing never reaches out of the document: a JSON-LD context
that is not inline (an IRI, a file, an @import) is refused before rdflib sees the document, and rdflib's
loader is closed for the whole parse besides. What a format's parser would drop without a word (a JSON-LD
@id that is no IRI, a key the context does not define, a named graph) is an error naming it. N-Triples
goes through pyoxigraph's parser: rdflib's grows its line buffer 2 KB at a time and matches it again from
the start each time, which makes a long literal quadratic (2 MB: 15 s).
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from decimal import Decimal
from pathlib import Path
from typing import Any

import pyoxigraph as ox
import rdflib.plugins.shared.jsonld.context as jsonld_context
from rdflib import RDF, BNode, Dataset, Graph, Literal, URIRef
from rdflib.exceptions import ParserError
from rdflib.graph import DATASET_DEFAULT_GRAPH_ID
from rdflib.namespace import XSD
from rdflib.parser import Parser
from rdflib.plugin import register
from rdflib.plugins.parsers.jsonld import Parser as JsonLDParser
from rdflib.plugins.parsers.notation3 import BadSyntax, RDFSink, SinkParser, TurtleParser, sfloat
from rdflib.plugins.shared.jsonld.context import Context

from affordkb.kb.errors import LoadError
from affordkb.kb.terms import Triple

FORMATS = {  # file suffix -> format
    ".ttl": "turtle", ".turtle": "turtle", ".nt": "nt", ".ntriples": "nt",
    ".jsonld": "json-ld", ".json": "json-ld",
}
_NAMES = {"turtle": "turtle", "ttl": "turtle", "nt": "nt", "ntriples": "nt", "json-ld": "json-ld", "jsonld": "json-ld"}
# JSON nesting (objects and arrays inside each other) a JSON-LD document may have. rdflib's parser recurses
# about three frames per level and Python stops at 1000: past ~300 levels it would fail somewhere inside.
# Scene graphs nest a handful of levels; the bound says so before any parser starts.
MAX_JSON_DEPTH = 64


def parse_rdf(path: str | Path | None = None, data: str | None = None, format: str | None = None) -> list[Triple]:
    """Triples of an RDF file or text (Turtle, N-Triples, JSON-LD), or a LoadError naming file and line."""
    source = str(path) if path is not None else "<data>"
    if format is None:
        if path is None:
            raise LoadError("give the format of RDF text: turtle, nt or json-ld")
        format = FORMATS.get(Path(path).suffix.lower())
        if format is None:
            raise LoadError(f"{source}: unknown file type {Path(path).suffix!r}; use .ttl, .nt or .jsonld")
    fmt = _NAMES.get(format.lower())
    if fmt is None:
        raise LoadError(f"{source}: unknown RDF format {format!r}; use turtle, nt or json-ld")
    if path is not None and not Path(path).is_file():
        raise LoadError(f"{source}: no such file")
    if fmt == "nt":
        return _ntriples(source, path, data)
    if fmt == "json-ld":
        return _jsonld(source, path, data)
    return _turtle(source, path, data)


# ---------------------------------------------------------------------- Turtle
# The base of Turtle text that brings none (@base): a relative IRI resolved against it is refused by name.
NO_BASE = "https://no-base.invalid/"  # .invalid is reserved (RFC 2606): no real IRI has it


def _no_relative_iris(source: str, triples: list[Triple]) -> list[Triple]:
    for t in triples:
        for term in t:
            if isinstance(term, URIRef) and str(term).startswith(NO_BASE):
                raise LoadError(f"{source}: the relative IRI <{str(term)[len(NO_BASE):]}> has no base: write a full "
                                "IRI, a prefixed name (akb:mug0), or give @base")
    return triples


# Literals as written. rdflib rewrites each literal it parses into its canonical form (normalize=True): "1."
# and "1"^^xsd:decimal both become "1", "+7" and 007 become "7", "1"^^xsd:boolean "true", so distinct terms of
# the file would reach the store and the mirror as one. These keep each literal's lexical form.
class _ExactSink(RDFSink):
    def newLiteral(self, s: str, dt: URIRef | None, lang: str | None) -> Literal:  # noqa: N802 - rdflib's name
        return Literal(s, datatype=dt, normalize=False) if dt else Literal(s, lang=lang)


_NUMBER_TAIL = re.compile(r"[-+0-9.eE]+\Z")  # a bare number token at the end of what was read
_BARE = {int: XSD.integer, Decimal: XSD.decimal, sfloat: XSD.double}


class _ExactSinkParser(SinkParser):
    """rdflib's Turtle reader, keeping a bare number's token (007, +7, 1.0E0) instead of its Python value."""

    def nodeOrLiteral(self, argstr: str, i: int, res: list) -> int:  # noqa: N802 - rdflib's name
        j = super().nodeOrLiteral(argstr, i, res)
        if j >= 0 and res and type(res[-1]) in _BARE:  # a number read just now (a bool is no int here)
            token = _NUMBER_TAIL.search(argstr[i:j])
            if token is not None:
                res[-1] = Literal(token.group(), datatype=_BARE[type(res[-1])], normalize=False)
        return j


class _ExactTurtleParser(TurtleParser):
    """rdflib's Turtle parser (TurtleParser.parse) with the sink and reader above."""

    def parse(self, source, graph: Graph, encoding: str | None = "utf-8", turtle: bool = True) -> None:
        if encoding not in (None, "utf-8"):
            raise ParserError(f"Turtle files are always utf-8 encoded, I was passed: {encoding}")
        sink = _ExactSink(graph)
        base = graph.absolutize(source.getPublicId() or source.getSystemId() or "")
        p = _ExactSinkParser(sink, baseURI=base, turtle=turtle)
        p.loadStream(source.getCharacterStream() or source.getByteStream())
        for prefix, namespace in p._bindings.items():
            graph.bind(prefix, namespace)


EXACT_TURTLE = "affordkb-exact-turtle"  # the format name Graph.parse knows it by
register(EXACT_TURTLE, Parser, __name__, "_ExactTurtleParser")


def _turtle(source: str, path: str | Path | None, data: str | None) -> list[Triple]:
    g = Graph()
    try:
        if path is not None:
            g.parse(str(path), format=EXACT_TURTLE)
        else:  # a client's text has no base: rdflib would resolve <x> against the server's working directory
            g.parse(data=data, format=EXACT_TURTLE, publicID=NO_BASE)
    except BadSyntax as e:
        why = getattr(e, "_why", None) or e.message
        raise LoadError(f"{source}:{e.lines + 1}: Turtle syntax error: {why}") from None
    except RecursionError:
        raise LoadError(f"{source}: Turtle nested too deeply ([ ] or ( ) inside each other past what the parser "
                        "can follow): write the inner nodes with names of their own") from None
    except (ParserError, ValueError, SyntaxError) as e:
        raise LoadError(f"{source}: Turtle: {e}") from None
    return _no_relative_iris(source, list(g))


# ---------------------------------------------------------------------- N-Triples
_OX_WHERE = re.compile(r"^Parser error (?:at|between) [^:]*: ")


def _ntriples(source: str, path: str | Path | None, data: str | None) -> list[Triple]:
    """pyoxigraph's N-Triples parser (linear), its terms made into rdflib's exactly as rdflib's parser makes them:
    a blank node label stands for one new node per document, "x"^^xsd:string is the plain "x"."""
    bnodes: dict[str, BNode] = {}
    iris: dict[str, URIRef] = {}  # an IRI recurs (predicates, classes, subjects): make each rdflib term once
    xsd_string = str(XSD.string)

    def iri(value: str) -> URIRef:
        u = iris.get(value)
        if u is None:
            u = iris[value] = URIRef(value)
        return u

    def term(t: Any) -> Any:
        if isinstance(t, ox.NamedNode):
            return iri(t.value)
        if isinstance(t, ox.BlankNode):
            return bnodes.setdefault(t.value, BNode())
        if isinstance(t, ox.Literal):
            if t.direction is not None:
                raise LoadError(f'{source}: "{t.value[:40]}"@{t.language}--{t.direction}: directional language '
                                "strings (RDF 1.2) are not supported")
            if t.language:
                return Literal(t.value, lang=t.language)
            dt = t.datatype.value
            if dt == xsd_string:
                return Literal(t.value)
            return Literal(t.value, datatype=iri(dt), normalize=False)  # as written
        raise LoadError(f"{source}: {str(t)[:80]}: triple terms (RDF 1.2) are not supported")

    try:
        if path is None:  # bytes: pyoxigraph takes a str it cannot convert (a lone surrogate) for a file object
            quads = ox.parse((data or "").encode("utf-8"), ox.RdfFormat.N_TRIPLES)
        else:
            quads = ox.parse(path=str(path), format=ox.RdfFormat.N_TRIPLES)
        return [(term(q.subject), term(q.predicate), term(q.object)) for q in quads]
    except SyntaxError as e:
        why = _OX_WHERE.sub("", str(e.msg))
        raise LoadError(f"{source}:{e.lineno}: N-Triples syntax error at column {e.offset}: {why}") from None
    except (ValueError, OSError) as e:  # text that is no Unicode (a lone surrogate), a file unreadable
        raise LoadError(f"{source}: N-Triples: {e}") from None


# ---------------------------------------------------------------------- JSON-LD
def _jsonld(source: str, path: str | Path | None, data: str | None) -> list[Triple]:
    """JSON-LD with inline contexts only, into the one default graph; nothing dropped without an error.

    A named graph (an @graph beside an @id) is refused rather than merged: its name would be lost, since a
    scene is one graph whose name is the scene's id.
    """
    try:
        text = Path(path).read_text(encoding="utf-8") if path is not None else (data or "")
        doc = json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as e:
        raise LoadError(f"{source}:{e.lineno}: JSON syntax error: {e.msg}") from None
    except RecursionError:
        raise LoadError(f"{source}: JSON nested too deeply (at most {MAX_JSON_DEPTH} levels)") from None
    except ValueError as e:  # no UTF-8, Infinity/NaN (below), or an integer past Python's digit limit
        raise LoadError(f"{source}: JSON: {e}") from None
    check_jsonld(doc, source)
    # A file's relative IRIs resolve against the file, as Turtle's do; text from a client has no base of its
    # own (the server's working directory is no base for it): a relative @id there is an error.
    base = Path(path).resolve().as_uri() if path is not None else None
    return jsonld_triples(doc, source, base)


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not JSON (JSON numbers are finite)")


def check_jsonld(doc: Any, source: str = "<data>") -> None:
    """Refuse a context that is not inline (anywhere, also nested, in arrays, in term definitions, @import),
    and nesting deeper than MAX_JSON_DEPTH. Walks the document without recursion."""
    stack: list[tuple[Any, int, str]] = [(doc, 1, "$")]
    while stack:
        node, depth, where = stack.pop()
        if depth > MAX_JSON_DEPTH:
            raise LoadError(f"{source}: JSON-LD nested too deeply at {where} (at most {MAX_JSON_DEPTH} levels of "
                            "objects and arrays)")
        if isinstance(node, dict):
            for key, value in node.items():
                if key == "@context":
                    for ctx in value if isinstance(value, list) else [value]:
                        if ctx is not None and not isinstance(ctx, dict):
                            raise LoadError(f"{source}: JSON-LD {where}.@context {ctx!r}: only inline contexts "
                                            "(JSON objects) are read; remote, file or other IRIs are refused")
                elif key == "@import":
                    raise LoadError(f"{source}: JSON-LD {where}.@import {value!r}: contexts are not imported; put "
                                    "the terms in the inline @context")
                stack.append((value, depth + 1, f"{where}.{key}"))
        elif isinstance(node, list):
            stack.extend((v, depth + 1, f"{where}[{i}]") for i, v in enumerate(node))


def jsonld_triples(doc: Any, source: str = "<data>", base: str | None = None) -> list[Triple]:
    """The triples of a parsed JSON-LD document (check_jsonld() first), rdflib's loader closed throughout."""
    dataset = _Sink()
    parser = _CheckedParser()
    try:
        with _loading_refused():
            parser.parse(doc, Context(base=base, version=1.1), dataset)
    except RecursionError:
        raise LoadError(f"{source}: JSON-LD nested too deeply") from None
    except LoadError:
        raise
    except Exception as e:  # noqa: BLE001 - rdflib's JSON-LD errors have no common base
        raise LoadError(f"{source}: JSON-LD: {type(e).__name__}: {e}") from None
    named = [(g.identifier, len(g)) for g in dataset.graphs() if g.identifier != DATASET_DEFAULT_GRAPH_ID and len(g)]
    if named:
        iri, n = named[0]
        raise LoadError(f"{source}: JSON-LD: the named graph {iri} holds {n} triple(s); a scene is one graph: put "
                        "its nodes at the top level, or in an @graph without @id")
    if parser.dropped:
        more = f" (and {len(parser.dropped) - 5} more)" if len(parser.dropped) > 5 else ""
        raise LoadError(f"{source}: JSON-LD: parts of the document make no triple and would be lost, so none "
                        "was read: " + "; ".join(parser.dropped[:5]) + more)
    out = list(dataset.default_graph)
    for s, p, o in out:  # @reverse of a literal makes a literal subject: no RDF triple
        if not isinstance(s, (URIRef, BNode)) or not isinstance(p, URIRef):
            raise LoadError(f"{source}: JSON-LD: {s.n3()} {p.n3()} {o.n3()[:80]}: the subject must be an IRI or a "
                            "blank node, the predicate an IRI")
    return out


class _Sink(Dataset):
    """A Dataset without the deprecation warning rdflib's JSON-LD parser makes by asking for default_context."""

    @property
    def default_context(self) -> Graph:
        return self.default_graph

    @default_context.setter
    def default_context(self, value: Graph) -> None:
        self.default_graph = value


class _CheckedParser(JsonLDParser):
    """rdflib's JSON-LD parser, noting each piece of the document that it drops where it makes no triple."""

    def __init__(self) -> None:
        super().__init__()
        self.dropped: list[str] = []

    def _to_rdf_id(self, context: Context, id_val: str):  # noqa: ANN202 - rdflib's signature
        node = super()._to_rdf_id(context, id_val)
        if node is None:
            self.dropped.append(f"the node {id_val!r} is not an absolute IRI (a space, a prefix the @context does "
                                "not define, or a relative IRI without @base)")
        return node

    def _add_to_graph(self, dataset, graph, context, node, topcontext=False):  # noqa: ANN001, ANN202
        if node is not None and (not isinstance(node, dict) or context.get_value(node) is not None):
            self.dropped.append(f"the value {_short(node)} stands where a node object must")
        return super()._add_to_graph(dataset, graph, context, node, topcontext)

    def _key_to_graph(self, dataset, graph, context, subj, key, obj, reverse=False, no_id=False):  # noqa: ANN001
        if not key.startswith("@") and obj is not None:
            term = context.terms.get(key)
            if term is None or (term.id is not None and not term.id.startswith("@")):  # a null term drops on purpose
                iri = term.id if term is not None else context.expand(key)
                if not iri:
                    self.dropped.append(f"the key {key!r} is neither a term of the @context nor an IRI")
                elif iri.startswith("_:"):
                    self.dropped.append(f"the key {key!r} names a blank node, which cannot be a predicate")
        super()._key_to_graph(dataset, graph, context, subj, key, obj, reverse, no_id)

    def _to_object(self, dataset, graph, context, term, node, inlist=False):  # noqa: ANN001, ANN202
        seen = len(self.dropped)
        out = super()._to_object(dataset, graph, context, term, node, inlist)
        if out is None and len(self.dropped) == seen and not _is_null(context, node):
            self.dropped.append(f"the value {_short(node)} (a language tag with a space, or a list in a list)")
        if isinstance(out, Literal) and out.datatype is not None and out.datatype != RDF.JSON:
            # A typed string value is a lexical form: kept as written (rdflib would write "1.0" as "1").
            lexical = context.get_value(node) if isinstance(node, dict) else node
            if isinstance(lexical, str) and lexical != str(out):
                out = Literal(lexical, datatype=out.datatype, normalize=False)
        return out


def _is_null(context: Context, node: Any) -> bool:
    if node is None or (isinstance(node, tuple) and node[0] is None):
        return True
    if isinstance(node, dict) and any(k in node for k in context.get_keys("@value")):
        return context.get_value(node) is None
    return False


def _short(v: Any) -> str:
    text = json.dumps(v, default=str)
    return text if len(text) <= 60 else text[:57] + "..."


# rdflib's JSON-LD context loader (Context._fetch_context -> source_to_json) opens any IRI or file a document
# names. check_jsonld() refuses such documents first; this closes the loader as well while affordkb parses,
# so a path into it that the check does not know of fetches nothing either. Other callers of rdflib in the
# process keep the loader (a context variable, so also per thread).
_refusing: ContextVar[bool] = ContextVar("affordkb_jsonld_loading_refused", default=False)
_rdflib_source_to_json = jsonld_context.source_to_json


def _guarded_source_to_json(source: Any, *args: Any, **kwargs: Any) -> Any:
    if _refusing.get():
        raise LoadError(f"JSON-LD: {source!r}: affordkb loads no remote or file contexts")
    return _rdflib_source_to_json(source, *args, **kwargs)


jsonld_context.source_to_json = _guarded_source_to_json


@contextmanager
def _loading_refused() -> Iterator[None]:
    token = _refusing.set(True)
    try:
        yield
    finally:
        _refusing.reset(token)


__all__ = ["FORMATS", "MAX_JSON_DEPTH", "check_jsonld", "jsonld_triples", "parse_rdf"]
