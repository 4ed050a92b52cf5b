:- use_module(fixture,
              [ begin_rdf_tests/2,
                end_rdf_tests/1
              ]).
:- use_module(graph, [in_scene/2]).
:- use_module(regrasp, [turn_first/3]).
:- use_module(grasp, [grasp_part/3]).

fixture(t_regrasp, "akb:mug0 a akb:Mug ; akb:hasPart akb:mug0_handle, akb:mug0_body .
                    akb:mug0_handle a akb:Handle .  akb:mug0_body a akb:Body .
                    akb:cup0 a akb:Cup ; akb:hasPart akb:cup0_body, akb:cup0_rim .
                    akb:cup0_body a akb:Body .  akb:cup0_rim a akb:Rim .
                    akb:knife0 a akb:Knife ; akb:hasPart akb:knife0_handle, akb:knife0_blade .
                    akb:knife0_handle a akb:Handle .  akb:knife0_blade a akb:Blade .
                    akb:micro0 a akb:Microwave ; akb:hasPart akb:micro0_handle, akb:micro0_body .
                    akb:micro0_handle a akb:Handle .  akb:micro0_body a akb:Body .
                    akb:ShowingTask a akb:Task ; akb:prefersPart akb:Handle ; akb:forbidsGrasping akb:Body .").

:- begin_rdf_tests(regrasp, t_regrasp).

test(a_mug_is_turned_by_its_body_to_pour, all(P == [akb:mug0_body])) :-
    in_scene(t_regrasp, turn_first(pouring, mug0, P)).
% The body is what pouring takes from a cup: there is no other part to turn it by first.
test(a_cup_poured_by_its_body_is_not_turned_first, fail) :-
    in_scene(t_regrasp, turn_first(pouring, cup0, _)).
% A knife is placed by its handle, the part cutting needs too; its blade is never grasped.
test(a_knife_is_never_turned_by_its_blade, fail) :-
    in_scene(t_regrasp, turn_first(cutting, knife0, _)).
test(a_fixture_is_not_picked_up_to_turn_it, fail) :-
    in_scene(t_regrasp, turn_first(opening, micro0, _)).
test(handing_over_never_takes_the_handle_even_to_turn, fail) :-
    in_scene(t_regrasp, turn_first(handover, mug0, akb:mug0_handle)).
% A task that forbids the part a pick and place takes: the object may not be turned by it either.
test(a_part_the_task_forbids_is_not_grasped_even_to_turn, fail) :-
    in_scene(t_regrasp, turn_first(akb:'ShowingTask', mug0, _)).
test(the_showing_task_takes_the_handle, all(P == [akb:mug0_handle])) :-
    in_scene(t_regrasp, grasp_part(akb:'ShowingTask', mug0, P)).

:- end_rdf_tests(regrasp).
