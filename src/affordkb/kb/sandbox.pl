:- module(akb_sandbox,
          [ sandboxed_goal/3,      % +Text, -Goal, -Bindings
            check_goal/1,          % +Goal
            sandboxed_call/3,      % :Goal, +TextLimit, +StackLimit
            answer_text_size/2,    % +Term, -Chars
            query_module/1         % -Module
          ]).
/** <module> Knowledge queries from untrusted clients

Goals that arrive over HTTP are read into a module of their own (akb_query), which sees SWI-Prolog's
system predicates, the read-only entry points of rules/ (entry_point/1) and nothing of `user`. Before
a goal runs:

  - library(sandbox)'s safe_goal/1 proves that every predicate it can reach is on the sandbox's list
    of safe predicates or is one of our entry points (no files, shell, network, halt);
  - check_goal/1 refuses explicitly what the sandbox would let through but this service must not
    allow: changes to the database (library(sandbox) judges assertz/1 on a local predicate safe), to
    the loaded rules, to flags and global variables, output and serialisation (they build text
    outside Prolog's stacks, in C loops no time limit interrupts), catching the limits' exceptions,
    cleanup handlers (they run after a limit fired), and module-qualified calls (they would bypass
    akb_query's bounded text predicates).

Inside akb_query, atom_concat/3 and atomic_list_concat/2,3 refuse to build text longer than the
query's text limit, and sandboxed_call/3 lowers the stack limit for the goal: together they bound the
memory one query can take. The time and inference limits are the caller's (akb_bridge:py_safe_query/7).
*/
:- use_module(library(sandbox)).
:- use_module(library(lists)).
:- use_module(library(apply)).

%!  query_module(-Module) is det.
%
%   The module user goals are read and run in.
query_module(akb_query).

%!  entry_point(?PI) is nondet.
%
%   PI (Module:Name/Arity) is a read-only entry point of the rules that a sandboxed goal may call.
%   Not listed: akb_graph:register_kb_graph/1, akb_choice:add_candidates/2 and drop_plan/1 (writes).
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
entry_point(akb_choice:method/2).
entry_point(akb_choice:candidate/6).
entry_point(akb_choice:approach/3).
entry_point(akb_choice:part_outward/3).
entry_point(akb_choice:acceptable/4).
entry_point(akb_choice:rejected/5).
entry_point(akb_choice:ranked/4).
entry_point(akb_choice:chosen_grasp/4).
entry_point(akb_choice:through_body/2).
entry_point(akb_explain:explain/2).

%!  meta_entry(?Head, ?Called) is nondet.
%
%   The entry points that call a goal of the user's: the sandbox checks Called as the user's goal.
meta_entry(akb_graph:in_scene(_, G), [G]).
meta_entry(akb_explain:explain(G, _), [G]).

:- multifile sandbox:safe_primitive/1, sandbox:safe_meta/2.

% The entry points' bodies read rdf_db (which library(sandbox) does not know): they are ours and read
% only, so the sandbox takes them as primitives instead of walking into them. (Written as
% sandbox:(Head :- Body): library(sandbox)'s expansion of sandbox:safe_primitive/1 clauses wants each
% predicate defined already, and the rules load after this file.)
sandbox:(safe_primitive(Goal) :- akb_sandbox:safe_entry(Goal)).
sandbox:safe_meta(Head, Called) :-
    meta_entry(Head, Called).

safe_entry(Goal) :-
    nonvar(Goal), Goal = M:H, callable(H),
    functor(H, N, A),
    entry_point(M:N/A),
    \+ meta_entry(M:H, _).

%!  refused_predicate(?Name, ?Arity, ?Why) is nondet.
%
%   A sandboxed goal may not name Name/Arity (Arity `any` for every arity; an atom Name alone, as a
%   closure, is refused too). Why is the reason the client reads.
refused_predicate(Name, any, "it changes the database") :-
    member(Name, [assert, asserta, assertz, retract, retractall, abolish, erase, recorda, recordz,
                  abolish_all_tables, abolish_table_subgoals, abolish_private_tables, abolish_shared_tables,
                  flag, nb_setval, b_setval, nb_linkval, rdf_assert, rdf_retractall, rdf_update,
                  rdf_unload_graph, rdf_load, rdf_transaction, add_candidates, drop_plan,
                  register_kb_graph]).
refused_predicate(Name, any, "it changes the loaded rules") :-
    member(Name, [consult, ensure_loaded, use_module, load_files, reexport, make, compile_aux_clauses,
                  dynamic, multifile, discontiguous, table]).
refused_predicate(Name, any, "it changes Prolog's settings") :-
    member(Name, [set_prolog_flag, create_prolog_flag, set_prolog_stack, set_stream, op, style_check,
                  garbage_collect_atoms, set_module, add_import_module, delete_import_module]).
refused_predicate(Name, any, "it writes output or serialises terms: that builds text outside Prolog's \c
                              stacks, which no limit bounds, and this service has no output channel") :-
    member(Name, [format, format_atom, sformat, with_output_to, tab, write, writeln, print, writeq,
                  write_canonical, write_term, portray_clause, print_message, print_message_lines,
                  term_to_atom, term_string, with_tty_raw, put_char, nl]).
refused_predicate(Name, any, "it reads input, which this service has none of") :-
    member(Name, [read, read_term, get_char, peek_char, get_code, peek_code, get_byte, peek_byte,
                  read_pending_codes, read_pending_chars]).
refused_predicate(Name, any, "it would run code after a limit stopped the goal") :-
    member(Name, [setup_call_cleanup, call_cleanup, setup_call_catcher_cleanup, catch_with_backtrace]).
refused_predicate(Name, any, "it blocks the engine thread, where a time limit does not interrupt a blocking wait") :-
    member(Name, [sleep, thread_get_message, thread_peek_message, thread_send_message, thread_join, thread_wait,
                  thread_idle, with_mutex, mutex_lock, mutex_unlock, wait_for_input, thread_create]).
refused_predicate(Name, any, "it would stop the server") :-
    member(Name, [halt, abort, thread_exit, thread_signal, prolog]).
refused_predicate(Name, any, "it runs programs on the server") :-
    member(Name, [shell, process_create]).
refused_predicate(Name, any, "it opens files, streams or network connections") :-
    member(Name, [open, see, tell, open_null_stream, tcp_connect, http_open, exists_file,
                  delete_file, directory_files]).

%!  sandboxed_goal(+Text, -Goal, -Bindings) is det.
%
%   Read Goal from Text in akb_query and check it (check_goal/1, then library(sandbox)).
%
%   @error permission_error(call, sandboxed, What) with a context naming why, when refused.
sandboxed_goal(Text, Goal, Bindings) :-
    prepare,
    query_module(M),
    term_string(Goal, Text, [variable_names(Bindings), module(M)]),
    (   callable(Goal) -> true ; type_error(callable, Goal) ),
    check_goal(Goal),
    safe_goal(M:Goal).

%!  check_goal(+Goal) is det.
%
%   Refuse Goal when it calls a refused predicate (by name, or as the closure of a meta-predicate
%   such as call/N, findall/3 or maplist/2), catches any exception or a limit's, or calls a predicate
%   through a module qualification.
%
%   @error permission_error(call, sandboxed, PI) with context(PI, Why).
check_goal(Goal) :-
    (   (   refused_call(Goal, PI, Why)
        ;   sub_term(T, Goal), compound(T), refusal(T, PI, Why)
        )
    ->  throw(error(permission_error(call, sandboxed, PI), context(PI, Why)))
    ;   true
    ).

refusal(T, PI, Why) :-
    refused_call(T, PI, Why).
refusal(T, PI, Why) :-                  % an atom in a goal or closure position: call(assertz, X)
    query_module(M),
    catch(predicate_property(M:T, meta_predicate(Spec)), _, fail),
    arg(I, Spec, S), meta_arg(S),
    arg(I, T, A), atom(A),
    (   refused_predicate(A, any, Why) ; A == catch, Why = "catch/3 may not be called as a closure" ),
    PI = A/closure.
refusal(catch(_, C, _), catch/3, Why) :-
    (   var(C)
    ->  Why = "a catch/3 whose catcher is a variable would catch the time and inference limits: \c
               name the error, e.g. error(_, _)"
    ;   member(Limit, [time_limit_exceeded, inference_limit_exceeded, '$aborted']),
        \+ C \= Limit
    ->  format(string(Why), "catch/3 may not catch ~w", [Limit])
    ).
refusal(M:G, M:Name/Arity, Why) :-
    atom(M), callable(G), current_module(M),
    functor(G, Name, Arity),
    current_predicate(M:Name/_),
    format(string(Why), "module-qualified calls are not allowed: call ~w unqualified", [Name]).

refused_call(T, Name/Arity, Why) :-
    callable(T),
    functor(T, Name, Arity),
    refused_predicate(Name, any, Why),
    !.

meta_arg(S) :- integer(S).
meta_arg(^).
meta_arg(//).

%!  prepare is det.
%
%   Set akb_query up once: it inherits from `system` only and imports the entry points.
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
    forall(entry_point(PI), @(import(PI), M)),
    define_bounded_text(M),
    assertz(prepared).

%   atom_concat/3 and atomic_list_concat/2,3 in akb_query: the system's, after a length check.
define_bounded_text(M) :-
    forall(bounded(Head, _),
           ( @(redefine_system_predicate(Head), M),
             Head =.. [Name|Args],
             Checked =.. [checked, Name|Args],
             assertz((M:Head :- akb_sandbox:Checked)) )).

bounded(atom_concat(_, _, _), system:atom_concat/3).
bounded(atomic_list_concat(_, _), system:atomic_list_concat/2).
bounded(atomic_list_concat(_, _, _), system:atomic_list_concat/3).

:- thread_local text_limit/1.

checked(atom_concat, A, B, C) :-
    (   var(C) -> text_length_of([A, B], N), within_text_limit(atom_concat/3, N) ; true ),
    atom_concat(A, B, C).
checked(atomic_list_concat, L, Sep, C) :-
    (   var(C), is_list(L)
    ->  length(L, K), text_length_of([Sep], S), text_length_of(L, N0),
        N is N0 + max(0, K - 1) * S,
        within_text_limit(atomic_list_concat/3, N)
    ;   true
    ),
    atomic_list_concat(L, Sep, C).

checked(atomic_list_concat, L, C) :-
    (   var(C) -> text_length_of(L, N), within_text_limit(atomic_list_concat/2, N) ; true ),
    atomic_list_concat(L, C).
text_length_of(L, N) :-
    must_be(list, L),
    foldl([X, N0, N1]>>( atomic(X) -> atom_length(X, K), N1 is N0 + K ; N1 = N0 ), L, 0, N).

within_text_limit(PI, N) :-
    (   text_limit(Max), N > Max
    ->  throw(error(resource_error(text_length), context(PI, N)))
    ;   true
    ).

%!  sandboxed_call(:Goal, +TextLimit, +StackLimit) is nondet.
%
%   Call Goal with text built by akb_query's concatenations bounded by TextLimit characters and the
%   stacks by StackLimit bytes; output goes nowhere and input is empty.
:- meta_predicate sandboxed_call(0, +, +).
sandboxed_call(Goal, TextLimit, StackLimit) :-
    current_prolog_flag(stack_limit, Old),
    current_output(Out), current_input(In),
    setup_call_cleanup(
        ( open_null_stream(Null), open_string("", Empty),
          set_output(Null), set_input(Empty),
          asserta(text_limit(TextLimit), Ref),
          set_prolog_flag(stack_limit, StackLimit) ),
        Goal,
        ( set_prolog_flag(stack_limit, Old),
          erase(Ref),
          set_output(Out), set_input(In),
          close(Null), close(Empty) )).

%!  answer_text_size(+Term, -Chars) is det.
%
%   The characters of text (atoms, strings) in Term: an answer of many references to one long atom
%   is small on the stack but huge as JSON.
answer_text_size(Term, Chars) :-
    answer_text_size(Term, 0, Chars).

answer_text_size(T, N0, N) :-
    (   var(T) -> N = N0
    ;   atom(T) -> atom_length(T, K), N is N0 + K
    ;   string(T) -> string_length(T, K), N is N0 + K
    ;   compound(T) -> T =.. [_|Args], foldl(answer_text_size, Args, N0, N)
    ;   N is N0 + 8
    ).
