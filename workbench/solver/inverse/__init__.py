"""The inverse dynamics of one design (Eqs. 2-10): partition, internal dynamics, redefinition.

- ``partition``: the QR of B and the output map (Eqs. 2-5);
- ``internal``: the internal dynamics, its poles and the transmission zeros (Eq. 7);
- ``frequency``: the chain and the exact inverse harmonic by harmonic;
- ``redefinition/``: the fictitious output that makes Eq. 9 regular and stable (Eqs. 8-9);
- ``inversion``: the causal inversion (Eqs. 9, 6, 10);
- ``discretization``: RK4 and the exact discretization, and their recurrences;
- ``simulation``: the run of Eq. 1 from rest, one plant in its modes or many lifted;
- ``modal_kernel``: the modal inversion's compiled loops (the series' basis, the modes'
  recurrences) and the modal run of Eq. 1;
- ``scan_kernel``: the lifted run's block starts, compiled.
"""
