:- module(akb_graph,
          [ triple/3,              % ?S, ?P, ?O
            in_scene/2,            % +Scene, :Goal
            scene_graph/2,         % ?Scene, ?Graph
            kb_graph/1,            % ?Graph
            register_kb_graph/1,   % +Graph
            resolve/2,             % +Name, -IRI
            resolve_individual/3,  % +Name, +Class, -IRI
            instance_of/2,         % ?X, ?Class
            subclass_of/2,         % ?Sub, ?Super
            local_name/2,          % +IRI, -Local
            number_value/2         % +Literal, -Number
          ]).
/** <module> Scene scope, name resolution and class reasoning

Every rule reads triples through triple/3, which sees the knowledge graphs (ontology and kb/) and the
active scene: the graph selected by in_scene/2, or every graph when none is selected (the REPL).
Users name things by local name (`mug0`), by `akb:mug0` or by full IRI; resolve/2 turns each into the
IRI the store holds.
*/
:- use_module(library(semweb/rdf11),
              [ rdf/3,
                rdf/4,
                rdf_reachable/3,
                rdf_is_bnode/1,
                rdf_global_id/2,
                rdf_current_prefix/2,
                rdf_register_prefix/2,
                (rdf_meta)/1,
                op(_, _, rdf_meta),
                op(_, _, ^^),
                op(_, _, @)
              ]).
:- use_module(library(solution_sequences), [distinct/2]).
:- use_module(library(lists), [member/2]).

:- rdf_register_prefix(akb, 'https://w3id.org/affordkb#').
:- rdf_register_prefix(skos, 'http://www.w3.org/2004/02/skos/core#').

:- meta_predicate in_scene(+, 0).
:- rdf_meta triple(r, r, o), instance_of(r, r), subclass_of(r, r), resolve_individual(+, r, -).

:- dynamic kb_graph/1.

%!  kb_graph(?Graph) is nondet.
%
%   Graph holds background knowledge (ontology, the Turtle files of kb/), visible from every scene.

%!  register_kb_graph(+Graph) is det.
%
%   Make Graph background knowledge, seen by every scene.
register_kb_graph(G) :-
    with_mutex(akb_kb_name_index,
               ( retractall(kb_name_index_built),
                 retractall(kb_name_index(_, _)),
                 (   kb_graph(G) -> true ; assertz(kb_graph(G)) ) )).

%!  scene_graph(?Scene, ?Graph) is det.
%
%   Graph is the named graph of scene Scene (an id such as `kitchen`, or the graph IRI itself).
scene_graph(Scene, Graph) :-
    atom(Scene), sub_atom(Scene, 0, _, _, 'https://w3id.org/affordkb/scene/'), !,
    Graph = Scene.
scene_graph(Scene, Graph) :-
    atom(Scene), !,
    atom_concat('https://w3id.org/affordkb/scene/', Scene, Graph).
scene_graph(Scene, Graph) :-
    atom(Graph),
    atom_concat('https://w3id.org/affordkb/scene/', Scene, Graph).

%!  in_scene(+Scene, :Goal) is nondet.
%
%   Prove Goal seeing only the knowledge graphs and the graph of Scene.
in_scene(Scene, Goal) :-
    scene_graph(Scene, G),
    b_setval(akb_scene, G),
    call(Goal).

%!  triple(?S, ?P, ?O) is nondet.
%
%   A triple of the active scope. Literals come back as rdf11 values (0.85^^xsd:double). Goals read
%   from text may write `akb:mass`: prefixed names are expanded at run time too.
%   In a scene this is rdf11's rdf/4 on the scene's graph, then on each knowledge graph, with rdf11's
%   conversion of the object done once around them rather than once per graph (six graphs: it was most
%   of a rule's time).
triple(S0, P0, O0) :-
    expand_class(S0, S), expand_class(P0, P), expand_class(O0, O),
    (   nb_current(akb_scene, G), atom(G)
    ->  rdf11:pre_object(O, O1, S, P),
        (   rdf_db:rdf(S, P, O1, G)
        ;   kb_graph(K), rdf_db:rdf(S, P, O1, K)
        ),
        rdf11:post_object(O, O1)
    ;   rdf(S, P, O)
    ).

%!  subclass_of(?Sub, ?Super) is nondet.
%
%   Sub is Super or below it by rdfs:subClassOf (reflexive, transitive).
subclass_of(Sub, Super) :-
    rdf_reachable(Sub, rdfs:subClassOf, Super).

%!  instance_of(?X, ?Class) is nondet.
%
%   X has an rdf:type at or below Class: a WineBottle is a Bottle.
instance_of(X, Class0) :-
    expand_class(Class0, Class),
    (   nonvar(Class), var(X)
    ->  subclass_of(Type, Class), triple(X, rdf:type, Type)
    ;   triple(X, rdf:type, Type), subclass_of(Type, Class)
    ).

% Goals inside meta-calls (distinct/2, findall/3) miss rdf_meta expansion: expand at run time too.
expand_class(X, X) :- var(X), !.
expand_class(P:L, IRI) :- atom(P), atom(L), !, rdf_global_id(P:L, IRI).
expand_class(X, X).

%!  resolve(+Name, -IRI) is semidet.
%
%   IRI is what Name denotes: a full IRI or blank node stays itself, `akb:mug0` expands, and a local
%   name (`mug0`) becomes the akb: IRI, or else the subject of the active scope whose IRI ends in it.
resolve(Name, IRI) :-
    var(Name), !, IRI = Name.
resolve(Prefix:Local, IRI) :- !,
    rdf_global_id(Prefix:Local, IRI).
resolve(Name, IRI) :-
    atom(Name),
    (   sub_atom(Name, 0, _, _, '_:')
    ->  IRI = Name
    ;   sub_atom(Name, B, _, A, ':')
    ->  (   sub_atom(Name, B, 3, _, '://')   % a scheme's colon (no local name starts with /): a full IRI
        ->  IRI = Name
        ;   sub_atom(Name, 0, B, _, Prefix),
            rdf_current_prefix(Prefix, Base)
        ->  sub_atom(Name, _, A, 0, Local), atom_concat(Base, Local, IRI)
        ;   IRI = Name
        )
    ;   atom_concat('https://w3id.org/affordkb#', Name, AkbIRI),
        triple(AkbIRI, _, _)
    ->  IRI = AkbIRI
    ;   once(( triple(IRI, rdf:type, _), local_name(IRI, Name) ))
    ->  true
    ;   atom_concat('https://w3id.org/affordkb#', Name, IRI)
    ), !.

%!  resolve_individual(+Name, +Class, -IRI) is semidet.
%
%   IRI is the instance of Class that Name denotes, by IRI, local name or (case-insensitive) rdfs:label
%   or skos:altLabel: `pour` and `pouring` both denote akb:PouringTask.
resolve_individual(Name, _Class, IRI) :- var(Name), !, IRI = Name.
resolve_individual(Name, Class, IRI) :-
    atom(Name), \+ sub_atom(Name, _, _, _, ':'), !,
    normalise(Name, Key),
    (   atom_concat('https://w3id.org/affordkb#', Name, IRI0), once(instance_of(IRI0, Class))
    ->  IRI = IRI0
    ;   kb_name(Key, IRI0), once(instance_of(IRI0, Class))
    ->  IRI = IRI0
    ;   instance_of(IRI0, Class), names(IRI0, Key)       % individuals a scene defines
    ->  IRI = IRI0
    ).
resolve_individual(Name, Class, IRI) :-
    resolve(Name, IRI0),
    once(instance_of(IRI0, Class)),
    IRI = IRI0.

names(IRI, Key) :- local_name(IRI, L), normalise(L, Key).
names(IRI, Key) :-
    ( triple(IRI, rdfs:label, Label) ; triple(IRI, skos:altLabel, Label) ),
    label_text(Label, Text), normalise(Text, Key).

:- dynamic kb_name_index/2, kb_name_index_built/0.

% Names of the knowledge graphs' individuals, indexed once: resolving `pour` must not scan the ontology.
kb_name(Key, IRI) :-
    (   kb_name_index_built -> true ; build_kb_name_index ),
    kb_name_index(Key, IRI).

% Goals of several threads (the service's query readers) may ask at once, and a time limit may stop the one
% building it: one thread at a time gathers the names (a knowledge graph registered meanwhile waits), then
% asserts them whole, signals held off.
build_kb_name_index :-
    with_mutex(akb_kb_name_index, build_kb_name_index_once).

build_kb_name_index_once :-
    kb_name_index_built, !.
build_kb_name_index_once :-
    findall(Key-IRI,
            ( kb_graph(G), rdf(IRI, rdf:type, _, G), atom(IRI), \+ rdf_is_bnode(IRI),
              distinct(Key, ( local_name(IRI, L), normalise(L, Key)
                            ; ( rdf(IRI, rdfs:label, Label, G) ; rdf(IRI, skos:altLabel, Label, G) ),
                              label_text(Label, Text), normalise(Text, Key) )) ),
            Names),
    sig_atomic(( retractall(kb_name_index(_, _)),
                 forall(member(Key-IRI, Names), assertz(kb_name_index(Key, IRI))),
                 assertz(kb_name_index_built) )).

label_text(S@_, S) :- !.
label_text(S^^_, S) :- !.
label_text(S, S).

normalise(Text, Key) :-
    downcase_atom(Text, Lower),
    atomic_list_concat(Parts, ' ', Lower),
    atomic_list_concat(Parts, '_', Key).

%!  local_name(+IRI, -Local) is semidet.
%
%   The part of IRI after its last `#` or `/`.
local_name(IRI, Local) :-
    atom(IRI),
    (   sub_atom(IRI, Before, 1, _, '#'),
        \+ ( sub_atom(IRI, B2, 1, _, '#'), B2 > Before )
    ->  Start is Before + 1
    ;   sub_atom(IRI, Before, 1, _, '/'),
        \+ ( sub_atom(IRI, B2, 1, _, '/'), B2 > Before )
    ->  Start is Before + 1
    ),
    sub_atom(IRI, Start, _, 0, Local).

%!  number_value(+Literal, -Number) is semidet.
%
%   Number is the numeric value of an rdf11 literal (or a plain number).
number_value(N, N) :- number(N), !.
number_value(V^^_, N) :- number(V), !, N = V.
number_value(S^^_, N) :- atomic(S), catch(atom_number(S, N), _, fail).
