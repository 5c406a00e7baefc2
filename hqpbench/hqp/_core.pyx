# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""The compiled cascade: ``HierarchicalSolver.solve``'s loop with the direct backend's DAQP
path, in C calls (LAPACK and BLAS through scipy's Cython bindings, DAQP's C API from the
vendored sources in ``vendor/daqp``).

It is the same algorithm as ``solver.py`` + ``backends/direct_backend.py`` line by line (the
Python code stays the readable reference and the tests hold the two to 1e-10): re-anchored
bounds, equalities and frozen rows eliminated through a null-space basis (a pivoted QR when it
certifies the SVD's rank decision, else the SVD), kept rows with no part left in z dropped,
the level's own rows as DAQP soft constraints. It only does the usual case: whenever DAQP
fails, a decomposition does not converge, or an option it does not read is set, it returns
None and the Python cascade solves the stack again with its whole fallback policy (implicit
equalities, explicit slack QP, Clarabel, OSQP), so answers and reports never depend on which
path ran.

Row-major (C-contiguous) matrices throughout; a row-major r x c buffer is a column-major c x r
one, which is how the BLAS and LAPACK calls below read them.
"""

from libc.math cimport fabs, sqrt, isfinite
from libc.stdlib cimport free, malloc
from libc.string cimport memcpy, memset
from posix.time cimport clock_gettime, timespec, CLOCK_MONOTONIC
from scipy.linalg.cython_blas cimport dgemm, dgemv, dsyrk
from scipy.linalg.cython_lapack cimport dgelsd, dgeqp3, dgesdd, dorgqr, dtrtri

import numpy as np

cdef extern from "types.h":
    ctypedef struct DAQPProblem:
        int n
        int m
        int ms
        double* H
        double* f
        double* A
        double* bupper
        double* blower
        int* sense
        int* break_points
        int nh
        int problem_type

    ctypedef struct DAQPSettings:
        double primal_tol
        double dual_tol
        double zero_tol
        double pivot_tol
        double progress_tol
        int cycle_tol
        int iter_limit
        double fval_bound
        double eps_prox
        double eta_prox
        double rho_soft
        double rel_subopt
        double abs_subopt
        double sing_tol
        double refactor_tol
        double time_limit
        double w_soft
        int eq_reduction
        int presolve

    ctypedef struct DAQPWorkspace:
        int n
        int m
        int ms
        int* sense
        DAQPSettings* settings

cdef extern from "api.h":
    ctypedef struct DAQPResult:
        double* x
        double* lam
        double fval
        double soft_slack
        int exitflag
        int iter
        int nodes
        double solve_time
        double setup_time

    int setup_daqp_main(DAQPProblem* qp, DAQPWorkspace* work, double* setup_time, int init_mask) nogil
    void daqp_solve(DAQPResult* res, DAQPWorkspace* work) nogil
    void free_daqp_workspace(DAQPWorkspace* work) nogil
    void free_daqp_ldp(DAQPWorkspace* work) nogil
    void daqp_default_settings(DAQPSettings* settings) nogil
    int daqp_set_soft_weights(DAQPWorkspace* work, double* rho_l, double* rho_u, double* w_l, double* w_u) nogil

cdef extern from "utils.h":
    int daqp_update_ldp(int mask, DAQPWorkspace* work, DAQPProblem* qp) nogil

cdef extern from "constants.h":
    int DAQP_UPDATE_Rinv
    int DAQP_UPDATE_M
    int DAQP_UPDATE_v
    int DAQP_UPDATE_d
    int DAQP_UPDATE_sense
    int DAQP_SOFT

DAQP_VERSION = "0.11.0"  # vendor/daqp (its LICENSE beside it)

# the cascade's thresholds (solver.py: ZERO_ROW, FROZEN, _QR_MIN_ROWS; direct_backend._INF)
cdef double ZERO_ROW = 1e-10
cdef double FROZEN = 1e-7
cdef int QR_MIN_ROWS = 8
cdef double INF = 1e30

_SETTING_NAMES = ("primal_tol", "dual_tol", "zero_tol", "pivot_tol", "progress_tol", "cycle_tol", "iter_limit",
                  "fval_bound", "eps_prox", "eta_prox", "rho_soft", "rel_subopt", "abs_subopt", "sing_tol",
                  "refactor_tol", "time_limit", "w_soft", "eq_reduction", "presolve")


cdef inline double now() noexcept nogil:
    cdef timespec ts
    clock_gettime(CLOCK_MONOTONIC, &ts)
    return ts.tv_sec + 1e-9 * ts.tv_nsec


# ---------------------------------------------------------------------- row-major BLAS
cdef void mm(int r, int c, int k, const double* A, const double* B, double* C) noexcept nogil:
    """C (r x c) = A (r x k) B (k x c)."""
    cdef double one = 1.0, zero = 0.0
    cdef char N = b'N'
    if r == 0 or c == 0:
        return
    if k == 0:
        memset(C, 0, r * c * sizeof(double))
        return
    dgemm(&N, &N, &c, &r, &k, &one, <double*>B, &c, <double*>A, &k, &zero, C, &c)


cdef void mtm(int r, int c, int k, const double* A, const double* B, double* C) noexcept nogil:
    """C (r x c) = A' B, A (k x r), B (k x c)."""
    cdef double one = 1.0, zero = 0.0
    cdef char N = b'N', T = b'T'
    if r == 0 or c == 0:
        return
    if k == 0:
        memset(C, 0, r * c * sizeof(double))
        return
    dgemm(&N, &T, &c, &r, &k, &one, <double*>B, &c, <double*>A, &r, &zero, C, &c)


cdef void mv(int r, int c, const double* A, const double* x, double* y, double beta) noexcept nogil:
    """y = A x + beta y, A (r x c)."""
    cdef double one = 1.0
    cdef int inc = 1, i
    cdef char T = b'T'
    if r == 0:
        return
    if c == 0:
        for i in range(r):
            y[i] = beta * y[i]
        return
    dgemv(&T, &c, &r, &one, <double*>A, &c, <double*>x, &inc, &beta, y, &inc)


cdef void mtv(int r, int c, const double* A, const double* x, double* y, double beta) noexcept nogil:
    """y = A' x + beta y, A (r x c), x (r,)."""
    cdef double one = 1.0
    cdef int inc = 1, i
    cdef char N = b'N'
    if c == 0:
        return
    if r == 0:
        for i in range(c):
            y[i] = beta * y[i]
        return
    dgemv(&N, &c, &r, &one, <double*>A, &c, <double*>x, &inc, &beta, y, &inc)


cdef void gram(int m, int p, const double* A, double add, double* H) noexcept nogil:
    """H (p x p) = A'A + add I, both triangles (A is m x p)."""
    cdef double one = 1.0, zero = 0.0
    cdef char U = b'U', N = b'N'
    cdef int i, j
    if m:
        dsyrk(&U, &N, &p, &m, &one, <double*>A, &p, &zero, H, &p)
    else:
        memset(H, 0, p * p * sizeof(double))
    for j in range(p):  # column-major upper = row-major lower: mirror it up
        H[j * p + j] += add
        for i in range(j + 1, p):
            H[j * p + i] = H[i * p + j]


cdef double frobenius(int n, const double* a) noexcept nogil:
    cdef double s = 0.0
    cdef int i
    for i in range(n):
        s += a[i] * a[i]
    return sqrt(s)


cdef inline double* P(double[::1] a):
    return NULL if a.shape[0] == 0 else &a[0]


cdef inline double* P2(double[:, ::1] a):
    return NULL if a.shape[0] == 0 or a.shape[1] == 0 else &a[0, 0]


cdef inline const double* C1(const double[::1] a):
    return NULL if a.shape[0] == 0 else &a[0]


cdef inline const double* C2(const double[:, ::1] a):
    return NULL if a.shape[0] == 0 or a.shape[1] == 0 else &a[0, 0]


# ---------------------------------------------------------------------- rank splits
cdef object split_rank(object AZ_obj, double scale):
    """solver.split_rank: (AZ without its round-off rank, orthonormal null basis) or None when
    a LAPACK call reports failure (the Python cascade then decides)."""
    cdef const double[:, ::1] AZ = AZ_obj
    cdef int m = AZ.shape[0], p = AZ.shape[1]
    cdef double tol = ZERO_ROW * (scale if scale > 1.0 else 1.0)
    if m == 0 or p == 0:
        return AZ_obj, np.eye(p)
    if m >= QR_MIN_ROWS and p >= m:
        split = _split_qr(AZ_obj, tol)
        if split is not None:
            return split
    return _split_svd(AZ_obj, tol)


cdef object _split_svd(object AZ_obj, double tol):
    cdef const double[:, ::1] AZ = AZ_obj
    cdef int m = AZ.shape[0], p = AZ.shape[1]
    cdef int k = m if m < p else p
    cdef double[::1] X = np.empty(m * p), s = np.empty(k if k else 1), work1 = np.empty(1)
    cdef double[::1] U = np.empty(p * p), VT = np.empty(m * m)
    cdef int[::1] iwork = np.empty(8 * (k if k else 1), dtype=np.intc)
    cdef int lwork = -1, info = 0, rank, i, j, r
    cdef char A = b'A'
    memcpy(&X[0], &AZ[0, 0], m * p * sizeof(double))
    # X (column-major p x m) = AZ' = U S VT: AZ's right singular vectors are U's columns
    dgesdd(&A, &p, &m, &X[0], &p, &s[0], &U[0], &p, &VT[0], &m, &work1[0], &lwork, &iwork[0], &info)
    lwork = <int>work1[0]
    cdef double[::1] work = np.empty(lwork)
    dgesdd(&A, &p, &m, &X[0], &p, &s[0], &U[0], &p, &VT[0], &m, &work[0], &lwork, &iwork[0], &info)
    if info != 0:
        return None
    rank = 0
    for i in range(k):
        if s[i] > tol:
            rank += 1
    null = np.empty((p, p - rank))
    cdef double[:, ::1] N = null
    for i in range(p):
        for j in range(p - rank):
            N[i, j] = U[i + (rank + j) * p]
    if rank == m:
        return AZ_obj, null
    clean = np.zeros((m, p))
    cdef double[:, ::1] Cl = clean
    for i in range(m):  # AZ = VT' S U': row i is sum_r VT[r, i] s_r U[:, r]'
        for r in range(rank):
            for j in range(p):
                Cl[i, j] += VT[r + i * m] * s[r] * U[j + r * p]
    return clean, null


cdef object _split_qr(object AZ_obj, double tol):
    """AZ' P = Q R, or None when R does not certify the SVD's rank (solver._split_by_pivoted_qr)."""
    cdef const double[:, ::1] AZ = AZ_obj
    cdef int m = AZ.shape[0], p = AZ.shape[1]
    cdef double[::1] X = np.empty(p * m), tau = np.empty(m), work1 = np.empty(1)
    cdef int[::1] jpvt = np.zeros(m, dtype=np.intc)
    cdef int lwork = -1, info = 0, rank, i, j, r
    cdef double s, t
    cdef char U = b'U', N = b'N'
    memcpy(&X[0], &AZ[0, 0], m * p * sizeof(double))
    dgeqp3(&p, &m, &X[0], &p, &jpvt[0], &tau[0], &work1[0], &lwork, &info)
    lwork = <int>work1[0]
    cdef double[::1] work = np.empty(lwork if lwork > p * p else p * p)
    lwork = work.shape[0]
    dgeqp3(&p, &m, &X[0], &p, &jpvt[0], &tau[0], &work[0], &lwork, &info)
    if info != 0:
        return None
    rank = m if fabs(X[(m - 1) + (m - 1) * p]) > tol else 0
    if rank == 0:
        for i in range(m):
            if fabs(X[i + i * p]) > tol:
                rank += 1
    if rank < m:
        s = 0.0
        for j in range(rank, m):
            for i in range(rank, j + 1):
                s += X[i + j * p] * X[i + j * p]
        if sqrt(s) > tol:
            return None
    cdef double[::1] T11
    if rank:
        T11 = np.zeros(rank * rank)
        for j in range(rank):
            for i in range(j + 1):
                T11[i + j * rank] = X[i + j * p]
        dtrtri(&U, &N, &rank, &T11[0], &rank, &info)
        if info != 0:
            return None
        s = 0.0
        for j in range(rank):
            for i in range(j + 1):
                s += T11[i + j * rank] * T11[i + j * rank]
        if not s * tol * tol < 1.0:
            return None
    cdef double[::1] Q = np.zeros(p * p)
    memcpy(&Q[0], &X[0], p * m * sizeof(double))
    lwork = work.shape[0]
    dorgqr(&p, &p, &m, &Q[0], &p, &tau[0], &work[0], &lwork, &info)
    if info != 0:
        return None
    null = np.empty((p, p - rank))
    cdef double[:, ::1] Nl = null
    for i in range(p):
        for j in range(p - rank):
            Nl[i, j] = Q[i + (rank + j) * p]
    if rank == m:
        return AZ_obj, null
    clean = np.zeros((m, p))
    cdef double[:, ::1] Cl = clean
    for j in range(m):  # column j of Q1 R1 is row jpvt[j] - 1 of the clean AZ
        for r in range(rank if rank < j + 1 else j + 1):
            t = X[r + j * p]
            for i in range(p):
                Cl[jpvt[j] - 1, i] += Q[i + r * p] * t
    return clean, null


# ---------------------------------------------------------------------- DAQP
cdef class DaqpSettings:
    """DAQP's settings struct, filled once from the policy's dict (``policy.settings_for``)."""
    cdef DAQPSettings s

    def __init__(self, dict settings):
        daqp_default_settings(&self.s)
        unknown = sorted(set(settings) - set(_SETTING_NAMES))
        if unknown:
            raise KeyError(unknown[0])
        for name, value in settings.items():
            if name == "primal_tol": self.s.primal_tol = value
            elif name == "dual_tol": self.s.dual_tol = value
            elif name == "zero_tol": self.s.zero_tol = value
            elif name == "pivot_tol": self.s.pivot_tol = value
            elif name == "progress_tol": self.s.progress_tol = value
            elif name == "cycle_tol": self.s.cycle_tol = value
            elif name == "iter_limit": self.s.iter_limit = value
            elif name == "fval_bound": self.s.fval_bound = value
            elif name == "eps_prox": self.s.eps_prox = value
            elif name == "eta_prox": self.s.eta_prox = value
            elif name == "rho_soft": self.s.rho_soft = value
            elif name == "rel_subopt": self.s.rel_subopt = value
            elif name == "abs_subopt": self.s.abs_subopt = value
            elif name == "sing_tol": self.s.sing_tol = value
            elif name == "refactor_tol": self.s.refactor_tol = value
            elif name == "time_limit": self.s.time_limit = value
            elif name == "w_soft": self.s.w_soft = value
            elif name == "eq_reduction": self.s.eq_reduction = value
            elif name == "presolve": self.s.presolve = value


cdef class DaqpQP:
    """One level's DAQP workspace, kept across control steps while the level's shape stays
    (direct_backend._Daqp with daqp_model.warm_or_fresh, without the Python wrapper). DAQP
    keeps pointers to the arrays: they are held here until the next update."""
    cdef DAQPWorkspace work
    cdef DAQPSettings settings
    cdef DAQPProblem qp
    cdef object arrays
    cdef double[::1] x
    cdef int[::1] sense
    cdef bint ready, solved
    cdef public object shape

    def __dealloc__(self):
        self.work.settings = NULL  # ours, not DAQP's to free
        if self.ready:
            free_daqp_workspace(&self.work)
            free_daqp_ldp(&self.work)

    cdef int setup(self, double[:, ::1] H, double[::1] f, double[:, ::1] M, double[::1] hi, double[::1] lo,
                   int m_soft, DaqpSettings settings):
        cdef int n = H.shape[0], m = M.shape[0], i
        self.x = np.zeros(n)
        self.sense = np.zeros(m, dtype=np.intc)
        for i in range(m - m_soft, m):
            self.sense[i] = DAQP_SOFT
        self.settings = settings.s
        self.work.settings = &self.settings
        self.arrays = (H, f, M, hi, lo)
        self.qp.n, self.qp.m, self.qp.ms = n, m, 0
        self.qp.H, self.qp.f, self.qp.A = &H[0, 0], &f[0], &M[0, 0]
        self.qp.bupper, self.qp.blower, self.qp.sense = &hi[0], &lo[0], &self.sense[0]
        self.qp.break_points, self.qp.nh, self.qp.problem_type = NULL, 0, 0
        flag = setup_daqp_main(&self.qp, &self.work, NULL, 0)
        if flag < 0:
            self.work.settings = NULL
            return flag
        self.ready = True
        cdef double[::1] ones, zeros
        if m_soft:
            ones, zeros = np.ones(m), np.zeros(m)
            daqp_set_soft_weights(&self.work, &ones[0], &ones[0], &zeros[0], &zeros[0])
        return flag

    cdef int update(self, double[:, ::1] H, double[::1] f, double[:, ::1] M, double[::1] hi, double[::1] lo):
        self.arrays = (H, f, M, hi, lo)
        self.qp.H, self.qp.f, self.qp.A = &H[0, 0], &f[0], &M[0, 0]
        self.qp.bupper, self.qp.blower = &hi[0], &lo[0]
        self.qp.sense = self.work.sense if self.solved else &self.sense[0]  # the last working set
        return daqp_update_ldp(DAQP_UPDATE_Rinv | DAQP_UPDATE_M | DAQP_UPDATE_v | DAQP_UPDATE_d | DAQP_UPDATE_sense,
                               &self.work, &self.qp)

    cdef int solve(self):
        """DAQP's exit flag; an x with a non-finite entry is -100 (daqp_model.NON_FINITE)."""
        cdef DAQPResult res
        cdef int i
        memset(&res, 0, sizeof(DAQPResult))
        res.x = &self.x[0]
        res.lam = NULL
        daqp_solve(&res, &self.work)
        self.solved = True
        if res.exitflag > 0:
            for i in range(self.x.shape[0]):
                if not isfinite(self.x[i]):
                    return -100
        return res.exitflag


cdef object daqp_level(dict store, object key, object H, object f, object M, object hi, object lo, int m_soft,
                       DaqpSettings settings, bint warm):
    """z, or None when DAQP fails warm and cold (daqp_model.warm_or_fresh)."""
    cdef DaqpQP model = None
    cdef int flag
    shape = (M.shape[0], M.shape[1])
    entry = store.get(key) if warm else None
    if entry is not None and (<DaqpQP>entry).shape == shape:
        model = entry
        model.update(H, f, M, hi, lo)
        flag = model.solve()
        if flag == 1 or (m_soft and flag == 2):
            return np.asarray(model.x).copy()
    model = DaqpQP()
    model.shape = shape
    flag = model.setup(H, f, M, hi, lo, m_soft, settings)
    if flag < 0:
        store.pop(key, None)
        return None
    flag = model.solve()
    if flag == 1 or (m_soft and flag == 2):
        if warm:
            store[key] = model
        return np.asarray(model.x).copy()
    store.pop(key, None)
    return None


cdef object lstsq(object Az_obj, object b_obj, double rho, object q_obj):
    """min ||Az z - b||^2 + rho^2 ||z + q / (2 rho^2)||^2, minimal norm (numpy's lstsq, rcond None)."""
    cdef const double[:, ::1] Az = Az_obj
    cdef const double[::1] b = b_obj, q = q_obj
    cdef int me = Az.shape[0], p = Az.shape[1]
    cdef int rows = me + (p if rho != 0.0 else 0), ld = rows if rows > p else p, one = 1, rank, info = 0
    cdef int lwork = -1, i, j
    z = np.zeros(p)
    if rows == 0:
        return z
    cdef double[::1] S = np.empty(rows if rows < p else p), work1 = np.empty(1), F = np.zeros(rows * p)
    cdef double[::1] B = np.zeros(ld)
    cdef int[::1] iwork1 = np.empty(1, dtype=np.intc)
    cdef double rcond = 2.220446049250313e-16 * (rows if rows > p else p)
    for i in range(me):  # column-major stacked [Az; rho I]
        for j in range(p):
            F[i + j * rows] = Az[i, j]
        B[i] = b[i]
    if rho != 0.0:
        for j in range(p):
            F[me + j + j * rows] = rho
            B[me + j] = -q[j] / (2.0 * rho)
    dgelsd(&rows, &p, &one, &F[0], &rows, &B[0], &ld, &S[0], &rcond, &rank, &work1[0], &lwork, &iwork1[0], &info)
    lwork = <int>work1[0]
    cdef double[::1] work = np.empty(lwork)
    cdef int[::1] iwork = np.empty(iwork1[0] if iwork1[0] > 1 else 1, dtype=np.intc)
    dgelsd(&rows, &p, &one, &F[0], &rows, &B[0], &ld, &S[0], &rcond, &rank, &work[0], &lwork, &iwork[0], &info)
    if info != 0:
        return None
    cdef double[::1] zv = z
    for j in range(p):
        zv[j] = B[j]
    return z


# ---------------------------------------------------------------------- the cascade
def solve_stack(list levels, bint min_norm, DaqpSettings settings, dict soft_store, dict plain_store, bint warm):
    """Solve a validated stack (``levels``: (A, b, C, d, rho) per level, C-contiguous).

    Returns (x, outcomes) with one (x_k*, solver, build_time, solve_time) per level and the
    min-norm step's (when asked) last, or None when the Python cascade must solve the stack.
    """
    cdef int L = len(levels), n = (<object>levels[0][0]).shape[1]
    cdef int k, i, j, me, mi, mg = 0, mg_live, p = n, nf
    cdef bint identity = True, is_mn
    cdef double rho, t0, t1, t2, scale, s, bound_i
    cdef double[:, ::1] Zv, Gv, Gzv, Mv, Czv
    cdef double[::1] xv, x0v, roomv, dzv, gv, fl2v, Cxv
    cdef unsigned char[::1] frv
    cdef const double[:, ::1] Av, Cv, Azv, Cfv
    cdef const double[::1] bv, dv, bzv
    x = np.zeros(n)
    Z = None  # n x p basis; None while it is the identity
    G, g, gnorm, floor2 = np.zeros((0, n)), np.zeros(0), np.zeros(0), np.zeros(0)
    empty_n, empty = np.zeros((0, n)), np.zeros(0)
    outcomes = []
    for k in range(L + (1 if min_norm else 0)):
        t0 = now()
        is_mn = k == L
        if is_mn:
            A, b, C, d, rho = empty_n, empty, empty_n, empty, 1.0
        else:
            A, b, C, d, rho = levels[k]
        Av, bv, Cv, dv = A, b, C, d
        me, mi = Av.shape[0], Cv.shape[0]
        Gv, gv = G, g
        xv = x
        # anchoring (solver._solve_reduced, band 0)
        room = np.empty(mg)
        roomv = room
        if not is_mn:
            x0 = x
            mv(mg, n, P2(Gv), &xv[0], P(roomv), 0.0)
            for i in range(mg):
                s = gv[i] - roomv[i]
                roomv[i] = s if s > 0.0 else 0.0
        else:
            if Z is None:
                x0 = np.zeros(n)
            else:
                Zv = Z
                zt = np.empty(p)
                mtv(n, p, P2(Zv), &xv[0], P(zt), 0.0)
                tmp = np.empty(n)
                mv(n, p, P2(Zv), P(zt), P(tmp), 0.0)
                x0 = x - tmp
            x0v = x0
            Gx0 = np.empty(mg)
            mv(mg, n, P2(Gv), &x0v[0], P(Gx0), 0.0)
            mv(mg, n, P2(Gv), &xv[0], P(roomv), 0.0)
            fl2v = Gx0
            for i in range(mg):
                s = gv[i] if gv[i] > roomv[i] else roomv[i]  # max(g, G x_last)
                roomv[i] = s - fl2v[i]
        x0v = x0
        dz = np.empty(mi)
        dzv = dz
        if mi:
            mv(mi, n, C2(Cv), &x0v[0], P(dzv), 0.0)
            for i in range(mi):
                dzv[i] = dv[i] - dzv[i]
        if p == 0:
            x_k = x0
            outcomes.append((x_k, "none", now() - t0, 0.0))
        else:
            if Z is None:
                Az = A
            else:
                Zv = Z
                Az = np.empty((me, p))
                mm(me, p, n, C2(Av), P2(Zv), P2(Az))
            Z_next = Z
            if me:
                scale = frobenius(me * n, C2(Av))
                split = split_rank(np.ascontiguousarray(Az), scale)
                if split is None:
                    return None
                Az, null = split
                if Z is None:
                    Z_next = null
                else:
                    Z_next = np.empty((n, (<object>null).shape[1]))
                    mm(n, null.shape[1], p, P2(Zv), P2(null), P2(Z_next))
            # kept rows in z, those with a part left in z only
            if Z is None:
                Gz = G
            else:
                Gz = np.empty((mg, p))
                mm(mg, p, n, P2(Gv), P2(Zv), P2(Gz))
            Gzv = Gz
            fl2v = floor2
            mg_live = 0
            for i in range(mg):
                s = 0.0
                for j in range(p):
                    s += Gzv[i, j] * Gzv[i, j]
                if s > fl2v[i]:
                    mg_live += 1
            if mg_live < mg:
                keep = np.empty(mg, dtype=bool)
                for i in range(mg):
                    s = 0.0
                    for j in range(p):
                        s += Gzv[i, j] * Gzv[i, j]
                    keep[i] = s > fl2v[i]
                Gz, room = np.ascontiguousarray(Gz[keep]), room[keep]
            if Z is None:
                Cz = C
            else:
                Cz = np.empty((mi, p))
                mm(mi, p, n, C2(Cv), P2(Zv), P2(Cz))
            q = np.zeros(p)
            if rho != 0.0:
                if Z is None:
                    q = (2.0 * rho * rho) * x0
                else:
                    mtv(n, p, P2(Zv), &x0v[0], P(q), 0.0)
                    q *= 2.0 * rho * rho
            bz = np.empty(me)
            if me:
                mv(me, n, C2(Av), &x0v[0], P(bz), 0.0)
                bz = b - bz
            # the level QP (direct_backend.solve_qp)
            t1 = now()
            if mi == 0 and mg_live == 0:
                z = lstsq(np.ascontiguousarray(Az), bz, rho, q)
                solver = "lstsq"
            else:
                Az = np.ascontiguousarray(Az)
                Azv = Az
                bzv = bz
                H = np.empty((p, p))
                gram(me, p, C2(Azv), rho * rho, P2(H))
                f = np.empty(p)
                mtv(me, p, C2(Azv), C1(bzv), P(f), 0.0)
                if rho != 0.0:
                    f = 0.5 * q - f
                else:
                    f = -f
                if mi:
                    M = np.empty((mg_live + mi, p))
                    M[:mg_live] = Gz
                    M[mg_live:] = Cz
                    hi = np.concatenate([room, dz])
                    lo = np.full(mg_live + mi, -INF)
                    t1 = now()
                    z = daqp_level(soft_store, k, H, f, M, hi, lo, mi, settings, warm)
                else:
                    lo = np.full(mg_live, -INF)
                    t1 = now()
                    z = daqp_level(plain_store, k, H, f, np.ascontiguousarray(Gz), np.ascontiguousarray(room), lo,
                                   0, settings, warm)
                solver = "daqp"
            if z is None:
                return None
            t2 = now()
            if Z is None:
                x_k = x0 + z
            else:
                x_k = x0.copy()
                mv(n, p, P2(Zv), P(z), P(x_k), 1.0)
            outcomes.append((x_k, solver, t1 - t0, t2 - t1))
            Z = Z_next
            p = n if Z is None else (<object>Z).shape[1]
        # frozen rows and the rows kept for the levels below (solver.solve)
        if not is_mn and mi:
            Cx = np.empty(mi)
            Cxv = Cx
            xv = x_k
            mv(mi, n, C2(Cv), &xv[0], &Cxv[0], 0.0)
            frozen = np.empty(mi, dtype=np.uint8)
            frv = frozen
            nf = 0
            for i in range(mi):
                frv[i] = Cxv[i] - dv[i] > FROZEN * (fabs(dv[i]) if fabs(dv[i]) > 1.0 else 1.0)
                nf += frv[i]
            frozen = frozen.view(bool)
            bound = np.maximum(d, Cx)
            if nf:
                Cf = C[frozen]
                if Z is None:
                    CfZ = np.ascontiguousarray(Cf)
                else:
                    Zv = Z
                    CfZ = np.empty((nf, p))
                    Cfv = Cf
                    mm(nf, p, n, C2(Cfv), P2(Zv), P2(CfZ))
                split = split_rank(CfZ, float(np.linalg.norm(Cf)))
                if split is None:
                    return None
                null = split[1]
                if Z is None:
                    Z = null
                else:
                    Znew = np.empty((n, (<object>null).shape[1]))
                    mm(n, null.shape[1], p, P2(Zv), P2(null), P2(Znew))
                    Z = Znew
                p = (<object>Z).shape[1]
                kept = ~frozen
                Ck, bound = C[kept], bound[kept]
            else:
                Ck = C
            norms = np.sqrt(np.einsum("ij,ij->i", Ck, Ck))
            G = np.vstack([G, Ck]) if mg else np.array(Ck)
            g = np.concatenate([g, bound])
            gnorm = np.concatenate([gnorm, norms])
            floor2 = np.square(ZERO_ROW * np.maximum(1.0, gnorm))
            mg = G.shape[0]
        x = x_k
    return x, outcomes
