:- module(akb_bridge,
          [ py_query/6,            % +GoalText, +Scene, +Max, +Seconds, +Inferences, -Json
            py_safe_query/8,       % +GoalText, +Scene, +Max, +Seconds, +Inferences, +Text, +Stack, -Json
            py_apply/4,            % +Graph, +AddNTriples, +DelNTriples, -Json
            py_replace/3,          % +Graph, +NTriples, -Json
            py_graph_triples/2,    % +Graph, -Json
            py_graphs/1,           % -Json
            py_add_plan/3,         % +Plan, +FactsText, -Json
            py_check_plan/3,       % +Plan, +UpdateText, -Json
            py_plan_reasons/4,     % +Plan, +Method, +Task, -Json
            py_drop_plan/2         % +Plan, -Json
          ]).
/** <module> The bridge between Python and the rules

Python calls only these predicates, always from the one engine thread. Arguments arrive as text;
answers leave as JSON text that Python turns into Python values, so no Prolog term text and no byte
strings reach a caller. Triples cross as N-Triples, which keeps IRIs, blank-node labels, datatypes and
language tags exact.

Lexical forms are kept exact too. rdf_db shares one stored literal among all that compare equal, and it
compares numeric literals with an atom lexical form by value: "1.0"^^xsd:decimal asserted after "1"^^xsd:decimal
(in any graph, the kb's included, even one since retracted) reads back as "1", and retracting "1.0" then finds
nothing. Any other value it matches without its datatype ("1"^^xsd:integer and "1"^^xsd:decimal as strings are
one triple to it). So a literal of a numeric datatype is stored as literal(type(T, lexical_form(T, Text))),
Text the lexical form as a string: a term rdf_db compares whole, datatype and text. rdf11's rdf/3 reads it as
a number (1.0^^xsd:decimal, through its out_type_hook/3 below), so the rules compare numbers as before. Only a
pattern with the number bound (rdf(S, P, 1.0^^xsd:decimal)) no longer matches a scene's literal (it matched
those spelled as rdf11 spells the number, and no other): read the value and compare it (number_value/2).
*/
:- use_module(library(semweb/rdf_db)).     % raw literal(type(T, Lex)) terms: exact round trip
:- use_module(library(xsdp_types), [xsdp_numeric_uri/2]).
:- use_module(library(sgml), [xsd_number_string/2]).
:- use_module(library(semweb/rdf_ntriples)).
:- use_module(library(http/json)).
:- use_module(library(time)).
:- use_module(library(apply)).
:- use_module(library(lists)).
:- use_module(library(yall)).
:- use_module(library(pairs), [group_pairs_by_key/2]).
:- use_module(sandbox).

% rdf11's literal operators, to read answers that rules return as rdf11 values.
:- op(110, xfx, @).
:- op(650, xfx, ^^).

%!  py_query(+GoalText, +Scene, +Max, +Seconds, +Inferences, -Json) is det.
%
%   Prove the goal read from GoalText (in the scope of Scene, or every graph when Scene is '') and
%   return up to Max answers as JSON `{"ok":true,"vars":[...],"answers":[...],"more":Bool}`, or
%   `{"ok":false,"error":{"kind":K,"message":M,...}}`. Seconds and Inferences bound the proof.
py_query(Text, Scene, Max, Seconds, Inferences, Json) :-
    catch(query_dict(trusted, Text, Scene, Max, Seconds, Inferences, Dict), E,
          error_dict(trusted, E, Text, Dict)),
    json_text(Dict, Json).

%!  py_safe_query(+GoalText, +Scene, +Max, +Seconds, +Inferences, +TextLimit, +StackLimit, -Json) is det.
%
%   py_query/6 for goals from untrusted clients: the goal is read in akb_sandbox's query module and
%   refused unless akb_sandbox accepts it; it runs with text of at most TextLimit characters per
%   concatenation and the stacks bounded by StackLimit bytes, and its answers' text by TextLimit.
%   A refusal is `{"ok":false,"error":{"kind":"refused","message":Why,"predicate":PI}}`.
py_safe_query(Text, Scene, Max, Seconds, Inferences, TextLimit, StackLimit, Json) :-
    catch(( maplist(text_number, [TextLimit, StackLimit], [TL, SL]),
            query_dict(sandboxed(TL, SL), Text, Scene, Max, Seconds, Inferences, Dict) ),
          E, error_dict(sandboxed, E, Text, Dict)),
    json_text(Dict, Json).

query_dict(Mode, Text, Scene0, Max0, Seconds0, Inferences0, _{ok:true, vars:Names, answers:Rows, more:More}) :-
    maplist(text_number, [Max0, Seconds0, Inferences0], [Max, Seconds, Inferences]),
    atom_string(Scene, Scene0),
    mode_goal(Mode, Text, M, Goal, Bindings),
    include(named_var, Bindings, Shown),
    maplist([Name=Var, Name, Var]>>true, Shown, Names, Vars),
    (   Scene == '' -> Scoped = M:Goal ; Scoped = akb_graph:in_scene(Scene, M:Goal) ),
    N is Max + 1,
    % Encoding counts against the limits too: a huge answer must not hold the engine thread.
    call_with_time_limit(Seconds,
        ( call_with_inference_limit(once(mode_call(Mode, findnsols(N, Vars, Scoped, Found0))), Inferences, Why),
          (   Why == inference_limit_exceeded -> throw(inference_limit_exceeded) ; true ),
          (   acyclic_term(Found0) -> true ; domain_error(acyclic_answer, Text) ),
          length(Found0, Len),
          (   Len > Max -> More = true, length(Found, Max), append(Found, _, Found0)
          ;   More = false, Found = Found0
          ),
          mode_check_answer(Mode, Found),
          maplist(encode_row, Found, Rows) )).

mode_goal(trusted, Text, user, Goal, Bindings) :-
    read_goal(Text, Goal, Bindings).
mode_goal(sandboxed(_, _), Text, M, Goal, Bindings) :-
    query_module(M),
    sandboxed_goal(Text, Goal, Bindings).

:- meta_predicate mode_call(+, 0).
mode_call(trusted, Goal) :- call(Goal).
mode_call(sandboxed(TextLimit, StackLimit), Goal) :- sandboxed_call(Goal, TextLimit, StackLimit).

%   JSON readers limit nesting (Python's json: about 1000 levels) and integer digits (Python: 4300):
%   a deeper answer or a longer integer is refused here, with a message, rather than break the reader.
answer_max_depth(200).
answer_max_digits(4000).

mode_check_answer(Mode, Found) :-
    answer_max_depth(Depth), answer_max_digits(Digits),
    answer_shape(Found, Depth, Digits, Chars),
    (   Mode = sandboxed(TextLimit, _), Chars > TextLimit
    ->  throw(error(resource_error(answer_text), context(answer, Chars)))
    ;   true
    ).

text_number(T, N) :- ( number(T) -> N = T ; number_string(N, T) ).

read_goal(Text, Goal, Bindings) :-
    term_string(Goal, Text, [variable_names(Bindings), module(user)]),
    (   callable(Goal) -> true ; type_error(callable, Goal) ).

named_var(Name=_) :- \+ sub_atom(Name, 0, _, _, '_').

encode_row(Values, Row) :- maplist(encode, Values, Row).

%   encode(+Term, -JSON): IRIs, blank nodes, literals, numbers, strings, lists and compounds, tagged
%   so that Python can rebuild each as its own kind of value.
encode(V, null) :- var(V), !.
encode(N, N) :- integer(N), !.
encode(F, J) :- float(F), !, ( F =:= F, abs(F) =\= inf -> J = F ; format(string(S), "~w", [F]), J = _{t:float, v:S} ).
encode(S, _{t:str, v:S}) :- string(S), !.
encode(A, J) :- atom(A), !, encode_atom(A, J).
encode(L, J) :- is_list(L), !, maplist(encode, L, J).
encode(literal(L), J) :- !, encode_literal(L, J).
encode(V^^T, _{t:lit, v:Lex, dt:T}) :- !, lexical(V, Lex).
encode(V@L, _{t:lit, v:Lex, lang:L}) :- !, lexical(V, Lex).
encode(D, _{t:text, v:S}) :- is_dict(D), !, bounded_text(D, 1000, S).  % a dict's functor is no JSON
encode(T, _{t:term, f:F, a:Args}) :- compound(T), !,
    compound_name_arguments(T, F, As), maplist(encode, As, Args).
encode(X, _{t:text, v:S}) :- bounded_text(X, 1000, S).

encode_atom(A, _{t:bnode, v:Id}) :- sub_atom(A, 0, 2, _, '_:'), !, sub_atom(A, 2, _, 0, Id).
encode_atom(A, _{t:iri, v:A}) :- iri_like(A), !.
encode_atom(A, _{t:atom, v:S}) :- atom_string(A, S).  % a string: the atom null is not JSON null

iri_like(A) :-
    sub_atom(A, B, _, _, ':'), B > 1, !,
    sub_atom(A, 0, B, _, Scheme),
    atom_codes(Scheme, [C|Cs]), code_type(C, alpha),
    forall(member(X, Cs), ( code_type(X, alnum) ; memberchk(X, `+-.`) )),
    \+ sub_atom(A, _, _, _, ' ').

encode_literal(type(T, V), _{t:lit, v:Lex, dt:T}) :- !, lexical(V, Lex).
encode_literal(lang(L, V), _{t:lit, v:Lex, lang:L}) :- !, lexical(V, Lex).
encode_literal(V, _{t:lit, v:Lex}) :- lexical(V, Lex).

lexical(lexical_form(_, S), S) :- string(S), !.   % a numeric literal as stored (stored/2)
lexical(V, S) :- ( string(V) -> S = V ; atom(V) -> atom_string(V, S) ; format(string(S), "~w", [V]) ).

%   error_dict(+Mode, +Error, +GoalText, -Dict): the reply for an error. A sandboxed goal's errors
%   are described by our own messages only: SWI-Prolog's message translation runs format/2 on parts
%   of the error term, and a client's term must never be formatted (`~@` calls a goal). The reply is
%   built under a time limit and its text is bounded, however large the error term.
error_dict(Mode, E, Text, Dict) :-
    catch(call_with_time_limit(2, error_dict_(Mode, E, Text, Dict)), _,
          Dict = _{ok:false, error:_{kind:exception, message:"the error could not be described", goal:Text}}).

error_dict_(Mode, E, Text, _{ok:false, error:Err}) :-
    error_kind(E, Kind, Extra),
    message_text(Mode, E, Msg0),
    bounded_string(Msg0, Msg),
    put_dict(Extra, _{kind:Kind, message:Msg, goal:Text}, Err).

bounded_string(S0, S) :-
    (   string_length(S0, L), L > 2000 -> sub_string(S0, 0, 2000, _, S1), string_concat(S1, "...", S) ; S = S0 ).

error_kind(error(syntax_error(What0), string(S, Pos)), syntax, _{what:What, line:L, column:C}) :-
    integer(Pos), !,
    bounded_text(What0, 200, What),
    line_column(S, Pos, L, C).
error_kind(error(syntax_error(What0), _), syntax, _{what:What}) :- !,
    bounded_text(What0, 200, What).
error_kind(error(permission_error(call, sandboxed, PI), context(_, Why)), refused, _{predicate:S, why:Why}) :-
    string(Why), !,
    bounded_text(PI, 200, S).
error_kind(time_limit_exceeded, time_limit, _{}) :- !.
error_kind(inference_limit_exceeded, inference_limit, _{}) :- !.
error_kind(error(existence_error(procedure, PI), _), unknown_predicate, _{predicate:S}) :- !,
    bounded_text(PI, 200, S).
error_kind(error(Formal, _), Kind, _{}) :- compound(Formal), !, functor(Formal, Kind, _).
error_kind(error(Formal, _), Formal, _{}) :- atom(Formal), !.
error_kind(_, exception, _{}).

line_column(S, Pos, Line, Col) :-
    sub_string(S, 0, Pos, _, Before),
    split_string(Before, "\n", "", Lines),
    length(Lines, Line),
    last(Lines, LastLine),
    string_length(LastLine, C0),
    Col is C0 + 1.

%   message_text(+Mode, +Error, -Message): what the client reads. Trusted goals (the CLI, the REPL)
%   get SWI-Prolog's own translation of errors this does not know; sandboxed goals get ours only.
message_text(_, error(permission_error(call, sandboxed, PI), context(_, Why)), Msg) :- string(Why), !,
    bounded_text(PI, 200, P),
    format(string(Msg), "Refused ~w: ~w", [P, Why]).
message_text(_, error(resource_error(text_length), context(PI, N)), Msg) :- !,
    format(string(Msg), "~q would make ~D characters of text, past the query's text limit (every atom a \c
                         query makes counts)", [PI, N]).
message_text(_, error(resource_error(entry_argument), context(_, Max)), Msg) :- !,
    format(string(Msg), "A name or literal given to an entry point holds more than ~D characters (or digits)",
           [Max]).
message_text(_, error(resource_error(integer_size), context(Op, Bits)), Msg) :- !,
    format(string(Msg), "~q would make an integer of ~D bits, more than a query may", [Op, Bits]).
message_text(_, error(resource_error(answer_text), context(answer, N)), Msg) :- !,
    format(string(Msg), "The answers hold ~D characters of text, more than the query's text limit", [N]).
message_text(_, error(resource_error(answer_depth), context(answer, N)), Msg) :- !,
    format(string(Msg), "An answer nests deeper than ~D levels, more than a JSON reply may", [N]).
message_text(_, error(resource_error(answer_integer), context(answer, Bits)), Msg) :- !,
    Digits is integer(Bits * log(2) / log(10)),
    format(string(Msg), "An answer holds an integer of more than ~D digits, more than a JSON reply may", [Digits]).
message_text(_, time_limit_exceeded, "Time limit exceeded: the goal ran too long (or loops)") :- !.
message_text(_, inference_limit_exceeded, "Inference limit exceeded: the goal ran too long (or loops)") :- !.
message_text(_, error(existence_error(procedure, PI), _), Msg) :- !,
    bounded_text(PI, 200, P),
    format(string(Msg), "Unknown procedure: ~w", [P]).
message_text(_, error(syntax_error(What), _), Msg) :-   % the reader's own terms: safe to translate
    (   atom(What) ; compound(What), What =.. [_|Args], maplist(atomic, Args) ), !,
    translated(error(syntax_error(What), _), Msg0),
    split_string(Msg0, "\n", "", [Msg1|_]),
    bounded_string(Msg1, Msg).
message_text(_, error(syntax_error(What), _), Msg) :- !,
    bounded_text(What, 200, W),
    format(string(Msg), "Syntax error: ~w", [W]).
message_text(trusted, E, Msg) :- !,
    translated(E, Msg).
message_text(sandboxed, E, Msg) :-
    sandboxed_message(E, Msg).

%   The errors a sandboxed goal can meet, described from their parts, each part written bounded.
sandboxed_message(error(Formal, _), Msg) :-
    nonvar(Formal), Formal = resource_error(What), !,
    bounded_text(What, 100, W),
    format(string(Msg), "Memory limit exceeded (~w): the goal used more than the query may", [W]).
sandboxed_message(error(Formal, _), Msg) :-
    nonvar(Formal), compound(Formal), !,
    compound_name_arguments(Formal, Kind, Args),
    maplist([A, T]>>bounded_text(A, 200, T), Args, Texts),
    atomic_list_concat(Texts, ', ', Parts),
    format(string(Msg), "~w: ~w", [Kind, Parts]).
sandboxed_message(error(Formal, _), Msg) :-
    atom(Formal), !,
    format(string(Msg), "~w", [Formal]).
sandboxed_message(E, Msg) :-
    bounded_text(E, 200, T),
    format(string(Msg), "The goal raised ~w", [T]).

translated(E, Msg) :-
    catch(( '$messages':translate_message(E, Lines, []),
            with_output_to(string(Msg0), print_message_lines(current_output, '', Lines)),
            split_string(Msg0, "", "\n ", [Msg]) ),
          _, format(string(Msg), "~q", [E])).

%   json_text(+Dict, -Json): Dict as compact JSON text, what json_write_dict/3 with width(0) writes (numbers,
%   true/false/null, atoms and strings as JSON strings, lists, dicts) without its layout machinery, which took
%   half of a short query's time in Prolog. Strings go through library(http/json)'s own escaping (C).
json_text(Dict, Json) :-
    with_output_to(string(Json), ( current_output(Out), json_out(Dict, Out) )).

json_out(N, Out) :- number(N), !,
    (   integer(N) -> write(Out, N) ; float(N) -> write(Out, N) ; F is float(N), write(Out, F) ).
json_out(true, Out) :- !, write(Out, true).
json_out(false, Out) :- !, write(Out, false).
json_out(null, Out) :- !, write(Out, null).
json_out(S, Out) :- ( atom(S) ; string(S) ), !, json:json_write_string(Out, S).
json_out(L, Out) :- is_list(L), !, write(Out, '['), json_items(L, Out), write(Out, ']').
json_out(D, Out) :- is_dict(D), !,
    dict_pairs(D, _, Pairs), write(Out, '{'), json_pairs(Pairs, Out), write(Out, '}').
json_out(X, _) :- type_error(json_term, X).

json_items([], _).
json_items([X|Xs], Out) :- json_out(X, Out), json_more_items(Xs, Out).
json_more_items([], _).
json_more_items([X|Xs], Out) :- write(Out, ','), json_out(X, Out), json_more_items(Xs, Out).

json_pairs([], _).
json_pairs([K-V|Ps], Out) :- json_pair(K, V, Out), json_more_pairs(Ps, Out).
json_more_pairs([], _).
json_more_pairs([K-V|Ps], Out) :- write(Out, ','), json_pair(K, V, Out), json_more_pairs(Ps, Out).
json_pair(K, V, Out) :-
    (   atom(K) -> json:json_write_string(Out, K) ; format(Out, '"~w"', [K]) ),
    write(Out, ':'), json_out(V, Out).

%!  py_apply(+Graph, +AddNTriples, +DelNTriples, -Json) is det.
%
%   Remove the triples of DelNTriples from Graph and add those of AddNTriples, as one transaction.
%   Json counts them: `{"ok":true,"added":A,"removed":R}`.
py_apply(Graph0, AddText, DelText, Json) :-
    atom_string(Graph, Graph0),
    catch(( ntriples(AddText, Adds),
            ntriples(DelText, Dels),
            rdf_transaction(( maplist(retract_in(Graph), Dels),
                              maplist(assert_in(Graph), Adds) )),
            length(Adds, A), length(Dels, R),
            Dict = _{ok:true, added:A, removed:R} ),
          E, error_dict(trusted, E, "", Dict)),
    json_text(Dict, Json).

%!  py_replace(+Graph, +NTriples, -Json) is det.
%
%   The bulk path: Graph holds exactly the triples of NTriples afterwards.
py_replace(Graph0, Text, Json) :-
    atom_string(Graph, Graph0),
    catch(( ntriples(Text, Triples),
            rdf_transaction(( rdf_unload_graph(Graph), maplist(assert_in(Graph), Triples) )),
            length(Triples, A),
            Dict = _{ok:true, added:A, removed:0} ),
          E, error_dict(trusted, E, "", Dict)),
    json_text(Dict, Json).

ntriples("", []) :- !.
ntriples('', []) :- !.
ntriples(Text, Triples) :-
    setup_call_cleanup(open_string(Text, In),
                       rdf_read_ntriples(In, Triples, [anon_prefix('_:'), on_error(error)]),
                       close(In)).

assert_in(G, rdf(S, P, O0)) :- stored(O0, O), rdf_assert(S, P, O, G).
% rdf_retractall/4 with a plain literal(V) also removes "V"@en and typed twins: put those back.
retract_in(G, rdf(S, P, literal(V))) :- atomic(V), !,
    findall(Twin, ( rdf(S, P, Twin, G), Twin = literal(X), X \== V, literal_text(X, V) ), Twins),
    rdf_retractall(S, P, literal(V), G),
    forall(member(T, Twins), rdf_assert(S, P, T, G)).
retract_in(G, rdf(S, P, O0)) :-
    stored(O0, O),
    rdf_retractall(S, P, O, G),
    (   O \== O0 -> rdf_retractall(S, P, O0, G) ; true ).   % and as an rdf11 assert (the REPL's) stores it

literal_text(lang(_, V), V).
literal_text(type(_, V), V).

%!  stored(+Object, -Stored) is det.
%
%   The term rdf_db holds for an object read from N-Triples: a numeric literal as
%   literal(type(T, lexical_form(T, Text))) (see the module's documentation), anything else as it is.
stored(literal(type(T, Lex)), literal(type(T, lexical_form(T, Text)))) :-
    atom(Lex), xsdp_numeric_uri(T, _), !,
    atom_string(Lex, Text).
stored(O, O).

%   rdf11 reads a stored numeric literal as its number, as it reads one with an atom lexical form, and
%   a form with a plus sign as a number too (xsd_number_string(N, "+7") gives the term +(7)). A lexical
%   form that is no number (validation lets none in) reads as its text.
:- multifile rdf11:out_type_hook/3.
rdf11:out_type_hook(_Type, Value, lexical_form(_, Text)) :-
    (   catch(xsd_number_string(N, Text), _, fail)
    ->  ( N = +(M), number(M) -> Value = M ; Value = N )
    ;   Value = Text
    ).

%!  py_graph_triples(+Graph, -Json) is det.
%
%   Every triple of Graph, exactly as stored, as a JSON list of [S, P, O].
py_graph_triples(Graph0, Json) :-
    atom_string(Graph, Graph0),
    findall([ES, EP, EO], ( rdf(S, P, O, Graph), maplist(encode, [S, P, O], [ES, EP, EO]) ), Rows),
    json_text(_{ok:true, triples:Rows}, Json).

%!  py_graphs(-Json) is det.
%
%   The graphs Prolog holds, with their sizes.
py_graphs(Json) :-
    findall(_{graph:G, triples:N}, ( rdf_graph(G), rdf_graph_property(G, triples(N)) ), Gs),
    json_text(_{ok:true, graphs:Gs}, Json).

%!  py_add_plan(+Plan, +FactsText, -Json) is det.
%
%   Assert a grasp plan's candidates for rules/choice.pl. FactsText is the planner's own term text (a
%   plan holds a thousand candidates or more, and SWI-Prolog reads a term twenty times faster than the
%   same facts as JSON): `plan(Object, Parts, Candidates, Outward)`, Parts a list of part IRIs,
%   Candidates `c(Id, PartIndex, SGeom, SStable, Static, Path, AX, AY, AZ)` with Static and Path true,
%   false or unchecked and (AX, AY, AZ) the approach, Outward `o(PartIndex, X, Y, Z)`. Text of another
%   shape is an error naming it.
py_add_plan(Plan0, Text, Json) :-
    atom_string(Plan, Plan0),
    catch(( plan_term(Text, plan(Object, Parts, Cands, Outward)),
            foldl(candidate_facts(Object, Parts), Cands, Facts0, []),
            maplist(outward_fact(Parts), Outward, OutFacts),
            append(Facts0, OutFacts, Facts),
            akb_choice:add_candidates(Plan, Facts),
            length(Cands, N),
            Dict = _{ok:true, added:N, removed:0} ),
          E, error_dict(trusted, E, "", Dict)),
    json_text(Dict, Json).

plan_term(Text, Term) :-
    term_string(Term, Text, [syntax_errors(error), variable_names(Vs)]),
    (   Vs == [], ground(Term) -> true ; domain_error(ground_plan_term, Text) ),
    (   Term = plan(O, Ps, Cs, Os), atom(O), is_list(Ps), is_list(Cs), is_list(Os)
    ->  true
    ;   domain_error(plan(object, parts, candidates, outward), Term)
    ).

candidate_facts(Object, Parts, c(Id, K, G, S, Static, Path, X, Y, Z),
                [candidate(Id, Object, Part, s(G, S), free(Static, Path)), approach(Id, v(X, Y, Z)) | T], T) :-
    integer(Id), number(G), number(S), number(X), number(Y), number(Z),
    free_value(Static), free_value(Path), !,
    part_at(Parts, K, Part).
candidate_facts(_, _, C, _, _) :-
    domain_error(plan_candidate, C).

outward_fact(Parts, o(K, X, Y, Z), part_outward(Part, v(X, Y, Z))) :- !,
    part_at(Parts, K, Part).
outward_fact(_, O, _) :-
    domain_error(plan_outward, O).

free_value(true).
free_value(false).
free_value(unchecked).

part_at(Parts, K, Part) :-
    (   integer(K), nth0(K, Parts, Part0) -> Part = Part0 ; domain_error(part_index, K) ).

%!  py_check_plan(+Plan, +UpdateText, -Json) is det.
%
%   The planner checked some of Plan's candidates: UpdateText is the term text of a list of
%   `f(Id, Static, Path)` (set_free/4) and `w(Id)` (withdraw/2: a candidate no longer offered).
py_check_plan(Plan0, Text, Json) :-
    atom_string(Plan, Plan0),
    catch(( term_string(Updates, Text, [syntax_errors(error)]),
            must_be(list, Updates),
            maplist(plan_update(Plan), Updates),
            length(Updates, N),
            Dict = _{ok:true, added:N, removed:0} ),
          E, error_dict(trusted, E, "", Dict)),
    json_text(Dict, Json).

plan_update(Plan, f(Id, Static, Path)) :- !, akb_choice:set_free(Plan, Id, Static, Path).
plan_update(Plan, w(Id)) :- !, akb_choice:withdraw(Plan, Id).
plan_update(_, U) :- domain_error(plan_update, U).

%!  py_plan_reasons(+Plan, +Method, +Task, -Json) is det.
%
%   Why Method turns each rejected candidate of Plan down for Task (rejected/5, the first reason), the
%   candidates grouped by reason, IRIs shortened:
%   `{"ok":true, "reasons":[["not_functional_part(akb:mug0_body)", [3, 4, ...]], ...]}`.
py_plan_reasons(Plan0, Method0, Task0, Json) :-
    maplist([A, S]>>atom_string(A, S), [Plan, Method, Task], [Plan0, Method0, Task0]),
    catch(( findall(Why-Id, ( akb_choice:candidate(Plan, Id, _, _, _, _),
                              once(akb_choice:rejected(Plan, Method, Task, Id, Why)) ), Pairs),
            keysort(Pairs, Sorted),
            group_pairs_by_key(Sorted, Groups),
            findall([Text, Ids], ( member(Why-Ids, Groups), reason_text(Why, Text) ), Rows),
            Dict = _{ok:true, reasons:Rows} ),
          E, error_dict(trusted, E, "", Dict)),
    json_text(Dict, Json).

reason_text(Why, Text) :-
    Why =.. [Name|Args],
    maplist(reason_arg, Args, Shown),
    (   Shown == []
    ->  atom_string(Name, Text)
    ;   atomic_list_concat(Shown, ', ', Inner),
        format(string(Text), "~w(~w)", [Name, Inner])
    ).

reason_arg(IRI, Shown) :-
    atom(IRI), rdf_global_id(Prefix:Local, IRI), !,
    format(atom(Shown), "~w:~w", [Prefix, Local]).
reason_arg(X, Shown) :-
    format(atom(Shown), "~w", [X]).

%!  py_drop_plan(+Plan, -Json) is det.
%
%   Forget a plan's candidates.
py_drop_plan(Plan0, Json) :-
    atom_string(Plan, Plan0),
    akb_choice:drop_plan(Plan),
    json_text(_{ok:true}, Json).
