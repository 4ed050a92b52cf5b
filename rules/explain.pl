:- module(akb_explain,
          [ explain/2              % :Goal, -Proof
          ]).
/** <module> Why an answer holds

explain/2 proves a goal with the rules of affordkb and returns the proof tree, so a user can ask why
the handle was chosen. A proof node is `proof(Goal, Why)` where Why is

  - `rule(Proofs)`: Goal is the head of a rule of ours, Proofs prove its body;
  - `triple`: Goal is a triple of the active scope;
  - `computed`: Goal was computed by a built-in, library or aggregate, not unfolded.
*/
:- use_module(library(lists), [append/3]).
:- use_module(library(error), [instantiation_error/1]).
:- use_module(library(solution_sequences), [distinct/2]).
:- use_module(graph, [in_scene/2]).

:- meta_predicate explain(0, -).

%!  explain(:Goal, -Proof) is nondet.
%
%   Goal holds and Proof says why, one proof per answer.
explain(M:Goal, Proof) :-
    prove(Goal, M, Proof).

prove(G, _, _) :- var(G), !, instantiation_error(G).
prove(M:G, _, P) :- !, prove(G, M, P).
prove(G, M, P) :-
    door(M:G, Q:Inner), !,
    prove(Inner, Q, P).
prove(in_scene(S, G), M, P) :-
    (   M == akb_graph ; predicate_property(M:in_scene(_, _), imported_from(akb_graph)) ), !,
    in_scene(S, prove(G, M, P)).       % the scope, then G's own proof, in the caller's module
prove(true, _, []) :- !.
prove((A, B), M, P) :- !,
    prove(A, M, PA), prove(B, M, PB), append(PA, PB, P).
prove((C -> T ; E), M, P) :- !,
    (   prove(C, M, PC) -> prove(T, M, PT), append(PC, PT, P) ; prove(E, M, P) ).
prove((A ; B), M, P) :- !,
    ( prove(A, M, P) ; prove(B, M, P) ).
prove((C -> T), M, P) :- !,
    prove(C, M, PC), !, prove(T, M, PT), append(PC, PT, P).
prove(once(G), M, P) :- !,
    once(prove(G, M, P)).
prove(distinct(W, G), M, P) :- !,
    distinct(W, prove(G, M, P)).
prove(G, M, []) :-
    quiet(G, M), !,
    call(M:G).
prove(G, M, [proof(G, triple)]) :-
    is_triple(G, M), !,
    call(M:G).
prove(G, M, [proof(G, rule(Body))]) :-
    rule_module(G, M, D), !,
    clause(D:G, B),
    (   split_cut(B, Guard, Rest)      % a clause's cut commits to it: no later clause is tried
    ->  prove(Guard, D, P1), !,
        prove(Rest, D, P2),
        append(P1, P2, Body)
    ;   prove(B, D, Body)
    ).
prove(G, M, [proof(G, computed)]) :-
    call(M:G).

% split_cut(+Body, -Guard, -Rest): Body is Guard, !, Rest at its top level.
split_cut(!, true, true) :- !.
split_cut((!, R), true, R) :- !.
split_cut((A, B), (A, G), R) :-
    split_cut(B, G, R).

is_triple(G, M) :-
    functor(G, triple, 3),
    predicate_property(M:G, imported_from(akb_graph)).
is_triple(G, akb_graph) :-
    functor(G, triple, 3).

% Unfold a predicate whose clauses live in one of the rule modules: those loaded from this folder.
rule_module(G, M, D) :-
    callable(G),
    (   predicate_property(M:G, imported_from(D0)) -> D = D0 ; D = M ),
    \+ D == akb_explain,
    module_property(D, file(File)),
    file_directory_name(File, Dir),
    rules_directory(Dir),
    predicate_property(D:G, number_of_clauses(_)).

:- prolog_load_context(directory, Dir), assertz(rules_directory(Dir)).

%!  door(+Goal, -Inner) is semidet.
%
%   Goal (Module:Head) only checks its arguments and calls Inner (Module:Head), so a proof of Goal is
%   a proof of Inner: the sandbox's query module declares its entry points so.
:- multifile door/2.

% Name resolution and term conversion are bookkeeping, not knowledge: proved, but left out of proofs.
quiet(G, M) :-
    callable(G),
    (   predicate_property(M:G, imported_from(D)) -> true ; D = M ),
    quiet_predicate(D:G).

quiet_predicate(akb_graph:resolve(_, _)).
quiet_predicate(akb_graph:resolve_individual(_, _, _)).
quiet_predicate(akb_graph:expand_class(_, _)).
quiet_predicate(akb_graph:local_name(_, _)).
quiet_predicate(akb_graph:number_value(_, _)).
