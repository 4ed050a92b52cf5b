:- use_module(fixture,
              [ begin_rdf_tests/2,
                end_rdf_tests/1
              ]).
:- use_module(graph, [in_scene/2]).
:- use_module(objects,
              [ object/1,
                has_part/2
              ]).
:- use_module(affordance, [affordance/2]).
:- use_module(risk, [collision_free/2]).
:- use_module(grasp,
              [ grasp_part/3,
                forbidden_part/3
              ]).

fixture(t_grasp, "akb:mug0 a akb:Mug ; akb:hasPart akb:mug0_handle, akb:mug0_body .
                  akb:mug0_handle a akb:Handle .  akb:mug0_body a akb:Body .
                  akb:cup0 a akb:Cup ; akb:hasPart akb:cup0_body, akb:cup0_rim .
                  akb:cup0_body a akb:Body .  akb:cup0_rim a akb:Rim .
                  akb:knife0 a akb:Knife ; akb:hasPart akb:knife0_handle, akb:knife0_blade .
                  akb:knife0_handle a akb:Handle .  akb:knife0_blade a akb:Blade .
                  akb:wb0 a akb:WineBottle ; akb:hasPart akb:wb0_body, akb:wb0_neck .
                  akb:wb0_body a akb:Body .  akb:wb0_neck a akb:Neck .
                  akb:box0 a akb:Box .").

:- begin_rdf_tests(grasp, t_grasp).

test(pouring_takes_handle, all(P == [akb:mug0_handle])) :-
    in_scene(t_grasp, grasp_part(pouring, mug0, P)).
test(pouring_without_handle_takes_body, all(P == [akb:cup0_body])) :-
    in_scene(t_grasp, grasp_part(pour, cup0, P)).
test(cutting_never_blade, all(P == [akb:knife0_handle])) :-
    in_scene(t_grasp, grasp_part(cutting, knife0, P)).
test(blade_forbidden, all(P == [akb:knife0_blade])) :-
    in_scene(t_grasp, forbidden_part(cutting, knife0, P)).
test(knife_cannot_pour, fail) :-
    in_scene(t_grasp, grasp_part(pouring, knife0, _)).
test(pick_bottle_by_body, all(P == [akb:wb0_body])) :-
    in_scene(t_grasp, grasp_part(pick_and_place, wb0, P)).
test(partless_object_is_its_own_part, P == akb:box0) :-
    in_scene(t_grasp, grasp_part(pick_and_place, box0, P)).
test(handover_leaves_handle, all(P == [akb:mug0_body])) :-
    in_scene(t_grasp, grasp_part(handover, mug0, P)).
test(paper_query, all(P == [akb:cup0_body])) :-   % Sec. III-B: object(cup0), hasPart(cup0, ?part), affordance(?part, grasp), collision_free(?part, scene)
    in_scene(t_grasp, ( object(cup0), has_part(cup0, P), affordance(P, grasp), collision_free(P, scene) )).
test(unknown_task, fail) :-
    in_scene(t_grasp, grasp_part(juggling, mug0, _)).

:- end_rdf_tests(grasp).
