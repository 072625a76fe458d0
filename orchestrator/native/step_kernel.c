/*
 * Compiled stepping loop of the co-simulation master (see orchestrator/native_loop.py).
 *
 * It executes a *plan* built in Python from the algorithms' public description of a macro step
 * (orchestrator/algorithms/plan.py): which instances step at which phase, in which order,
 * which value references are set/read and where their values live in the signal vector y, and
 * (iterative scheme) which group iterates.  The Python algorithms in orchestrator/algorithms/
 * are the reference; the kernel repeats their operations in the same order and IEEE double
 * arithmetic (compile with -ffp-contract=off), so results are bit-identical (tests).
 *
 * Ports are typed (Real, Integer/Enumeration, Boolean); the FMUs' own fmi2Set<type>, fmi2Get<type>,
 * fmi2DoStep/fmi2Get|Set|FreeFMUstate are called through pointers resolved from the loaded
 * library.  After each macro step the kernel runs the observers: declarative record programs
 * (copy slots of y, refresh inputs, batched fmi2Get* into a row) and Python callbacks; before
 * each step it runs the pre-step callbacks.  Everything else returns to Python:
 *
 *   - an iterative group step whose first sweep does not converge (the Python accelerators
 *     take over from the state the kernel leaves; their further sweeps come back, cosim_sweep);
 *   - a status above fmi2Warning (Python raises the error naming component and function);
 *   - a non-finite value in y (Python names the variable); a callback's exception;
 *   - Ctrl-C (the master's SIGINT handler sets *interrupt; checked after every step).
 *
 * The caller holds the GIL (ctypes.PyDLL); Python FMUs and callbacks take it recursively.
 * Only plain C99 and <time.h>; no Python headers.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <time.h>

typedef int (*set_fn)(void *, const uint32_t *, size_t, const void *);
typedef int (*get_fn)(void *, const uint32_t *, size_t, void *);
typedef int (*do_step_fn)(void *, double, double, int);
typedef int (*get_state_fn)(void *, void **);
typedef int (*set_state_fn)(void *, void *);
typedef int (*free_state_fn)(void *, void **);
typedef int (*hook_fn)(int64_t, double);

enum { KIND_REAL = 0, KIND_INTEGER = 1, KIND_BOOLEAN = 2 };
enum { PRED_CONSTANT = 0, PRED_LINEAR = 1, PRED_QUADRATIC = 2 };
enum { DONE = 0, NEED_GROUP = 1, FMI_ERROR = 2, NON_FINITE = 3, INTERRUPTED = 4, HOOK_ERROR = 5 };
/* function ids of error reports: F_SET + kind, F_GET + kind, ... (native_loop.FUNCTIONS) */
enum { F_SET = 0, F_GET = 3, F_DO_STEP = 6, F_GET_STATE = 7, F_SET_STATE = 8, F_FREE_STATE = 9 };

/* one port: value references of one FMI type and their slots in y */
typedef struct {
    int64_t kind;
    int64_t n;
    const uint32_t *vr;
    const int64_t *slot;
    void *buf;              /* double (Real) or int32 values set/read last (shared with Python) */
    double *direct;         /* Real outputs with contiguous slots: read straight into y, else NULL */
    const int64_t *blend;   /* group-member inputs: index into w0ys per value, or -1 */
    void *fn;               /* fmi2Set<kind> (inputs) or fmi2Get<kind> (outputs) */
} Port;

typedef struct {
    void *c;
    do_step_fn do_step;
    get_state_fn get_state;
    set_state_fn set_state;
    free_state_fn free_state;
    void **checkpoint;      /* the instance's one checkpoint handle (shared with Python) */
    double step_size;
    int64_t n_in;
    Port *in;
    int64_t n_out;
    Port *out;
    int64_t comparable;     /* every input Real: a refresh compares before setting */
    double time;            /* end of the last step, for error messages */
} Inst;

/* an observer's record program: after every ``every``-th recorded step, one row */
typedef struct {
    int64_t every;
    double *time, *data;
    int64_t capacity, ncols;
    int64_t *rows;
    double t0, h;
    int64_t n_copy;
    const int64_t *copy_col, *copy_slot;
    int64_t n_refresh;
    const int64_t *refresh_inst;
    int64_t n_read;
    const int64_t *read_inst;
    Port *read;             /* batched fmi2Get* (fn, vr, n, buf); slot = the row's columns */
} Record;

typedef struct {
    int64_t jacobi;         /* 1: set all due, step all, read all; 0: unit by unit */
    int64_t n_inst;
    Inst *inst;
    /* units due at phase p: due_units[due_start[p] .. due_start[p+1]) (instance, -1 = group) */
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
    /* observers */
    int64_t n_records;
    Record *records;
    int64_t n_after;
    hook_fn *after;         /* Python observers: (recorded step m, t) -> 0, or nonzero on error */
    const int64_t *after_every;
    int64_t n_before;
    hook_fn *before;        /* pre-step hooks: (macro step n, t) -> 0, or nonzero on error */
    double *clock;          /* the current macro-step time, read by the log sink */
    const int32_t *interrupt;
    /* timing (optional): wall time inside FMI calls */
    int64_t timing;
    double fmi_seconds;
    int64_t fmi_calls;
    double *inst_seconds;   /* per instance (timing only) */
    /* where and why the kernel stopped */
    int64_t stop_n, stop_pos, err_inst, err_func, err_status;
    double err_time;
} Plan;

static double now_s(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* The FMI call ``expr`` (an int status) of instance ``i``, timed when the plan asks for it. */
#define FMI(p, i, status, expr)                                     \
    do {                                                            \
        if ((p)->timing) {                                          \
            double t0_ = now_s();                                   \
            (status) = (expr);                                      \
            t0_ = now_s() - t0_;                                    \
            (p)->fmi_seconds += t0_;                                \
            (p)->inst_seconds[i] += t0_;                            \
            (p)->fmi_calls += 1;                                    \
        } else {                                                    \
            (status) = (expr);                                      \
        }                                                           \
    } while (0)

#define TRY(expr)                    \
    do {                             \
        int rc_ = (expr);            \
        if (rc_ != DONE) return rc_; \
    } while (0)

static int fail(Plan *p, int64_t i, int64_t func, int status, double t) {
    p->err_inst = i;
    p->err_func = func;
    p->err_status = status;
    p->err_time = t;
    return FMI_ERROR;
}

/* y -> the port's buffer: Real values plain or blended, Integer/Boolean truncated (numpy's cast) */
static void gather(const Plan *p, const Port *q, int blended) {
    const double *y = p->y;
    if (q->kind == KIND_REAL) {
        double *b = (double *)q->buf;
        if (blended && q->blend) {
            for (int64_t j = 0; j < q->n; ++j) {
                int64_t k = q->blend[j];
                b[j] = k < 0 ? y[q->slot[j]] : p->blend * y[q->slot[j]] + p->w0ys[k];
            }
        } else {
            for (int64_t j = 0; j < q->n; ++j) b[j] = y[q->slot[j]];
        }
    } else {
        int32_t *b = (int32_t *)q->buf;
        for (int64_t j = 0; j < q->n; ++j) b[j] = (int32_t)y[q->slot[j]];
    }
}

static int set_port(Plan *p, int64_t i, const Port *q) {
    int status;
    FMI(p, i, status, ((set_fn)q->fn)(p->inst[i].c, q->vr, (size_t)q->n, q->buf));
    return status > 1 ? fail(p, i, F_SET + q->kind, status, p->inst[i].time) : DONE;
}

/* FmuInstance.set_inputs (blended: the group members' inputs, fused.py) */
static int set_inputs(Plan *p, int64_t i, int blended) {
    Inst *m = &p->inst[i];
    for (int64_t k = 0; k < m->n_in; ++k) {
        gather(p, &m->in[k], blended);
        TRY(set_port(p, i, &m->in[k]));
    }
    return DONE;
}

/* FmuInstance.set_inputs_if_changed */
static int refresh_inputs(Plan *p, int64_t i) {
    Inst *m = &p->inst[i];
    if (m->comparable) {
        int changed = 0;
        for (int64_t k = 0; k < m->n_in && !changed; ++k) {
            const Port *q = &m->in[k];
            const double *b = (const double *)q->buf;
            for (int64_t j = 0; j < q->n; ++j)
                if (!(p->y[q->slot[j]] == b[j])) changed = 1;  /* a NaN counts as changed */
        }
        if (!changed) return DONE;
    }
    return set_inputs(p, i, 0);
}

/* FmuInstance.get_outputs */
static int get_outputs(Plan *p, int64_t i) {
    Inst *m = &p->inst[i];
    int status;
    for (int64_t k = 0; k < m->n_out; ++k) {
        const Port *q = &m->out[k];
        void *dst = q->direct ? (void *)q->direct : q->buf;
        FMI(p, i, status, ((get_fn)q->fn)(m->c, q->vr, (size_t)q->n, dst));
        if (!q->direct) {
            if (q->kind == KIND_REAL)
                for (int64_t j = 0; j < q->n; ++j) p->y[q->slot[j]] = ((double *)q->buf)[j];
            else
                for (int64_t j = 0; j < q->n; ++j) p->y[q->slot[j]] = (double)((int32_t *)q->buf)[j];
        }
        if (status > 1) return fail(p, i, F_GET + q->kind, status, m->time);
    }
    return DONE;
}

static int do_step(Plan *p, int64_t i, double t, int no_set_prior) {
    Inst *m = &p->inst[i];
    int status;
    m->time = t;
    FMI(p, i, status, m->do_step(m->c, t, m->step_size, no_set_prior));
    if (status > 1) return fail(p, i, F_DO_STEP, status, t);
    m->time = t + m->step_size;
    return DONE;
}

/* fused.py FusedMember.step / GenericMember.step */
static int member_step(Plan *p, int64_t i, int refresh, double t) {
    TRY(set_inputs(p, i, 1));
    TRY(do_step(p, i, t, 0));
    if (refresh) TRY(set_inputs(p, i, 0));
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
            FMI(p, p->members[k], status, m->free_state(m->c, m->checkpoint));
            *m->checkpoint = NULL;  /* pythonfmu leaves the freed handle in place */
            if (status > 1) return fail(p, p->members[k], F_FREE_STATE, status, m->time);
        }
    }
    return DONE;
}

/* Iterative.step_group up to its first residual; returns DONE when that sweep converged (or its
   residual is not finite: the master's check names the variable), else NEED_GROUP with the
   checkpoints saved and x_n, scale, x, hx filled in. */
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
        FMI(p, p->members[k], status, m->get_state(m->c, m->checkpoint));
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

/* Recorder.record: one row of a record program */
static int record(Plan *p, Record *r, int64_t m_step) {
    int64_t i = *r->rows;
    int status;
    if (i >= r->capacity) return DONE;
    r->time[i] = r->t0 + (double)m_step * r->h;
    double *row = r->data + i * r->ncols;
    for (int64_t k = 0; k < r->n_copy; ++k) row[r->copy_col[k]] = p->y[r->copy_slot[k]];
    for (int64_t k = 0; k < r->n_refresh; ++k) TRY(refresh_inputs(p, r->refresh_inst[k]));
    for (int64_t g = 0; g < r->n_read; ++g) {
        const Port *q = &r->read[g];
        int64_t idx = r->read_inst[g];
        Inst *m = &p->inst[idx];
        FMI(p, idx, status, ((get_fn)q->fn)(m->c, q->vr, (size_t)q->n, q->buf));
        if (status > 1) return fail(p, idx, F_GET + q->kind, status, m->time);
        if (q->kind == KIND_REAL)
            for (int64_t k = 0; k < q->n; ++k) row[q->slot[k]] = ((double *)q->buf)[k];
        else
            for (int64_t k = 0; k < q->n; ++k) row[q->slot[k]] = (double)((int32_t *)q->buf)[k];
    }
    *r->rows = i + 1;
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
    if (m >= 0) {
        double t_m = (p->t_init + (double)n * p->h) + p->h;  /* as the Python loop: t + h */
        int rc = DONE;
        for (int64_t k = 0; k < p->n_records && rc == DONE; ++k)
            if (m == 0 || m % p->records[k].every == 0) rc = record(p, &p->records[k], m);
        for (int64_t k = 0; k < p->n_after && rc == DONE; ++k)
            if (m == 0 || m % p->after_every[k] == 0)
                if (p->after[k](m, t_m)) rc = HOOK_ERROR;
        if (rc != DONE) {
            p->stop_n = n;
            p->stop_pos = -1;  /* step n itself completed: an observer failed */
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

/* The due units of step n from position ``from`` on (one after the other; the group at its
   position). */
static int step_units(Plan *p, int64_t n, double t, int64_t from) {
    int64_t phase = n % p->period;
    int64_t a = p->due_start[phase], b = p->due_start[phase + 1];
    for (int64_t u = a + from; u < b; ++u) {
        int64_t i = p->due_units[u];
        if (i < 0) {
            TRY(group_first_pass(p, n, u - a, t));
            continue;
        }
        TRY(set_inputs(p, i, 0));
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
        p->stop_pos = 0;
        for (int64_t k = 0; k < p->n_before; ++k)
            if (p->before[k](n, t)) return HOOK_ERROR;
        if (p->jacobi) {
            for (int64_t u = a; u < b; ++u)
                if ((rc = set_inputs(p, p->due_units[u], 0)) != DONE) return rc;
            for (int64_t u = a; u < b; ++u)
                if ((rc = do_step(p, p->due_units[u], t, 1)) != DONE) return rc;
            for (int64_t u = a; u < b; ++u)
                if ((rc = get_outputs(p, p->due_units[u])) != DONE) return rc;
        } else {
            int group_due = 0;
            for (int64_t u = a; u < b; ++u)
                if (p->due_units[u] < 0) group_due = 1;
            if (group_due)  /* (1 - blend) * start-of-step value, before any unit steps */
                for (int64_t k = 0; k < p->n_blend; ++k) p->w0ys[k] = p->w0 * p->y[p->blend_slots[k]];
            if ((rc = step_units(p, n, t, 0)) != DONE) return rc;
            record_iterations(p, n, 1);  /* (Jacobi and Gauss-Seidel preset 1 everywhere) */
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

/* Iterative.sweep: one Gauss-Seidel pass over the group members with the interface guess in
   p->x, from the saved checkpoints if ``restore`` (the Python accelerator's iterations k > 1). */
int64_t cosim_sweep(Plan *p, double t, int64_t restore) {
    int status;
    if (restore)
        for (int64_t k = 0; k < p->n_members; ++k) {
            Inst *m = &p->inst[p->members[k]];
            FMI(p, p->members[k], status, m->set_state(m->c, *m->checkpoint));
            if (status > 1) return fail(p, p->members[k], F_SET_STATE, status, m->time);
        }
    for (int64_t k = 0; k < p->n_if; ++k) p->y[p->cidx[k]] = p->x[k];
    for (int64_t k = 0; k < p->n_members; ++k)
        TRY(member_step(p, p->members[k], (int)p->member_refresh[k], t));
    return DONE;
}

/* The structures' layout (field names and offsets in declaration order), checked field by field
   against the ctypes declarations generated in orchestrator/native_loop.py when loaded. */
typedef struct {
    const char *name;
    int64_t offset;
} Field;
#define FIELD(S, f) {#f, (int64_t)offsetof(S, f)}
static const Field port_fields[] = {
    FIELD(Port, kind), FIELD(Port, n), FIELD(Port, vr), FIELD(Port, slot), FIELD(Port, buf),
    FIELD(Port, direct), FIELD(Port, blend), FIELD(Port, fn)
};
static const Field inst_fields[] = {
    FIELD(Inst, c), FIELD(Inst, do_step), FIELD(Inst, get_state), FIELD(Inst, set_state),
    FIELD(Inst, free_state), FIELD(Inst, checkpoint), FIELD(Inst, step_size), FIELD(Inst, n_in),
    FIELD(Inst, in), FIELD(Inst, n_out), FIELD(Inst, out), FIELD(Inst, comparable),
    FIELD(Inst, time)
};
static const Field record_fields[] = {
    FIELD(Record, every), FIELD(Record, time), FIELD(Record, data), FIELD(Record, capacity),
    FIELD(Record, ncols), FIELD(Record, rows), FIELD(Record, t0), FIELD(Record, h),
    FIELD(Record, n_copy), FIELD(Record, copy_col), FIELD(Record, copy_slot),
    FIELD(Record, n_refresh), FIELD(Record, refresh_inst), FIELD(Record, n_read),
    FIELD(Record, read_inst), FIELD(Record, read)
};
static const Field plan_fields[] = {
    FIELD(Plan, jacobi), FIELD(Plan, n_inst), FIELD(Plan, inst), FIELD(Plan, period),
    FIELD(Plan, due_start), FIELD(Plan, due_units), FIELD(Plan, y), FIELD(Plan, ny),
    FIELD(Plan, t_init), FIELD(Plan, h), FIELD(Plan, n_settle), FIELD(Plan, n_members),
    FIELD(Plan, members), FIELD(Plan, member_refresh), FIELD(Plan, n_if), FIELD(Plan, cidx),
    FIELD(Plan, nominal), FIELD(Plan, x_prev), FIELD(Plan, x_prev2), FIELD(Plan, n_prev),
    FIELD(Plan, predictor), FIELD(Plan, atol), FIELD(Plan, rtol), FIELD(Plan, blend),
    FIELD(Plan, w0), FIELD(Plan, n_blend), FIELD(Plan, blend_slots), FIELD(Plan, w0ys),
    FIELD(Plan, x_n), FIELD(Plan, scale), FIELD(Plan, x), FIELD(Plan, hx), FIELD(Plan, iterations),
    FIELD(Plan, n_iterations), FIELD(Plan, stats_offset), FIELD(Plan, n_records),
    FIELD(Plan, records), FIELD(Plan, n_after), FIELD(Plan, after), FIELD(Plan, after_every),
    FIELD(Plan, n_before), FIELD(Plan, before), FIELD(Plan, clock), FIELD(Plan, interrupt),
    FIELD(Plan, timing), FIELD(Plan, fmi_seconds), FIELD(Plan, fmi_calls), FIELD(Plan, inst_seconds), FIELD(Plan, stop_n),
    FIELD(Plan, stop_pos), FIELD(Plan, err_inst), FIELD(Plan, err_func), FIELD(Plan, err_status),
    FIELD(Plan, err_time)
};

#define LAYOUT(tbl, S)                                  \
    do {                                                \
        *fields = tbl;                                  \
        *size = (int64_t)sizeof(S);                     \
        return (int64_t)(sizeof tbl / sizeof tbl[0]);   \
    } while (0)

int64_t cosim_layout(int64_t which, const Field **fields, int64_t *size) {
    switch (which) {
    case 0: LAYOUT(plan_fields, Plan);
    case 1: LAYOUT(inst_fields, Inst);
    case 2: LAYOUT(port_fields, Port);
    default: LAYOUT(record_fields, Record);
    }
}
