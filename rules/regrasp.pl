:- module(akb_regrasp,
          [ turn_first/3            % +Task, ?Object, ?Part
          ]).
/** <module> Turning an object before the grasp a task needs

A person who finds a mug's handle walled in by its neighbours picks the mug up by its body, sets it down
turned so that the handle is free, and takes it by the handle then. This module says when that is allowed
and by which part; which turn frees the part is the planner's to find (src/affordkb/regrasp.py checks each
turn of the object with the same collision checks and rules as the grasp itself).
*/
:- use_module(grasp,
              [ grasp_part/3,
                forbidden_part/3
              ]).

%!  turn_first(+Task, ?Object, ?Part) is nondet.
%
%   When no grasp of the part Task needs is acceptable where Object stands, Object may be picked by Part,
%   set down turned and grasped again: Part is the part a pick and place takes (akb:PickAndPlaceTask's
%   grasp part, so the object must be one that can be placed, not a fixture), it is not the part Task
%   needs, and Task does not forbid grasping it.
turn_first(Task, Object, Part) :-
    grasp_part(Task, Object, Functional),
    grasp_part(akb:'PickAndPlaceTask', Object, Part),
    Part \== Functional,
    \+ forbidden_part(Task, Object, Part).
