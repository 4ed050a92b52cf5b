:- use_module(fixture).

:- begin_tests(params, [ setup(load_fixture(t_params, "")), cleanup(drop_fixture(t_params)) ]).

test(tau_coll, V =:= 0.8) :-
    param(tau_coll, V).
test(lambda_d, V =:= 20.0) :-
    param(lambda_d, V).
test(unknown, fail) :-
    param(no_such_parameter, _).

:- end_tests(params).
