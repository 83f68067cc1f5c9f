"""Dynamic structural modification and the study (Eqs. 11-23, Tables 1 and 2).

- ``problem``: the modification basis and the harmonic sub-problems (Eqs. 11-21);
- ``homotopy``: Eq. 21 solved by homotopy from its convex relaxation (Eq. 23);
- ``damped``: the damped model of a modification and its figures;
- ``modification``: the DSM as run: the homotopy, the objective, the refinements;
- ``scaled``: the refinements' objective and floor constraint in variables scaled to [0, 1];
- ``selection``: the modification chosen among the candidates;
- ``tables``: Table 1, Table 2 and the distances to the limit;
- ``study``: original against modified, and the floor trade-off.
"""
