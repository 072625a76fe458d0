/*
 * Compiled stepping loop of the co-simulation master (see orchestrator/native_loop.py).
 *
 * It runs macro steps of the Jacobi, Gauss-Seidel and iterative algorithms exactly as their
 * Python implementations in orchestrator/algorithms/ do, calling the FMUs' fmi2SetReal /
 * fmi2DoStep / fmi2GetReal / fmi2Get|Set|FreeFMUstate functions through the pointers fmpy
 * loaded, and records the chosen signals.  Everything it cannot do returns to Python:
 *
 *   - an iterative group step whose first sweep does not converge (the Python accelerators
 *     take over from the state the kernel leaves: checkpoints saved, x and H(x) in buffers;
 *     their further sweeps come back here, cosim_sweep);
 *   - a status above fmi2Warning (Python raises the error naming component and function);
 *   - a non-finite value in the signal vector (Python names the variable);
 *   - Ctrl-C (the master's SIGINT handler sets *interrupt; checked after every step).
 *
 * The arithmetic is the Python code's, operation by operation, in IEEE double (compile with
 * -ffp-contract=off so no fused multiply-add changes a rounding): results are bit-identical.
 * The caller holds the GIL (ctypes.PyDLL); Python FMUs take it recursively.
 *
 * Only plain C99 and <time.h>; no Python headers.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <time.h>

typedef int (*set_real_fn)(void *, const uint32_t *, size_t, const double *);
typedef int (*get_real_fn)(void *, const uint32_t *, size_t, double *);
typedef int (*do_step_fn)(void *, double, double, int);
typedef int (*get_state_fn)(void *, void **);
typedef int (*set_state_fn)(void *, void *);
typedef int (*free_state_fn)(void *, void **);

/* one FMU instance: its one Real input port and one Real output port (read in place) */
typedef struct {
    void *c;
    set_real_fn set_real;
    get_real_fn get_real;
    do_step_fn do_step;
    get_state_fn get_state;
    set_state_fn set_state;
    free_state_fn free_state;
    void **checkpoint;      /* the instance's one checkpoint handle (shared with Python) */
    double step_size;
    int64_t n_in;
    const uint32_t *in_vr;
    const int64_t *in_slot; /* source slot in y per input */
    double *in_buf;         /* the values set last (shared with Python's port buffer) */
    const int64_t *in_blend;/* iterative group members: index into w0ys, or -1 (not blended) */
    int64_t n_out;
    const uint32_t *out_vr;
    double *out_ptr;        /* into y */
    double time;            /* end of the last step, for error messages */
} Inst;

enum { ALG_JACOBI = 0, ALG_GAUSS_SEIDEL = 1, ALG_ITERATIVE = 2 };
enum { PRED_CONSTANT = 0, PRED_LINEAR = 1, PRED_QUADRATIC = 2 };
enum { DONE = 0, NEED_GROUP = 1, FMI_ERROR = 2, NON_FINITE = 3, INTERRUPTED = 4 };
enum { F_SET_REAL = 0, F_DO_STEP = 1, F_GET_REAL = 2, F_GET_STATE = 3, F_SET_STATE = 4, F_FREE_STATE = 5 };

typedef struct {
    int64_t algorithm;
    int64_t n_inst;
    Inst *inst;
    /* schedule: units due at phase p are due_units[due_start[p] .. due_start[p+1]) (instance
       index, or -1 for the iterative group) */
    int64_t period;
    const int64_t *due_start;
    const int64_t *due_units;
    double *y;
    int64_t ny;
    double t_init, h;
    int64_t n_settle;
    /* iterative group */
    int64_t n_members;
    const int64_t *members;
    const int64_t *member_refresh;
    int64_t n_if;
    const int64_t *cidx;
    double *nominal, *x_prev, *x_prev2;
    int64_t *n_prev;        /* how many of x_prev, x_prev2 are set (0, 1, 2) */
    int64_t predictor;
    double atol, rtol, blend, w0;
    int64_t n_blend;
    const int64_t *blend_slots;
    double *w0ys;
    double *x_n, *scale, *x, *hx;   /* the group step handed to Python (NEED_GROUP) */
    /* statistics */
    int32_t *iterations;
    int64_t n_iterations, stats_offset;
    /* recorder */
    double *rec_time, *rec_data;
    int64_t rec_capacity, rec_ncols;
    int64_t *rec_rows;
    int64_t rec_every;
    double rec_t0, rec_h;
    int64_t n_rec_y;
    const int64_t *rec_cols_y, *rec_idx_y;
    int64_t n_refresh;
    const int64_t *refresh_inst;
    int64_t n_extra;             /* groups of extra fmi2GetReal reads (non-connected outputs) */
    const int64_t *extra_inst;
    const int64_t *extra_start;  /* per group: its vrs/columns at [extra_start[g], extra_start[g+1]) */
    const uint32_t *extra_vr;
    const int64_t *extra_cols;
    double *extra_buf;
    double *clock;               /* the current macro-step time, read by the log sink */
    const int32_t *interrupt;    /* set by the master's SIGINT handler: stop after this step */
    /* timing (optional): wall time inside FMI calls */
    int64_t timing;
    double fmi_seconds;
    int64_t fmi_calls;
    /* where and why the kernel stopped */
    int64_t stop_n, stop_pos, err_inst, err_func, err_status;
    double err_time;
} Plan;

static double now_s(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* The FMI call ``expr`` (an int status), timed when the plan asks for it. */
#define FMI(p, status, expr)                                        \
    do {                                                            \
        if ((p)->timing) {                                          \
            double t0_ = now_s();                                   \
            (status) = (expr);                                      \
            (p)->fmi_seconds += now_s() - t0_;                      \
            (p)->fmi_calls += 1;                                    \
        } else {                                                    \
            (status) = (expr);                                      \
        }                                                           \
    } while (0)

static int fail(Plan *p, int64_t i, int64_t func, int status, double t) {
    p->err_inst = i;
    p->err_func = func;
    p->err_status = status;
    p->err_time = t;
    return FMI_ERROR;
}

/* FmuInstance.set_inputs / get_outputs / do_step for one instance */
static int set_inputs(Plan *p, int64_t i) {
    Inst *m = &p->inst[i];
    int status;
    if (m->n_in == 0) return DONE;
    for (int64_t j = 0; j < m->n_in; ++j) m->in_buf[j] = p->y[m->in_slot[j]];
    FMI(p, status, m->set_real(m->c, m->in_vr, (size_t)m->n_in, m->in_buf));
    return status > 1 ? fail(p, i, F_SET_REAL, status, m->time) : DONE;
}

static int get_outputs(Plan *p, int64_t i) {
    Inst *m = &p->inst[i];
    int status;
    if (m->n_out == 0) return DONE;
    FMI(p, status, m->get_real(m->c, m->out_vr, (size_t)m->n_out, m->out_ptr));
    return status > 1 ? fail(p, i, F_GET_REAL, status, m->time) : DONE;
}

static int do_step(Plan *p, int64_t i, double t, int no_set_prior) {
    Inst *m = &p->inst[i];
    int status;
    m->time = t;
    FMI(p, status, m->do_step(m->c, t, m->step_size, no_set_prior));
    if (status > 1) return fail(p, i, F_DO_STEP, status, t);
    m->time = t + m->step_size;
    return DONE;
}

#define TRY(expr)                  \
    do {                           \
        int rc_ = (expr);          \
        if (rc_ != DONE) return rc_; \
    } while (0)

/* orchestrator/algorithms/fused.py FusedMember.step */
static int member_step(Plan *p, int64_t i, int refresh, double t) {
    Inst *m = &p->inst[i];
    const double *y = p->y;
    int status;
    for (int64_t j = 0; j < m->n_in; ++j) {
        int64_t b = m->in_blend[j];
        m->in_buf[j] = b < 0 ? y[m->in_slot[j]] : p->blend * y[m->in_slot[j]] + p->w0ys[b];
    }
    if (m->n_in) {
        FMI(p, status, m->set_real(m->c, m->in_vr, (size_t)m->n_in, m->in_buf));
        if (status > 1) return fail(p, i, F_SET_REAL, status, m->time);
    }
    TRY(do_step(p, i, t, 0));
    if (refresh && m->n_in) {
        for (int64_t j = 0; j < m->n_in; ++j) m->in_buf[j] = y[m->in_slot[j]];
        FMI(p, status, m->set_real(m->c, m->in_vr, (size_t)m->n_in, m->in_buf));
        if (status > 1) return fail(p, i, F_SET_REAL, status, m->time);
    }
    return get_outputs(p, i);
}

/* _max_finite of orchestrator/algorithms/iterative.py */
static double max_finite(const double *v, int64_t n) {
    double total = 0.0, best;
    int all_finite = 1;
    if (n == 0) return 0.0;
    for (int64_t k = 0; k < n; ++k) total += v[k];
    if (!isfinite(total)) {
        for (int64_t k = 0; k < n; ++k)
            if (!isfinite(v[k])) all_finite = 0;
        if (!all_finite) return INFINITY;
    }
    best = v[0];
    for (int64_t k = 1; k < n; ++k)
        if (v[k] > best) best = v[k];
    return best;
}

static int free_checkpoints(Plan *p) {
    int status;
    for (int64_t k = 0; k < p->n_members; ++k) {
        Inst *m = &p->inst[p->members[k]];
        if (*m->checkpoint) {
            FMI(p, status, m->free_state(m->c, m->checkpoint));
            *m->checkpoint = NULL;  /* pythonfmu leaves the freed handle in place */
            if (status > 1) return fail(p, p->members[k], F_FREE_STATE, status, m->time);
        }
    }
    return DONE;
}

/* Iterative._step_group up to its first residual; returns DONE with *k = 1 when that sweep
   converged (or its residual is not finite: the master's check names the variable), else
   NEED_GROUP with the checkpoints saved and x_n, scale, x, hx filled in. */
static int group_first_pass(Plan *p, int64_t n, int64_t pos, double t) {
    double *y = p->y;
    int64_t ni = p->n_if;
    int status;
    double *scaled = p->hx + ni;   /* scratch after hx (allocated 2 * n_if) */
    for (int64_t k = 0; k < ni; ++k) {
        double a = p->nominal[k], b = fabs(y[p->cidx[k]]);
        p->x_n[k] = y[p->cidx[k]];
        p->nominal[k] = a >= b ? a : b;
        p->scale[k] = p->atol + p->rtol * p->nominal[k];
    }
    for (int64_t k = 0; k < ni; ++k) {
        if (p->predictor == PRED_QUADRATIC && p->n_prev[0] >= 2)
            p->x[k] = 3.0 * (p->x_n[k] - p->x_prev[k]) + p->x_prev2[k];
        else if (p->predictor != PRED_CONSTANT && p->n_prev[0] >= 1)
            p->x[k] = 2.0 * p->x_n[k] - p->x_prev[k];
        else
            p->x[k] = p->x_n[k];
    }
    for (int64_t k = 0; k < p->n_members; ++k) {
        Inst *m = &p->inst[p->members[k]];
        FMI(p, status, m->get_state(m->c, m->checkpoint));
        if (status > 1) return fail(p, p->members[k], F_GET_STATE, status, m->time);
    }
    for (int64_t k = 0; k < ni; ++k) y[p->cidx[k]] = p->x[k];
    for (int64_t k = 0; k < p->n_members; ++k)
        TRY(member_step(p, p->members[k], (int)p->member_refresh[k], t));
    for (int64_t k = 0; k < ni; ++k) {
        p->hx[k] = y[p->cidx[k]];
        scaled[k] = fabs(p->hx[k] - p->x[k]) / p->scale[k];
    }
    double res = max_finite(scaled, ni);
    if (isfinite(res) && res > 1.0) {
        p->stop_n = n;
        p->stop_pos = pos;
        return NEED_GROUP;
    }
    TRY(free_checkpoints(p));
    for (int64_t k = 0; k < ni; ++k) {
        p->x_prev2[k] = p->x_prev[k];
        p->x_prev[k] = p->x_n[k];
    }
    if (p->n_prev[0] < 2) p->n_prev[0] += 1;
    return DONE;
}

static int record(Plan *p, int64_t m_step) {
    int64_t i = *p->rec_rows;
    int status;
    if (i >= p->rec_capacity) return DONE;
    p->rec_time[i] = p->rec_t0 + (double)m_step * p->rec_h;
    double *row = p->rec_data + i * p->rec_ncols;
    for (int64_t k = 0; k < p->n_rec_y; ++k) row[p->rec_cols_y[k]] = p->y[p->rec_idx_y[k]];
    for (int64_t r = 0; r < p->n_refresh; ++r) {   /* FmuInstance.set_inputs_if_changed */
        int64_t idx = p->refresh_inst[r];
        Inst *m = &p->inst[idx];
        int changed = 0;
        for (int64_t j = 0; j < m->n_in; ++j)
            if (!(p->y[m->in_slot[j]] == m->in_buf[j])) changed = 1;
        if (changed) TRY(set_inputs(p, idx));
    }
    for (int64_t g = 0; g < p->n_extra; ++g) {
        int64_t idx = p->extra_inst[g], a = p->extra_start[g], b = p->extra_start[g + 1];
        Inst *m = &p->inst[idx];
        FMI(p, status, m->get_real(m->c, p->extra_vr + a, (size_t)(b - a), p->extra_buf));
        if (status > 1) return fail(p, idx, F_GET_REAL, status, m->time);
        for (int64_t k = a; k < b; ++k) row[p->extra_cols[k]] = p->extra_buf[k - a];
    }
    *p->rec_rows = i + 1;
    return DONE;
}

/* What the master loop (orchestrator/master.py) does after the algorithm's step n. */
static int64_t after_step(Plan *p, int64_t n) {
    for (int64_t k = 0; k < p->ny; ++k)
        if (!isfinite(p->y[k])) {
            p->stop_n = n;
            return NON_FINITE;
        }
    int64_t m = n + 1 - p->n_settle;
    if (m == 0 || (m > 0 && m % p->rec_every == 0)) {
        int rc = record(p, m);
        if (rc != DONE) {
            p->stop_n = n;
            p->stop_pos = -1;  /* step n itself completed: the recorder's read failed */
            return rc;
        }
    }
    if (*p->interrupt) {
        p->stop_n = n;
        return INTERRUPTED;
    }
    return DONE;
}

static void record_iterations(Plan *p, int64_t n, int32_t k) {
    int64_t j = n - p->stats_offset;
    if (j >= 0 && j < p->n_iterations) p->iterations[j] = k;
}

/* The due units of step n from position ``from`` on (iterative: Gauss-Seidel around the
   group; the group itself at its position). */
static int step_units(Plan *p, int64_t n, double t, int64_t from) {
    int64_t phase = n % p->period;
    int64_t a = p->due_start[phase], b = p->due_start[phase + 1];
    for (int64_t u = a + from; u < b; ++u) {
        int64_t i = p->due_units[u];
        if (i < 0) {
            TRY(group_first_pass(p, n, u - a, t));
            continue;
        }
        TRY(set_inputs(p, i));
        TRY(do_step(p, i, t, 1));
        TRY(get_outputs(p, i));
    }
    return DONE;
}

/* Run macro steps n0 .. n1-1 (each followed by after_step); returns DONE, or why it
   stopped at p->stop_n (NEED_GROUP: Python finishes the group step, then calls
   cosim_finish_step). */
int64_t cosim_run(Plan *p, int64_t n0, int64_t n1) {
    for (int64_t n = n0; n < n1; ++n) {
        double t = p->t_init + (double)n * p->h;
        int64_t phase = n % p->period;
        int64_t a = p->due_start[phase], b = p->due_start[phase + 1];
        int rc;
        p->clock[0] = t;
        p->stop_n = n;
        if (p->algorithm == ALG_JACOBI) {
            for (int64_t u = a; u < b; ++u)
                if ((rc = set_inputs(p, p->due_units[u])) != DONE) return rc;
            for (int64_t u = a; u < b; ++u)
                if ((rc = do_step(p, p->due_units[u], t, 1)) != DONE) return rc;
            for (int64_t u = a; u < b; ++u)
                if ((rc = get_outputs(p, p->due_units[u])) != DONE) return rc;
        } else {
            if (p->algorithm == ALG_ITERATIVE) {
                int group_due = 0;
                for (int64_t u = a; u < b; ++u)
                    if (p->due_units[u] < 0) group_due = 1;
                if (group_due)  /* (1 - blend) * start-of-step value, before any unit steps */
                    for (int64_t k = 0; k < p->n_blend; ++k) p->w0ys[k] = p->w0 * p->y[p->blend_slots[k]];
            }
            if ((rc = step_units(p, n, t, 0)) != DONE) return rc;
            if (p->algorithm == ALG_ITERATIVE) record_iterations(p, n, 1);
        }
        if ((rc = (int)after_step(p, n)) != DONE) return rc;
    }
    p->stop_n = n1;
    return DONE;
}

/* The rest of step n after Python finished its group (the units from position ``from`` on,
   then after_step). */
int64_t cosim_finish_step(Plan *p, int64_t n, int64_t from) {
    double t = p->t_init + (double)n * p->h;
    int rc;
    p->stop_n = n;
    if ((rc = step_units(p, n, t, from)) != DONE) return rc;
    return after_step(p, n);
}

/* Iterative._sweep: one Gauss-Seidel pass over the group members with the interface guess in
   p->x, from the saved checkpoints if ``restore`` (the Python accelerator's iterations k > 1). */
int64_t cosim_sweep(Plan *p, double t, int64_t restore) {
    int status;
    if (restore)
        for (int64_t k = 0; k < p->n_members; ++k) {
            Inst *m = &p->inst[p->members[k]];
            FMI(p, status, m->set_state(m->c, *m->checkpoint));
            if (status > 1) return fail(p, p->members[k], F_SET_STATE, status, m->time);
        }
    for (int64_t k = 0; k < p->n_if; ++k) p->y[p->cidx[k]] = p->x[k];
    for (int64_t k = 0; k < p->n_members; ++k)
        TRY(member_step(p, p->members[k], (int)p->member_refresh[k], t));
    return DONE;
}

/* The structures' layout (field names and offsets in declaration order), checked field by field
   against the ctypes mirror in orchestrator/native_loop.py when the kernel is loaded. */
typedef struct {
    const char *name;
    int64_t offset;
} Field;
#define FIELD(S, f) {#f, (int64_t)offsetof(S, f)}
static const Field inst_fields[] = {
    FIELD(Inst, c), FIELD(Inst, set_real), FIELD(Inst, get_real), FIELD(Inst, do_step),
    FIELD(Inst, get_state), FIELD(Inst, set_state), FIELD(Inst, free_state),
    FIELD(Inst, checkpoint), FIELD(Inst, step_size), FIELD(Inst, n_in), FIELD(Inst, in_vr),
    FIELD(Inst, in_slot), FIELD(Inst, in_buf), FIELD(Inst, in_blend), FIELD(Inst, n_out),
    FIELD(Inst, out_vr), FIELD(Inst, out_ptr), FIELD(Inst, time)
};
static const Field plan_fields[] = {
    FIELD(Plan, algorithm), FIELD(Plan, n_inst), FIELD(Plan, inst), FIELD(Plan, period),
    FIELD(Plan, due_start), FIELD(Plan, due_units), FIELD(Plan, y), FIELD(Plan, ny),
    FIELD(Plan, t_init), FIELD(Plan, h), FIELD(Plan, n_settle), FIELD(Plan, n_members),
    FIELD(Plan, members), FIELD(Plan, member_refresh), FIELD(Plan, n_if), FIELD(Plan, cidx),
    FIELD(Plan, nominal), FIELD(Plan, x_prev), FIELD(Plan, x_prev2), FIELD(Plan, n_prev),
    FIELD(Plan, predictor), FIELD(Plan, atol), FIELD(Plan, rtol), FIELD(Plan, blend),
    FIELD(Plan, w0), FIELD(Plan, n_blend), FIELD(Plan, blend_slots), FIELD(Plan, w0ys),
    FIELD(Plan, x_n), FIELD(Plan, scale), FIELD(Plan, x), FIELD(Plan, hx), FIELD(Plan, iterations),
    FIELD(Plan, n_iterations), FIELD(Plan, stats_offset), FIELD(Plan, rec_time),
    FIELD(Plan, rec_data), FIELD(Plan, rec_capacity), FIELD(Plan, rec_ncols),
    FIELD(Plan, rec_rows), FIELD(Plan, rec_every), FIELD(Plan, rec_t0), FIELD(Plan, rec_h),
    FIELD(Plan, n_rec_y), FIELD(Plan, rec_cols_y), FIELD(Plan, rec_idx_y), FIELD(Plan, n_refresh),
    FIELD(Plan, refresh_inst), FIELD(Plan, n_extra), FIELD(Plan, extra_inst),
    FIELD(Plan, extra_start), FIELD(Plan, extra_vr), FIELD(Plan, extra_cols),
    FIELD(Plan, extra_buf), FIELD(Plan, clock), FIELD(Plan, interrupt), FIELD(Plan, timing),
    FIELD(Plan, fmi_seconds), FIELD(Plan, fmi_calls), FIELD(Plan, stop_n), FIELD(Plan, stop_pos),
    FIELD(Plan, err_inst), FIELD(Plan, err_func), FIELD(Plan, err_status), FIELD(Plan, err_time)
};

int64_t cosim_layout(int64_t which, const Field **fields, int64_t *size) {
    if (which == 0) {
        *fields = plan_fields;
        *size = (int64_t)sizeof(Plan);
        return (int64_t)(sizeof plan_fields / sizeof plan_fields[0]);
    }
    *fields = inst_fields;
    *size = (int64_t)sizeof(Inst);
    return (int64_t)(sizeof inst_fields / sizeof inst_fields[0]);
}
