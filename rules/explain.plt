:- use_module(fixture).

fixture("akb:knife0 a akb:Knife ; akb:hasPart akb:knife0_handle, akb:knife0_blade .
         akb:knife0_handle a akb:Handle .  akb:knife0_blade a akb:Blade .").

:- begin_tests(explain, [ setup((fixture(T), load_fixture(t_explain, T))), cleanup(drop_fixture(t_explain)) ]).

test(proof_mentions_forbidden_blade, [nondet]) :-
    in_scene(t_explain, explain(grasp_part(cutting, knife0, P), Proof)),
    P == 'https://w3id.org/affordkb#knife0_handle',
    Proof = [proof(grasp_part(_, _, _), rule(_))],
    sub_term(Leaf, Proof), Leaf == proof(triple('https://w3id.org/affordkb#CuttingTask',
                                                 'https://w3id.org/affordkb#prefersPart',
                                                 'https://w3id.org/affordkb#Handle'), triple), !.
test(proof_of_the_forbidden_part, [nondet]) :-
    in_scene(t_explain, explain(forbidden_part(cutting, knife0, P), Proof)),
    P == 'https://w3id.org/affordkb#knife0_blade',
    sub_term(Leaf, Proof), Leaf == proof(triple('https://w3id.org/affordkb#CuttingTask',
                                                 'https://w3id.org/affordkb#forbidsGrasping',
                                                 'https://w3id.org/affordkb#Blade'), triple), !.
test(same_answers_as_goal, Ps == Qs) :-
    in_scene(t_explain, findall(P, grasp_part(cutting, knife0, P), Ps)),
    in_scene(t_explain, findall(P, explain(grasp_part(cutting, knife0, P), _), Qs)).
test(fails_when_goal_fails, fail) :-
    in_scene(t_explain, explain(grasp_part(pouring, knife0, _), _)).

:- end_tests(explain).
