:- module(akb_reference,
          [ referent/3,             % ?Category, +Where, -Object
            position/4              % +Object, -X, -Y, -Z
          ]).
/** <module> Which object a phrase means

"The black bowl between the plate and the ramekin", "the bowl next to the cookie box", "the bowl on the
stove": when a scene holds several objects of one category, the words that follow the noun say which one is
meant. This module decides it over the scene graph: its spatial relations (akb:on, akb:in, written by
perception) and the objects' perceived positions (akb:position). Reading the words into a Where term is
perception's (src/affordkb/perception/reference.py); which object they pick out is said here.

Distances are measured in the table's plane (x, y).
*/
:- use_module(library(semweb/rdf11), [op(_, _, (^^))]).   % typed literals: String^^Type
:- use_module(library(lists), [member/2, min_member/2, max_list/2, min_list/2]).
:- use_module(library(yall)).
:- use_module(library(apply), [maplist/3, foldl/4]).
:- use_module(graph, [triple/3, resolve/2, instance_of/2]).
:- use_module(objects, [object/1]).

%!  referent(?Category, +Where, -Object) is nondet.
%
%   Object is a perceived object of Category (a class) that the phrase Where describes:
%
%     * on(L): Object rests on L (akb:on), is above it (akb:above), or stands over it: its middle is within
%       L's footprint and its top higher than L's (perception extends what it cannot see of an object down to
%       the table, so a bowl stacked on a ramekin may come with neither relation);
%     * in(L): Object is in or inside L (akb:in, akb:inside), its top below L's;
%     * next_to(L): of the Category's objects not on or in L, Object is the nearest to L;
%     * between(A, B): of the Category's objects, Object is the nearest to the segment from A to B, and lies
%       alongside it (its foot on the segment falls between the ends);
%     * side(S, VX, VY): of the Category's objects, Object is the leftmost, rightmost, frontmost (nearest the
%       viewer), backmost or middle one (S = left, right, front, back, middle) as a viewer at (VX, VY) looking
%       at them sees them: the words' speaker (LIBERO's instructions speak as its agentview camera sees the
%       table, facing the robot: their left is the robot's right);
%     * centre: of the Category's objects, Object is the nearest to the middle of the perceived objects'
%       extent (the table's centre as the camera sees what stands on it).
%
%   L, A and B are objects (local names, akb: names or IRIs). Without an object that fits, it fails.
referent(Category, Where, Object) :-
    findall(O, ( object(O), instance_of(O, Category) ), Os),
    Os \== [],
    pick(Where, Os, Object).

pick(on(L0), Os, O) :-
    resolve(L0, L), member(O, Os), once(( triple(O, akb:on, L) ; triple(O, akb:above, L) ; stands_over(O, L) )).
pick(in(L0), Os, O) :-
    resolve(L0, L), member(O, Os), once(( triple(O, akb:in, L) ; triple(O, akb:inside, L) )),
    \+ tops_over(O, L).

pick(next_to(L0), Os, O) :-
    resolve(L0, L), position(L, LX, LY, _),
    findall(D-C, ( member(C, Os), C \== L, \+ triple(C, akb:on, L), \+ triple(C, akb:in, L),
                   position(C, X, Y, _), plane_distance(X-Y, LX-LY, D) ), Ds),
    min_member(_-O, Ds).
pick(between(A0, B0), Os, O) :-
    resolve(A0, A), resolve(B0, B), position(A, AX, AY, _), position(B, BX, BY, _),
    findall(D-C, ( member(C, Os), C \== A, C \== B, position(C, X, Y, _),
                   segment_foot(AX-AY, BX-BY, X-Y, T, D), T > 0, T < 1 ), Ds),
    min_member(_-O, Ds).
pick(side(Side, VX, VY), Os, O) :-
    findall(X-Y, ( member(C, Os), position(C, X, Y, _) ), XYs),
    XYs = [_, _|_],                     % a side among one is no side
    mean_xy(XYs, MX, MY),
    plane_distance(MX-MY, VX-VY, L), L > 0,
    DX is (MX - VX) / L, DY is (MY - VY) / L,    % the viewer's line of sight; its right is (DY, -DX)
    findall(K-C, ( member(C, Os), position(C, X, Y, _), R is (X - MX) * DY - (Y - MY) * DX,
                   side_key(Side, R, X-Y, VX-VY, MX-MY, K) ), Ks),
    min_member(_-O, Ks).
pick(centre, Os, O) :-
    findall(X-Y, ( object(S), position(S, X, Y, _) ), XYs),
    maplist([X-_, X]>>true, XYs, Xs), maplist([_-Y, Y]>>true, XYs, Ys),
    max_list(Xs, X1), min_list(Xs, X0), max_list(Ys, Y1), min_list(Ys, Y0),
    MX is (X0 + X1) / 2, MY is (Y0 + Y1) / 2,
    findall(D-C, ( member(C, Os), position(C, X, Y, _), plane_distance(X-Y, MX-MY, D) ), Ds),
    min_member(_-O, Ds).

%   tops_over(+O, +L): O's top is above L's: what stands on a cabinet is not in its drawer, though perception,
%   extending each object down to the table, may find it within the cabinet's box.
tops_over(O, L) :-
    position(O, _, _, Z), vector(O, akb:dimensions, _, _, DZ),
    position(L, _, _, LZ), vector(L, akb:dimensions, _, _, LDZ),
    Z + DZ / 2 > LZ + LDZ / 2.
%   side_key(+Side, +Right, +P, +Viewer, +Middle, -Key): the least Key is the object furthest to Side; Right is
%   how far P lies to the viewer's right of the objects' middle.
side_key(left, R, _, _, _, R).
side_key(right, R, _, _, _, K) :- K is -R.
side_key(front, _, P, V, _, K) :- plane_distance(P, V, K).
side_key(back, _, P, V, _, K) :- plane_distance(P, V, D), K is -D.
side_key(middle, _, P, _, M, K) :- plane_distance(P, M, K).

mean_xy(XYs, MX, MY) :-
    length(XYs, N), N > 0,
    foldl([X-Y, SX0-SY0, SX-SY]>>(SX is SX0 + X, SY is SY0 + Y), XYs, 0-0, TX-TY),
    MX is TX / N, MY is TY / N.

%   segment_foot(+A, +B, +P, -T, -D): the foot of P on the line through A and B is A + T (B - A), at distance D.
segment_foot(AX-AY, BX-BY, PX-PY, T, D) :-
    DX is BX - AX, DY is BY - AY, L2 is DX * DX + DY * DY, L2 > 0,
    T is ((PX - AX) * DX + (PY - AY) * DY) / L2,
    FX is AX + T * DX, FY is AY + T * DY,
    plane_distance(PX-PY, FX-FY, D).

plane_distance(X0-Y0, X1-Y1, D) :-
    D is sqrt((X0 - X1) ** 2 + (Y0 - Y1) ** 2).

%   stands_over(+O, +L): one's middle lies within the other's footprint (a bowl on a smaller ramekin covers
%   its middle, a cup on a larger box stands within it), and O's top is above L's.
stands_over(O, L) :-
    O \== L,
    position(O, X, Y, _), vector(O, akb:dimensions, DX, DY, _),
    position(L, LX, LY, _), vector(L, akb:dimensions, LDX, LDY, _),
    (   abs(X - LX) =< LDX / 2, abs(Y - LY) =< LDY / 2
    ->  true
    ;   abs(X - LX) =< DX / 2, abs(Y - LY) =< DY / 2
    ),
    tops_over(O, L).

%!  position(+Object, -X, -Y, -Z) is semidet.
%
%   X, Y, Z (m, world frame) are Object's perceived position (akb:position, a akb:Vector3 "x y z").
position(Object, X, Y, Z) :-
    vector(Object, akb:position, X, Y, Z).

vector(Object0, Property, X, Y, Z) :-
    resolve(Object0, Object),
    once(triple(Object, Property, Literal)),
    Literal = String^^_,
    split_string(String, " ", " ", [SX, SY, SZ]),
    number_string(X, SX), number_string(Y, SY), number_string(Z, SZ).
