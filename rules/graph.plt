:- use_module(fixture).

fixture("akb:wb0 a akb:WineBottle .  <http://example.org/s#cup7> a akb:Cup .").

:- begin_tests(graph, [ setup((fixture(T), load_fixture(t_graph, T))),
                        cleanup(drop_fixture(t_graph)) ]).

test(local_name_resolves_to_akb, I == 'https://w3id.org/affordkb#wb0') :-
    in_scene(t_graph, resolve(wb0, I)).
test(prefixed_name, I == 'https://w3id.org/affordkb#wb0') :-
    resolve('akb:wb0', I).
test(foreign_namespace_by_local_name, I == 'http://example.org/s#cup7') :-
    in_scene(t_graph, resolve(cup7, I)).
test(full_iri_stays, I == 'http://example.org/s#cup7') :-
    resolve('http://example.org/s#cup7', I).
test(subclass_reasoning, [nondet]) :-
    in_scene(t_graph, instance_of('https://w3id.org/affordkb#wb0', akb:'Bottle')).
test(label_resolution, T == 'https://w3id.org/affordkb#PouringTask') :-
    resolve_individual(pour, akb:'Task', T).
test(scene_scope_hides_other_scenes, fail) :-
    in_scene(other_scene, triple('https://w3id.org/affordkb#wb0', _, _)).
test(local_name, L == mug0) :-
    local_name('https://w3id.org/affordkb#mug0', L).

:- end_tests(graph).
