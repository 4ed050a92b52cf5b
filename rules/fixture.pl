:- module(akb_fixture,
          [ load_fixture/2,        % +Scene, +Turtle
            drop_fixture/1         % +Scene
          ]).
/** <module> Throwaway scene graphs for plunit tests

A test unit loads its fixture triples, written as Turtle text, into a graph of its own and drops the
graph after; the knowledge graphs are loaded once.
*/
:- use_module(library(semweb/rdf11)).
:- use_module(library(semweb/turtle)).
:- use_module(graph).

:- multifile user:load_kb/0.

%!  load_fixture(+Scene, +Turtle) is det.
%
%   Load the Turtle text (prefix akb: predeclared) into the graph of Scene, after the knowledge graphs.
load_fixture(Scene, Turtle) :-
    (   kb_graph(_) -> true ; user:load_kb ),
    scene_graph(Scene, Graph),
    rdf_unload_graph(Graph),
    string_concat("@prefix akb: <https://w3id.org/affordkb#> .\n", Turtle, Text),
    setup_call_cleanup(open_string(Text, In),
                       rdf_load(In, [graph(Graph), format(turtle), silent(true)]),
                       close(In)).

%!  drop_fixture(+Scene) is det.
%
%   Remove the graph of Scene.
drop_fixture(Scene) :-
    scene_graph(Scene, Graph),
    rdf_unload_graph(Graph).
