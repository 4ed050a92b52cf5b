:- use_module(fixture,
              [ begin_rdf_tests/2,
                end_rdf_tests/1
              ]).
:- use_module(graph, [in_scene/2]).
:- use_module(risk,
              [ collision_risk/3,
                max_risk/3,
                collision_free/2,
                risk_exceeded/2,
                replan_needed/2
              ]).

fixture(t_risk, "akb:bottle0 a akb:Bottle .  akb:cup1 a akb:Cup .  akb:plate2 a akb:Plate ; akb:collisionThreshold 0.5e0 .
                 akb:gripper a akb:Gripper ; akb:holds akb:bottle0 .
                 akb:r1 a akb:CollisionRisk ; akb:source akb:bottle0 ; akb:target akb:cup1 ;
                        akb:riskScore 0.85e0 ; akb:time 1.0e0 .
                 akb:r2 a akb:CollisionRisk ; akb:source akb:bottle0 ; akb:target akb:plate2 ;
                        akb:riskScore 0.9e0 ; akb:time 1.0e0 .
                 akb:r3 a akb:CollisionRisk ; akb:source akb:bottle0 ; akb:target akb:plate2 ;
                        akb:riskScore 0.2e0 ; akb:time 2.0e0 .").

:- begin_rdf_tests(risk, t_risk).

test(edge, [nondet, R =:= 0.85]) :-
    in_scene(t_risk, collision_risk(bottle0, cup1, R)).
test(latest_edge_counts, [nondet, R =:= 0.2]) :-
    in_scene(t_risk, collision_risk(bottle0, plate2, R)).
test(max_risk, [T, R] == [akb:cup1, 0.85]) :-
    in_scene(t_risk, max_risk(bottle0, T, R)).
test(replan, [nondet, Reason == risk(akb:cup1, 0.85, 0.8)]) :-
    in_scene(t_risk, replan_needed(bottle0, Reason)).
test(replan_enumerates_gripped, [nondet, O == akb:bottle0]) :-
    in_scene(t_risk, replan_needed(O, _)).
test(not_gripped_no_replan, fail) :-
    in_scene(t_risk, replan_needed(cup1, _)).
test(cup_not_free, fail) :-
    in_scene(t_risk, collision_free(cup1, scene)).
test(plate_free_with_own_threshold) :-
    in_scene(t_risk, collision_free(plate2, scene)).
test(free_by_scene_id) :-
    collision_free(plate2, t_risk).
test(exceeded_without_grip, [Reason == risk(akb:cup1, 0.85, 0.8)]) :-
    in_scene(t_risk, risk_exceeded(bottle0, Reason)).
test(no_edge_from_object_not_exceeded, fail) :-
    in_scene(t_risk, risk_exceeded(plate2, _)).

:- end_rdf_tests(risk).

fixture(t_risk_low, "akb:bottle0 a akb:Bottle .  akb:cup1 a akb:Cup .  akb:gripper akb:holds akb:bottle0 .
                     akb:gripper a akb:Gripper .
                     akb:r1 a akb:CollisionRisk ; akb:source akb:bottle0 ; akb:target akb:cup1 ; akb:riskScore 0.3e0 .").

:- begin_rdf_tests(risk_low, t_risk_low).

test(below_threshold_no_replan, fail) :-
    in_scene(t_risk_low, replan_needed(_, _)).
test(free) :-
    in_scene(t_risk_low, collision_free(bottle0, scene)).
test(below_threshold_not_exceeded, fail) :-
    in_scene(t_risk_low, risk_exceeded(bottle0, _)).

:- end_rdf_tests(risk_low).
