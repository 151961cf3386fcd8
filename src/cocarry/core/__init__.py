"""The compiled core: every stage of the 500 Hz co-carrying cycle, implemented once.

Each stage is a function over float64 parameter and state arrays whose fields are declared once
with :class:`~cocarry.core.layout.Layout`; the thin Python classes of the other sub-packages
(``cocarry.control.AdmittanceController``, the predictors, the estimators, the simulation backend,
the pipeline) validate their input, own these arrays and call these functions. The simulation's
loop and the real robot's loop run the same compiled functions. Compiled with numba
(:func:`~cocarry.core.jit.jit`, cached on disk); with ``NUMBA_DISABLE_JIT=1`` the same source
runs as plain Python (slow, but readable and debuggable).

This package imports nothing else of ``cocarry`` (the layering runs core ← stages ← system ← cli).
Bad input is the callers' job: the core assumes valid arrays and reports run-time faults as
integer codes, never as exceptions.

============================  ==================================================================
stage                         module
============================  ==================================================================
field layouts                 :mod:`.layout`
quaternions, small rotations  :mod:`.quat`
MuJoCo's C functions          :mod:`.mujoco_c`
intention predictors          :mod:`.predictor` (dispatch), ``pred_*`` modules
impedance estimators          :mod:`.estimator` (dispatch), ``est_*`` modules
============================  ==================================================================
"""
