"""A third party's solver entered in hqpbench's HQP benchmark: the recursive pseudo-inverse of
the classical task-priority framework (equalities only; a stack with inequalities is refused,
which the benchmark records as a failure)."""

import numpy as np


class PinvCascade:
    solves = "rho = 0 only"  # no regularisation: on stacks with rho > 0 it solves another problem

    def solve(self, levels):
        if any(lv.C.shape[0] for lv in levels):
            raise ValueError("inequalities: the pseudo-inverse cascade has none")
        n = levels[0].A.shape[1]
        x, P = np.zeros(n), np.eye(n)
        for lv in levels:
            AP = lv.A @ P
            # an absolute threshold: a row dependent on those above leaves round-off in A P, not rank
            U, sv, Vt = np.linalg.svd(AP, full_matrices=False)
            keep = sv > 1e-9 * max(1.0, np.linalg.norm(lv.A, 2))
            pinv = (Vt[keep].T / sv[keep]) @ U[:, keep].T
            x = x + pinv @ (lv.b - lv.A @ x)
            P = P - pinv @ AP
        return x


def make():
    return PinvCascade()
