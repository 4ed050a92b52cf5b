:- module(akb_objects,
          [ object/1,              % ?Object
            has_part/2,            % ?Object, ?Part
            category/2,            % ?Object, ?Category
            whole/2                % +ObjectOrPart, -Object
          ]).
/** <module> Objects and their parts

The scene's objects are the individuals typed with a category below akb:PhysicalObject; their parts
are linked by akb:hasPart (or akb:partOf, its inverse).
*/
:- use_module(library(solution_sequences), [distinct/2]).
:- use_module(graph,
              [ triple/3,
                resolve/2,
                instance_of/2,
                subclass_of/2
              ]).

%!  object(?Object) is nondet.
%
%   Object is an object of the active scene: it has a category below akb:PhysicalObject.
object(Name) :-
    resolve(Name, O),
    (   var(O)
    ->  distinct(O, instance_of(O, akb:'PhysicalObject'))
    ;   once(instance_of(O, akb:'PhysicalObject'))
    ).

%!  has_part(?Object, ?Part) is nondet.
%
%   Part is a part of Object (akb:hasPart, or akb:partOf the other way).
has_part(ObjName, PartName) :-
    resolve(ObjName, O),
    resolve(PartName, P),
    (   ground(O-P)   % a check: the first proof is the only answer (distinct/2's set costs more than the proof)
    ->  once(( triple(O, akb:hasPart, P) ; triple(P, akb:partOf, O) ))
    ;   distinct(O-P, ( triple(O, akb:hasPart, P) ; triple(P, akb:partOf, O) ))
    ).

%!  category(?Object, ?Category) is nondet.
%
%   Category is the asserted class of Object below akb:PhysicalObject (most specific, as written).
category(Name, Category) :-
    resolve(Name, O),
    triple(O, rdf:type, Category),
    subclass_of(Category, akb:'PhysicalObject').

%!  whole(+ObjectOrPart, -Object) is det.
%
%   Object is the object a part belongs to, or the object itself.
whole(X, O) :-
    (   has_part(O0, X) -> O = O0 ; O = X ).
