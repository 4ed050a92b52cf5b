% plunit tests of akb_sandbox: consult rules/load.pl and src/affordkb/kb/bridge.pl first (tests/api runs them).
:- use_module(sandbox).

fixture("@prefix akb: <https://w3id.org/affordkb#> .
         akb:mug0 a akb:Mug ; akb:hasPart akb:mug0_handle, akb:mug0_body .
         akb:mug0_handle a akb:Handle .  akb:mug0_body a akb:Body .").

setup_scene :-
    ( akb_graph:kb_graph(_) -> true ; user:load_kb ),
    fixture(T),
    setup_call_cleanup(open_string(T, In),
                       rdf_load(In, [graph('https://w3id.org/affordkb/scene/t_sandbox'), format(turtle), silent(true)]),
                       close(In)).
drop_scene :-
    rdf_unload_graph('https://w3id.org/affordkb/scene/t_sandbox').

refused(Text, Why) :-
    catch(( sandboxed_goal(Text, _, _), Why = accepted ),
          error(permission_error(call, sandboxed, _), Ctx),
          ( Ctx = context(_, Why0), string(Why0) -> Why = Why0 ; Why = "not safe" )).
refused_kind(Text, Kind) :-
    catch(( sandboxed_goal(Text, _, _), Kind = accepted ), error(Kind0, _), functor(Kind0, Kind, _)).

answer(Text, Var, Value) :-
    sandboxed_goal(Text, G, Bindings),
    memberchk(Var=Value, Bindings),
    query_module(M),
    akb_graph:in_scene(t_sandbox, sandboxed_call(M:G, 1000, 100000000)).

:- begin_tests(sandbox, [ setup(setup_scene), cleanup(drop_scene) ]).

test(entry_point, [nondet, P == 'https://w3id.org/affordkb#mug0_handle']) :-
    answer("grasp_part(pouring, mug0, P)", 'P', P).
test(explain_of_entry_point, [nondet, true(nonvar(Proof))]) :-
    answer("explain(grasp_part(pouring, mug0, _), Proof)", 'Proof', Proof).
test(library_predicates, X == [1, 2]) :-
    answer("findall(Y, member(Y, [1, 2]), X)", 'X', X).
test(lambda_closure, X == [2, 4]) :-
    answer("maplist([A, B]>>(B is A * 2), [1, 2], X)", 'X', X).
test(bagof_with_carets, X == [a, b]) :-
    answer("setof(K, V^member(K-V, [b-1, a-2]), X)", 'X', X).
test(bounded_concat_within, X == ab) :-
    answer("atom_concat(a, b, X)", 'X', X).
test(bounded_concat_over, throws(error(resource_error(text_length), _))) :-
    answer("length(L, 600), maplist(=(ab), L), atomic_list_concat(L, X)", 'X', _).
test(atoms_paid_in_all, throws(error(resource_error(text_length), _))) :-
    answer("numlist(1, 500, L), member(N, L), atom_number(A, N), upcase_atom(A, X), fail", 'X', _).
test(sub_atom_enumeration_paid, throws(error(resource_error(text_length), _))) :-
    answer("sub_atom(abcdefghijklmnopqrstuvwxyzabcdefghijklmnopqrstuvwxyz, _, _, _, S), fail", 'S', _).
test(assertz, Why == "it changes the database") :-
    refused("assertz(foo(1))", Why).
test(assert_as_closure, Why == "it changes the database") :-
    refused("call(assertz, foo(1))", Why).
test(assert_in_lambda, Why == "it changes the database") :-
    refused("maplist([X]>>assertz(X), [foo(1)])", Why).
test(plan_facts_are_not_writable, Why == "it changes the database") :-
    refused("add_candidates(p, [])", Why).
test(shell, Why == "it runs programs on the server") :-
    refused("shell('rm -rf /')", Why).
test(open_file) :-
    refused("open('/etc/passwd', read, _)", Why),
    once(sub_string(Why, _, _, _, "files")).
test(halt_in_findall, Why == "it would stop the server") :-
    refused("findall(x, halt, _)", Why).
test(message_to_string_with_a_built_goal) :-
    refused("atom_concat(she, ll, N), G =.. [N, 'touch /tmp/x'], F =.. [format, \"~@\", [G]], message_to_string(F, S)",
            Why),
    once(sub_string(Why, _, _, _, "format")).
test(throw_refused) :-
    refused("F =.. [format, \"~@\", [halt]], throw(F)", Why),
    once(sub_string(Why, _, _, _, "throw")).
test(goal_built_at_run_time) :-
    refused("atom_concat(ha, lt, G), call(G)", Why),
    once(sub_string(Why, _, _, _, "variable")).
test(closure_built_at_run_time) :-
    refused("X = shell, maplist(X, [ls])", Why),
    once(sub_string(Why, _, _, _, "variable")).
test(sleep) :-
    refused("sleep(30)", Why),
    once(sub_string(Why, _, _, _, "blocks")).
test(op) :-
    refused("op(700, xfx, ===>)", Why),
    once(sub_string(Why, _, _, _, "settings")).
test(format_to_atom) :-
    refused("format(atom(_), '~*c', [2000000000, 0'x])", Why),
    once(sub_string(Why, _, _, _, "output")).
test(catch_any) :-
    refused("catch(repeat, _, true)", Why),
    once(sub_string(Why, _, _, _, "error(_, _)")).
test(catch_time_limit) :-
    refused("catch(repeat, time_limit_exceeded, true)", Why),
    once(sub_string(Why, _, _, _, "limits")).
test(catch_named_error_allowed, X == caught) :-
    answer("catch(atom_length(_, _), error(instantiation_error, _), X = caught)", 'X', X).
test(catch_recovery_checked, Why == "it runs programs on the server") :-
    refused("catch(atom_length(_, _), error(_, _), shell(ls))", Why).
test(module_qualified) :-
    refused("system:atom_concat(a, b, _)", Why),
    once(sub_string(Why, _, _, _, "module-qualified")).
test(module_qualified_rdf_db) :-
    refused("rdf_db:rdf_retractall(_, _, _, _)", Why),
    once(sub_string(Why, _, _, _, "module-qualified")).
test(data_named_like_a_module_allowed) :-
    sandboxed_goal("triple(S, rdfs:label, L)", _, _).
test(rule_bodies_not_read) :-
    refused("clause(grasp_part(_, _, _), B)", Why),
    once(sub_string(Why, _, _, _, "rules")).
test(not_on_the_list) :-
    refused("tab(3)", Why),
    once(sub_string(Why, _, _, _, "output")).
test(quasi_quotation) :-
    refused("X = {|string(Y)||hello|}", Why),
    once(sub_string(Why, _, _, _, "quasi")).
test(unknown_predicate, Kind == existence_error) :-
    refused_kind("no_such_predicate_anywhere(1)", Kind).
test(bounded_text_of_a_large_term) :-
    length(L, 100000), maplist(=(abcdefghijklmnopqrstuvwxyzabcdefghijklmnopqrstuvwxyzabcdefghijklmnopqrstuvwxyzabcdefghijklmnopqrstuvwxyz), L),
    bounded_text(f(L, L), 300, S),
    string_length(S, N), N =< 303.
test(answer_too_deep, throws(error(resource_error(answer_depth), _))) :-
    length(L, 300), foldl([_, T0, f(T0)]>>true, L, a, T),
    answer_shape(T, 200, 4000, _).
test(answer_long_list_is_flat, N == 10000) :-
    length(L, 10000), maplist(=(x), L),
    answer_shape(L, 200, 4000, N).
test(answer_integer_too_long, throws(error(resource_error(answer_integer), _))) :-
    X is 10^5000,
    answer_shape([X], 200, 4000, _).

:- end_tests(sandbox).
