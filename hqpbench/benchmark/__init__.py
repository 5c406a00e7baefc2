"""The HQP benchmark: versioned sets of hierarchical problems with certified answers, solvers
entered through one small interface, and a report scored as qpbenchmark scores single QPs
(success rates at stated tolerances, shifted geometric means, performance profiles).

- :mod:`.problem`: one problem (its levels, its certified reference) and a set's files;
- :mod:`.sets`: how each shipped set is built from seeds and shipped experiments, and certified;
- :mod:`.entrants`: the solvers entered (a registry; plugins through entry points);
- :mod:`.runner`: every solver on every problem, each in a worker process that may crash or hang;
- :mod:`.scoring`: success, shifted geometric means, performance profiles;
- :mod:`.report`: the results table, ``REPORT.md`` and the figures.
"""

from .problem import Problem, load_set, set_names

__all__ = ["Problem", "load_set", "set_names"]
