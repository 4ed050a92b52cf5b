:- use_module(fixture,
              [ begin_rdf_tests/2,
                end_rdf_tests/1
              ]).
:- use_module(graph, [in_scene/2]).
:- use_module(affordance, [affordance/2]).

fixture(t_aff, "akb:knife0 a akb:Knife ; akb:hasPart akb:knife0_handle, akb:knife0_blade .
                akb:knife0_handle a akb:Handle .  akb:knife0_blade a akb:Blade .
                akb:wb0 a akb:WineBottle ; akb:hasPart akb:wb0_neck .  akb:wb0_neck a akb:Neck .
                akb:box0 a akb:Box ; akb:affords akb:Openable .").

:- begin_rdf_tests(affordance, t_aff).

test(blade_cuts, [nondet]) :-
    in_scene(t_aff, affordance(knife0_blade, cutting)).
test(blade_not_graspable, fail) :-
    in_scene(t_aff, affordance(knife0_blade, grasp)).
test(handle_graspable_by_verb, [nondet]) :-
    in_scene(t_aff, affordance(knife0_handle, grasp)).
test(inherited_from_bottle, [nondet]) :-
    in_scene(t_aff, affordance(wb0_neck, pourable)).
test(observed, true(memberchk(akb:'Openable', As))) :-
    in_scene(t_aff, findall(A, affordance(box0, A), As)).
test(object_affordances_distinct) :-
    in_scene(t_aff, findall(A, affordance(knife0, A), As)),
    sort(As, Set), length(As, N), length(Set, N).

:- end_rdf_tests(affordance).
