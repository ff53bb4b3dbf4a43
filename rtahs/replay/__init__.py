"""Re-running the controller on a recorded run (``rtahs replay``): ``recorded`` reads the run,
``run`` replays and compares it (``replay_run``), ``metrics`` the offline tracking metrics,
``output`` what a replay writes, ``command`` the command line."""
