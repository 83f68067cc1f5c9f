"""The feeder's model: its design, the assembled Eq. 1, the reference motion and the budget.

- ``schema``: the settings engine (one definition per field, the generic checks);
- ``structure``: the tray, supports, actuators and damping;
- ``settings``: the method's settings (reference, redefinition, simulation, DSM, ...);
- ``design``: the whole feeder, :class:`FeederDesign`;
- ``assembly``: M, C, K, B of Eq. 1; ``shapes``: the deformed tray between the nodes;
- ``reference``: eta_des(t) and its harmonics (Eq. 11);
- ``budget``: the work and memory a design asks for, refused before any heavy work;
- ``family``: seeded families of generated feeders;
- ``content``: the one content hash of designs and inputs (the caches' keys).
"""
