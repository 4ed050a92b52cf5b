:- use_module(fixture,
              [ begin_rdf_tests/2,
                end_rdf_tests/1
              ]).
:- use_module(params, [param/2]).

fixture(t_params, "").      % no scene triples: the parameters are background knowledge (kb/params.ttl)

:- begin_rdf_tests(params, t_params).

test(tau_coll, V =:= 0.8) :-
    param(tau_coll, V).
test(lambda_d, V =:= 20.0) :-
    param(lambda_d, V).
test(other_value_fails, fail) :-
    param(tau_coll, 0.5).
test(unknown, error(existence_error(parameter, no_such_parameter))) :-
    param(no_such_parameter, _).

:- end_rdf_tests(params).
