/*
 * Plain C baseline for the pendulum empowerment landscape (bench/bench_c_baseline.py).
 *
 * Computes, for every state x0 = (theta, theta_dot) of a grid, exactly what
 * `emp.empowerment(emp.discretize(emp.systems.pendulum(), dt, method), x0, T_e=T,
 * power=P, obs_noise=sigma2, process_noise=0)` computes (method "gramian", the whole state
 * observed), in double precision, one state per loop iteration, an OpenMP parallel-for over
 * the states. libm's sin and cos; no algorithmic shortcut that the library does not take.
 *
 * Model (theta from upright, SI units):
 *     f(theta, w, a) = ( w,  (g/l) sin(theta) + a / (m l^2) )          [rad/s, rad/s^2]
 * with the action a held over a step of h = dt seconds. Per step k = 0..T-1, along the
 * action-free trajectory xbar_k:
 *     xbar_{k+1} = step(xbar_k, 0),
 *     A_k = d step / d x  (2x2),   Bt_k = (d step / d a) / sqrt(dt)  (2x1),
 *     G  <- A_k G A_k^T + Bt_k Bt_k^T,      G = 0 at k = 0,
 * so that after T steps G = sum_r Phi(T, r+1) Bt_r Bt_r^T Phi(T, r+1)^T, the final-state
 * controllability Gramian of power-normalized actions (units rad^2 / (N^2 m^2 s) etc.).
 *
 * Step Jacobians, derived by hand (forward-mode chain rule through the step). The Jacobian
 * of f with respect to (theta, w, a) is
 *     Jf(y) = [[0,                 1, 0        ],
 *              [(g/l) cos(y_theta), 0, 1/(m l^2)]].
 *   Euler:  step = x + h f(x, a)  =>  [A | B] = [I | 0] + h Jf(x).
 *   RK4:    y1 = x, k1 = f(y1); y2 = x + (h/2) k1, k2 = f(y2); y3 = x + (h/2) k2,
 *           k3 = f(y3); y4 = x + h k3, k4 = f(y4); step = x + (h/6)(k1 + 2k2 + 2k3 + k4).
 *           With D_i = d y_i / d(x, a) (2x3, D_1 = [I | 0]) and
 *           dk_i = Jf(y_i) [D_i ; e_a^T] (the action enters every stage with da = 1):
 *           D_2 = D_1 + (h/2) dk_1, D_3 = D_1 + (h/2) dk_2, D_4 = D_1 + h dk_3,
 *           [A | B] = D_1 + (h/6)(dk_1 + 2 dk_2 + 2 dk_3 + dk_4).
 *   One sin and one cos of the same angle per stage (Euler: 1 stage, RK4: 4 stages); gcc
 *   merges each pair into one call of libm's sincos at -O1 and above (no -ffast-math, so libm
 *   is called once per stage and the state loop stays scalar, as a plain C loop does).
 *
 * Capacity: with observation noise R = sigma2 I the gains are the eigenvalues of G / sigma2,
 * in closed form for 2x2 (the library's `generalized_eigvals`): b = tr, d = det,
 *     big = (b + sqrt(b^2 - 4 d)) / 2,   small = d / big,
 * then exact water-filling with budget P (the library's `water_filling`, in its
 * cancellation-free form): C = 1/2 sum_active log1p(g_i p_i) nats.
 *
 * Usage:
 *     pendulum_landscape METHOD N_THETA THETA_MIN THETA_MAX N_OMEGA OMEGA_MIN OMEGA_MAX
 *                        T DT M L G POWER SIGMA2 REPEATS OUT_FILE
 *   METHOD: euler | rk4. The grid is numpy.linspace(MIN, MAX, N) on each axis, theta along
 *   the slow axis (state_grid's indexing="ij"). REPEATS full landscapes are computed; each
 *   one's wall time (omp_get_wtime) is printed as "run <i> <seconds>", then the values of
 *   the last run are written to OUT_FILE as N_THETA*N_OMEGA native doubles.
 *   Threads: OMP_NUM_THREADS.
 */
#include <math.h>
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    double cg;   /* g / l            [1/s^2]        */
    double b;    /* 1 / (m l^2)      [1/(kg m^2)]   */
    double h;    /* step dt          [s]            */
    double rs;   /* 1 / sqrt(dt)     [1/sqrt(s)]    */
    int T;       /* steps                           */
    int rk4;     /* 1: RK4, 0: Euler                */
} Model;

/* Symmetric 2x2 Gramian, upper triangle. */
typedef struct { double g00, g01, g11; } Gram;

/* G <- A G A^T + B B^T for A = [[a00, a01], [a10, a11]], B = (b0, b1)^T. */
static inline Gram gram_update(Gram G, double a00, double a01, double a10, double a11,
                               double b0, double b1) {
    double t00 = a00 * G.g00 + a01 * G.g01, t01 = a00 * G.g01 + a01 * G.g11;
    double t10 = a10 * G.g00 + a11 * G.g01, t11 = a10 * G.g01 + a11 * G.g11;
    Gram out;
    out.g00 = t00 * a00 + t01 * a01 + b0 * b0;
    out.g01 = t00 * a10 + t01 * a11 + b0 * b1;
    out.g11 = t10 * a10 + t11 * a11 + b1 * b1;
    return out;
}

/* One Euler step from (th, w) with a = 0: the new state and [A | B] (B not yet / sqrt(dt)). */
static inline void euler_step(const Model *M, double *th, double *w, double J[2][3]) {
    const double x = *th, v = *w, h = M->h;
    const double s = sin(x), c = cos(x);
    J[0][0] = 1.0;              J[0][1] = h;   J[0][2] = 0.0;
    J[1][0] = h * (M->cg * c);  J[1][1] = 1.0; J[1][2] = h * M->b;
    *th = x + h * v;
    *w = v + h * (M->cg * s);
}

/* Stage derivative of RK4: k = f(y) and dk = Jf(y) [D; e_a] for the 3 tangent columns. */
static inline void rk4_stage(const Model *M, double yth, double yw, const double D[2][3],
                             double k[2], double dk[2][3]) {
    double s = sin(yth), c = cos(yth);
    double cc = M->cg * c;
    k[0] = yw;
    k[1] = M->cg * s;
    for (int j = 0; j < 3; j++) {
        dk[0][j] = D[1][j];
        dk[1][j] = cc * D[0][j];
    }
    dk[1][2] += M->b;
}

static inline void rk4_step(const Model *M, double *th, double *w, double J[2][3]) {
    const double h = M->h, hh = 0.5 * M->h, h6 = M->h / 6.0;
    const double D1[2][3] = {{1.0, 0.0, 0.0}, {0.0, 1.0, 0.0}};
    double k1[2], k2[2], k3[2], k4[2];
    double dk1[2][3], dk2[2][3], dk3[2][3], dk4[2][3], D[2][3];
    rk4_stage(M, *th, *w, D1, k1, dk1);
    for (int i = 0; i < 2; i++) for (int j = 0; j < 3; j++) D[i][j] = D1[i][j] + hh * dk1[i][j];
    rk4_stage(M, *th + hh * k1[0], *w + hh * k1[1], D, k2, dk2);
    for (int i = 0; i < 2; i++) for (int j = 0; j < 3; j++) D[i][j] = D1[i][j] + hh * dk2[i][j];
    rk4_stage(M, *th + hh * k2[0], *w + hh * k2[1], D, k3, dk3);
    for (int i = 0; i < 2; i++) for (int j = 0; j < 3; j++) D[i][j] = D1[i][j] + h * dk3[i][j];
    rk4_stage(M, *th + h * k3[0], *w + h * k3[1], D, k4, dk4);
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 3; j++)
            J[i][j] = D1[i][j] + h6 * (dk1[i][j] + 2.0 * dk2[i][j] + 2.0 * dk3[i][j] + dk4[i][j]);
    double nth = *th + h6 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]);
    double nw = *w + h6 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]);
    *th = nth;
    *w = nw;
}

/* Final-state Gramian after T steps from (th, w); one loop per scheme (no branch inside). */
static Gram gramian_euler(const Model *M, double th, double w) {
    Gram G = {0.0, 0.0, 0.0};
    double J[2][3];
    for (int k = 0; k < M->T; k++) {
        euler_step(M, &th, &w, J);
        G = gram_update(G, J[0][0], J[0][1], J[1][0], J[1][1], J[0][2] * M->rs, J[1][2] * M->rs);
    }
    return G;
}

static Gram gramian_rk4(const Model *M, double th, double w) {
    Gram G = {0.0, 0.0, 0.0};
    double J[2][3];
    for (int k = 0; k < M->T; k++) {
        rk4_step(M, &th, &w, J);
        G = gram_update(G, J[0][0], J[0][1], J[1][0], J[1][1], J[0][2] * M->rs, J[1][2] * M->rs);
    }
    return G;
}

static Gram gramian(const Model *M, double th, double w) {
    return M->rk4 ? gramian_rk4(M, th, w) : gramian_euler(M, th, w);
}

/* Capacity [nats] of the channel with gains = eigenvalues of G / sigma2, budget P. */
static double capacity(Gram G, double sigma2, double P) {
    /* Eigenvalues of N^{-1} S with N = sigma2 I (generalized_eigvals, 2x2 branch). */
    double n11 = sigma2, n22 = sigma2, n12 = 0.0;
    double s11 = G.g00, s12 = G.g01, s22 = G.g11;
    double det_n = n11 * n22 - n12 * n12;
    double det_s = fmax(s11 * s22 - s12 * s12, 0.0);
    double bb = s11 * n22 + s22 * n11 - 2.0 * s12 * n12;
    double disc = bb * bb - 4.0 * det_n * det_s;
    double r = disc > 0 ? sqrt(disc) : 0.0;
    double big = (bb + r) / (2.0 * det_n);
    double small = big > 0 ? det_s / (det_n * big) : 0.0;
    if (!isfinite(big) || !isfinite(small)) return NAN;
    /* Water-filling over (g1 >= g2), measured from g1 (water_filling). */
    double g1 = big >= small ? big : small, g2 = big >= small ? small : big;
    if (!(g1 > 0)) return 0.0;
    double e2 = g2 > 0 ? ((g1 - g2) / g1) / g2 : 0.0;
    int two = g2 > 0 && (P + e2 - 2.0 * e2 >= 0);
    if (!two) return 0.5 * log1p(g1 * P);
    double p1 = (P + e2) / 2.0, p2 = (P + e2 - 2.0 * e2) / 2.0;
    if (p2 < 0) p2 = 0.0;
    return 0.5 * (log1p(g1 * p1) + log1p(g2 * p2));
}

/* numpy.linspace(lo, hi, n)[i]. */
static double linspace(double lo, double hi, int n, int i) {
    if (n == 1) return lo;
    if (i == n - 1) return hi;
    return i * ((hi - lo) / (n - 1)) + lo;
}

int main(int argc, char **argv) {
    if (argc != 17) {
        fprintf(stderr, "usage: %s euler|rk4 N_THETA THETA_MIN THETA_MAX N_OMEGA OMEGA_MIN OMEGA_MAX "
                        "T DT M L G POWER SIGMA2 REPEATS OUT_FILE\n", argv[0]);
        return 2;
    }
    Model M;
    if (strcmp(argv[1], "rk4") == 0) M.rk4 = 1;
    else if (strcmp(argv[1], "euler") == 0) M.rk4 = 0;
    else { fprintf(stderr, "method must be euler or rk4\n"); return 2; }
    int nth = atoi(argv[2]), nom = atoi(argv[5]);
    double th0 = atof(argv[3]), th1 = atof(argv[4]), om0 = atof(argv[6]), om1 = atof(argv[7]);
    M.T = atoi(argv[8]);
    double dt = atof(argv[9]), m = atof(argv[10]), l = atof(argv[11]), g = atof(argv[12]);
    double P = atof(argv[13]), sigma2 = atof(argv[14]);
    int repeats = atoi(argv[15]);
    const char *out_path = argv[16];
    if (nth < 1 || nom < 1 || M.T < 1 || !(dt > 0) || repeats < 1 || !(sigma2 > 0)) {
        fprintf(stderr, "bad arguments\n");
        return 2;
    }
    M.h = dt;
    M.cg = g / l;
    M.b = 1.0 / (m * (l * l));
    M.rs = 1.0 / sqrt(dt);

    long n = (long)nth * nom;
    double *out = malloc(sizeof(double) * n);
    if (!out) return 1;
    printf("threads %d\n", omp_get_max_threads());
    for (int rep = 0; rep < repeats; rep++) {
        double t0 = omp_get_wtime();
#pragma omp parallel for schedule(dynamic, 16)
        for (long i = 0; i < n; i++) {
            double th = linspace(th0, th1, nth, (int)(i / nom));
            double w = linspace(om0, om1, nom, (int)(i % nom));
            out[i] = capacity(gramian(&M, th, w), sigma2, P);
        }
        printf("run %d %.6f\n", rep, omp_get_wtime() - t0);
        fflush(stdout);
    }
    FILE *f = fopen(out_path, "wb");
    if (!f || fwrite(out, sizeof(double), n, f) != (size_t)n) {
        fprintf(stderr, "cannot write %s\n", out_path);
        return 1;
    }
    fclose(f);
    free(out);
    return 0;
}
