:- module(akb_grasp,
          [ task/1,                % ?Task
            grasp_part/3,          % +Task, ?Object, ?Part
            forbidden_part/3,      % +Task, ?Object, ?Part
            suits_task/2           % +Task, ?Object
          ]).
/** <module> Which part to grasp for a task

Task knowledge (kb/tasks.ttl) says what the task needs of the object (akb:objectMustAfford), what the
grasped part must afford (akb:graspedPartMustAfford), which part class it prefers (akb:prefersPart:
pouring takes the handle where one exists) and which part classes it forbids (akb:forbidsGrasping:
cutting never closes the gripper on the blade). Tasks may be named by IRI, local name or label
(`pouring`, `pour`, `akb:PouringTask`).
*/
:- use_module(graph,
              [ triple/3,
                resolve/2,
                resolve_individual/3,
                instance_of/2
              ]).
:- use_module(objects,
              [ object/1,
                has_part/2
              ]).
:- use_module(affordance, [affordance/2]).

%!  task(?Task) is nondet.
%
%   Task is a task the knowledge base knows.
task(Name) :-
    resolve_individual(Name, akb:'Task', T),
    instance_of(T, akb:'Task').

%!  suits_task(+Task, ?Object) is nondet.
%
%   Object affords what Task needs of the object it acts with (pouring needs something pourable).
suits_task(TaskName, ObjName) :-
    resolve_individual(TaskName, akb:'Task', T),
    object(ObjName),
    resolve(ObjName, O),
    forall(triple(T, akb:objectMustAfford, A), affordance(O, A)).

%!  forbidden_part(+Task, ?Object, ?Part) is nondet.
%
%   Part of Object must never be grasped during Task (a knife's blade when cutting).
forbidden_part(TaskName, ObjName, PartName) :-
    resolve_individual(TaskName, akb:'Task', T),
    has_part(ObjName, PartName),
    resolve(PartName, P),
    triple(T, akb:forbidsGrasping, PartClass),
    once(instance_of(P, PartClass)).

%!  grasp_part(+Task, ?Object, ?Part) is nondet.
%
%   Part is the functionally right part of Object to grasp for Task: not forbidden, affording what the
%   task needs of the grasped part, and of the preferred class where Object has such a part. An object
%   modelled without parts is its own grasp part.
grasp_part(TaskName, ObjName, Part) :-
    resolve_individual(TaskName, akb:'Task', T),
    suits_task(T, ObjName),
    resolve(ObjName, O),
    (   has_part(O, _)
    ->  findall(P, preferred_candidate(T, O, P), Preferred),
        (   Preferred == []
        ->  candidate(T, O, Part)
        ;   preferred_candidate(T, O, Part)
        )
    ;   grasp_affordance_ok(T, O),
        Part = O
    ).

preferred_candidate(T, O, P) :-
    triple(T, akb:prefersPart, PartClass),
    candidate(T, O, P),
    once(instance_of(P, PartClass)).

candidate(T, O, P) :-
    has_part(O, P),
    \+ forbidden_part(T, O, P),
    grasp_affordance_ok(T, P).

grasp_affordance_ok(T, X) :-
    forall(triple(T, akb:graspedPartMustAfford, A), affordance(X, A)).
