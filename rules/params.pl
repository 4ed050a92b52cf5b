:- module(akb_params,
          [ param/2                % +Symbol, -Value
          ]).
/** <module> The method's constants

The constants of the paper (tau_coll, lambda_d, lambda_t, lambda_com, tau_a) live in kb/params.ttl;
rules read them here and never write them as literals.
*/
:- use_module(library(semweb/rdf11), [op(_, _, ^^)]).
:- use_module(library(error), [existence_error/2]).
:- use_module(graph,
              [ triple/3,
                number_value/2
              ]).

%!  param(+Symbol, -Value) is det.
%
%   Value is the number kb/params.ttl gives the parameter named Symbol (`tau_coll`). With Value
%   bound, param/2 fails when the parameter has another value.
%
%   @error existence_error(parameter, Symbol) when kb/params.ttl names no parameter Symbol: a misspelt
%   name is an error, never a silent failure (through_body/2 would otherwise accept every grasp).
param(Symbol, Value) :-
    atom_string(Symbol, S),
    triple(P, akb:symbol, S^^xsd:string),
    triple(P, akb:defaultValue, Lit),
    number_value(Lit, Value), !.
param(Symbol, _) :-
    atom_string(Symbol, S),
    \+ triple(_, akb:symbol, S^^xsd:string),
    existence_error(parameter, Symbol).
