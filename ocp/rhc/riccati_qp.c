/*
 * A primal-dual interior-point solver for the stage-structured QP of a real-time iteration,
 * with a Riccati recursion for every Newton step.
 *
 *   min  sum_{k<N} 1/2 z_k' H_k z_k + h_k' z_k  +  1/2 x_N' H_N x_N + h_N' x_N,
 *        z_k = [x_k; u_k]
 *   s.t. x_{k+1} = A_k x_k + B_k u_k + b_k,          x_0 given,
 *        lbu_k <= u_k <= ubu_k,                       (box, any side may be infinite)
 *        lg_k  <= Cx_k x_k + Cu_k u_k <= ug_k.        (rows, any side may be infinite)
 *
 * Every finite bound is one inequality  G z - e - t = 0,  t >= 0, with multiplier
 * lambda >= 0 (lower box: G = e_i; upper box: G = -e_i; lower row: G = C; upper row: G = -C).
 * Stationarity  H z + h + E' pi - G' lambda = 0  with the dynamics  A x + B u + b - x+ = 0
 * (multiplier pi_k). Mehrotra's predictor-corrector (Nocedal & Wright 2006, alg. 16.4 and
 * sec. 14.2; Mehrotra 1992): each iteration factorises once and solves twice. Eliminating
 * dt and dlambda leaves the equality-constrained LQ problem in dz with the Hessian
 * H + G' S G (S = diag(lambda / t)), solved by the discrete Riccati recursion (Rao, Wright
 * & Rawlings 1998): backward  R^ = R + B'PB, S^ = S + B'PA, K = -R^-1 S^,
 * P = Q + A'PA + S^' K; forward  du = K dx + k, dx+ = A dx + B du + c.
 *
 * Matrices are row-major per stage. Sizes are small (nx, nu ~ 10): plain loops, compiled
 * with the machine's own instruction set.
 */
#include <math.h>
#include <string.h>

#define BIG 1e20
#ifndef WARM_FLOOR
#define WARM_FLOOR 1e-2 /* slacks and multipliers of a warm start are pushed up to this */
#endif

/* Sizes: compile-time constants when the library is built for one problem size (-DRQP_NX=..
 * etc.: the compiler unrolls and vectorises the small loops), else read at run time. */
#if defined(RQP_NX) && defined(RQP_NU) && defined(RQP_NG)
#define D_NX(d) RQP_NX
#define D_NU(d) RQP_NU
#define D_NG(d) RQP_NG
#define D_NZ(d) (RQP_NX + RQP_NU)
#define D_NI(d) (2 * RQP_NU + 2 * RQP_NG)
#else
#define D_NX(d) ((d)->nx)
#define D_NU(d) ((d)->nu)
#define D_NG(d) ((d)->ng)
#define D_NZ(d) ((d)->nz)
#define D_NI(d) ((d)->ni)
#endif
#define D_N(d) ((d)->N)
#define INLINE static inline __attribute__((always_inline))

typedef struct {
    int N, nx, nu, ng, nz, ni; /* ni: inequality slots per stage = 2 nu + 2 ng */
} dims_t;

/* ---------------------------------------------------------------- small dense algebra */
/* C (m x n) = A (m x k) * B (k x n) (+ C if acc) */
INLINE void mm(int m, int k, int n, const double *A, const double *B, double *C, int acc) {
    for (int i = 0; i < m; i++) {
        double *c = C + i * n;
        if (!acc) memset(c, 0, sizeof(double) * n);
        for (int l = 0; l < k; l++) {
            const double a = A[i * k + l];
            const double *b = B + l * n;
            for (int j = 0; j < n; j++) c[j] += a * b[j];
        }
    }
}

/* C (m x n) = A' (A is k x m) * B (k x n) (+ C if acc) */
INLINE void mtm(int m, int k, int n, const double *A, const double *B, double *C, int acc) {
    if (!acc) memset(C, 0, sizeof(double) * m * n);
    for (int l = 0; l < k; l++) {
        const double *a = A + l * m;
        const double *b = B + l * n;
        for (int i = 0; i < m; i++) {
            const double ai = a[i];
            double *c = C + i * n;
            for (int j = 0; j < n; j++) c[j] += ai * b[j];
        }
    }
}

/* y (m) = A (m x n) x (+ y if acc) */
INLINE void mv(int m, int n, const double *A, const double *x, double *y, int acc) {
    for (int i = 0; i < m; i++) {
        double s = acc ? y[i] : 0.0;
        const double *a = A + i * n;
        for (int j = 0; j < n; j++) s += a[j] * x[j];
        y[i] = s;
    }
}

/* y (n) = A' (A is m x n) x (m) (+ y if acc) */
INLINE void mtv(int m, int n, const double *A, const double *x, double *y, int acc) {
    if (!acc) memset(y, 0, sizeof(double) * n);
    for (int i = 0; i < m; i++) {
        const double xi = x[i];
        const double *a = A + i * n;
        for (int j = 0; j < n; j++) y[j] += a[j] * xi;
    }
}

/* In-place Cholesky A = L L' (lower triangle of A overwritten); returns 0 or -1. */
INLINE int chol(int n, double *A) {
    for (int j = 0; j < n; j++) {
        double d = A[j * n + j];
        for (int l = 0; l < j; l++) d -= A[j * n + l] * A[j * n + l];
        if (!(d > 1e-300)) return -1;
        d = sqrt(d);
        A[j * n + j] = d;
        for (int i = j + 1; i < n; i++) {
            double s = A[i * n + j];
            for (int l = 0; l < j; l++) s -= A[i * n + l] * A[j * n + l];
            A[i * n + j] = s / d;
        }
    }
    return 0;
}

/* Solve L L' x = b in place (b has m columns, stored row-major n x m). */
INLINE void chol_solve(int n, int m, const double *L, double *b) {
    for (int i = 0; i < n; i++) {
        for (int l = 0; l < i; l++) {
            const double a = L[i * n + l];
            for (int j = 0; j < m; j++) b[i * m + j] -= a * b[l * m + j];
        }
        const double d = L[i * n + i];
        for (int j = 0; j < m; j++) b[i * m + j] /= d;
    }
    for (int i = n - 1; i >= 0; i--) {
        for (int l = i + 1; l < n; l++) {
            const double a = L[l * n + i];
            for (int j = 0; j < m; j++) b[i * m + j] -= a * b[l * m + j];
        }
        const double d = L[i * n + i];
        for (int j = 0; j < m; j++) b[i * m + j] /= d;
    }
}

/* ---------------------------------------------------------------- problem data */
typedef struct {
    const double *A, *B, *b, *H, *h, *HN, *hN, *lbu, *ubu, *Cx, *Cu, *lg, *ug, *x0;
} qp_t;

typedef struct {
    double *x, *u, *pi, *lam, *t;           /* iterate: (N+1)nx, N nu, N nx, N ni, N ni */
    double *dx, *du, *dpi, *dlam, *dt;      /* step */
    double *P, *p, *L, *K, *Sx, *kf;        /* Riccati: (N+1)nx^2, (N+1)nx, N nu^2, N nu nx,
                                               N nu nx, N nu */
    double *rd, *rp, *rg, *w;               /* residuals: N nz + nx, N nx, N ni; w: N ni */
    double *mask, *e;                       /* 1 for a finite bound; its value e */
    double *Hh, *gh, *tmp, *tmp2;           /* per stage scratch: nz^2, nz, nx^2 + nz^2 */
} ws_t;

static size_t ws_doubles(const dims_t *d) {
    const size_t N = D_N(d), nx = D_NX(d), nu = D_NU(d), ni = D_NI(d), nz = D_NZ(d);
    return 2 * ((N + 1) * nx + N * nu + N * nx + 2 * N * ni) /* iterate + step */
        + (N + 1) * nx * nx + (N + 1) * nx + N * nu * nu + 2 * N * nu * nx + N * nu
        + N * nz + nx + N * nx + 2 * N * ni + 2 * N * ni
        + nz * nz + nz + 2 * (nx * nx + nz * nz + nz * nx) + 64;
}

static void ws_map(const dims_t *d, double *m, ws_t *w) {
    const int N = D_N(d), nx = D_NX(d), nu = D_NU(d), ni = D_NI(d), nz = D_NZ(d);
#define TAKE(ptr, n) do { (ptr) = m; m += (n); } while (0)
    TAKE(w->x, (N + 1) * nx); TAKE(w->u, N * nu); TAKE(w->pi, N * nx);
    TAKE(w->lam, N * ni); TAKE(w->t, N * ni);
    TAKE(w->dx, (N + 1) * nx); TAKE(w->du, N * nu); TAKE(w->dpi, N * nx);
    TAKE(w->dlam, N * ni); TAKE(w->dt, N * ni);
    TAKE(w->P, (N + 1) * nx * nx); TAKE(w->p, (N + 1) * nx); TAKE(w->L, N * nu * nu);
    TAKE(w->K, N * nu * nx); TAKE(w->Sx, N * nu * nx); TAKE(w->kf, N * nu);
    TAKE(w->rd, N * nz + nx); TAKE(w->rp, N * nx); TAKE(w->rg, N * ni); TAKE(w->w, N * ni);
    TAKE(w->mask, N * ni); TAKE(w->e, N * ni);
    TAKE(w->Hh, nz * nz); TAKE(w->gh, nz);
    TAKE(w->tmp, nx * nx + nz * nz + nz * nx); TAKE(w->tmp2, nx * nx + nz * nz + nz * nx);
#undef TAKE
}

/* Inequality slots of stage k: [0, nu) lower box, [nu, 2nu) upper box,
 * [2nu, 2nu+ng) lower rows, [2nu+ng, 2nu+2ng) upper rows. */

/* out (ni) = G z_k (dz given as x-part and u-part) */
INLINE void G_times(const dims_t *d, const qp_t *q, int k, const double *x, const double *u,
                    double *out) {
    const int nx = D_NX(d), nu = D_NU(d), ng = D_NG(d);
    for (int i = 0; i < nu; i++) { out[i] = u[i]; out[nu + i] = -u[i]; }
    for (int j = 0; j < ng; j++) {
        double c = 0.0;
        const double *cx = q->Cx + (size_t)k * ng * nx + j * nx;
        const double *cu = q->Cu + (size_t)k * ng * nu + j * nu;
        for (int l = 0; l < nx; l++) c += cx[l] * x[l];
        for (int l = 0; l < nu; l++) c += cu[l] * u[l];
        out[2 * nu + j] = c;
        out[2 * nu + ng + j] = -c;
    }
}

/* gz (nz) += G' v (v: ni, masked entries must be zero) */
INLINE void Gt_times(const dims_t *d, const qp_t *q, int k, const double *v, double *gz) {
    const int nx = D_NX(d), nu = D_NU(d), ng = D_NG(d);
    for (int i = 0; i < nu; i++) gz[nx + i] += v[i] - v[nu + i];
    for (int j = 0; j < ng; j++) {
        const double a = v[2 * nu + j] - v[2 * nu + ng + j];
        if (a == 0.0) continue;
        const double *cx = q->Cx + (size_t)k * ng * nx + j * nx;
        const double *cu = q->Cu + (size_t)k * ng * nu + j * nu;
        for (int l = 0; l < nx; l++) gz[l] += a * cx[l];
        for (int l = 0; l < nu; l++) gz[nx + l] += a * cu[l];
    }
}

/* Residuals at the iterate; returns the max-norms in res[0..3] (dual, dynamics, ineq, mu). */
static void residuals(const dims_t *d, const qp_t *q, ws_t *w, double *res) {
    const int N = D_N(d), nx = D_NX(d), nu = D_NU(d), nz = D_NZ(d), ni = D_NI(d);
    double rdn = 0, rpn = 0, rgn = 0, mu = 0;
    int m = 0;
    double *z = w->tmp;
    for (int k = 0; k < N; k++) {
        double *rd = w->rd + k * nz;
        memcpy(z, w->x + k * nx, sizeof(double) * nx);
        memcpy(z + nx, w->u + k * nu, sizeof(double) * nu);
        mv(nz, nz, q->H + (size_t)k * nz * nz, z, rd, 0);
        for (int i = 0; i < nz; i++) rd[i] += q->h[k * nz + i];
        mtv(nx, nx, q->A + (size_t)k * nx * nx, w->pi + k * nx, rd, 1);
        mtv(nx, nu, q->B + (size_t)k * nx * nu, w->pi + k * nx, rd + nx, 1);
        if (k > 0)
            for (int i = 0; i < nx; i++) rd[i] -= w->pi[(k - 1) * nx + i];
        double *lm = w->w + k * ni; /* masked multipliers */
        for (int i = 0; i < ni; i++) lm[i] = w->mask[k * ni + i] * w->lam[k * ni + i];
        for (int i = 0; i < ni; i++) lm[i] = -lm[i];
        Gt_times(d, q, k, lm, rd);
        for (int i = (k == 0 ? nx : 0); i < nz; i++) rdn = fmax(rdn, fabs(rd[i]));
        double *rp = w->rp + k * nx;
        mv(nx, nx, q->A + (size_t)k * nx * nx, w->x + k * nx, rp, 0);
        mv(nx, nu, q->B + (size_t)k * nx * nu, w->u + k * nu, rp, 1);
        for (int i = 0; i < nx; i++) {
            rp[i] += q->b[k * nx + i] - w->x[(k + 1) * nx + i];
            rpn = fmax(rpn, fabs(rp[i]));
        }
        double *rg = w->rg + k * ni;
        G_times(d, q, k, w->x + k * nx, w->u + k * nu, rg);
        for (int i = 0; i < ni; i++) {
            if (w->mask[k * ni + i] == 0.0) { rg[i] = 0.0; continue; }
            rg[i] -= w->e[k * ni + i] + w->t[k * ni + i];
            rgn = fmax(rgn, fabs(rg[i]));
            mu += w->lam[k * ni + i] * w->t[k * ni + i];
            m++;
        }
    }
    double *rd = w->rd + N * nz;
    mv(nx, nx, q->HN, w->x + N * nx, rd, 0);
    for (int i = 0; i < nx; i++) {
        rd[i] += q->hN[i] - w->pi[(N - 1) * nx + i];
        rdn = fmax(rdn, fabs(rd[i]));
    }
    res[0] = rdn; res[1] = rpn; res[2] = rgn; res[3] = m ? mu / m : 0.0;
}

/* Factorise: Riccati on H + G' S G. Returns 0 or -1 (not positive definite). */
static int factorise(const dims_t *d, const qp_t *q, ws_t *w) {
    const int N = D_N(d), nx = D_NX(d), nu = D_NU(d), ng = D_NG(d), nz = D_NZ(d), ni = D_NI(d);
    double *PA = w->tmp, *PB = w->tmp2;
    memcpy(w->P + N * nx * nx, q->HN, sizeof(double) * nx * nx);
    for (int k = N - 1; k >= 0; k--) {
        const double *A = q->A + (size_t)k * nx * nx, *B = q->B + (size_t)k * nx * nu;
        const double *Pn = w->P + (k + 1) * nx * nx;
        double *Hh = w->Hh;
        memcpy(Hh, q->H + (size_t)k * nz * nz, sizeof(double) * nz * nz);
        const double *lam = w->lam + k * ni, *t = w->t + k * ni, *msk = w->mask + k * ni;
        for (int i = 0; i < nu; i++)
            Hh[(nx + i) * nz + nx + i] += msk[i] * lam[i] / t[i] + msk[nu + i] * lam[nu + i] / t[nu + i];
        for (int j = 0; j < ng; j++) {
            const double s = msk[2 * nu + j] * lam[2 * nu + j] / t[2 * nu + j]
                + msk[2 * nu + ng + j] * lam[2 * nu + ng + j] / t[2 * nu + ng + j];
            if (s == 0.0) continue;
            double *c = w->gh;
            memcpy(c, q->Cx + (size_t)k * ng * nx + j * nx, sizeof(double) * nx);
            memcpy(c + nx, q->Cu + (size_t)k * ng * nu + j * nu, sizeof(double) * nu);
            for (int a = 0; a < nz; a++) {
                const double sa = s * c[a];
                if (sa == 0.0) continue;
                for (int b = 0; b < nz; b++) Hh[a * nz + b] += sa * c[b];
            }
        }
        mm(nx, nx, nx, Pn, A, PA, 0);                  /* P A  (nx x nx) */
        mm(nx, nx, nu, Pn, B, PB, 0);                  /* P B  (nx x nu) */
        double *L = w->L + k * nu * nu, *Sx = w->Sx + k * nu * nx, *K = w->K + k * nu * nx;
        for (int i = 0; i < nu; i++)
            for (int j = 0; j < nu; j++) L[i * nu + j] = Hh[(nx + i) * nz + nx + j];
        mtm(nu, nx, nu, B, PB, L, 1);                  /* R + B'PB */
        for (int i = 0; i < nu; i++)
            for (int j = 0; j < nx; j++) Sx[i * nx + j] = Hh[(nx + i) * nz + j];
        mtm(nu, nx, nx, B, PA, Sx, 1);                 /* S + B'PA */
        if (chol(nu, L) != 0) {
            /* round-off (huge lambda / t): retry with a regularisation of 1e-10 of the
             * largest diagonal entry (Nocedal & Wright 2006, sec. 3.4) */
            double dmax = 0.0;
            for (int i = 0; i < nu; i++) dmax = fmax(dmax, fabs(Hh[(nx + i) * nz + nx + i]));
            for (int i = 0; i < nu; i++)
                for (int j = 0; j < nu; j++) L[i * nu + j] = Hh[(nx + i) * nz + nx + j];
            mtm(nu, nx, nu, B, PB, L, 1);
            for (int i = 0; i < nu; i++) L[i * nu + i] += 1e-10 * (1.0 + dmax);
            if (chol(nu, L) != 0) return -1;
        }
        memcpy(K, Sx, sizeof(double) * nu * nx);
        chol_solve(nu, nx, L, K);
        for (int i = 0; i < nu * nx; i++) K[i] = -K[i];
        if (k == 0) break;
        double *P = w->P + k * nx * nx;
        for (int i = 0; i < nx; i++)
            for (int j = 0; j < nx; j++) P[i * nx + j] = Hh[i * nz + j];
        mtm(nx, nx, nx, A, PA, P, 1);                  /* Q + A'PA */
        mtm(nx, nu, nx, Sx, K, P, 1);                  /* + S^' K */
        for (int i = 0; i < nx; i++)
            for (int j = 0; j < i; j++) {
                const double s = 0.5 * (P[i * nx + j] + P[j * nx + i]);
                P[i * nx + j] = s; P[j * nx + i] = s;
            }
    }
    return 0;
}

/* One Newton solve with complementarity residual rc (ni per stage, masked); the step goes
 * to dx, du, dpi, dlam, dt. */
static void solve_step(const dims_t *d, const qp_t *q, ws_t *w, const double *rc) {
    const int N = D_N(d), nx = D_NX(d), nu = D_NU(d), nz = D_NZ(d), ni = D_NI(d);
    double *v = w->tmp, *gk = w->gh, *wk = w->tmp2;
    /* terminal */
    for (int i = 0; i < nx; i++) w->p[N * nx + i] = w->rd[N * nz + i];
    for (int k = N - 1; k >= 0; k--) {
        const double *A = q->A + (size_t)k * nx * nx, *B = q->B + (size_t)k * nx * nu;
        /* g^ = rd + G' ((rc + lam rg) / t) */
        memcpy(gk, w->rd + k * nz, sizeof(double) * nz);
        for (int i = 0; i < ni; i++) {
            const int s = k * ni + i;
            wk[i] = w->mask[s] * (rc[s] + w->lam[s] * w->rg[s]) / w->t[s];
        }
        Gt_times(d, q, k, wk, gk);
        /* v = P_{k+1} c_k + p_{k+1}, c_k = rp_k */
        mv(nx, nx, w->P + (k + 1) * nx * nx, w->rp + k * nx, v, 0);
        for (int i = 0; i < nx; i++) v[i] += w->p[(k + 1) * nx + i];
        double *kf = w->kf + k * nu;
        for (int i = 0; i < nu; i++) kf[i] = gk[nx + i];
        mtv(nx, nu, B, v, kf, 1);                      /* ru = g^u + B'v */
        chol_solve(nu, 1, w->L + k * nu * nu, kf);
        for (int i = 0; i < nu; i++) kf[i] = -kf[i];
        if (k == 0) break;
        double *p = w->p + k * nx;
        for (int i = 0; i < nx; i++) p[i] = gk[i];
        mtv(nx, nx, A, v, p, 1);                       /* qx = g^x + A'v */
        mtv(nu, nx, w->Sx + k * nu * nx, kf, p, 1);    /* + S^' k */
    }
    memset(w->dx, 0, sizeof(double) * nx);
    for (int k = 0; k < N; k++) {
        const double *A = q->A + (size_t)k * nx * nx, *B = q->B + (size_t)k * nx * nu;
        double *du = w->du + k * nu, *dx = w->dx + k * nx, *dxn = w->dx + (k + 1) * nx;
        memcpy(du, w->kf + k * nu, sizeof(double) * nu);
        if (k > 0) mv(nu, nx, w->K + k * nu * nx, dx, du, 1);
        mv(nx, nx, A, dx, dxn, 0);
        mv(nx, nu, B, du, dxn, 1);
        for (int i = 0; i < nx; i++) dxn[i] += w->rp[k * nx + i];
        double *dpi = w->dpi + k * nx;
        mv(nx, nx, w->P + (k + 1) * nx * nx, dxn, dpi, 0);
        for (int i = 0; i < nx; i++) dpi[i] += w->p[(k + 1) * nx + i];
        /* dt = G dz + rg; dlam = -(rc + lam dt) / t */
        double *dt = w->dt + k * ni, *dl = w->dlam + k * ni;
        G_times(d, q, k, dx, du, dt);
        for (int i = 0; i < ni; i++) {
            const int s = k * ni + i;
            if (w->mask[s] == 0.0) { dt[i] = 0.0; dl[i] = 0.0; continue; }
            dt[i] += w->rg[s];
            dl[i] = -(rc[s] + w->lam[s] * dt[i]) / w->t[s];
        }
    }
}

static double max_step(const dims_t *d, const ws_t *w, double tau) {
    double a = 1.0;
    const int n = D_N(d) * D_NI(d);
    for (int s = 0; s < n; s++) {
        if (w->mask[s] == 0.0) continue;
        if (w->dt[s] < 0.0) a = fmin(a, -tau * w->t[s] / w->dt[s]);
        if (w->dlam[s] < 0.0) a = fmin(a, -tau * w->lam[s] / w->dlam[s]);
    }
    return a;
}

/* The objective at the iterate, and the iterate copied out (multipliers masked). */
static double finish(const dims_t *d, const qp_t *q, ws_t *w, double *x, double *u,
                     double *pi, double *lam) {
    const int N = D_N(d), nx = D_NX(d), nu = D_NU(d), nz = D_NZ(d), ni = D_NI(d);
    double obj = 0.0;
    double *z = w->tmp, *Hz = w->tmp2;
    for (int k = 0; k < N; k++) {
        memcpy(z, w->x + k * nx, sizeof(double) * nx);
        memcpy(z + nx, w->u + k * nu, sizeof(double) * nu);
        mv(nz, nz, q->H + (size_t)k * nz * nz, z, Hz, 0);
        for (int i = 0; i < nz; i++) obj += z[i] * (0.5 * Hz[i] + q->h[k * nz + i]);
    }
    mv(nx, nx, q->HN, w->x + N * nx, Hz, 0);
    for (int i = 0; i < nx; i++) obj += w->x[N * nx + i] * (0.5 * Hz[i] + q->hN[i]);
    memcpy(x, w->x, sizeof(double) * (N + 1) * nx);
    memcpy(u, w->u, sizeof(double) * N * nu);
    memcpy(pi, w->pi, sizeof(double) * N * nx);
    for (int s = 0; s < N * ni; s++) lam[s] = w->mask[s] * w->lam[s];
    return obj;
}

/* ---------------------------------------------------------------- public entry points */
size_t rqp_work_size(int N, int nx, int nu, int ng) {
    dims_t d = {N, nx, nu, ng, nx + nu, 2 * nu + 2 * ng};
    /* the iterate and the complementarity buffer persist across calls (warm start) */
    return sizeof(double) * (ws_doubles(&d) + (size_t)N * d.ni);
}

/*
 * Solve. `work` (rqp_work_size bytes, 8-byte aligned) keeps the last iterate: warm = 1
 * starts from it (the slacks and multipliers pushed into the interior); warm = 2 (the next
 * sample's QP) and 3 (the same QP again) start the primal step at zero and keep the
 * multipliers, shifted by one stage for 2; warm = 0 starts cold (inputs at the box
 * centre, states simulated; t = max(slack, 1), lambda = 1).
 * Outputs: x ((N+1) nx), u (N nu), pi (N nx), lam (N ni: lower box, upper box, lower rows,
 * upper rows; zero for infinite bounds); info[0..5] = iterations, max dual residual,
 * max dynamics residual, max inequality residual, mu, objective.
 * Returns 0 (converged), 1 (iteration limit), 2 (factorisation failed), 3 (non-finite),
 * 4 (sizes other than the library was built for).
 */
int rqp_solve(int N, int nx, int nu, int ng,
              const double *A, const double *B, const double *b,
              const double *H, const double *h, const double *HN, const double *hN,
              const double *lbu, const double *ubu,
              const double *Cx, const double *Cu, const double *lg, const double *ug,
              const double *x0, int warm, int max_iter, double tol,
              double *work, double *x, double *u, double *pi, double *lam, double *info) {
#if defined(RQP_NX)
    if (nx != RQP_NX || nu != RQP_NU || ng != RQP_NG) return 4; /* built for other sizes */
#endif
    dims_t d = {N, nx, nu, ng, nx + nu, 2 * nu + 2 * ng};
    qp_t q = {A, B, b, H, h, HN, hN, lbu, ubu, Cx, Cu, lg, ug, x0};
    ws_t w;
    ws_map(&d, work, &w);
    double *rc = work + ws_doubles(&d);
    const int ni = d.ni;
    int status = 1, it = 0;
    double res[4] = {0, 0, 0, 0};
    /* bounds */
    for (int k = 0; k < N; k++) {
        for (int i = 0; i < nu; i++) {
            const double lo = lbu[k * nu + i], hi = ubu[k * nu + i];
            w.mask[k * ni + i] = (isfinite(lo) && lo > -BIG) ? 1.0 : 0.0;
            w.e[k * ni + i] = w.mask[k * ni + i] != 0.0 ? lo : 0.0;
            w.mask[k * ni + nu + i] = (isfinite(hi) && hi < BIG) ? 1.0 : 0.0;
            w.e[k * ni + nu + i] = w.mask[k * ni + nu + i] != 0.0 ? -hi : 0.0;
        }
        for (int j = 0; j < ng; j++) {
            const double lo = lg[k * ng + j], hi = ug[k * ng + j];
            const int sl = k * ni + 2 * nu + j, su = k * ni + 2 * nu + ng + j;
            w.mask[sl] = (isfinite(lo) && lo > -BIG) ? 1.0 : 0.0;
            w.e[sl] = w.mask[sl] != 0.0 ? lo : 0.0;
            w.mask[su] = (isfinite(hi) && hi < BIG) ? 1.0 : 0.0;
            w.e[su] = w.mask[su] != 0.0 ? -hi : 0.0;
        }
    }
    memcpy(w.x, x0, sizeof(double) * nx);
    if (!warm) {
        for (int k = 0; k < N; k++) {
            for (int i = 0; i < nu; i++) {
                double v = 0.0;
                const double lo = lbu[k * nu + i], hi = ubu[k * nu + i];
                if (isfinite(lo) && lo > -BIG && isfinite(hi) && hi < BIG) v = 0.5 * (lo + hi);
                else if (isfinite(lo) && lo > -BIG) v = fmax(0.0, lo + 1.0);
                else if (isfinite(hi) && hi < BIG) v = fmin(0.0, hi - 1.0);
                w.u[k * nu + i] = v;
            }
            mv(nx, nx, A + (size_t)k * nx * nx, w.x + k * nx, w.x + (k + 1) * nx, 0);
            mv(nx, nu, B + (size_t)k * nx * nu, w.u + k * nu, w.x + (k + 1) * nx, 1);
            for (int i = 0; i < nx; i++) w.x[(k + 1) * nx + i] += b[k * nx + i];
        }
        memset(w.pi, 0, sizeof(double) * N * nx);
        for (int k = 0; k < N; k++) {
            double *g = w.rg + k * ni;
            G_times(&d, &q, k, w.x + k * nx, w.u + k * nu, g);
            for (int i = 0; i < ni; i++) {
                const int s = k * ni + i;
                w.t[s] = w.mask[s] != 0.0 ? fmax(g[i] - w.e[s], 1.0) : 1.0;
                w.lam[s] = w.mask[s] != 0.0 ? 1.0 : 0.0;
            }
        }
    } else if (warm == 1) {
        for (int s = 0; s < N * ni; s++) {
            w.t[s] = fmax(w.t[s], WARM_FLOOR);
            w.lam[s] = w.mask[s] != 0.0 ? fmax(w.lam[s], WARM_FLOOR) : 0.0;
        }
    } else {
        /* warm = 2: the next sample's QP. The primal step restarts at zero (the new
         * linearisation point already contains the last step); the multipliers are the
         * last QP's, shifted one stage (the horizon moved by one sample). */
        if (warm == 2) {
            memmove(w.pi, w.pi + nx, sizeof(double) * (N - 1) * nx);
            memmove(w.lam, w.lam + ni, sizeof(double) * (N - 1) * ni);
        }
        memset(w.u, 0, sizeof(double) * N * nu);
        for (int k = 0; k < N; k++) {
            for (int i = 0; i < nu; i++) { /* zero, moved into the box */
                const double lo = lbu[k * nu + i], hi = ubu[k * nu + i];
                if (isfinite(lo) && lo > -BIG && w.u[k * nu + i] < lo) w.u[k * nu + i] = lo;
                if (isfinite(hi) && hi < BIG && w.u[k * nu + i] > hi) w.u[k * nu + i] = hi;
            }
            mv(nx, nx, A + (size_t)k * nx * nx, w.x + k * nx, w.x + (k + 1) * nx, 0);
            mv(nx, nu, B + (size_t)k * nx * nu, w.u + k * nu, w.x + (k + 1) * nx, 1);
            for (int i = 0; i < nx; i++) w.x[(k + 1) * nx + i] += b[k * nx + i];
        }
        for (int k = 0; k < N; k++) {
            double *g = w.rg + k * ni;
            G_times(&d, &q, k, w.x + k * nx, w.u + k * nu, g);
            for (int i = 0; i < ni; i++) {
                const int s = k * ni + i;
                w.t[s] = w.mask[s] != 0.0 ? fmax(g[i] - w.e[s], WARM_FLOOR) : 1.0;
                w.lam[s] = w.mask[s] != 0.0 ? fmax(w.lam[s], WARM_FLOOR) : 0.0;
            }
        }
    }
    for (it = 0; it <= max_iter; it++) {
        residuals(&d, &q, &w, res);
        if (!(isfinite(res[0]) && isfinite(res[1]) && isfinite(res[2]) && isfinite(res[3]))) {
            status = 3;
            break;
        }
        if (res[0] <= tol && res[1] <= tol && res[2] <= tol && res[3] <= tol) {
            status = 0;
            /* the factorisation at the solution, for rqp_predict */
            if (factorise(&d, &q, &w) != 0) status = 2;
            break;
        }
        if (it == max_iter) break;
        if (factorise(&d, &q, &w) != 0) { status = 2; break; }
        /* predictor: rc = lam t */
        for (int s = 0; s < N * ni; s++) rc[s] = w.mask[s] * w.lam[s] * w.t[s];
        solve_step(&d, &q, &w, rc);
        const double a_aff = max_step(&d, &w, 1.0);
        double mu_aff = 0.0, mu = 0.0;
        int m = 0;
        for (int s = 0; s < N * ni; s++) {
            if (w.mask[s] == 0.0) continue;
            mu += w.lam[s] * w.t[s];
            mu_aff += (w.lam[s] + a_aff * w.dlam[s]) * (w.t[s] + a_aff * w.dt[s]);
            m++;
        }
        if (m == 0) { /* no inequality: the predictor is the exact Newton step */
            for (int i = 0; i < (N + 1) * nx; i++) w.x[i] += w.dx[i];
            for (int i = 0; i < N * nu; i++) w.u[i] += w.du[i];
            for (int i = 0; i < N * nx; i++) w.pi[i] += w.dpi[i];
            continue;
        }
        mu /= m; mu_aff /= m;
        /* centring target sigma mu, kept above tol / 10: driving mu far below the
         * tolerance only blows up lambda / t and the round-off of the Riccati recursion */
        const double target = fmax(pow(mu_aff / mu, 3.0) * mu, 0.1 * tol);
        /* corrector: rc = lam t + dlam_aff dt_aff - sigma mu */
        for (int s = 0; s < N * ni; s++)
            rc[s] = w.mask[s] * (w.lam[s] * w.t[s] + w.dlam[s] * w.dt[s] - target);
        solve_step(&d, &q, &w, rc);
        const double alpha = max_step(&d, &w, 0.995);
        for (int i = nx; i < (N + 1) * nx; i++) w.x[i] += alpha * w.dx[i];
        for (int i = 0; i < N * nu; i++) w.u[i] += alpha * w.du[i];
        for (int i = 0; i < N * nx; i++) w.pi[i] += alpha * w.dpi[i];
        for (int s = 0; s < N * ni; s++) {
            if (w.mask[s] == 0.0) continue;
            w.t[s] += alpha * w.dt[s];
            w.lam[s] += alpha * w.dlam[s];
        }
    }
    const double obj = finish(&d, &q, &w, x, u, pi, lam);
    info[0] = it; info[1] = res[0]; info[2] = res[1]; info[3] = res[2]; info[4] = res[3];
    info[5] = obj;
    return status;
}

/*
 * Tangential predictor (Diehl, Bock & Schloeder 2005; Zavala & Biegler 2009): the solution
 * of the same QP after the initial state moved by dx0, from the factorisation that
 * rqp_solve left at its converged iterate (call it right after a converged solve, same
 * data). With the residuals zero, the Newton step of the interior-point system is one
 * forward pass: du = K dx, dx+ = A dx + B du, dpi = P dx+ (+ p = 0), dt = G dz,
 * dlam = -(lam / t) dt. The step is linear in dx0; the KKT conditions of the moved QP are
 * met exactly except complementarity, which becomes lam t + dlam dt. The predicted point
 * is accepted (and becomes the stored iterate) only if every t and lambda stays >= -tol and
 * every product lam t stays below max(10 tol, twice the largest product at the solution):
 * then it is the QP's solution to the solver's tolerance (the active set did not change). Otherwise nothing is stored and 5 is returned: solve again
 * (warm) with the new initial state.
 * Outputs as rqp_solve; info[0] = 0 iterations, info[4] = the largest lam t.
 */
int rqp_predict(int N, int nx, int nu, int ng,
                const double *A, const double *B, const double *H, const double *h,
                const double *HN, const double *hN, const double *Cx, const double *Cu,
                const double *dx0, double tol,
                double *work, double *x, double *u, double *pi, double *lam, double *info) {
#if defined(RQP_NX)
    if (nx != RQP_NX || nu != RQP_NU || ng != RQP_NG) return 4;
#endif
    dims_t d = {N, nx, nu, ng, nx + nu, 2 * nu + 2 * ng};
    qp_t q = {A, B, 0, H, h, HN, hN, 0, 0, Cx, Cu, 0, 0, 0};
    ws_t w;
    ws_map(&d, work, &w);
    const int ni = d.ni;
    memcpy(w.dx, dx0, sizeof(double) * nx);
    double worst = 0.0, comp = 0.0, comp0 = 0.0;
    for (int s = 0; s < N * ni; s++) comp0 = fmax(comp0, w.mask[s] * w.lam[s] * w.t[s]);
    for (int k = 0; k < N; k++) {
        double *du = w.du + k * nu, *dx = w.dx + k * nx, *dxn = w.dx + (k + 1) * nx;
        mv(nu, nx, w.K + k * nu * nx, dx, du, 0);
        mv(nx, nx, A + (size_t)k * nx * nx, dx, dxn, 0);
        mv(nx, nu, B + (size_t)k * nx * nu, du, dxn, 1);
        mv(nx, nx, w.P + (k + 1) * nx * nx, dxn, w.dpi + k * nx, 0);
        double *dt = w.dt + k * ni, *dl = w.dlam + k * ni;
        G_times(&d, &q, k, dx, du, dt);
        for (int i = 0; i < ni; i++) {
            const int s = k * ni + i;
            if (w.mask[s] == 0.0) { dt[i] = 0.0; dl[i] = 0.0; continue; }
            dl[i] = -w.lam[s] * dt[i] / w.t[s];
            const double tn = w.t[s] + dt[i], ln = w.lam[s] + dl[i];
            worst = fmin(worst, fmin(tn, ln));
            comp = fmax(comp, ln * tn);
        }
    }
    info[0] = 0; info[4] = comp;
    if (!(worst >= -tol && comp <= fmax(10.0 * tol, 2.0 * comp0) && isfinite(comp))) return 5;
    for (int i = 0; i < (N + 1) * nx; i++) w.x[i] += w.dx[i];
    for (int i = 0; i < N * nu; i++) w.u[i] += w.du[i];
    for (int i = 0; i < N * nx; i++) w.pi[i] += w.dpi[i];
    for (int s = 0; s < N * ni; s++) {
        if (w.mask[s] == 0.0) continue;
        w.t[s] = fmax(w.t[s] + w.dt[s], 0.0);
        w.lam[s] = fmax(w.lam[s] + w.dlam[s], 0.0);
    }
    info[5] = finish(&d, &q, &w, x, u, pi, lam);
    return 0;
}
