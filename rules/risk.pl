:- module(akb_risk,
          [ collision_risk/3,      % ?Source, ?Target, ?Risk
            max_risk/3,            % +Object, -Target, -Risk
            collision_free/2,      % ?ObjectOrPart, +Scene
            collision_threshold/2, % +Object, -Threshold
            gripped/1,             % ?Object
            risk_exceeded/2,       % +Object, -Reason
            replan_needed/2        % ?Object, -Reason
          ]).
/** <module> Collision risk and the replan decision

Perception and the execution monitor write collision-risk edges (akb:CollisionRisk nodes with
akb:source, akb:target, akb:riskScore rho_ij of eq. 2 and akb:time). When one pair has several edges,
the latest one counts. The monitor replans when the largest risk on the gripped object exceeds its
threshold: akb:collisionThreshold on the object, else the parameter tau_coll.
*/
:- use_module(library(aggregate), [aggregate_all/3]).
:- use_module(library(solution_sequences), [distinct/2]).
:- use_module(graph,
              [ triple/3,
                in_scene/2,
                resolve/2,
                number_value/2
              ]).
:- use_module(objects,
              [ object/1,
                has_part/2,
                whole/2
              ]).
:- use_module(params, [param/2]).

%!  collision_risk(?Source, ?Target, ?Risk) is nondet.
%
%   The current risk rho of the edge from Source (the gripped object) to Target is Risk (a float).
collision_risk(SName, TName, Risk) :-
    resolve(SName, S),
    resolve(TName, T),
    distinct(S-T, edge(S, T, _, _)),
    latest_edge(S, T, Risk).

% Start from whichever end is known: a scene holds many edges, an object few.
edge(S, T, Risk, Time) :-
    (   nonvar(S)
    ->  triple(E, akb:source, S), triple(E, akb:target, T)
    ;   nonvar(T)
    ->  triple(E, akb:target, T), triple(E, akb:source, S)
    ;   triple(E, akb:source, S), triple(E, akb:target, T)
    ),
    triple(E, rdf:type, akb:'CollisionRisk'),
    triple(E, akb:riskScore, R), number_value(R, Risk),
    (   triple(E, akb:time, Tm), number_value(Tm, Time) -> true ; Time = 0 ).

latest_edge(S, T, Risk) :-
    aggregate_all(max(Time, Risk0), edge(S, T, Risk0, Time), max(_, Risk)).

%!  max_risk(+Object, -Target, -Risk) is semidet.
%
%   Risk is the largest current risk on an edge from Object, towards Target.
max_risk(Name, Target, Risk) :-
    resolve(Name, O),
    aggregate_all(max(R, T), collision_risk(O, T, R), max(Risk, Target)).

%!  collision_threshold(+Object, -Threshold) is det.
%
%   The risk above which Object must not move on: its own akb:collisionThreshold, else tau_coll.
collision_threshold(Name, Threshold) :-
    resolve(Name, O),
    (   triple(O, akb:collisionThreshold, L), number_value(L, T0)
    ->  Threshold = T0
    ;   param(tau_coll, Threshold)
    ).

%!  collision_free(?ObjectOrPart, +Scene) is nondet.
%
%   No current risk edge from or to ObjectOrPart's object exceeds that object's threshold. Scene is
%   `scene` for the active scope, or a scene id.
collision_free(XName, Scene) :-
    (   Scene == scene -> Goal = free(XName) ; Goal = in_scene(Scene, free(XName)) ),
    call(Goal).

free(XName) :-
    resolve(XName, X),
    (   var(X) -> ( object(X) ; has_part(_, X) ) ; true ),
    whole(X, O),
    collision_threshold(O, Threshold),
    \+ ( ( collision_risk(O, _, R) ; collision_risk(_, O, R) ), R > Threshold ).

%!  gripped(?Object) is nondet.
%
%   An agent (the gripper) akb:holds Object now.
gripped(Name) :-
    resolve(Name, O),
    distinct(O, triple(_, akb:holds, O)).

%!  risk_exceeded(+Object, -Reason) is semidet.
%
%   The largest risk on an edge from Object exceeds Object's threshold, gripped or not; Reason is
%   risk(Target, Risk, Threshold). The execution monitor asks this while the hand is still on its way
%   to Object (nothing is held yet), and replan_needed/2 once Object is held.
risk_exceeded(Name, risk(Target, Risk, Threshold)) :-
    resolve(Name, O),
    max_risk(O, Target, Risk),
    collision_threshold(O, Threshold),
    Risk > Threshold.

%!  replan_needed(?Object, -Reason) is nondet.
%
%   Object is gripped and the largest risk on it exceeds its threshold; Reason is
%   risk(Target, Risk, Threshold).
replan_needed(Name, Reason) :-
    gripped(Name),
    risk_exceeded(Name, Reason).
