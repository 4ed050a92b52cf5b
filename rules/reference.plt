:- use_module(fixture,
              [ begin_rdf_tests/2,
                end_rdf_tests/1
              ]).
:- use_module(graph, [in_scene/2]).
:- use_module(reference, [referent/3, position/4]).

% Two bowls, a plate, a ramekin, a cookie box; bowl1 stands between the plate and the ramekin, bowl0 on the box.
fixture(t_reference, "akb:bowl0 a akb:Bowl ; akb:position \"0.10 0.20 0.95\"^^akb:Vector3 ; akb:on akb:box0 .
                      akb:bowl1 a akb:Bowl ; akb:position \"0.00 -0.01 0.90\"^^akb:Vector3 .
                      akb:plate0 a akb:Plate ; akb:position \"0.00 0.15 0.90\"^^akb:Vector3 .
                      akb:ramekin0 a akb:Ramekin ; akb:position \"0.02 -0.20 0.90\"^^akb:Vector3 .
                      akb:box0 a akb:CookieBox ; akb:position \"0.10 0.20 0.88\"^^akb:Vector3 .").

% Stacks and a cabinet: perceived down to the table, what stands on a thing is within its box too.
fixture(t_reference_stacks, "akb:bowl2 a akb:Bowl ; akb:position \"-0.30 0.00 0.93\"^^akb:Vector3 ;
                                akb:dimensions \"0.16 0.16 0.10\"^^akb:Vector3 .
                      akb:ramekin1 a akb:Ramekin ; akb:position \"-0.31 0.01 0.92\"^^akb:Vector3 ;
                                   akb:dimensions \"0.07 0.07 0.04\"^^akb:Vector3 .
                      akb:cabinet0 a akb:Cabinet ; akb:position \"0.00 -0.60 1.00\"^^akb:Vector3 ;
                                   akb:dimensions \"0.30 0.20 0.20\"^^akb:Vector3 .
                      akb:bowl3 a akb:Bowl ; akb:position \"0.00 -0.60 1.05\"^^akb:Vector3 ;
                                akb:dimensions \"0.16 0.16 0.15\"^^akb:Vector3 ; akb:in akb:cabinet0 .
                      akb:bowl4 a akb:Bowl ; akb:position \"0.05 -0.60 1.00\"^^akb:Vector3 ;
                                akb:dimensions \"0.16 0.16 0.08\"^^akb:Vector3 ; akb:in akb:cabinet0 .").

:- begin_rdf_tests(reference, t_reference).

test(position_reads_the_perceived_vector, [true(X-Y-Z == 0.1-0.2-0.95)]) :-
    in_scene(t_reference, position(bowl0, X, Y, Z)).
test(the_bowl_between_the_plate_and_the_ramekin, all(O == [akb:bowl1])) :-
    in_scene(t_reference, referent(akb:'Bowl', between(plate0, ramekin0), O)).
test(the_bowl_on_the_cookie_box, all(O == [akb:bowl0])) :-
    in_scene(t_reference, referent(akb:'Bowl', on(box0), O)).
% bowl0 is nearer the box's centre, but it stands on the box: "next to" means the other one.
test(the_bowl_next_to_the_box_is_not_the_one_on_it, all(O == [akb:bowl1])) :-
    in_scene(t_reference, referent(akb:'Bowl', next_to(box0), O)).
test(the_bowl_next_to_the_ramekin, all(O == [akb:bowl1])) :-
    in_scene(t_reference, referent(akb:'Bowl', next_to(ramekin0), O)).
test(the_bowl_at_the_centre, all(O == [akb:bowl1])) :-
    in_scene(t_reference, referent(akb:'Bowl', centre, O)).
% Seen from behind the robot (x = -1, looking along +x), the bowl at y = 0.2 is on the left; seen from the far
% side of the table (x = 1, as LIBERO's instructions speak), it is on the right.
test(the_left_bowl_as_seen_from_the_robot, all(O == [akb:bowl0])) :-
    in_scene(t_reference, referent(akb:'Bowl', side(left, -1.0, 0.0), O)).
test(the_left_bowl_as_seen_from_across_the_table, all(O == [akb:ramekin0])) :-
    in_scene(t_reference, referent(akb:'Bowl', side(left, 1.0, 0.0), O)).
test(the_front_bowl_is_the_nearest_the_viewer, all(O == [akb:bowl1])) :-
    in_scene(t_reference, referent(akb:'Bowl', side(front, -1.0, 0.0), O)).
test(the_middle_bowl, all(O == [akb:bowl1])) :-
    in_scene(t_reference, referent(akb:'Bowl', side(middle, -1.0, 0.0), O)).
test(one_plate_has_no_side, fail) :-
    in_scene(t_reference, referent(akb:'Plate', side(left, -1.0, 0.0), _)).
test(no_bowl_is_in_the_plate, fail) :-
    in_scene(t_reference, referent(akb:'Bowl', in(plate0), _)).
% A ramekin is a bowl (kb/libero.ttl): it is not between the plate and itself.
test(a_landmark_is_not_its_own_referent, all(O == [akb:bowl1])) :-
    in_scene(t_reference, referent(akb:'Bowl', between(plate0, ramekin0), O)).

:- end_rdf_tests(reference).

:- begin_rdf_tests(reference_stacks, t_reference_stacks).

% Perceived down to the table, a bowl stacked on a ramekin has neither akb:on nor akb:above: it stands over it.
test(the_bowl_stacked_on_the_ramekin, all(O == [akb:bowl2])) :-
    in_scene(t_reference_stacks, referent(akb:'Bowl', on(ramekin1), O)).
% Both are within the cabinet's box as perceived; the one whose top stands over the cabinet's is on it.
test(the_bowl_in_the_cabinet_is_the_one_below_its_top, all(O == [akb:bowl4])) :-
    in_scene(t_reference_stacks, referent(akb:'Bowl', in(cabinet0), O)).
test(the_bowl_on_the_cabinet, all(O == [akb:bowl3])) :-
    in_scene(t_reference_stacks, referent(akb:'Bowl', on(cabinet0), O)).

:- end_rdf_tests(reference_stacks).
