:- module(akb_fixture,
          [ begin_rdf_tests/2,     % +Unit, +Fixture
            begin_rdf_tests/3,     % +Unit, +Fixture, +Options
            end_rdf_tests/1,       % +Unit
            load_fixture/2,        % +Scene, +Turtle
            drop_fixture/1         % +Scene
          ]).
/** <module> Throwaway scene graphs for plunit tests

A test unit loads its fixture triples, written as Turtle text, into a graph of its own and drops the
graph after; the knowledge graphs are loaded once. A .plt file states each fixture as a fact
`fixture(Scene, Turtle)` and opens a unit on it with begin_rdf_tests/2:

    fixture(t_objects, "akb:mug0 a akb:Mug ; akb:hasPart akb:mug0_handle .  akb:mug0_handle a akb:Handle .").

    :- begin_rdf_tests(objects, t_objects).

    test(parts, Ps == [akb:mug0_handle]) :-
        in_scene(t_objects, findall(P, has_part(mug0, P), Ps)).

    :- end_rdf_tests(objects).

In such a unit the head of a test names IRIs by prefix (`akb:mug0_handle`): Prefix:Local terms in a
test's options expand to full IRIs when the test is loaded, as rdf_meta/1 expands the arguments of a
predicate, so `==` still compares IRIs exactly.
*/
:- use_module(library(plunit),
              [ begin_tests/2,
                end_tests/1
              ]).
:- use_module(library(option), [select_option/3]).
:- use_module(library(error), [existence_error/2]).
:- use_module(library(semweb/rdf11),
              [ rdf_load/2,
                rdf_unload_graph/1,
                rdf_global_term/2
              ]).
:- use_module(library(semweb/turtle), []).      % rdf_load/2 reads Turtle only with this loaded
:- use_module(graph,
              [ kb_graph/1,
                scene_graph/2
              ]).

:- multifile user:load_kb/0.
:- multifile user:fixture/2.

:- dynamic rdf_unit_file/2.            % Unit, File: a unit of begin_rdf_tests/3 is being loaded from File

%!  user:fixture(?Scene, ?Turtle) is nondet.
%
%   Turtle is the text of the fixture named Scene, which a unit begun by begin_rdf_tests/2 on Scene
%   loads into the graph of Scene. Each .plt file states its own fixtures.

%!  begin_rdf_tests(+Unit, +Fixture) is det.
%
%   begin_rdf_tests/3 without options.
begin_rdf_tests(Unit, Fixture) :-
    begin_rdf_tests(Unit, Fixture, []).

%!  begin_rdf_tests(+Unit, +Fixture, +Options) is det.
%
%   Begin the plunit unit Unit (begin_tests/2 with Options) whose setup loads the fixture named
%   Fixture (fixture/2) into the graph of scene Fixture and whose cleanup drops that graph. A
%   setup(Goal) in Options runs once the fixture is loaded, a cleanup(Goal) before it is dropped.
%   The unit ends with end_rdf_tests/1.
begin_rdf_tests(Unit, Fixture, Options0) :-
    option_goal(setup, Options0, Setup, Options1),
    option_goal(cleanup, Options1, Cleanup, Options),
    begin_tests(Unit, [ setup(( akb_fixture:setup_fixture(Fixture), Setup )),
                        cleanup(( Cleanup, akb_fixture:drop_fixture(Fixture) ))
                      | Options ]),
    source_location(File, _),
    retractall(rdf_unit_file(_, File)),
    asserta(rdf_unit_file(Unit, File)).

%   option_goal(+Name, +Options0, -Goal, -Options): Goal is the Name(Goal) option of Options0, or true
%   if there is none, and Options the other options.
option_goal(Name, Options0, Goal, Options) :-
    Option =.. [Name, Goal0],
    (   select_option(Option, Options0, Options)
    ->  Goal = Goal0
    ;   Goal = true, Options = Options0
    ).

%!  end_rdf_tests(+Unit) is det.
%
%   End the unit begun by begin_rdf_tests/3.
end_rdf_tests(Unit) :-
    end_tests(Unit),
    retractall(rdf_unit_file(Unit, _)).

:- multifile user:term_expansion/2.

% In a unit of begin_rdf_tests/3, a test's options name IRIs by prefix: expand them as rdf_meta/1 would
% (user's term_expansion/2 runs before plunit's, in system).
user:term_expansion((test(Name, Options0) :- Body), (test(Name, Options) :- Body)) :-
    source_location(File, _),
    rdf_unit_file(_, File),
    rdf_global_term(Options0, Options).

setup_fixture(Scene) :-
    (   user:fixture(Scene, Turtle)
    ->  load_fixture(Scene, Turtle)
    ;   existence_error(fixture, Scene)
    ).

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
