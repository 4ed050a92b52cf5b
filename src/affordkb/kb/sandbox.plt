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
test(bounded_concat_within, X == ab) :-
    answer("atom_concat(a, b, X)", 'X', X).
test(bounded_concat_over, throws(error(resource_error(text_length), _))) :-
    answer("length(L, 600), maplist(=(ab), L), atomic_list_concat(L, X)", 'X', _).
test(assertz, Why == "it changes the database") :-
    refused("assertz(foo(1))", Why).
test(assert_as_closure, Why == "it changes the database") :-
    refused("call(assertz, foo(1))", Why).
test(retract, Why == "it changes the database") :-
    refused("retract(foo(_))", Why).
test(abolish, Why == "it changes the database") :-
    refused("abolish(foo/1)", Why).
test(plan_facts_are_not_writable, Why == "it changes the database") :-
    refused("add_candidates(p, [])", Why).
test(shell, Why == "it runs programs on the server") :-
    refused("shell('rm -rf /')", Why).
test(open_file, Why == "it opens files, streams or network connections") :-
    refused("open('/etc/passwd', read, _)", Why).
test(halt, Why == "it would stop the server") :-
    refused("halt", Why).
test(halt_in_findall, Why == "it would stop the server") :-
    refused("findall(x, halt, _)", Why).
test(sleep) :-
    refused("sleep(30)", Why),
    once(sub_string(Why, _, _, _, "blocks")).
test(consult, Why == "it changes the loaded rules") :-
    refused("consult('/tmp/x.pl')", Why).
test(format_to_atom) :-
    refused("format(atom(_), '~*c', [2000000000, 0'x])", Why),
    once(sub_string(Why, _, _, _, "output")).
test(catch_any) :-
    refused("catch(repeat, _, true)", Why),
    once(sub_string(Why, _, _, _, "variable")).
test(catch_time_limit, Why == "catch/3 may not catch time_limit_exceeded") :-
    refused("catch(repeat, time_limit_exceeded, true)", Why).
test(catch_named_error_allowed, X == caught) :-
    answer("catch(atom_length(_, _), error(instantiation_error, _), X = caught)", 'X', X).
test(module_qualified) :-
    refused("system:atom_concat(a, b, _)", Why),
    once(sub_string(Why, _, _, _, "module-qualified")).
test(data_named_like_a_module_allowed) :-
    sandboxed_goal("triple(S, rdfs:label, L)", _, _).
test(variable_goal, Kind == instantiation_error) :-
    refused_kind("G = halt, call(G)", Kind).
test(unknown_predicate_of_user_module, Kind == existence_error) :-
    refused_kind("load_kb", Kind).

:- end_tests(sandbox).
