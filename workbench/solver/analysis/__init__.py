"""What is computed from solved designs: the conveyed parts, the actuators' duty, robustness.

- ``actuators``: each actuator's stroke, peak force and mean power against its ratings;
- ``conveying`` (with its compiled ``conveying_kernel``): the parts on the tray;
- ``perturbation``: the plant's parameters and their sampled deviations;
- ``robustness``: the nominal drive on sampled plants, in batches;
- ``statistics``: quantiles, rank correlations and the sensitivity summary;
- ``sweeps``: the solve or the study over a grid of settings or parameters.
"""
