:- module(akb_sandbox,
          [ sandboxed_goal/3,      % +Text, -Goal, -Bindings
            check_goal/1,          % +Goal
            sandboxed_call/3,      % :Goal, +TextLimit, +StackLimit
            answer_text_size/2,    % +Term, -Chars
            answer_shape/4,        % +Term, +MaxDepth, +MaxDigits, -Chars
            bounded_text/3,        % +Term, +MaxChars, -String
            query_module/1,        % -Module
            allowed_predicate/1    % ?Name/Arity
          ]).
/** <module> Knowledge queries from untrusted clients: an allow-list

Goals that arrive over HTTP are read into a module of their own (akb_query) and run only when every
goal they can call is on an allow-list, checked before anything runs:

  - affordkb's read-only entry points (entry_point/1: grasp_part/3, collision_risk/3, explain/2 ...);
  - the pure built-ins of allowed_predicate/1: control, unification and comparison, type tests,
    arithmetic, term inspection, lists, and text predicates whose new atoms are paid from a budget;
  - the meta-predicates of meta_allowed/2 (findall/3, forall/2, maplist/2..5, \+ ...), whose goal
    and closure arguments are checked the same way.

Everything else is refused, whatever its name: a goal held in a variable or built at run time
(`G =.. [shell, X], call(G)`) cannot be checked and is refused; so are module-qualified calls,
throw/1, and catch/3 unless it catches error(_, _) only (which the time and inference limits do not
match). Nothing on the list formats, prints, translates messages, reads text into terms, defines
operators, sets flags or global variables, touches streams, files, the environment or threads, or
writes to any database. This replaces library(sandbox), whose safe list let `message_to_string/2`
call a client-built `format("~@", [Goal])` goal.

Memory: the stacks are bounded by sandboxed_call/3; atoms (which live outside the stacks and are
reclaimed only by atom garbage collection) by a per-query text budget that every atom-creating
predicate of akb_query pays from (bounded/2).
*/
:- use_module(library(lists)).
:- use_module(library(apply)).
:- use_module(library(aggregate), [aggregate_all/3, aggregate_all/4]).
:- use_module(library(solution_sequences), [limit/2, offset/2, distinct/1, distinct/2]).
:- use_module(library(pairs), [pairs_keys_values/3, pairs_keys/2, pairs_values/2]).
:- use_module(library(yall)).
:- use_module(library(time), [call_with_time_limit/2]).

%!  query_module(-Module) is det.
%
%   The module user goals are read and run in.
query_module(akb_query).

%!  entry_point(?PI) is nondet.
%
%   PI (Module:Name/Arity) is a read-only entry point of the rules that a sandboxed goal may call.
%   Not listed: akb_graph:register_kb_graph/1, akb_choice:add_candidates/2, set_free/4,
%   withdraw/2 and drop_plan/1 (writes), and part_rejected/6 (it caches a verdict for any plan name, so a
%   client could fill the cache with names or reach into a live plan's).
entry_point(akb_graph:triple/3).
entry_point(akb_graph:in_scene/2).
entry_point(akb_graph:scene_graph/2).
entry_point(akb_graph:kb_graph/1).
entry_point(akb_graph:resolve/2).
entry_point(akb_graph:resolve_individual/3).
entry_point(akb_graph:instance_of/2).
entry_point(akb_graph:subclass_of/2).
entry_point(akb_graph:local_name/2).
entry_point(akb_graph:number_value/2).
entry_point(akb_objects:object/1).
entry_point(akb_objects:has_part/2).
entry_point(akb_objects:category/2).
entry_point(akb_objects:whole/2).
entry_point(akb_affordance:affordance/2).
entry_point(akb_params:param/2).
entry_point(akb_risk:collision_risk/3).
entry_point(akb_risk:max_risk/3).
entry_point(akb_risk:collision_free/2).
entry_point(akb_risk:collision_threshold/2).
entry_point(akb_risk:gripped/1).
entry_point(akb_risk:replan_needed/2).
entry_point(akb_grasp:task/1).
entry_point(akb_grasp:grasp_part/3).
entry_point(akb_grasp:forbidden_part/3).
entry_point(akb_grasp:suits_task/2).
entry_point(akb_regrasp:turn_first/3).
entry_point(akb_reference:referent/3).
entry_point(akb_reference:position/4).
entry_point(akb_choice:method/2).
entry_point(akb_choice:candidate/6).
entry_point(akb_choice:approach/3).
entry_point(akb_choice:part_outward/3).
entry_point(akb_choice:admissible/4).
entry_point(akb_choice:acceptable/4).
entry_point(akb_choice:rejected/5).
entry_point(akb_choice:prospects/4).
entry_point(akb_choice:ranked/4).
entry_point(akb_choice:chosen_grasp/4).
entry_point(akb_choice:through_body/2).
entry_point(akb_explain:explain/2).

%!  allowed_predicate(?PI) is nondet.
%
%   Name/Arity is a pure built-in or library predicate a sandboxed goal may call directly: it
%   neither calls a goal, nor has an effect outside the goal's own stacks. The text predicates
%   that make atoms are redefined in akb_query to pay from the query's text budget (bounded/2).
allowed_predicate(PI) :- allowed(Group), allowed_group(Group, PIs), member(PI, PIs).

allowed(control).
allowed(comparison).
allowed(type).
allowed(arithmetic).
allowed(term).
allowed(list).
allowed(text).

allowed_group(control, [true/0, fail/0, false/0, !/0, repeat/0]).
allowed_group(comparison, [(=)/2, (\=)/2, (==)/2, (\==)/2, (@<)/2, (@>)/2, (@=<)/2, (@>=)/2, compare/3,
                           unify_with_occurs_check/2, (?=)/2]).
allowed_group(type, [var/1, nonvar/1, atom/1, number/1, integer/1, float/1, rational/1, atomic/1,
                     compound/1, callable/1, is_list/1, string/1, ground/1]).
allowed_group(arithmetic, [(is)/2, (=:=)/2, (=\=)/2, (<)/2, (>)/2, (=<)/2, (>=)/2, succ/2, plus/3,
                           between/3, numlist/3]).
allowed_group(term, [functor/3, arg/3, (=..)/2, copy_term/2, term_variables/2]).
allowed_group(list, [length/2, member/2, memberchk/2, append/2, append/3, nth0/3, nth1/3, last/2,
                     reverse/2, msort/2, sort/2, sort/4, permutation/2, flatten/2, sum_list/2,
                     sumlist/2, max_list/2, min_list/2, max_member/2, min_member/2, list_to_set/2,
                     subtract/3, intersection/3, union/3, delete/3, select/3, selectchk/3, subset/2,
                     nextto/3, keysort/2, pairs_keys_values/3, pairs_keys/2, pairs_values/2]).
allowed_group(text, [atom_length/2, string_length/2, string_concat/3, sub_string/5, split_string/4,
                     string_chars/2, string_codes/2, string_code/3, number_string/2, number_codes/2,
                     string_lower/2, string_upper/2, char_code/2
                    | Bounded ]) :-
    findall(N/A, ( bounded(H), functor(H, N, A) ), Bounded).

%!  meta_allowed(+Head, -Goals) is semidet.
%
%   Head is an allowed meta-predicate; Goals lists its goal arguments as Arg-Extra: a goal (Extra 0)
%   or a closure that is called with Extra more arguments. Each is checked like the goal itself.
meta_allowed(findall(_, G, _), [G-0]).
meta_allowed(findall(_, G, _, _), [G-0]).
meta_allowed(aggregate_all(_, G, _), [G-0]).
meta_allowed(aggregate_all(_, _, G, _), [G-0]).
meta_allowed(bagof(_, G, _), [G-carets]).
meta_allowed(setof(_, G, _), [G-carets]).
meta_allowed(forall(C, A), [C-0, A-0]).
meta_allowed(once(G), [G-0]).
meta_allowed(ignore(G), [G-0]).
meta_allowed(\+(G), [G-0]).
meta_allowed(limit(_, G), [G-0]).
meta_allowed(offset(_, G), [G-0]).
meta_allowed(distinct(G), [G-0]).
meta_allowed(distinct(_, G), [G-0]).
meta_allowed(maplist(C, _), [C-1]).
meta_allowed(maplist(C, _, _), [C-2]).
meta_allowed(maplist(C, _, _, _), [C-3]).
meta_allowed(maplist(C, _, _, _, _), [C-4]).
meta_allowed(foldl(C, _, _, _), [C-3]).
meta_allowed(foldl(C, _, _, _, _), [C-4]).
meta_allowed(foldl(C, _, _, _, _, _), [C-5]).
meta_allowed(include(C, _, _), [C-1]).
meta_allowed(exclude(C, _, _), [C-1]).
meta_allowed(partition(C, _, _, _), [C-1]).
meta_allowed(predsort(C, _, _), [C-3]).
meta_allowed(Call, [C-N]) :-
    compound(Call), compound_name_arity(Call, call, A), A >= 1, A =< 8,
    arg(1, Call, C), N is A - 1.
meta_allowed(akb_graph:in_scene(_, G), [G-0]).
meta_allowed(akb_explain:explain(G, _), [G-0]).

%!  refused_predicate(?Name, ?Why) is nondet.
%
%   Why a well-known predicate is not on the allow-list, for the client's message; every other
%   predicate that is not on it is refused with a general reason.
refused_predicate(Name, "it changes the database") :-
    member(Name, [assert, asserta, assertz, retract, retractall, abolish, erase, recorda, recordz,
                  flag, nb_setval, b_setval, nb_linkval, setarg, nb_setarg, rdf_assert, rdf_retractall,
                  rdf_update, rdf_unload_graph, rdf_load, rdf_transaction, rdf_reset_db, add_candidates,
                  set_free, withdraw, drop_plan, register_kb_graph]).
refused_predicate(Name, "it changes the loaded rules") :-
    member(Name, [consult, ensure_loaded, use_module, load_files, reexport, make, compile_aux_clauses,
                  dynamic, multifile, discontiguous, table]).
refused_predicate(Name, "it changes Prolog's settings") :-
    member(Name, [set_prolog_flag, create_prolog_flag, set_prolog_stack, set_stream, op, style_check,
                  garbage_collect_atoms, set_module, add_import_module, delete_import_module]).
refused_predicate(Name, "it writes output, formats or translates messages: format directives such as \c
                        ~@ call goals, and this service has no output channel") :-
    member(Name, [format, format_atom, sformat, with_output_to, tab, write, writeln, print, writeq,
                  write_canonical, write_term, portray_clause, print_message, print_message_lines,
                  message_to_codes, message_to_string, format_time, nl, put_char]).
refused_predicate(Name, "it reads text into terms or goals") :-
    member(Name, [read, read_term, read_term_from_atom, atom_to_term, term_to_atom, term_string,
                  string_to_term, sformat, number_vars]).
refused_predicate(Name, "queries do not throw: errors come from the server's own checks") :-
    member(Name, [throw]).
refused_predicate(Name, "it would run code after a limit stopped the goal") :-
    member(Name, [setup_call_cleanup, call_cleanup, setup_call_catcher_cleanup, catch_with_backtrace]).
refused_predicate(Name, "it blocks the engine thread, where a time limit does not interrupt a blocking wait") :-
    member(Name, [sleep, thread_get_message, thread_peek_message, thread_send_message, thread_join, thread_wait,
                  thread_idle, with_mutex, mutex_lock, mutex_unlock, wait_for_input, thread_create]).
refused_predicate(Name, "it would stop the server") :-
    member(Name, [halt, abort, thread_exit, thread_signal, prolog]).
refused_predicate(Name, "it runs programs on the server") :-
    member(Name, [shell, process_create]).
refused_predicate(Name, "it reads the server's files, streams, environment or network") :-
    member(Name, [open, see, tell, open_null_stream, tcp_connect, http_open, exists_file, read_file_to_string,
                  read_file_to_terms, delete_file, directory_files, getenv, setenv, unsetenv]).
refused_predicate(Name, "it reads the rules' code; ask the entry points, or read rules/ in the repository") :-
    member(Name, [clause, listing, predicate_property, current_predicate]).

%!  sandboxed_goal(+Text, -Goal, -Bindings) is det.
%
%   Read Goal from Text in akb_query and check it (check_goal/1).
%
%   @error permission_error(call, sandboxed, What) with context(What, Why), when refused.
sandboxed_goal(Text, Goal, Bindings) :-
    prepare,
    (   sub_string(Text, _, _, _, "{|")   % a quasi quotation would call its parser while reading
    ->  refuse('{|}'/quasi_quotation, "quasi quotations are not read in queries")
    ;   true
    ),
    query_module(M),
    term_string(Goal, Text, [variable_names(Bindings), module(M)]),
    (   callable(Goal) -> true ; type_error(callable, Goal) ),
    check_goal(Goal).

%!  check_goal(+Goal) is det.
%
%   True when Goal calls only what the allow-list names, in every goal and closure position.
%
%   @error permission_error(call, sandboxed, PI) with context(PI, Why), naming the first goal refused.
check_goal(G) :-
    var(G), !,
    refuse(variable/goal, "a goal held in a variable (built at run time) cannot be checked before it runs: \c
                           write the goal itself").
check_goal(M:G) :- !,
    (   callable(G) -> functor(G, N, A) ; N = G, A = 0 ),
    refuse(M:N/A, "module-qualified calls are not allowed: call the predicate unqualified").
check_goal((A, B)) :- !, check_goal(A), check_goal(B).
check_goal((A ; B)) :- !, check_goal(A), check_goal(B).
check_goal((A -> B)) :- !, check_goal(A), check_goal(B).
check_goal((A *-> B)) :- !, check_goal(A), check_goal(B).
check_goal(G) :-
    \+ callable(G), !,
    type_error(callable, G).
check_goal(catch(G, C, R)) :- !,
    (   nonvar(C), C = error(_, _)
    ->  check_goal(G), check_goal(R)
    ;   refuse(catch/3, "catch/3 may catch only error(_, _): a broader catcher would catch the time and \c
                         inference limits")
    ).
check_goal(G) :-
    functor(G, N, A),
    (   meta_head(G, Args)
    ->  maplist(check_meta_arg, Args)
    ;   allowed_predicate(N/A)
    ->  true
    ;   entry(N/A)
    ->  true
    ;   refused_predicate(N, Why)
    ->  refuse(N/A, Why)
    ;   \+ current_predicate(_:N/A)
    ->  existence_error(procedure, N/A)
    ;   format(string(Why), "~q is not on the query sandbox's allow-list (the entry points of the rules and \c
                             pure built-ins: see the README)", [N/A]),
        refuse(N/A, Why)
    ).

meta_head(G, Args) :-
    (   meta_allowed(G, Args)
    ->  true
    ;   functor(G, N, A),
        entry_point(Q:N/A),
        meta_allowed(Q:G, Args)
    ).

entry(N/A) :- entry_point(_:N/A), !.

check_meta_arg(G-0) :- !, check_goal(G).
check_meta_arg(G-carets) :- !, strip_carets(G, G1), check_goal(G1).
check_meta_arg(C-N) :- check_closure(C, N).

strip_carets(G, G) :- var(G), !.
strip_carets(_^G0, G) :- !, strip_carets(G0, G).
strip_carets(G, G).

%   check_closure(+Closure, +Extra): Closure called with Extra more arguments is an allowed goal.
check_closure(C, _) :-
    var(C), !,
    check_goal(C).
check_closure(_:_, _) :- !,
    refuse((:)/2, "module-qualified closures are not allowed").
check_closure(_/Lambda, N) :- !,                       % yall: Free/[X]>>Goal
    check_closure(Lambda, N).
check_closure(Params>>Body, N) :- !,
    (   is_list(Params)
    ->  length(Params, K),
        Extra is max(0, N - K),
        (   Extra =:= 0 -> check_goal(Body) ; check_closure(Body, Extra) )
    ;   refuse((>>)/2, "a lambda's parameters must be a list")
    ).
check_closure(C, N) :-
    callable(C), !,
    C =.. L0,
    length(More, N),
    append(L0, More, L),
    G =.. L,
    check_goal(G).
check_closure(C, _) :-
    type_error(callable, C).

refuse(PI, Why) :-
    throw(error(permission_error(call, sandboxed, PI), context(PI, Why))).

%!  prepare is det.
%
%   Set akb_query up once: it inherits from `system` only, and imports the entry points, the
%   allowed library predicates and the bounded text predicates.
:- dynamic prepared/0.
prepare :-
    prepared, !.
prepare :-
    with_mutex(akb_sandbox, prepare_once).

prepare_once :-
    prepared, !.
prepare_once :-
    query_module(M),
    set_module(M:base(system)),
    forall(entry_point(PI), define_entry(M, PI)),
    forall(library_import(PI), @(import(PI), M)),
    define_bounded_text(M),
    define_bounded_arithmetic(M),
    assertz(prepared).

%   The allowed predicates that libraries define: imported, so no autoloading happens in akb_query.
library_import(PI) :-
    (   allowed_predicate(N/A), \+ bounded_name(N/A)
    ;   meta_allowed(H, _), callable(H), \+ H = _:_, functor(H, N, A)
    ),
    functor(H0, N, A),
    predicate_property(akb_sandbox:H0, imported_from(From)),
    From \== system,
    PI = From:N/A.

bounded_name(N/A) :- bounded(H), functor(H, N, A).

% ----------------------------------------------------------------------------------- entry points
%
% Each entry point is called through a door in akb_query that checks the arguments first: the rules
% turn names and literals into atoms (IRIs under every registered prefix) that no budget sees, and
% rdf11 parses an rdf:XMLLiteral or rdf:HTML value with the SGML parser, whose entity expansion runs in
% C outside every limit (a 600-character "billion laughs" literal exhausts memory).

%!  entry_argument_limit(-Chars) is det.
%
%   The longest name or literal text (and the most digits) an entry point's argument may have.
entry_argument_limit(1000).

define_entry(M, Q:N/A) :-
    functor(Head, N, A),
    (   meta_allowed(Q:Head, _)
    ->  meta_door(Q, Head, Body)
    ;   Body = akb_sandbox:entry_call(Q:Head)
    ),
    assertz((M:Head :- Body)).

%   The meta entry points keep the client's goal in akb_query, where it was checked.
meta_door(akb_graph, in_scene(S, G), (akb_sandbox:entry_check(in_scene(S, G)), akb_graph:in_scene(S, akb_query:G))).
meta_door(akb_explain, explain(G, P), akb_explain:explain(akb_query:G, P)).

% explain/2 proves a door as the entry point behind it, after the same check.
:- multifile akb_explain:door/2.
akb_explain:door(akb_query:G, Inner) :-
    akb_sandbox:door(G, Inner).

door(in_scene(S, G), akb_graph:in_scene(S, akb_query:G)) :- !,
    entry_check(in_scene(S, G)).
door(explain(G, P), akb_explain:explain(akb_query:G, P)) :- !.
door(G, Q:G) :-
    callable(G), functor(G, N, A),
    entry_point(Q:N/A), !,
    entry_check(G).

%!  entry_call(:Goal) is nondet.
%
%   Call the entry point Goal (Module:Head) after entry_check/1.
entry_call(Q:G) :-
    entry_check(G),
    call(Q:G).

%!  entry_check(+Head) is det.
%
%   Every argument of Head is a variable, a compound, or text and numbers within
%   entry_argument_limit/1; no argument is a literal that rdf11 would parse as XML or HTML.
%
%   @error resource_error(entry_argument) or permission_error(call, sandboxed, xml_literal).
entry_check(G) :-
    G =.. [_|Args],
    entry_argument_limit(Max),
    maplist(entry_argument(Max), Args).

entry_argument(_, A) :- var(A), !.
entry_argument(Max, A) :- atom(A), !, atom_length(A, L), within_entry_limit(L, Max).
entry_argument(Max, A) :- string(A), !, string_length(A, L), within_entry_limit(L, Max).
entry_argument(Max, A) :- integer(A), !,
    (   A =:= 0 -> true ; Digits is msb(abs(A)) * 0.302, within_entry_limit(Digits, Max) ).
entry_argument(_, A) :- number(A), !.
entry_argument(Max, '^^'(V, T)) :- !, markup_type_refused(T), entry_argument(Max, V).
entry_argument(Max, literal(type(T, V))) :- !, markup_type_refused(T), entry_argument(Max, V).
entry_argument(Max, '@'(V, L)) :- !, entry_argument(Max, V), entry_argument(Max, L).
entry_argument(Max, P:L) :- !, entry_argument(Max, P), entry_argument(Max, L).
entry_argument(Max, literal(V)) :- !, entry_argument(Max, V).
entry_argument(_, _).

within_entry_limit(L, Max) :-
    (   L > Max -> throw(error(resource_error(entry_argument), context(entry_point, Max))) ; true ).

markup_type_refused(T) :-
    (   nonvar(T), markup_type(T)
    ->  refuse(xml_literal, "rdf:XMLLiteral and rdf:HTML values are not parsed in queries")
    ;   true
    ).

markup_type(_:L) :- !, memberchk(L, ['XMLLiteral', 'HTML']).
markup_type(T) :- atom(T), ( sub_atom(T, _, _, 0, 'XMLLiteral') ; sub_atom(T, _, _, 0, 'HTML') ), !.

% ----------------------------------------------------------------------------------- arithmetic
%
% GMP multiplies and raises to powers in C, where no time limit reaches (7**150000000 ran 4.4 s past a
% 2 s limit, and writing the result's digits longer still). akb_query's arithmetic evaluates each
% operation's arguments first and refuses one whose integer result would pass integer_bits_limit/1.

%!  integer_bits_limit(-Bits) is det.
%
%   The largest integer arithmetic in a query may make: about 100,000 decimal digits.
integer_bits_limit(350000).

arithmetic_head(is(_, _)).
arithmetic_head(_ =:= _).
arithmetic_head(_ =\= _).
arithmetic_head(_ < _).
arithmetic_head(_ > _).
arithmetic_head(_ =< _).
arithmetic_head(_ >= _).

define_bounded_arithmetic(M) :-
    forall(arithmetic_head(Head),
           ( @(redefine_system_predicate(Head), M),
             Head =.. [Op, A, B],
             (   Op == is
             ->  Body = (akb_sandbox:eval(B, V), A = V)
             ;   Compare =.. [Op, VA, VB],
                 Body = (akb_sandbox:eval(A, VA), akb_sandbox:eval(B, VB), Compare)
             ),
             assertz((M:Head :- Body)) )).

%!  eval(+Expression, -Value) is det.
%
%   Value is Expression evaluated as is/2 does, each operation checked by integer_size_ok/2 first.
%
%   @error resource_error(integer_size) with context(Op, Bits) for an operation that would pass the limit.
eval(E, _) :- var(E), !, instantiation_error(E).
eval(E, V) :- number(E), !, V = E.
eval(E, V) :- compound(E), \+ is_list(E), !,
    compound_name_arguments(E, F, Args),
    maplist(eval, Args, Vs),
    integer_size_ok(F, Vs),
    compound_name_arguments(E1, F, Vs),
    V is E1.
eval(E, V) :- V is E.

integer_size_ok(F, [A, B]) :-
    memberchk(F, [**, ^]), integer_like(A), integer(B), !,
    bits(A, BA),
    (   BA =< 1 -> true ; Bits is BA * abs(B), within_bits(F, Bits) ).   % 0, 1 and -1 stay small
integer_size_ok(<<, [A, B]) :- integer(A), integer(B), !,
    bits(A, BA), Bits is BA + B, within_bits(<<, Bits).
integer_size_ok(*, [A, B]) :- integer_like(A), integer_like(B), !,
    bits(A, BA), bits(B, BB), Bits is BA + BB, within_bits(*, Bits).
integer_size_ok(_, _).

integer_like(X) :- integer(X), !.
integer_like(X) :- rational(X).

bits(X, B) :-
    (   integer(X) -> ( X =:= 0 -> B = 1 ; B is msb(abs(X)) + 1 )
    ;   rational(X, N, D) -> B is msb(abs(N)) + msb(D) + 2
    ;   B = 64
    ).

within_bits(Op, Bits) :-
    integer_bits_limit(Max),
    (   Bits > Max -> throw(error(resource_error(integer_size), context(Op, Bits))) ; true ).

% ----------------------------------------------------------------------------------- text budget
%
% Atoms live outside the stacks. Each atom-making predicate of akb_query takes its text from the
% query's budget (nb_setval(akb_text_budget, ...), set by sandboxed_call/3) before it makes the atom,
% or, where the length is known only after (sub_atom/5 enumerating), right after.

bounded(atom_concat(_, _, _)).
bounded(atomic_list_concat(_, _)).
bounded(atomic_list_concat(_, _, _)).
bounded(atom_string(_, _)).
bounded(atom_number(_, _)).
bounded(atom_chars(_, _)).
bounded(atom_codes(_, _)).
bounded(upcase_atom(_, _)).
bounded(downcase_atom(_, _)).
bounded(sub_atom(_, _, _, _, _)).

define_bounded_text(M) :-
    forall(bounded(Head),
           ( functor(Head, Name, _),
             @(redefine_system_predicate(Head), M),
             Head =.. [Name|Args],
             Checked =.. [bounded_call, Name|Args],
             assertz((M:Head :- akb_sandbox:Checked)) )).

bounded_call(atom_concat, A, B, C) :-
    (   var(C) -> text_length_of([A, B], N), pay(atom_concat/3, N), atom_concat(A, B, C)
    ;   atom_concat(A, B, C), atom_length(C, N), pay(atom_concat/3, N)
    ).
bounded_call(atomic_list_concat, L, Sep, C) :-
    (   var(C)
    ->  must_be(list, L),
        length(L, K), text_length_of([Sep], S), text_length_of(L, N0),
        N is N0 + max(0, K - 1) * S,
        pay(atomic_list_concat/3, N)
    ;   text_length_of([C], N), pay(atomic_list_concat/3, N)   % splitting makes atoms of C's text
    ),
    atomic_list_concat(L, Sep, C).
bounded_call(atomic_list_concat, L, C) :-
    (   var(C) -> text_length_of(L, N), pay(atomic_list_concat/2, N) ; true ),
    atomic_list_concat(L, C).
bounded_call(atom_string, A, S) :-
    (   var(A) -> text_length_of([S], N), pay(atom_string/2, N) ; true ),
    atom_string(A, S).
bounded_call(atom_number, A, Num) :-
    (   var(A), number(Num) -> number_codes(Num, Cs), length(Cs, N), pay(atom_number/2, N) ; true ),
    atom_number(A, Num).
bounded_call(atom_chars, A, L) :-
    (   var(A) -> must_be(list, L), length(L, N), pay(atom_chars/2, N) ; true ),
    atom_chars(A, L).
bounded_call(atom_codes, A, L) :-
    (   var(A) -> must_be(list, L), length(L, N), pay(atom_codes/2, N) ; true ),
    atom_codes(A, L).
bounded_call(upcase_atom, A, U) :-
    text_length_of([A], N), pay(upcase_atom/2, N),
    upcase_atom(A, U).
bounded_call(downcase_atom, A, U) :-
    text_length_of([A], N), pay(downcase_atom/2, N),
    downcase_atom(A, U).
bounded_call(sub_atom, A, B, L, After, Sub) :-
    (   var(Sub)
    ->  sub_atom(A, B, L, After, Sub), atom_length(Sub, N), pay(sub_atom/5, N)
    ;   sub_atom(A, B, L, After, Sub)
    ).

text_length_of(L, N) :-
    must_be(list, L),
    foldl([X, N0, N1]>>( atomic(X) -> atom_length(X, K), N1 is N0 + K ; N1 = N0 ), L, 0, N).

pay(PI, N) :-
    (   nb_current(akb_text_budget, B0), integer(B0)
    ->  B is B0 - N,
        (   B < 0
        ->  throw(error(resource_error(text_length), context(PI, N)))
        ;   nb_setval(akb_text_budget, B)
        )
    ;   true
    ).

%!  sandboxed_call(:Goal, +TextLimit, +StackLimit) is nondet.
%
%   Call Goal with the atoms it makes bounded by TextLimit characters in all and the stacks by
%   StackLimit bytes; output goes nowhere and input is empty.
:- meta_predicate sandboxed_call(0, +, +).
sandboxed_call(Goal, TextLimit, StackLimit) :-
    current_prolog_flag(stack_limit, Old),
    current_output(Out), current_input(In),
    setup_call_cleanup(
        ( open_null_stream(Null), open_string("", Empty),
          set_output(Null), set_input(Empty),
          nb_setval(akb_text_budget, TextLimit),
          set_prolog_flag(stack_limit, StackLimit) ),
        Goal,
        ( set_prolog_flag(stack_limit, Old),
          nb_setval(akb_text_budget, none),
          set_output(Out), set_input(In),
          close(Null), close(Empty) )).

%!  answer_text_size(+Term, -Chars) is det.
%
%   The characters of text (atoms, strings) in Term: an answer of many references to one long atom
%   is small on the stack but huge as JSON.
answer_text_size(Term, Chars) :-
    answer_shape(Term, inf, inf, Chars).

%!  answer_shape(+Term, +MaxDepth, +MaxDigits, -Chars) is det.
%
%   Chars as answer_text_size/2, after checking that Term nests at most MaxDepth deep (a list counts
%   once, as JSON writes it) and holds no integer of more than MaxDigits decimal digits: deeper JSON
%   or longer integers than a client's parser takes would make a valid answer an error there.
%
%   @error resource_error(answer_depth) or resource_error(answer_integer), with context(answer, Max).
answer_shape(Term, MaxDepth, MaxDigits, Chars) :-
    (   MaxDigits == inf -> MaxBits = inf ; MaxBits is integer(MaxDigits * log(10) / log(2)) ),
    shape(Term, 0, MaxDepth-MaxBits, 0, Chars).

shape(T, _, _, N0, N) :- var(T), !, N = N0.
shape(T, _, _, N0, N) :- atom(T), !, atom_length(T, K), N is N0 + K.
shape(T, _, _, N0, N) :- string(T), !, string_length(T, K), N is N0 + K.
shape(T, _, _-MaxBits, N0, N) :- integer(T), !,
    (   MaxBits \== inf, T =\= 0, msb(abs(T)) > MaxBits
    ->  throw(error(resource_error(answer_integer), context(answer, MaxBits)))
    ;   N is N0 + 8
    ).
shape(T, D, Max-B, N0, N) :- compound(T), !,
    D1 is D + 1,
    (   Max \== inf, D1 > Max -> throw(error(resource_error(answer_depth), context(answer, Max))) ; true ),
    (   is_list(T) -> Args = T ; T =.. [_|Args] ),
    shapes(Args, D1, Max-B, N0, N).
shape(_, _, _, N0, N) :- N is N0 + 8.

shapes([], _, _, N, N).
shapes([A|As], D, Max, N0, N) :-
    shape(A, D, Max, N0, N1),
    shapes(As, D, Max, N1, N).

%!  bounded_text(+Term, +MaxChars, -String) is det.
%
%   Term written quoted, without portray hooks, cut to at most MaxChars characters: long atoms and
%   strings, long argument lists and deep nesting are shortened before the term is written, so
%   writing a client's term costs little however big it is.
bounded_text(Term, Max, String) :-
    catch(call_with_time_limit(1, bounded_text_(Term, Max, String)), _, String = "<a term too large to show>").

bounded_text_(Term, Max, String) :-
    copy_term_nat(Term, T0),
    shrink(T0, 4, T),
    numbervars(T, 0, _, [singletons(true)]),
    with_output_to(string(S0), write_term(T, [quoted(true), numbervars(true), portray(false)])),
    (   string_length(S0, L), L > Max
    ->  sub_string(S0, 0, Max, _, S1), string_concat(S1, "...", String)
    ;   String = S0
    ).

shrink(T, _, T) :- var(T), !.
shrink(T, _, S) :- integer(T), T =\= 0, msb(abs(T)) > 3000, !,   % writing its digits would cost more than it says
    Bits is msb(abs(T)) + 1,
    format(atom(S), '<an integer of ~D bits>', [Bits]).
shrink(T, _, S) :- atom(T), !,
    (   atom_length(T, L), L > 80 -> sub_atom(T, 0, 80, _, A), atom_concat(A, '...', S) ; S = T ).
shrink(T, _, S) :- string(T), !,
    (   string_length(T, L), L > 80 -> sub_string(T, 0, 80, _, A), string_concat(A, "...", S) ; S = T ).
shrink(T, 0, '...') :- compound(T), !.
shrink(T, D, S) :- is_list(T), !,
    D1 is D - 1,
    length(T, Len),
    (   Len > 10 -> length(Head, 10), append(Head, _, T), Tail = ['...'] ; Head = T, Tail = [] ),
    shrink_all(Head, D1, Head1),
    append(Head1, Tail, S).
shrink(T, D, S) :- compound(T), !,
    D1 is D - 1,
    compound_name_arguments(T, F, Args),
    length(Args, Len),
    (   Len > 10 -> length(Head, 10), append(Head, _, Args), Tail = ['...'] ; Head = Args, Tail = [] ),
    shrink_all(Head, D1, Head1),
    append(Head1, Tail, Args1),
    compound_name_arguments(S, F, Args1).
shrink(T, _, T).

shrink_all([], _, []).
shrink_all([X|Xs], D, [Y|Ys]) :-
    shrink(X, D, Y),
    shrink_all(Xs, D, Ys).
