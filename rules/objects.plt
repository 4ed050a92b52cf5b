:- use_module(library(semweb/rdf11), [rdf_global_id/2]).
:- use_module(fixture,
              [ begin_rdf_tests/2,
                end_rdf_tests/1
              ]).
:- use_module(graph, [in_scene/2]).
:- use_module(objects,
              [ object/1,
                has_part/2,
                category/2,
                whole/2
              ]).

fixture(t_objects, "akb:mug0 a akb:Mug ; akb:hasPart akb:mug0_handle, akb:mug0_body .
                    akb:mug0_handle a akb:Handle .  akb:mug0_body a akb:Body .
                    akb:wb0 a akb:WineBottle .  akb:wb0_neck a akb:Neck ; akb:partOf akb:wb0 .").

:- begin_rdf_tests(objects, t_objects).

test(object_by_local_name) :-
    in_scene(t_objects, object(mug0)).
test(objects, Os == [akb:mug0, akb:wb0]) :-
    in_scene(t_objects, findall(O, object(O), Os0)), msort(Os0, Os).
test(part_is_not_object, fail) :-
    in_scene(t_objects, object(mug0_handle)).
test(parts, Ps == [akb:mug0_body, akb:mug0_handle]) :-
    in_scene(t_objects, findall(P, has_part(mug0, P), Ps0)), msort(Ps0, Ps).
test(part_of_inverse, [nondet, O == akb:wb0]) :-
    in_scene(t_objects, has_part(O, wb0_neck)).
test(category, [nondet, C == akb:'WineBottle']) :-
    in_scene(t_objects, category(wb0, C)).
test(whole, O == akb:mug0) :-
    rdf_global_id(akb:mug0_handle, Handle),
    in_scene(t_objects, whole(Handle, O)).

:- end_rdf_tests(objects).
