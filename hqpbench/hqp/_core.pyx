# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""The compiled cascade: ``HierarchicalSolver.solve``'s loop with the direct backend's DAQP
path, in C calls (LAPACK and BLAS through scipy's Cython bindings, DAQP's C API from the
vendored sources in ``vendor/daqp``).

It is the same algorithm as ``solver.py`` + ``backends/direct_backend.py`` line by line (the
Python code stays the readable reference; tests/test_compiled_backend.py holds the two
together): re-anchored bounds, equalities and frozen rows eliminated through a null-space
basis (a pivoted QR when it certifies the SVD's rank decision, else the SVD), kept rows with
no part left in z dropped,
the level's own rows as DAQP soft constraints. It only does the usual case: whenever DAQP
fails, a decomposition does not converge, or an option it does not read is set, it returns
None and the Python cascade solves the stack again with its whole fallback policy (implicit
equalities, explicit slack QP, Clarabel, OSQP), so answers and reports never depend on which
path ran.

Row-major (C-contiguous) matrices throughout; a row-major r x c buffer is a column-major c x r
one, which is how the BLAS and LAPACK calls below read them.
"""

from libc.math cimport fabs, sqrt, isfinite
from cpython.mem cimport PyMem_Free, PyMem_Malloc, PyMem_Realloc
from libc.string cimport memcmp, memcpy, memset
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


cdef void gemv(bint transposed, int r, int c, const double* A, const double* x, double* y,
               double beta) noexcept nogil:
    """y = A x + beta y, or A' x + beta y when ``transposed``; A (r x c)."""
    cdef double one = 1.0
    cdef int inc = 1, i
    cdef int out = c if transposed else r, inner = r if transposed else c
    cdef char op = b'N' if transposed else b'T'  # the column-major view of A is A'
    if out == 0:
        return
    if inner == 0:
        for i in range(out):
            y[i] = beta * y[i]
        return
    dgemv(&op, &c, &r, &one, <double*>A, &c, <double*>x, &inc, &beta, y, &inc)


cdef inline void mv(int r, int c, const double* A, const double* x, double* y, double beta) noexcept nogil:
    gemv(False, r, c, A, x, y, beta)


cdef inline void mtv(int r, int c, const double* A, const double* x, double* y, double beta) noexcept nogil:
    """x (r,), y (c,)."""
    gemv(True, r, c, A, x, y, beta)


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


# ---------------------------------------------------------------------- scratch
cdef enum:
    S_Z, S_ZN, S_G, S_g, S_FL2, S_ROOM, S_T2, S_DZ, S_Q, S_BZ, S_TMP, S_X0, S_AZ, S_GZ, S_CZ
    S_H, S_F, S_M, S_HI, S_LIVE, S_Z_OUT, S_SX, S_SS, S_SU, S_SVT, S_WORK, S_IWORK, S_TAU, S_JPVT
    S_SQ, S_ST, S_NULL, S_CLEAN, S_CX, S_FROZEN, S_CF, S_CFZ, S_LF, S_LB, S_LS
    S_COUNT


cdef class Buffers:
    """Scratch arrays reused from one solve to the next, grown when a stack needs more (a slot's
    pointer stays valid until that slot is asked for a larger size)."""
    cdef double** ptr
    cdef Py_ssize_t* cap

    def __cinit__(self):
        self.ptr = <double**>PyMem_Malloc(S_COUNT * sizeof(double*))
        self.cap = <Py_ssize_t*>PyMem_Malloc(S_COUNT * sizeof(Py_ssize_t))
        if self.ptr == NULL or self.cap == NULL:
            raise MemoryError()
        for i in range(S_COUNT):
            self.ptr[i] = NULL
            self.cap[i] = 0

    def __dealloc__(self):
        if self.ptr != NULL:
            for i in range(S_COUNT):
                PyMem_Free(self.ptr[i])
            PyMem_Free(self.ptr)
        PyMem_Free(self.cap)

    cdef double* get(self, int slot, Py_ssize_t size) except NULL:
        cdef double* grown
        if size < 1:
            size = 1
        if size > self.cap[slot]:
            grown = <double*>PyMem_Realloc(self.ptr[slot], size * sizeof(double))
            if grown == NULL:
                raise MemoryError()
            self.ptr[slot], self.cap[slot] = grown, size
        return self.ptr[slot]

    cdef int* ints(self, int slot, Py_ssize_t size) except NULL:
        return <int*>self.get(slot, (size * sizeof(int)) // sizeof(double) + 1)


# ---------------------------------------------------------------------- rank splits
cdef int split_rank(Buffers bf, const double* AZ, int m, int p, double scale, int* rank_out,
                    double** null_out, double** clean_out) except -2:
    """solver.split_rank: the null basis of AZ (m x p) as p x (p - rank) in null_out, AZ
    without its round-off rank in clean_out (NULL when it has full row rank). -1 when a LAPACK
    call reports failure (the Python cascade then decides)."""
    cdef double tol = ZERO_ROW * (scale if scale > 1.0 else 1.0)
    cdef int i, flag
    clean_out[0] = NULL
    if m == 0 or p == 0:  # nothing to split (solver.split_rank: AZ itself, the identity of size p)
        null_out[0] = bf.get(S_NULL, p * p)
        memset(null_out[0], 0, p * p * sizeof(double))
        for i in range(p):
            null_out[0][i * p + i] = 1.0
        rank_out[0] = 0
        return 0
    if m >= QR_MIN_ROWS and p >= m:
        flag = _split_qr(bf, AZ, m, p, tol, rank_out, null_out, clean_out)
        if flag == 0:
            return 0
    return _split_svd(bf, AZ, m, p, tol, rank_out, null_out, clean_out)


cdef double* trailing_columns(Buffers bf, const double* U, int p, int rank) except NULL:
    """The last p - rank columns of the column-major p x p basis U, row-major in S_NULL: the
    null space both splits hand down."""
    cdef int q = p - rank, i, j
    cdef double* N = bf.get(S_NULL, p * q)
    for i in range(p):
        for j in range(q):
            N[i * q + j] = U[i + (rank + j) * p]
    return N


cdef int _split_svd(Buffers bf, const double* AZ, int m, int p, double tol, int* rank_out, double** null_out,
                    double** clean_out) except -2:
    cdef int k = m if m < p else p
    cdef double* X = bf.get(S_SX, m * p)
    cdef double* s = bf.get(S_SS, k)
    cdef double* U = bf.get(S_SU, p * p)
    cdef double* VT = bf.get(S_SVT, m * m)
    cdef int* iwork = bf.ints(S_IWORK, 8 * k)
    cdef double query
    cdef int lwork = -1, info = 0, rank = 0, i, j, r
    cdef char A = b'A'
    memcpy(X, AZ, m * p * sizeof(double))
    # X (column-major p x m) = AZ' = U S VT: AZ's right singular vectors are U's columns
    dgesdd(&A, &p, &m, X, &p, s, U, &p, VT, &m, &query, &lwork, iwork, &info)
    lwork = <int>query
    cdef double* work = bf.get(S_WORK, lwork)
    dgesdd(&A, &p, &m, X, &p, s, U, &p, VT, &m, work, &lwork, iwork, &info)
    if info != 0:
        return -1
    for i in range(k):
        if s[i] > tol:
            rank += 1
    rank_out[0], null_out[0] = rank, trailing_columns(bf, U, p, rank)
    if rank == m:
        return 0
    cdef double* Cl = bf.get(S_CLEAN, m * p)
    memset(Cl, 0, m * p * sizeof(double))
    for i in range(m):  # AZ = VT' S U': row i is sum_r VT[r, i] s_r U[:, r]'
        for r in range(rank):
            for j in range(p):
                Cl[i * p + j] += VT[r + i * m] * s[r] * U[j + r * p]
    clean_out[0] = Cl
    return 0


cdef int _split_qr(Buffers bf, const double* AZ, int m, int p, double tol, int* rank_out, double** null_out,
                   double** clean_out) except -2:
    """AZ' P = Q R; 1 when R does not certify the SVD's rank (solver._split_by_pivoted_qr)."""
    cdef double* X = bf.get(S_SX, p * m)
    cdef double* tau = bf.get(S_TAU, m)
    cdef int* jpvt = bf.ints(S_JPVT, m)
    cdef double query, s, t
    cdef int lwork = -1, info = 0, rank, i, j, r
    cdef char U = b'U', N = b'N'
    memcpy(X, AZ, m * p * sizeof(double))
    memset(jpvt, 0, m * sizeof(int))
    dgeqp3(&p, &m, X, &p, jpvt, tau, &query, &lwork, &info)
    lwork = <int>query
    if lwork < p * p:
        lwork = p * p
    cdef double* work = bf.get(S_WORK, lwork)
    dgeqp3(&p, &m, X, &p, jpvt, tau, work, &lwork, &info)
    if info != 0:
        return 1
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
            return 1
    cdef double* T11
    if rank:
        T11 = bf.get(S_ST, rank * rank)
        memset(T11, 0, rank * rank * sizeof(double))
        for j in range(rank):
            for i in range(j + 1):
                T11[i + j * rank] = X[i + j * p]
        dtrtri(&U, &N, &rank, T11, &rank, &info)
        if info != 0:
            return 1
        s = 0.0
        for j in range(rank):
            for i in range(j + 1):
                s += T11[i + j * rank] * T11[i + j * rank]
        if not s * tol * tol < 1.0:
            return 1
    cdef double* Q = bf.get(S_SQ, p * p)
    memcpy(Q, X, p * m * sizeof(double))
    dorgqr(&p, &p, &m, Q, &p, tau, work, &lwork, &info)
    if info != 0:
        return 1
    rank_out[0], null_out[0] = rank, trailing_columns(bf, Q, p, rank)
    if rank == m:
        return 0
    cdef double* Cl = bf.get(S_CLEAN, m * p)
    memset(Cl, 0, m * p * sizeof(double))
    for j in range(m):  # column j of Q1 R1 is row jpvt[j] - 1 of the clean AZ
        for r in range(rank if rank < j + 1 else j + 1):
            t = X[r + j * p]
            for i in range(p):
                Cl[(jpvt[j] - 1) * p + i] += Q[i + r * p] * t
    clean_out[0] = Cl
    return 0


cdef int lstsq(Buffers bf, const double* Az, int me, int p, const double* b, double rho, const double* q,
               double* z) except -2:
    """z = argmin ||Az z - b||^2 + rho^2 ||z + q / (2 rho^2)||^2 of minimal norm (numpy's
    lstsq with rcond None, as direct_backend does); -1 on a LAPACK failure."""
    cdef int rows = me + (p if rho != 0.0 else 0)
    cdef int ld = rows if rows > p else p, one = 1, rank = 0, info = 0, lwork = -1, i, j, iquery = 0
    cdef double query, rcond = 2.220446049250313e-16 * (rows if rows > p else p)
    if rows == 0:
        memset(z, 0, p * sizeof(double))
        return 0
    cdef double* F = bf.get(S_LF, rows * p)
    cdef double* B = bf.get(S_LB, ld)
    cdef double* S = bf.get(S_LS, rows if rows < p else p)
    memset(F, 0, rows * p * sizeof(double))
    memset(B, 0, ld * sizeof(double))
    for i in range(me):  # column-major [Az; rho I]
        for j in range(p):
            F[i + j * rows] = Az[i * p + j]
        B[i] = b[i]
    if rho != 0.0:
        for j in range(p):
            F[me + j + j * rows] = rho
            B[me + j] = -q[j] / (2.0 * rho)
    dgelsd(&rows, &p, &one, F, &rows, B, &ld, S, &rcond, &rank, &query, &lwork, &iquery, &info)
    lwork = <int>query
    cdef double* work = bf.get(S_WORK, lwork)
    cdef int* iwork = bf.ints(S_IWORK, iquery if iquery > 1 else 1)
    dgelsd(&rows, &p, &one, F, &rows, B, &ld, S, &rcond, &rank, work, &lwork, iwork, &info)
    if info != 0:
        return -1
    memcpy(z, B, p * sizeof(double))
    return 0


# ---------------------------------------------------------------------- DAQP
cdef class DaqpQP:
    """One level's DAQP workspace and the QP's numbers, kept across control steps while the
    level's shape stays (direct_backend._Daqp with daqp_model.warm_or_fresh, without the Python
    wrapper). DAQP reads H, f, M and the bounds through pointers: they live here."""
    cdef DAQPWorkspace work
    cdef DAQPSettings settings
    cdef DAQPProblem qp
    cdef double* H
    cdef double* f
    cdef double* M
    cdef double* hi
    cdef double* lo
    cdef double* x
    cdef int* sense
    cdef int n, m, m_soft, changed
    cdef bint ready, solved

    def __cinit__(self, int n, int m, int m_soft):
        self.n, self.m, self.m_soft = n, m, m_soft
        self.H = <double*>PyMem_Malloc(n * n * sizeof(double))
        self.f = <double*>PyMem_Malloc(n * sizeof(double))
        self.M = <double*>PyMem_Malloc(m * n * sizeof(double))
        self.hi = <double*>PyMem_Malloc(m * sizeof(double))
        self.lo = <double*>PyMem_Malloc(m * sizeof(double))
        self.x = <double*>PyMem_Malloc(n * sizeof(double))
        self.sense = <int*>PyMem_Malloc(m * sizeof(int))
        if not (self.H and self.f and self.M and self.hi and self.lo and self.x and self.sense):
            raise MemoryError()
        memset(self.H, 0, n * n * sizeof(double))
        memset(self.M, 0, m * n * sizeof(double))
        for i in range(m):
            self.sense[i] = DAQP_SOFT if i >= m - m_soft else 0  # DAQP keeps its working set here

    def __dealloc__(self):
        self.work.settings = NULL  # ours, not DAQP's to free
        if self.ready:
            free_daqp_workspace(&self.work)
            free_daqp_ldp(&self.work)
        PyMem_Free(self.H)
        PyMem_Free(self.f)
        PyMem_Free(self.M)
        PyMem_Free(self.hi)
        PyMem_Free(self.lo)
        PyMem_Free(self.x)
        PyMem_Free(self.sense)

    cdef void load(self, const double* H, const double* f, const double* M, const double* hi, bint reuse) noexcept:
        """The QP's numbers; what is bit for bit as before (H = I of the min-norm step, rows
        that did not move) is not factorised or transformed again at the update, unless
        ``reuse`` is off."""
        cdef int i
        self.changed = 0 if reuse else DAQP_UPDATE_Rinv | DAQP_UPDATE_M
        if memcmp(self.H, H, self.n * self.n * sizeof(double)) != 0:
            memcpy(self.H, H, self.n * self.n * sizeof(double))
            self.changed |= DAQP_UPDATE_Rinv | DAQP_UPDATE_M
        if memcmp(self.M, M, self.m * self.n * sizeof(double)) != 0:
            memcpy(self.M, M, self.m * self.n * sizeof(double))
            self.changed |= DAQP_UPDATE_M
        memcpy(self.f, f, self.n * sizeof(double))
        memcpy(self.hi, hi, self.m * sizeof(double))
        for i in range(self.m):
            self.lo[i] = -INF

    cdef int setup(self, DaqpSettings settings) except? -1000:
        cdef double* ones
        cdef double* zeros
        cdef int i, flag
        self.settings = settings.s
        self.work.settings = &self.settings
        self.qp.n, self.qp.m, self.qp.ms = self.n, self.m, 0
        self.qp.H, self.qp.f, self.qp.A, self.qp.bupper, self.qp.blower = self.H, self.f, self.M, self.hi, self.lo
        self.qp.sense, self.qp.break_points, self.qp.nh, self.qp.problem_type = self.sense, NULL, 0, 0
        flag = setup_daqp_main(&self.qp, &self.work, NULL, 0)
        if flag < 0:
            self.work.settings = NULL
            return flag
        self.ready = True
        if self.m_soft:
            ones = <double*>PyMem_Malloc(2 * self.m * sizeof(double))
            if ones == NULL:
                raise MemoryError()
            zeros = ones + self.m
            for i in range(self.m):
                ones[i], zeros[i] = 1.0, 0.0
            daqp_set_soft_weights(&self.work, ones, ones, zeros, zeros)
            PyMem_Free(ones)
        return flag

    cdef int update(self) noexcept:
        cdef int mask = self.changed | DAQP_UPDATE_v | DAQP_UPDATE_d
        if self.changed:  # as daqp.Model.update: a new LDP starts from the last working set
            self.qp.sense = self.work.sense if self.solved else self.sense
            mask |= DAQP_UPDATE_sense
        return daqp_update_ldp(mask, &self.work, &self.qp)

    cdef int solve(self) noexcept:
        """DAQP's exit flag; an x with a non-finite entry is -100 (daqp_model.NON_FINITE)."""
        cdef DAQPResult res
        cdef int i
        memset(&res, 0, sizeof(DAQPResult))
        res.x = self.x
        daqp_solve(&res, &self.work)
        self.solved = True
        if res.exitflag > 0:
            for i in range(self.n):
                if not isfinite(self.x[i]):
                    return -100
        return res.exitflag


cdef int daqp_level(dict store, int key, bint warm, int p, int m, int m_soft, const double* H, const double* f,
                    const double* M, const double* hi, DaqpSettings settings, double* z, bint reuse) except -1000:
    """0 with DAQP's answer in z, else DAQP's exit flag when it fails warm and cold
    (daqp_model.warm_or_fresh)."""
    cdef DaqpQP model
    cdef int flag
    entry = store.get(key) if warm else None
    if entry is not None:
        model = entry
        if model.n == p and model.m == m and model.m_soft == m_soft:
            model.load(H, f, M, hi, reuse)
            model.update()
            flag = model.solve()
            if flag == 1 or (m_soft and flag == 2):
                memcpy(z, model.x, p * sizeof(double))
                return 0
    model = DaqpQP(p, m, m_soft)
    model.load(H, f, M, hi, True)
    flag = model.setup(settings)
    if flag < 0:
        store.pop(key, None)
        return flag
    flag = model.solve()
    if flag == 1 or (m_soft and flag == 2):
        if warm:
            store[key] = model
        memcpy(z, model.x, p * sizeof(double))
        return 0
    store.pop(key, None)
    return flag if flag != 0 else -999


# ---------------------------------------------------------------------- the cascade
cdef inline const double* rows_of(const double[:, ::1] a):
    return NULL if a.shape[0] == 0 or a.shape[1] == 0 else &a[0, 0]


cdef inline const double* entries_of(const double[::1] a):
    return NULL if a.shape[0] == 0 else &a[0]


cdef class Cascade:
    """The cascade of one backend: its scratch and its DAQP workspaces (soft-row and plain QPs
    per level, as the direct backend keeps them)."""
    cdef Buffers bf
    cdef dict soft, plain
    cdef public DaqpSettings settings
    cdef public object why  # what made the last solve decline, for the log
    #: keep DAQP's factorisation of a level's H (and its transformed rows) while they are bit for
    #: bit the same from one step to the next (off: as the direct backend, every update refactorises)
    cdef public bint reuse

    def __init__(self, DaqpSettings settings):
        self.bf = Buffers()
        self.soft, self.plain = {}, {}
        self.settings = settings
        self.reuse = True

    def reset(self):
        """Forget the warm starts."""
        self.soft.clear()
        self.plain.clear()

    def solve(self, list levels, bint min_norm, bint warm):
        """Solve a validated stack (``levels``: (A, b, C, d, rho) per level, C-contiguous).

        Returns (x, outcomes), one (x_k*, solver, build_time, solve_time) per level and the
        min-norm step's (when asked) last, or None when the Python cascade must solve it.
        """
        cdef Buffers bf = self.bf
        cdef int L = len(levels), n = (<object>levels[0][0]).shape[1]
        cdef int flag, k, i, j, r, me, mi, mg = 0, mg_live, p = n, p2, rank, nf, total = 0, m_tot, row
        cdef bint ident = True, is_mn
        cdef double rho, t0, t1, t2, s, c
        cdef const double[:, ::1] Av, Cv
        cdef const double[::1] bv, dv
        cdef const double* Ap
        cdef const double* bp
        cdef const double* Cp
        cdef const double* dp
        cdef const double* Azp
        cdef const double* Gzp
        cdef const double* Czp
        cdef double* null
        cdef double* clean
        cdef double* swap
        cdef double[::1] xk_v
        cdef double* dz
        cdef double* bz
        cdef double* H
        cdef double* f
        cdef double* M
        cdef double* hi
        cdef double* Cx
        cdef double* Cf
        cdef double* CfZ
        cdef int* frozen
        for k in range(L):
            total += (<object>levels[k][2]).shape[0]
        cdef double* Z = bf.get(S_Z, n * n)
        cdef double* ZN = bf.get(S_ZN, n * n)
        cdef double* G = bf.get(S_G, total * n)
        cdef double* g = bf.get(S_g, total)
        cdef double* fl2 = bf.get(S_FL2, total)
        cdef double* room = bf.get(S_ROOM, total)
        cdef double* t2v = bf.get(S_T2, total)
        cdef double* x0 = bf.get(S_X0, n)
        cdef double* tmp = bf.get(S_TMP, n)
        cdef double* q = bf.get(S_Q, n)
        cdef double* zz = bf.get(S_Z_OUT, n)
        cdef int* live = bf.ints(S_LIVE, total)
        cdef double* xp
        x = np.zeros(n)
        xk_v = x
        xp = &xk_v[0]
        outcomes = []
        for k in range(L + (1 if min_norm else 0)):
            t0 = now()
            is_mn = k == L
            if is_mn:
                me = mi = 0
                rho = 1.0
                Ap = bp = Cp = dp = NULL
            else:
                A, b, C, d, rho = levels[k]
                Av, bv, Cv, dv = A, b, C, d
                me, mi = Av.shape[0], Cv.shape[0]
                Ap, bp, Cp, dp = rows_of(Av), entries_of(bv), rows_of(Cv), entries_of(dv)
            dz = bf.get(S_DZ, mi)
            # anchoring (solver._solve_reduced with band 0): z = 0 lies in the kept set exactly
            mv(mg, n, G, xp, room, 0.0)
            if not is_mn:
                memcpy(x0, xp, n * sizeof(double))
                for i in range(mg):
                    s = g[i] - room[i]
                    room[i] = s if s > 0.0 else 0.0
            else:
                if ident:
                    memset(x0, 0, n * sizeof(double))
                else:
                    mtv(n, p, Z, xp, tmp, 0.0)
                    mv(n, p, Z, tmp, x0, 0.0)
                    for i in range(n):
                        x0[i] = xp[i] - x0[i]
                mv(mg, n, G, x0, t2v, 0.0)
                for i in range(mg):
                    s = g[i] if g[i] > room[i] else room[i]  # max(g, G x_last)
                    room[i] = s - t2v[i]
            mv(mi, n, Cp, x0, dz, 0.0)
            for i in range(mi):
                dz[i] = dp[i] - dz[i]
            xk = np.empty(n)
            xk_v = xk
            if p == 0:
                memcpy(&xk_v[0], x0, n * sizeof(double))
                outcomes.append((xk, "none", now() - t0, 0.0))
            else:
                p2 = p
                if ident:
                    Azp = Ap
                else:
                    Azp = bf.get(S_AZ, me * p)
                    mm(me, p, n, Ap, Z, <double*>Azp)
                if me:
                    if split_rank(bf, Azp, me, p, frobenius(me * n, Ap), &rank, &null, &clean) < 0:
                        self.why = f"level {k}: the SVD of its rows did not converge"
                        return None
                    if clean != NULL:
                        Azp = clean
                    p2 = p - rank
                    if ident:
                        memcpy(ZN, null, n * p2 * sizeof(double))
                    else:
                        mm(n, p2, p, Z, null, ZN)
                # kept rows with a part left in z (a row of 0 z <= 0 leaves an interior-point solver no interior)
                if ident:
                    Gzp = G
                else:
                    Gzp = bf.get(S_GZ, mg * p)
                    mm(mg, p, n, G, Z, <double*>Gzp)
                mg_live = 0
                for i in range(mg):
                    s = 0.0
                    for j in range(p):
                        s += Gzp[i * p + j] * Gzp[i * p + j]
                    if s > fl2[i]:
                        live[mg_live] = i
                        mg_live += 1
                if ident:
                    Czp = Cp
                else:
                    Czp = bf.get(S_CZ, mi * p)
                    mm(mi, p, n, Cp, Z, <double*>Czp)
                if rho != 0.0:
                    if ident:
                        for i in range(n):
                            q[i] = 2.0 * rho * rho * x0[i]
                    else:
                        mtv(n, p, Z, x0, q, 0.0)
                        for i in range(p):
                            q[i] *= 2.0 * rho * rho
                else:
                    memset(q, 0, p * sizeof(double))
                bz = bf.get(S_BZ, me)
                mv(me, n, Ap, x0, bz, 0.0)
                for i in range(me):
                    bz[i] = bp[i] - bz[i]
                t1 = now()
                if mi == 0 and mg_live == 0:
                    # no inequality at all: least squares in closed form (direct_backend.solve_qp)
                    if lstsq(bf, Azp, me, p, bz, rho, q, zz) < 0:
                        self.why = f"level {k}: least squares did not converge"
                        return None
                    solver = "lstsq"
                else:
                    m_tot = mg_live + mi
                    H = bf.get(S_H, p * p)
                    f = bf.get(S_F, p)
                    M = bf.get(S_M, m_tot * p)
                    hi = bf.get(S_HI, m_tot)
                    gram(me, p, Azp, rho * rho, H)
                    mtv(me, p, Azp, bz, f, 0.0)
                    for i in range(p):
                        f[i] = (0.5 * q[i] - f[i]) if rho != 0.0 else -f[i]
                    for r in range(mg_live):
                        memcpy(M + r * p, Gzp + live[r] * p, p * sizeof(double))
                        hi[r] = room[live[r]]
                    if mi:
                        memcpy(M + mg_live * p, Czp, mi * p * sizeof(double))
                        memcpy(hi + mg_live, dz, mi * sizeof(double))
                    t1 = now()
                    flag = daqp_level(self.soft if mi else self.plain, k, warm, p, m_tot, mi, H, f, M, hi,
                                      self.settings, zz, self.reuse)
                    if flag != 0:
                        self.why = f"level {k}: DAQP exit flag {flag}"
                        return None
                    solver = "daqp"
                t2 = now()
                memcpy(&xk_v[0], x0, n * sizeof(double))
                if ident:
                    for i in range(n):
                        xk_v[i] += zz[i]
                else:
                    mv(n, p, Z, zz, &xk_v[0], 1.0)
                outcomes.append((xk, solver, t1 - t0, t2 - t1))
                if me:
                    swap = Z
                    Z = ZN
                    ZN = swap
                    ident, p = False, p2
            xp = &xk_v[0]
            # frozen rows and the rows kept for the levels below (solver.solve)
            if not is_mn and mi:
                Cx = bf.get(S_CX, mi)
                frozen = bf.ints(S_FROZEN, mi)
                mv(mi, n, Cp, xp, Cx, 0.0)
                nf = 0
                for i in range(mi):
                    c = fabs(dp[i])
                    frozen[i] = Cx[i] - dp[i] > FROZEN * (c if c > 1.0 else 1.0)
                    nf += frozen[i]
                if nf:
                    Cf = bf.get(S_CF, nf * n)
                    r = 0
                    for i in range(mi):
                        if frozen[i]:
                            memcpy(Cf + r * n, Cp + i * n, n * sizeof(double))
                            r += 1
                    if ident:
                        CfZ = Cf
                    else:
                        CfZ = bf.get(S_CFZ, nf * p)
                        mm(nf, p, n, Cf, Z, CfZ)
                    if split_rank(bf, CfZ, nf, p, frobenius(nf * n, Cf), &rank, &null, &clean) < 0:
                        self.why = f"level {k}: the SVD of its frozen rows did not converge"
                        return None
                    p2 = p - rank
                    if ident:
                        memcpy(ZN, null, n * p2 * sizeof(double))
                    else:
                        mm(n, p2, p, Z, null, ZN)
                    swap = Z
                    Z = ZN
                    ZN = swap
                    ident, p = False, p2
                for i in range(mi):
                    if frozen[i]:
                        continue
                    row = mg
                    memcpy(G + row * n, Cp + i * n, n * sizeof(double))
                    g[row] = dp[i] if dp[i] > Cx[i] else Cx[i]
                    s = 0.0
                    for j in range(n):
                        s += Cp[i * n + j] * Cp[i * n + j]
                    s = sqrt(s)  # the row's norm: its floor below which its part in z is round-off
                    c = ZERO_ROW * (s if s > 1.0 else 1.0)
                    fl2[row] = c * c
                    mg += 1
            x = xk
        return x, outcomes
