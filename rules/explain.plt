:- use_module(library(semweb/rdf11), [rdf_global_term/2]).
:- use_module(library(occurs), [sub_term/2]).
:- use_module(fixture,
              [ begin_rdf_tests/2,
                end_rdf_tests/1
              ]).
:- use_module(graph, [in_scene/2]).
:- use_module(grasp,
              [ grasp_part/3,
                forbidden_part/3
              ]).
:- use_module(explain, [explain/2]).

fixture(t_explain, "akb:knife0 a akb:Knife ; akb:hasPart akb:knife0_handle, akb:knife0_blade .
                    akb:knife0_handle a akb:Handle .  akb:knife0_blade a akb:Blade .").

%   proves_triple(+Proof, +Triple): Triple (IRIs by prefix) is a leaf of Proof, read from the scope.
proves_triple(Proof, Triple0) :-
    rdf_global_term(Triple0, Triple),
    sub_term(Leaf, Proof), Leaf == proof(Triple, triple), !.

:- begin_rdf_tests(explain, t_explain).

test(proof_mentions_forbidden_blade, [nondet, P == akb:knife0_handle]) :-
    in_scene(t_explain, explain(grasp_part(cutting, knife0, P), Proof)),
    Proof = [proof(grasp_part(_, _, _), rule(_))],
    proves_triple(Proof, triple(akb:'CuttingTask', akb:prefersPart, akb:'Handle')).
test(proof_of_the_forbidden_part, [nondet, P == akb:knife0_blade]) :-
    in_scene(t_explain, explain(forbidden_part(cutting, knife0, P), Proof)),
    proves_triple(Proof, triple(akb:'CuttingTask', akb:forbidsGrasping, akb:'Blade')).
test(same_answers_as_goal, Ps == Qs) :-
    in_scene(t_explain, findall(P, grasp_part(cutting, knife0, P), Ps)),
    in_scene(t_explain, findall(P, explain(grasp_part(cutting, knife0, P), _), Qs)).
test(fails_when_goal_fails, fail) :-
    in_scene(t_explain, explain(grasp_part(pouring, knife0, _), _)).

:- end_rdf_tests(explain).
