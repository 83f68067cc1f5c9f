"""What the causal method is measured against: the floor and the best forces any method has.

- ``limits``: the non-minimum-phase floor, the least error any causal forces from rest leave;
- ``periodic``: the exact periodic inverse and the best-uniformity forces (not causal);
- ``optimal``: the least-squares forces from rest over the run.
"""
