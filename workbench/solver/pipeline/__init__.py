"""One solve of one design: the causal chain or a yardstick, verified (SPEC §3-5, Fig. 2).

- ``solving``: :func:`solve`, which builds the system and the reference once, then dispatches
  to a method;
- ``causal``: the causal chain, its alternatives verified and the pick made;
- ``plant``: the design's chain up to the redefinition, built once and read as fields;
- ``alternatives``: the ways the chain can go (assigned, relaxed bound, collocated);
- ``motion``: the exact periodic motion as the drive, inverted mode by mode;
- ``methods``: the yardsticks' forces as methods;
- ``verification``: what every method shares: the run, the prediction, the figures;
- ``executor``: the ``spawn`` protocol the side-by-side pieces take (``Handle``);
- ``metrics``: Table 2's errors and histories.

:data:`METHODS` is the one registry of the solve methods (name -> what it is, in order).
"""

METHODS = {
    "causal": "the paper's: output redefinition, then the causal inverse from rest",
    "periodic": "exact periodic inverse (a yardstick: not causal)",
    "uniform": "best-uniformity periodic forces (a yardstick)",
    "optimal": "least-squares forces from rest (a yardstick at the NMP floor)",
}

__all__ = ["METHODS", "solve"]


def __getattr__(name):
    # ``solve`` loads the solver (scipy) when first asked for: the CLI refuses bad input and
    # reads sessions without it
    if name == "solve":
        from .solving import solve

        return solve
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
