:- use_module(library(semweb/rdf11), [rdf_global_term/2]).
:- use_module(library(occurs), [sub_term/2]).
:- use_module(fixture,
              [ begin_rdf_tests/3,
                end_rdf_tests/1
              ]).
:- use_module(graph, [in_scene/2]).
:- use_module(choice,
              [ method/2,
                admissible/4,
                acceptable/4,
                rejected/5,
                part_rejected/6,
                prospects/4,
                ranked/4,
                chosen_grasp/4,
                add_candidates/2,
                set_free/4,
                withdraw/2,
                drop_plan/1
              ]).
:- use_module(explain, [explain/2]).

fixture(t_choice, "akb:mug0 a akb:Mug ; akb:hasPart akb:mug0_handle, akb:mug0_body .
                   akb:mug0_handle a akb:Handle .  akb:mug0_body a akb:Body .
                   akb:knife0 a akb:Knife ; akb:hasPart akb:knife0_handle, akb:knife0_blade .
                   akb:knife0_handle a akb:Handle .  akb:knife0_blade a akb:Blade .").

explained_goal(Id, acceptable(p1, full, pouring, Id)).
explained_goal(Id-W, rejected(p1, full, pouring, Id, W)).
explained_goal(Id-W, rejected(p1, collision, pouring, Id, W)).

mug(Plan) :-
    rdf_global_term(
        [ candidate(1, akb:mug0, akb:mug0_body, s(0.95, 0.90), free(true, true)),
          candidate(2, akb:mug0, akb:mug0_handle, s(0.80, 0.60), free(true, true)),
          candidate(3, akb:mug0, akb:mug0_handle, s(0.90, 0.70), free(true, true)),
          candidate(4, akb:mug0, akb:mug0_handle, s(0.99, 0.99), free(true, false)),
          candidate(5, akb:mug0, akb:mug0_body, s(0.99, 0.2), free(false, false)),
          approach(1, v(1, 0, 0)), approach(2, v(-1, 0, 0)), approach(3, v(1, 0, 0)),
          approach(4, v(-1, 0, 0)), approach(5, v(0, 0, -1)),
          part_outward(akb:mug0_handle, v(1, 0, 0))
        ], Facts),
    add_candidates(Plan, Facts).

:- begin_tests(choice_methods).

test(methods_are_those_of_the_registry, Ms == [geometry, collision, com, full, 'full-no-com', 'full-no-rules']) :-
    findall(M, method(M, _), Ms).
test(full_criteria, C == [score(stable), collision(path), knowledge]) :-
    method(full, C).
test(no_com_ranks_by_geometry, C == [score(geom), collision(path), knowledge]) :-
    method('full-no-com', C).
test(geometry_asks_no_knowledge, C == [score(geom), collision(static)]) :-
    method(geometry, C).

:- end_tests(choice_methods).

:- begin_rdf_tests(choice, t_choice, [setup(mug(p1)), cleanup(drop_plan(p1))]).

test(full_takes_the_handle_from_outside, Id == 2) :-
    in_scene(t_choice, chosen_grasp(p1, full, pouring, Id)).
test(handle_from_the_body_side_is_rejected, [nondet, Why == through_body(akb:mug0_handle)]) :-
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
    in_scene(t_choice, ranked(p1, 'full-no-rules', pouring, Ids)).
test(no_com_ablation_keeps_the_knowledge, Ids == [2]) :-
    in_scene(t_choice, ranked(p1, 'full-no-com', pouring, Ids)).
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
    rdf_global_term(verdict(p1, pouring, akb:mug0, akb:mug0_handle, functional), Verdict),
    sub_term(G, Proof), G == Verdict.

:- end_rdf_tests(choice).

knife(Plan) :-
    rdf_global_term(
        [ candidate(1, akb:knife0, akb:knife0_blade, s(0.99, 0.99), free(true, true)),
          candidate(2, akb:knife0, akb:knife0_handle, s(0.70, 0.50), free(true, true)),
          approach(1, v(0, 0, -1)), approach(2, v(0, 0, -1))
        ], Facts),
    add_candidates(Plan, Facts).

:- begin_rdf_tests(choice_knife, t_choice, [setup(knife(p2)), cleanup(drop_plan(p2))]).

test(never_the_blade, Id == 2) :-
    in_scene(t_choice, chosen_grasp(p2, full, cutting, Id)).
test(blade_forbidden, [nondet, Why == forbidden_part(akb:knife0_blade)]) :-
    in_scene(t_choice, rejected(p2, full, cutting, 1, Why)).
test(geometry_takes_the_blade, Id == 1) :-
    in_scene(t_choice, chosen_grasp(p2, geometry, cutting, Id)).

:- end_rdf_tests(choice_knife).

unchecked(Plan) :-
    rdf_global_term(
        [ candidate(1, akb:mug0, akb:mug0_handle, s(0.90, 0.80), free(unchecked, unchecked)),
          candidate(2, akb:mug0, akb:mug0_handle, s(0.70, 0.50), free(true, true)),
          candidate(3, akb:mug0, akb:mug0_body, s(0.99, 0.99), free(unchecked, unchecked)),
          approach(1, v(-1, 0, 0)), approach(2, v(-1, 0, 0)), approach(3, v(0, 0, -1)),
          part_outward(akb:mug0_handle, v(1, 0, 0))
        ], Facts),
    add_candidates(Plan, Facts).

:- begin_rdf_tests(choice_lazy, t_choice, [setup(unchecked(p3)), cleanup(drop_plan(p3))]).

test(prospects_ignore_collisions, Ids == [1, 2]) :-
    in_scene(t_choice, prospects(p3, full, pouring, Ids)).
test(prospects_of_geometry_are_every_candidate, Ids == [3, 1, 2]) :-
    in_scene(t_choice, prospects(p3, geometry, pouring, Ids)).
test(admissible_is_not_acceptable_unchecked, [nondet]) :-
    in_scene(t_choice, admissible(p3, full, pouring, 1)),
    \+ in_scene(t_choice, acceptable(p3, full, pouring, 1)).
test(unchecked_is_the_reason, [nondet, Why == unchecked]) :-
    in_scene(t_choice, rejected(p3, full, pouring, 1, Why)).
test(the_knowledge_comes_before_unchecked, [nondet, Why = not_functional_part(_)]) :-
    in_scene(t_choice, rejected(p3, full, pouring, 3, Why)).
test(checked_clear_is_ranked_first, Ids == [1, 2]) :-
    set_free(p3, 1, true, true),
    in_scene(t_choice, ranked(p3, full, pouring, Ids)).
test(checked_colliding_is_not_ranked, Ids == [2]) :-
    set_free(p3, 1, true, false),
    in_scene(t_choice, ranked(p3, full, pouring, Ids)).
test(a_part_the_task_does_not_need, [Why == not_functional_part(akb:mug0_body)]) :-
    rdf_global_term(part_rejected(p3, full, pouring, akb:mug0, akb:mug0_body, Why0), G),
    in_scene(t_choice, G), rdf_global_term(Why, Why0).
test(the_functional_part_is_not_rejected_whole, [fail]) :-
    rdf_global_term(part_rejected(p3, full, pouring, akb:mug0, akb:mug0_handle, _), G),
    in_scene(t_choice, G).
test(geometry_rejects_no_part_whole, [fail]) :-
    rdf_global_term(part_rejected(p3, geometry, cutting, akb:knife0, akb:knife0_blade, _), G),
    in_scene(t_choice, G).
test(the_blade_is_rejected_whole_for_cutting, [Why == forbidden_part(akb:knife0_blade)]) :-
    rdf_global_term(part_rejected(p3, full, cutting, akb:knife0, akb:knife0_blade, Why0), G),
    in_scene(t_choice, G), rdf_global_term(Why, Why0).
test(withdrawn_is_no_candidate, Ids == [3, 2]) :-
    set_free(p3, 3, true, false),
    withdraw(p3, 1),
    in_scene(t_choice, ranked(p3, geometry, pouring, Ids)).
test(set_free_of_an_unknown_candidate, [error(existence_error(candidate, p3/9))]) :-
    set_free(p3, 9, true, true).
test(set_free_takes_booleans, [error(type_error(boolean, maybe))]) :-
    set_free(p3, 1, maybe, true).

:- end_rdf_tests(choice_lazy).

ties(Plan) :-
    rdf_global_term(
        [ candidate(1, akb:mug0, akb:mug0_handle, s(0.80, 0.60), free(unchecked, unchecked)),
          candidate(2, akb:mug0, akb:mug0_handle, s(0.80, 0.60), free(true, true)),
          approach(1, v(-1, 0, 0)), approach(2, v(-1, 0, 0)),
          part_outward(akb:mug0_handle, v(1, 0, 0))
        ], Facts),
    add_candidates(Plan, Facts).

:- begin_rdf_tests(choice_ties, t_choice, [setup(ties(p4)), cleanup(drop_plan(p4))]).

test(equal_scores_rank_by_id_whatever_was_checked_last, Ids == [1, 2]) :-
    set_free(p4, 1, true, true),
    in_scene(t_choice, ranked(p4, full, pouring, Ids)).

:- end_rdf_tests(choice_ties).
