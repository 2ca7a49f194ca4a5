"""The test bed: the flights, logs and runs that the tests and the benchmarks both use.

Small analytic flights and logs written by other code (``flights``, ``foreign_logs``), hostile
logs and mutations (``hostile``), the JSBSim flight generators (``jsbsim_flights``,
``jsbsim_fleet``, ``jsbsim_phugoid``), kill points of a batch (``kill_points``), the command fuzz
(``command_fuzz``), the design loop (``design_loop``), the reference reads a fast reader is
checked against (``reference``) and the tests' time and memory guard for an in-process read
(``contained``).

Part of the repository, not of the installed library: it runs from the checkout's root, as
``tests`` and ``bench`` do, and may need what only the test extra installs (jsbsim, hypothesis).
The library never imports it; it imports neither ``tests`` nor ``bench`` (tests/test_architecture.py).
"""
