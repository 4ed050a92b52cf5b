:- use_module(library(semweb/rdf11), [rdf_global_id/2]).
:- use_module(fixture,
              [ begin_rdf_tests/2,
                end_rdf_tests/1
              ]).
:- use_module(graph,
              [ in_scene/2,
                triple/3,
                resolve/2,
                resolve_individual/3,
                instance_of/2,
                local_name/2
              ]).

fixture(t_graph, "akb:wb0 a akb:WineBottle .  <http://example.org/s#cup7> a akb:Cup .").

:- begin_rdf_tests(graph, t_graph).

test(local_name_resolves_to_akb, I == akb:wb0) :-
    in_scene(t_graph, resolve(wb0, I)).
test(prefixed_name, I == akb:wb0) :-
    resolve('akb:wb0', I).
test(foreign_namespace_by_local_name, I == 'http://example.org/s#cup7') :-
    in_scene(t_graph, resolve(cup7, I)).
test(full_iri_stays, I == 'http://example.org/s#cup7') :-
    resolve('http://example.org/s#cup7', I).
test(subclass_reasoning, [nondet]) :-
    in_scene(t_graph, instance_of(akb:wb0, akb:'Bottle')).
test(label_resolution, T == akb:'PouringTask') :-
    resolve_individual(pour, akb:'Task', T).
test(scene_scope_hides_other_scenes, fail) :-
    in_scene(other_scene, triple(akb:wb0, _, _)).
test(local_name, L == mug0) :-
    rdf_global_id(akb:mug0, IRI),
    local_name(IRI, L).

:- end_rdf_tests(graph).
