:- use_module(fixture).

fixture("akb:mug0 a akb:Mug ; akb:hasPart akb:mug0_handle, akb:mug0_body .
         akb:mug0_handle a akb:Handle .  akb:mug0_body a akb:Body .
         akb:knife0 a akb:Knife ; akb:hasPart akb:knife0_handle, akb:knife0_blade .
         akb:knife0_handle a akb:Handle .  akb:knife0_blade a akb:Blade .").

explained_goal(Id, acceptable(p1, full, pouring, Id)).
explained_goal(Id-W, rejected(p1, full, pouring, Id, W)).
explained_goal(Id-W, rejected(p1, collision, pouring, Id, W)).

mug(Plan) :-
    add_candidates(Plan,
        [ candidate(1, 'https://w3id.org/affordkb#mug0', 'https://w3id.org/affordkb#mug0_body', s(0.95, 0.90), free(true, true)),
          candidate(2, 'https://w3id.org/affordkb#mug0', 'https://w3id.org/affordkb#mug0_handle', s(0.80, 0.60), free(true, true)),
          candidate(3, 'https://w3id.org/affordkb#mug0', 'https://w3id.org/affordkb#mug0_handle', s(0.90, 0.70), free(true, true)),
          candidate(4, 'https://w3id.org/affordkb#mug0', 'https://w3id.org/affordkb#mug0_handle', s(0.99, 0.99), free(true, false)),
          candidate(5, 'https://w3id.org/affordkb#mug0', 'https://w3id.org/affordkb#mug0_body', s(0.99, 0.2), free(false, false)),
          approach(1, v(1, 0, 0)), approach(2, v(-1, 0, 0)), approach(3, v(1, 0, 0)),
          approach(4, v(-1, 0, 0)), approach(5, v(0, 0, -1)),
          part_outward('https://w3id.org/affordkb#mug0_handle', v(1, 0, 0))
        ]).

:- begin_tests(choice, [ setup((fixture(T), load_fixture(t_choice, T), mug(p1))),
                         cleanup((drop_plan(p1), drop_fixture(t_choice))) ]).

test(full_takes_the_handle_from_outside, Id == 2) :-
    in_scene(t_choice, chosen_grasp(p1, full, pouring, Id)).
test(handle_from_the_body_side_is_rejected, [nondet, Why == through_body('https://w3id.org/affordkb#mug0_handle')]) :-
    in_scene(t_choice, rejected(p1, full, pouring, 3, Why)).
test(path_collision_rejected_by_full, [nondet]) :-
    in_scene(t_choice, rejected(p1, full, pouring, 4, collides(path))).
test(geometry_takes_best_static_free_geom, Ids == [4, 1, 3, 2]) :-
    in_scene(t_choice, ranked(p1, geometry, pouring, Ids)).
test(collision_method_filters_paths, Ids == [1, 3, 2]) :-
    in_scene(t_choice, ranked(p1, collision, pouring, Ids)).
test(com_ranks_by_stability, Ids == [4, 1, 3, 2]) :-
    in_scene(t_choice, ranked(p1, com, pouring, Ids)).
test(no_rules_ablation_ranks_path_free_by_stability, Ids == [1, 3, 2]) :-
    in_scene(t_choice, ranked(p1, full_no_rules, pouring, Ids)).
test(no_com_ablation_keeps_the_knowledge, Ids == [2]) :-
    in_scene(t_choice, ranked(p1, full_no_com, pouring, Ids)).
test(rejected_is_not_acceptable) :-
    forall(( method(M, _), between(1, 5, Id) ),
           in_scene(t_choice, ( acceptable(p1, M, pouring, Id) -> \+ rejected(p1, M, pouring, Id, _)
                                ; rejected(p1, M, pouring, Id, _) ))).
test(explain_gives_the_goals_answers) :-
    forall(explained_goal(Template, Goal),
           ( in_scene(t_choice, findall(Template, Goal, Direct)),
             in_scene(t_choice, findall(Template, explain(Goal, _), Explained)),
             Direct == Explained )).
test(explained, [nondet]) :-
    in_scene(t_choice, explain(chosen_grasp(p1, full, pouring, Id), Proof)),
    Id == 2,
    sub_term(G, Proof), G == verdict(p1, pouring, 'https://w3id.org/affordkb#mug0',
                                     'https://w3id.org/affordkb#mug0_handle', functional).

:- end_tests(choice).

knife(Plan) :-
    add_candidates(Plan,
        [ candidate(1, 'https://w3id.org/affordkb#knife0', 'https://w3id.org/affordkb#knife0_blade', s(0.99, 0.99), free(true, true)),
          candidate(2, 'https://w3id.org/affordkb#knife0', 'https://w3id.org/affordkb#knife0_handle', s(0.70, 0.50), free(true, true)),
          approach(1, v(0, 0, -1)), approach(2, v(0, 0, -1))
        ]).

:- begin_tests(choice_knife, [ setup((fixture(T), load_fixture(t_choice_k, T), knife(p2))),
                               cleanup((drop_plan(p2), drop_fixture(t_choice_k))) ]).

test(never_the_blade, Id == 2) :-
    in_scene(t_choice_k, chosen_grasp(p2, full, cutting, Id)).
test(blade_forbidden, [nondet, Why == forbidden_part('https://w3id.org/affordkb#knife0_blade')]) :-
    in_scene(t_choice_k, rejected(p2, full, cutting, 1, Why)).
test(geometry_takes_the_blade, Id == 1) :-
    in_scene(t_choice_k, chosen_grasp(p2, geometry, cutting, Id)).

:- end_tests(choice_knife).
