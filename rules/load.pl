/** <module> Load affordkb's rules and knowledge

Consult this file to get every entry point in `user`. load_kb/0 loads the ontology and the Turtle files of kb/ into
their own graphs (background knowledge every scene sees); load_scene/1 loads a scene file into the
graph of its scene id (the file's base name).
*/
:- use_module(library(semweb/rdf11)).
:- use_module(library(semweb/turtle)).      % rdf_load/2 reads .ttl only with this loaded
:- use_module(library(semweb/rdf_ntriples)).
:- use_module(library(filesex)).

:- use_module(graph).
:- use_module(params).
:- use_module(objects).
:- use_module(affordance).
:- use_module(risk).
:- use_module(grasp).
:- use_module(choice).
:- use_module(explain).

:- prolog_load_context(directory, Dir),
   file_directory_name(Dir, Root),
   retractall(user:affordkb_root(_)),
   assertz(user:affordkb_root(Root)).

%!  kb_file(-File, -Graph) is nondet.
%
%   File is a background-knowledge Turtle file and Graph the graph it loads into.
kb_file(File, Graph) :-
    user:affordkb_root(Root),
    member(Path-Name, ['ontology/affordkb.ttl'-ontology, 'kb/objects.ttl'-objects,
                       'kb/tasks.ttl'-tasks, 'kb/params.ttl'-params]),
    atomic_list_concat([Root, '/', Path], File),
    atom_concat('https://w3id.org/affordkb/graph/', Name, Graph).

%!  load_kb is det.
%
%   Load the ontology and the Turtle files of kb/ into their graphs, once.
load_kb :-
    forall(kb_file(File, Graph),
           ( rdf_load(File, [graph(Graph), format(turtle), silent(true)]),
             register_kb_graph(Graph) )).

%!  load_scene(+File) is det.
%
%   Load a Turtle or N-Triples scene file into the graph of the scene named by the file's base name.
load_scene(File) :-
    file_base_name(File, Base),
    file_name_extension(Id, _, Base),
    scene_graph(Id, Graph),
    rdf_load(File, [graph(Graph), silent(true)]).
