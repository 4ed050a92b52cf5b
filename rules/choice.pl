:- module(akb_choice,
          [ method/2,              % ?Method, ?Criteria
            candidate/6,           % ?Plan, ?Id, ?Object, ?Part, ?Scores, ?Free
            approach/3,            % ?Plan, ?Id, ?Vector
            part_outward/3,        % ?Plan, ?Part, ?Vector
            admissible/4,          % +Plan, +Method, +Task, ?Id
            acceptable/4,          % +Plan, +Method, +Task, ?Id
            rejected/5,            % +Plan, +Method, +Task, ?Id, -Why
            part_rejected/6,       % +Plan, +Method, +Task, +Object, +Part, -Why
            prospects/4,           % +Plan, +Method, +Task, -Ids
            ranked/4,              % +Plan, +Method, +Task, -Ids
            chosen_grasp/4,        % +Plan, +Method, +Task, -Id
            through_body/2,        % +Plan, ?Id
            add_candidates/2,      % +Plan, +Facts
            set_free/4,            % +Plan, +Id, +Static, +Path
            withdraw/2,            % +Plan, +Id
            drop_plan/1            % +Plan
          ]).
/** <module> Choosing among grasp candidates

The grasp planner asserts its candidates as facts, one plan at a time:

  - candidate(Plan, Id, Object, Part, s(Geom, Stable), free(Static, Path)): Part is the part's IRI (or
    the object's, for an object without parts); Geom is s_geom, Stable is s_stable of eq. 3; Static and
    Path say whether the hand is collision-free at the grasp, and along the approach and lift: true,
    false, or unchecked while the planner has not checked it.
  - approach(Plan, Id, v(X, Y, Z)): the direction the hand moves in to grasp.
  - part_outward(Plan, Part, v(X, Y, Z)): for a handle, the direction it sticks out of the body.

Collision checks are the planner's expensive step, so it asks first which candidates a method would take
if their paths were clear (prospects/4, best first), checks those in that order and tells the result
(set_free/4), until ranked/4 holds enough: the best acceptable candidates are then those of every
candidate checked, without checking most of them.

The methods the task runs compare differ only in the criteria method/2 gives them, so they share one code
path. The methods and their criteria are data, kb/methods.json, which the Python side reads too.
*/
:- use_module(library(lists), [member/2]).
:- use_module(library(pairs), [pairs_values/2]).
:- use_module(library(error),
              [ domain_error/2,
                existence_error/2,
                must_be/2
              ]).
:- use_module(library(http/json), [json_read_dict/3]).
:- use_module(graph, [instance_of/2]).
:- use_module(grasp,
              [ grasp_part/3,
                forbidden_part/3
              ]).
:- use_module(params, [param/2]).

:- dynamic candidate/6, approach/3, part_outward/3, verdict/5, is_handle/3, plan_param/3.

%!  candidate(?Plan, ?Id, ?Object, ?Part, ?Scores, ?Free) is nondet.
%
%   Candidate Id of Plan grasps Part of Object; Scores is s(Geom, Stable) and Free is
%   free(Static, Path), as add_candidates/2 asserted them.

%!  approach(?Plan, ?Id, ?Vector) is nondet.
%
%   The hand moves along Vector, v(X, Y, Z), to grasp candidate Id of Plan.

%!  part_outward(?Plan, ?Part, ?Vector) is nondet.
%
%   Handle Part sticks out of its body along Vector, v(X, Y, Z), in Plan.

%   registry_methods(+RulesDir, -Clauses): method/2 clauses from kb/methods.json beside RulesDir; a
%   method without criteria of its own (its "planner" is another's) makes none.
registry_methods(Dir, Clauses) :-
    directory_file_path(Dir, '../kb/methods.json', File),
    setup_call_cleanup(open(File, read, In, [encoding(utf8)]),
                       json_read_dict(In, Registry, [value_string_as(atom)]),
                       close(In)),
    findall(method(Name, Criteria),
            ( member(M, Registry.methods),
              get_dict(criteria, M, C),
              Name = M.name,
              criteria(C, Criteria)
            ),
            Clauses).

%   criteria(+Dict, -Criteria): {"score": S, "collision": K, "knowledge": B} as method/2's list; a value
%   out of its domain is an error when this file loads.
criteria(C, [score(Score), collision(Check)|Knowledge]) :-
    Score = C.score,
    must_be(oneof([geom, stable]), Score),
    Check = C.collision,
    must_be(oneof([static, path]), Check),
    must_be(boolean, C.knowledge),
    (   C.knowledge == true
    ->  Knowledge = [knowledge]
    ;   Knowledge = []
    ).

%!  method(?Method, ?Criteria) is nondet.
%
%   Criteria of a planning method: the score it ranks by (score(geom) or score(stable)), the collision
%   check it trusts (collision(static) or collision(path)) and whether it asks the knowledge base
%   (knowledge). Method is the name users type and trial rows record, e.g. full or 'full-no-com'. The
%   clauses are made when this file loads, one per method of kb/methods.json that has criteria of its
%   own (full-no-monitor plans as full does, so it is none).
:- prolog_load_context(directory, Dir),
   registry_methods(Dir, Clauses),
   compile_aux_clauses(Clauses).

%!  admissible(+Plan, +Method, +Task, ?Id) is nondet.
%
%   Candidate Id passes every check Method makes for Task but the collision check: the part and the
%   approach are right, whether or not the hand's path is clear.
admissible(Plan, Method, Task, Id) :-
    method(Method, Criteria),
    candidate(Plan, Id, Object, Part, _, _),
    knowledge_ok(Criteria, Plan, Task, Id, Object, Part).

knowledge_ok(Criteria, Plan, Task, Id, Object, Part) :-
    (   memberchk(knowledge, Criteria)
    ->  knowledge_accepts(Plan, Task, Id, Object, Part)
    ;   true
    ).

%!  acceptable(+Plan, +Method, +Task, ?Id) is nondet.
%
%   Candidate Id passes every check Method makes for Task: it is admissible and its hand is clear where
%   Method looks (at the grasp, or along the approach and lift too).
acceptable(Plan, Method, Task, Id) :-
    method(Method, Criteria),
    candidate(Plan, Id, Object, Part, _, free(Static, Path)),
    collision_ok(Criteria, Static, Path),
    knowledge_ok(Criteria, Plan, Task, Id, Object, Part).

collision_ok(Criteria, Static, Path) :-
    (   memberchk(collision(path), Criteria)
    ->  Static == true, Path == true
    ;   Static == true
    ).

% The functional part for the task, not a forbidden one, and not reached through the body.
knowledge_accepts(Plan, Task, Id, Object, Part) :-
    part_verdict(Plan, Task, Object, Part, functional),
    \+ through_body(Plan, Id).

%   part_verdict(+Plan, +Task, +Object, +Part, -Verdict): forbidden, functional or other. A plan asks it
%   of hundreds of candidates on a handful of parts, so each part's verdict is worked out once per plan.
part_verdict(Plan, Task, Object, Part, Verdict) :-
    verdict(Plan, Task, Object, Part, V0), !,
    Verdict = V0.
part_verdict(Plan, Task, Object, Part, Verdict) :-
    (   forbidden_part(Task, Object, Part) -> V = forbidden
    ;   grasp_part(Task, Object, Part) -> V = functional
    ;   V = other
    ),
    assertz(verdict(Plan, Task, Object, Part, V)),
    Verdict = V.

%!  rejected(+Plan, +Method, +Task, ?Id, -Why) is nondet.
%
%   Method turns candidate Id down for Task, for reason Why: forbidden_part(Part),
%   not_functional_part(Part), through_body(Part), unchecked (its collisions were not checked),
%   collides(static) or collides(path); the knowledge's reasons come first. A candidate is rejected
%   exactly when it is not acceptable/4.
rejected(Plan, Method, Task, Id, Why) :-
    method(Method, Criteria),
    candidate(Plan, Id, Object, Part, _, free(Static, Path)),
    (   memberchk(knowledge, Criteria), knowledge_rejects(Plan, Task, Id, Object, Part, Why)
    ;   Static == unchecked, Why = unchecked
    ;   Static \== unchecked, memberchk(collision(static), Criteria), Static \== true, Why = collides(static)
    ;   Static \== unchecked, memberchk(collision(path), Criteria), ( Static \== true ; Path \== true ),
        Why = collides(path)
    ).

knowledge_rejects(Plan, Task, _Id, Object, Part, Why) :-
    part_knowledge_rejects(Plan, Task, Object, Part, Why), !.
knowledge_rejects(Plan, _Task, Id, _Object, Part, through_body(Part)) :-
    through_body(Plan, Id).

%!  part_rejected(+Plan, +Method, +Task, +Object, +Part, -Why) is semidet.
%
%   Method turns every grasp of Part of Object down for Task, whatever its pose: Why is
%   forbidden_part(Part) or not_functional_part(Part), as rejected/5 gives it. The planner asks it of
%   each part first and offers only the other parts' candidates: of a mug for pouring, the handle's.
part_rejected(Plan, Method, Task, Object, Part, Why) :-
    method(Method, Criteria),
    memberchk(knowledge, Criteria),
    part_knowledge_rejects(Plan, Task, Object, Part, Why).

part_knowledge_rejects(Plan, Task, Object, Part, forbidden_part(Part)) :-
    part_verdict(Plan, Task, Object, Part, forbidden), !.
part_knowledge_rejects(Plan, Task, Object, Part, not_functional_part(Part)) :-
    part_verdict(Plan, Task, Object, Part, other).

%!  through_body(+Plan, ?Id) is nondet.
%
%   Id grasps a handle coming from the body's side: its approach has a component above
%   handle_approach_limit along the handle's outward axis, so the hand would pass through the body.
through_body(Plan, Id) :-
    candidate(Plan, Id, _, Part, _, _),
    handle(Plan, Part),
    part_outward(Plan, Part, v(OX, OY, OZ)),
    approach(Plan, Id, v(AX, AY, AZ)),
    approach_limit(Plan, Limit),
    AX*OX + AY*OY + AZ*OZ > Limit.

%   approach_limit(+Plan, -Limit): handle_approach_limit, read once per plan (it is asked per candidate).
approach_limit(Plan, Limit) :-
    plan_param(Plan, handle_approach_limit, L0), !,
    Limit = L0.
approach_limit(Plan, Limit) :-
    param(handle_approach_limit, Limit),
    assertz(plan_param(Plan, handle_approach_limit, Limit)).

%   handle(+Plan, +Part): Part is a handle; asked once per part and plan, as part_verdict/5 is.
handle(Plan, Part) :-
    is_handle(Plan, Part, B), !,
    B == true.
handle(Plan, Part) :-
    (   instance_of(Part, akb:'Handle') -> B = true ; B = false ),
    assertz(is_handle(Plan, Part, B)),
    B == true.

%!  prospects(+Plan, +Method, +Task, -Ids) is det.
%
%   The admissible candidates, best first by the score Method ranks by: the order in which their
%   collisions are worth checking.
prospects(Plan, Method, Task, Ids) :-
    best_first(Plan, Method, Id, admissible(Plan, Method, Task, Id), Ids).

%!  ranked(+Plan, +Method, +Task, -Ids) is det.
%
%   The acceptable candidates, best first by the score Method ranks by.
ranked(Plan, Method, Task, Ids) :-
    best_first(Plan, Method, Id, acceptable(Plan, Method, Task, Id), Ids).

:- meta_predicate best_first(+, +, -, 0, -).

% Best score first; among equal scores (the approaches of one contact pair tie), the lower id first, so that the
% order is the candidates' own and not the order in which set_free/4 re-asserted them.
best_first(Plan, Method, Id, Goal, Ids) :-
    method(Method, Criteria),
    memberchk(score(Kind), Criteria),
    findall(S-Id, ( Goal, score(Plan, Id, Kind, S) ), Pairs),
    sort(2, @=<, Pairs, ById),
    sort(1, @>=, ById, Sorted),             % stable: equal scores stay in id order
    pairs_values(Sorted, Ids).

score(Plan, Id, geom, S) :- candidate(Plan, Id, _, _, s(S, _), _).
score(Plan, Id, stable, S) :- candidate(Plan, Id, _, _, s(_, S), _).

%!  chosen_grasp(+Plan, +Method, +Task, -Id) is semidet.
%
%   Id is the best acceptable candidate; ask explain/2 why.
chosen_grasp(Plan, Method, Task, Id) :-
    ranked(Plan, Method, Task, [Id|_]),
    once(acceptable(Plan, Method, Task, Id)).     % proved again, so that explain/2 shows why it passed

%!  add_candidates(+Plan, +Facts) is det.
%
%   Assert a plan's facts (candidate/6, approach/3, part_outward/3 terms without the Plan argument).
add_candidates(Plan, Facts) :-
    drop_plan(Plan),
    forall(member(F, Facts), add_fact(Plan, F)).

add_fact(Plan, candidate(Id, O, P, S, F)) :- !, assertz(candidate(Plan, Id, O, P, S, F)).
add_fact(Plan, approach(Id, V)) :- !, assertz(approach(Plan, Id, V)).
add_fact(Plan, part_outward(P, V)) :- !, assertz(part_outward(Plan, P, V)).
add_fact(_, F) :- domain_error(plan_fact, F).

%!  set_free(+Plan, +Id, +Static, +Path) is det.
%
%   Candidate Id of Plan was checked: Static and Path (true or false) say whether the hand is clear at
%   the grasp, and along the approach and lift.
set_free(Plan, Id, Static, Path) :-
    must_be(boolean, Static),
    must_be(boolean, Path),
    (   retract(candidate(Plan, Id, O, P, S, _))
    ->  assertz(candidate(Plan, Id, O, P, S, free(Static, Path)))
    ;   existence_error(candidate, Plan/Id)
    ).

%!  withdraw(+Plan, +Id) is det.
%
%   Candidate Id is no longer offered in Plan (the execution monitor takes it for something in the way).
withdraw(Plan, Id) :-
    retractall(candidate(Plan, Id, _, _, _, _)),
    retractall(approach(Plan, Id, _)).

%!  drop_plan(+Plan) is det.
%
%   Forget a plan's facts.
drop_plan(Plan) :-
    retractall(candidate(Plan, _, _, _, _, _)),
    retractall(approach(Plan, _, _)),
    retractall(part_outward(Plan, _, _)),
    retractall(verdict(Plan, _, _, _, _)),
    retractall(is_handle(Plan, _, _)),
    retractall(plan_param(Plan, _, _)).
