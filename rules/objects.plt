:- use_module(fixture).

fixture("akb:mug0 a akb:Mug ; akb:hasPart akb:mug0_handle, akb:mug0_body .
         akb:mug0_handle a akb:Handle .  akb:mug0_body a akb:Body .
         akb:wb0 a akb:WineBottle .  akb:wb0_neck a akb:Neck ; akb:partOf akb:wb0 .").

:- begin_tests(objects, [ setup((fixture(T), load_fixture(t_objects, T))),
                          cleanup(drop_fixture(t_objects)) ]).

test(object_by_local_name) :-
    in_scene(t_objects, object(mug0)).
test(objects, Os == ['https://w3id.org/affordkb#mug0', 'https://w3id.org/affordkb#wb0']) :-
    in_scene(t_objects, findall(O, object(O), Os0)), msort(Os0, Os).
test(part_is_not_object, fail) :-
    in_scene(t_objects, object(mug0_handle)).
test(parts, Ps == ['https://w3id.org/affordkb#mug0_body', 'https://w3id.org/affordkb#mug0_handle']) :-
    in_scene(t_objects, findall(P, has_part(mug0, P), Ps0)), msort(Ps0, Ps).
test(part_of_inverse, [nondet, O == 'https://w3id.org/affordkb#wb0']) :-
    in_scene(t_objects, has_part(O, wb0_neck)).
test(category, [nondet, C == 'https://w3id.org/affordkb#WineBottle']) :-
    in_scene(t_objects, category(wb0, C)).
test(whole, O == 'https://w3id.org/affordkb#mug0') :-
    in_scene(t_objects, whole('https://w3id.org/affordkb#mug0_handle', O)).

:- end_tests(objects).
