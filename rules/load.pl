/** <module> Load affordkb's rules and knowledge

Consult this file to get every entry point in `user`. load_kb/0 loads the ontology and the Turtle files of kb/ into
their own graphs (background knowledge every scene sees); load_scene/1 loads a scene file into the
graph of its scene id (the file's base name).
*/
% All of rdf11 on purpose: goals typed at the REPL or sent by Python run in user, and may use rdf/3
% with rdf11 literals and write 0.3^^xsd:double or "mug"@en (its operators).
:- use_module(library(semweb/rdf11)).
:- use_module(library(semweb/turtle), []).          % rdf_load/2 reads .ttl only with this loaded
:- use_module(library(semweb/rdf_ntriples), []).    % and .nt only with this
:- use_module(library(lists), [member/2]).

% Every entry point of the rules, for user.
:- use_module(graph,
              [ triple/3,
                in_scene/2,
                scene_graph/2,
                kb_graph/1,
                register_kb_graph/1,
                resolve/2,
                resolve_individual/3,
                instance_of/2,
                subclass_of/2,
                local_name/2,
                number_value/2
              ]).
:- use_module(params, [param/2]).
:- use_module(objects,
              [ object/1,
                has_part/2,
                category/2,
                whole/2
              ]).
:- use_module(affordance, [affordance/2]).
:- use_module(risk,
              [ collision_risk/3,
                max_risk/3,
                collision_free/2,
                collision_threshold/2,
                gripped/1,
                risk_exceeded/2,
                replan_needed/2
              ]).
:- use_module(grasp,
              [ task/1,
                grasp_part/3,
                forbidden_part/3,
                suits_task/2
              ]).
:- use_module(choice,
              [ method/2,
                candidate/6,
                approach/3,
                part_outward/3,
                admissible/4,
                acceptable/4,
                rejected/5,
                part_rejected/6,
                prospects/4,
                ranked/4,
                chosen_grasp/4,
                through_body/2,
                add_candidates/2,
                set_free/4,
                withdraw/2,
                drop_plan/1
              ]).
:- use_module(regrasp, [turn_first/3]).
:- use_module(reference, [referent/3, position/4]).
:- use_module(explain, [explain/2]).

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
                       'kb/tasks.ttl'-tasks, 'kb/params.ttl'-params, 'kb/libero.ttl'-libero]),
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
