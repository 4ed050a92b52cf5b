"""Benchmark of RDF input: one long literal read as N-Triples and as Turtle, by affordkb and by rdflib.

Run:  .venv/bin/python bench/rdf_input.py [--mb 0.5 1 2] [--no-rdflib-nt]

Figures printed, per literal size: seconds to parse one triple whose literal has that many bytes, with
affordkb's parse_rdf (N-Triples through pyoxigraph; Turtle through rdflib) and with rdflib's own N-Triples
parser, whose time grows with the square of the line's length (it refills its line buffer 2 KB at a time
and matches it again from the start). Target: affordkb's N-Triples no slower than 3x its Turtle, at every size.
"""

from __future__ import annotations

import argparse
import time

from rdflib import Graph

from affordkb.kb.rdf_input import parse_rdf

LINE = '<https://w3id.org/affordkb#mug0> <http://www.w3.org/2000/01/rdf-schema#comment> "{}" .\n'


def best(fn, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mb", type=float, nargs="+", default=[0.5, 1.0, 2.0], help="literal sizes in MB")
    ap.add_argument("--no-rdflib-nt", action="store_true", help="skip rdflib's N-Triples parser (15 s at 2 MB)")
    args = ap.parse_args()
    print(f"command: .venv/bin/python bench/rdf_input.py --mb {' '.join(map(str, args.mb))}"
          + (" --no-rdflib-nt" if args.no_rdflib_nt else ""))
    print(f"  {'literal':>8} {'affordkb nt':>12} {'affordkb ttl':>13} {'nt/ttl':>7} {'rdflib nt':>10}")
    for mb in args.mb:
        text = LINE.format("x" * int(mb * 1_000_000))
        nt = best(lambda t=text: parse_rdf(data=t, format="nt"))
        ttl = best(lambda t=text: parse_rdf(data=t, format="turtle"))
        rdflib_nt = "skipped"
        if not args.no_rdflib_nt:
            rdflib_nt = f"{best(lambda t=text: Graph().parse(data=t, format='nt'), 1):.2f}s"
        print(f"  {mb:6.2f}MB {nt:11.3f}s {ttl:12.3f}s {nt / ttl:7.2f} {rdflib_nt:>10}")


if __name__ == "__main__":
    main()
