:- module(akb_affordance,
          [ affordance/2           % ?ObjectOrPart, ?Affordance
          ]).
/** <module> What objects and parts afford

An affordance holds when perception observed it (akb:affords, eq. 1) or when the knowledge of the
category says so (kb/objects.ttl): in a Knife the Blade affords Cutting, a Mug as a whole is Pourable.
Affordances may be named by IRI, local name or label: `grasp` denotes akb:Graspable.
*/
:- use_module(library(solution_sequences), [distinct/2]).
:- use_module(graph,
              [ triple/3,
                resolve/2,
                resolve_individual/3,
                instance_of/2,
                subclass_of/2
              ]).
:- use_module(objects,
              [ has_part/2,
                category/2
              ]).

%!  affordance(?ObjectOrPart, ?Affordance) is nondet.
%
%   ObjectOrPart affords Affordance, observed in the scene or known for its category.
affordance(XName, AName) :-
    resolve(XName, X),
    resolve_individual(AName, akb:'Affordance', A),
    (   ground(X-A)   % a check: the first proof is the only answer
    ->  once(affords(X, A))
    ;   distinct(X-A, affords(X, A))
    ).

affords(X, A) :-
    triple(X, akb:affords, A).
affords(P, A) :-
    part_prior(P, A).
affords(O, A) :-
    object_prior(O, A).

% A part affords what its object's category grants parts of its class.
part_prior(P, A) :-
    has_part(O, P),
    category(O, C),
    subclass_of(C, Cat),
    triple(Cat, akb:partAffordance, Node),
    triple(Node, akb:partClass, PartClass),
    instance_of(P, PartClass),
    triple(Node, akb:affordance, A).

% An object affords what its category affords as a whole.
object_prior(O, A) :-
    category(O, C),
    subclass_of(C, Cat),
    triple(Cat, akb:objectAffordance, A).
