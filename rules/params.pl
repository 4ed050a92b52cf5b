:- module(akb_params,
          [ param/2                % +Symbol, -Value
          ]).
/** <module> The method's constants

The constants of the paper (tau_coll, lambda_d, lambda_t, lambda_com, tau_a) live in kb/params.ttl;
rules read them here and never write them as literals.
*/
:- use_module(library(semweb/rdf11)).
:- use_module(graph).

%!  param(+Symbol, -Value) is semidet.
%
%   Value is the number kb/params.ttl gives the parameter named Symbol (`tau_coll`).
param(Symbol, Value) :-
    atom_string(Symbol, S),
    triple(P, akb:symbol, S^^xsd:string),
    triple(P, akb:defaultValue, Lit),
    number_value(Lit, Value), !.
