"""Experiments over a rig (simulated or real), each written once: ``earth-rate`` (:mod:`.earth_rate`),
``sweep`` (:mod:`.sweep`), ``seek`` (:mod:`.seek`) and ``characterize`` (:mod:`.characterize`),
over a common base (:mod:`.base`) and the shared steps turn, settle and dwell (:mod:`.steps`);
:mod:`.registry` names them; :mod:`.static` is the plain static recording of ``simulate``.
They never print and never write files."""
