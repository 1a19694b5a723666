/*
 * replay.c -- replay a golden-vector set through the C ISR.
 *
 * Usage: replay DIR
 *
 * DIR is a vector set written by rdc.io.vectors.write_vectors():
 *   params.csv   name,value          every fw_params_t register
 *   tables.csv   table,index,value   demod_ref (index m * n_samples + j),
 *                                    atan_table, sin_table, atan2_coefs_q31,
 *                                    atan2_coefs_q15
 *   state0.csv   name,value          the state before the first ISR
 *   inputs.csv   isr,i_fb,v_cmd,adc_sin_0..adc_sin_{N-1},adc_cos_0..adc_cos_{N-1}
 *   trace.csv    isr,<every fw_state_t register>   the state after each ISR
 *
 * Runs fw_isr() once per row of inputs.csv and compares every register with
 * the same row of trace.csv.  Exit status: 0 when every register of every
 * ISR matches (one summary line on stdout); 1 at the first mismatch (ISR
 * index, register name, expected and actual value on stderr); 2 for a usage,
 * file or format error.
 *
 * This is a host tool, not firmware: it uses stdio and malloc.  Built by
 * `make replay` (build/replay) and, with -fsanitize=undefined,address, by
 * `make cfw` (build/replay_san).
 */
#include <errno.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fw_types.h"
#include "isr.h"
#include "layout.h"
#include "runner.h"

#define MAX_LINE 8192
#define MAX_COLS 128
#define PATH_LEN 4096

typedef struct {
    FILE *f;
    char path[PATH_LEN];
    long line_no;
    char line[MAX_LINE];
    char *cols[MAX_COLS];
    int ncols;
} csv_t;

static void die(const char *fmt, ...)
{
    va_list ap;
    fputs("replay: ", stderr);
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fputc('\n', stderr);
    exit(2);
}

static void csv_open(csv_t *c, const char *dir, const char *name)
{
    int n = snprintf(c->path, sizeof c->path, "%s/%s", dir, name);
    if (n < 0 || (size_t)n >= sizeof c->path) {
        die("path too long: %s/%s", dir, name);
    }
    c->f = fopen(c->path, "r");
    if (c->f == NULL) {
        die("cannot open %s: %s", c->path, strerror(errno));
    }
    c->line_no = 0;
    c->ncols = 0;
}

static void csv_close(csv_t *c)
{
    if (c->f != NULL) {
        fclose(c->f);
        c->f = NULL;
    }
}

/* Read the next non-empty line and split it at commas.  0 at end of file. */
static int csv_next(csv_t *c)
{
    for (;;) {
        size_t len;
        char *p;
        if (fgets(c->line, (int)sizeof c->line, c->f) == NULL) {
            if (ferror(c->f)) {
                die("%s: read error", c->path);
            }
            return 0;
        }
        c->line_no++;
        len = strlen(c->line);
        if (len > 0 && c->line[len - 1] != '\n' && !feof(c->f)) {
            die("%s:%ld: line longer than %d characters", c->path, c->line_no, MAX_LINE - 2);
        }
        while (len > 0 && (c->line[len - 1] == '\n' || c->line[len - 1] == '\r')) {
            c->line[--len] = '\0';
        }
        if (len == 0) {
            continue;
        }
        c->ncols = 0;
        p = c->line;
        for (;;) {
            char *comma = strchr(p, ',');
            if (c->ncols >= MAX_COLS) {
                die("%s:%ld: more than %d columns", c->path, c->line_no, MAX_COLS);
            }
            c->cols[c->ncols++] = p;
            if (comma == NULL) {
                break;
            }
            *comma = '\0';
            p = comma + 1;
        }
        return 1;
    }
}

static int64_t parse_i64(const csv_t *c, const char *s)
{
    char *end;
    long long v;
    errno = 0;
    v = strtoll(s, &end, 10);
    if (errno != 0 || end == s || *end != '\0') {
        die("%s:%ld: not an integer: '%s'", c->path, c->line_no, s);
    }
    return (int64_t)v;
}

static int32_t parse_i32(const csv_t *c, const char *s)
{
    int64_t v = parse_i64(c, s);
    if (v < INT32_MIN || v > INT32_MAX) {
        die("%s:%ld: %s does not fit int32", c->path, c->line_no, s);
    }
    return (int32_t)v;
}

/* The field at byte offset `offset` (fw_check_* report 1 + offset). */
static const fw_field_t *field_at(const fw_field_t *tab, int32_t n, int32_t offset)
{
    int32_t i;
    for (i = 0; i < n; i++) {
        if ((int64_t)tab[i].offset == (int64_t)offset) {
            return &tab[i];
        }
    }
    die("no register at offset %ld", (long)offset);
    return NULL;
}

static int find_field(const fw_field_t *tab, int32_t n, const char *name)
{
    int32_t i;
    for (i = 0; i < n; i++) {
        if (strcmp(tab[i].name, name) == 0) {
            return (int)i;
        }
    }
    return -1;
}

/* Store v into the field of a record (int32_t or int64_t by the layout). */
static void put_field(void *rec, const fw_field_t *f, int64_t v, const csv_t *c)
{
    char *base = (char *)rec + f->offset;
    if (f->size == sizeof(int64_t)) {
        int64_t x = v;
        memcpy(base, &x, sizeof x);
    } else {
        int32_t x;
        if (v < INT32_MIN || v > INT32_MAX) {
            die("%s:%ld: %s = %lld does not fit int32", c->path, c->line_no, f->name,
                (long long)v);
        }
        x = (int32_t)v;
        memcpy(base, &x, sizeof x);
    }
}

static int64_t get_field(const void *rec, const fw_field_t *f)
{
    const char *base = (const char *)rec + f->offset;
    if (f->size == sizeof(int64_t)) {
        int64_t x;
        memcpy(&x, base, sizeof x);
        return x;
    } else {
        int32_t x;
        memcpy(&x, base, sizeof x);
        return x;
    }
}

/* Read a name,value file into a record: every field exactly once. */
static void read_record(const char *dir, const char *name, void *rec, const fw_field_t *tab,
                        int32_t n)
{
    csv_t c;
    char seen[MAX_COLS];
    int32_t i;
    memset(seen, 0, sizeof seen);
    csv_open(&c, dir, name);
    if (!csv_next(&c) || c.ncols != 2 || strcmp(c.cols[0], "name") != 0 ||
        strcmp(c.cols[1], "value") != 0) {
        die("%s: the first line must be 'name,value'", c.path);
    }
    while (csv_next(&c)) {
        int k;
        if (c.ncols != 2) {
            die("%s:%ld: expected 2 columns, got %d", c.path, c.line_no, c.ncols);
        }
        k = find_field(tab, n, c.cols[0]);
        if (k < 0) {
            die("%s:%ld: unknown register '%s'", c.path, c.line_no, c.cols[0]);
        }
        if (seen[k]) {
            die("%s:%ld: register '%s' given twice", c.path, c.line_no, c.cols[0]);
        }
        seen[k] = 1;
        put_field(rec, &tab[k], parse_i64(&c, c.cols[1]), &c);
    }
    for (i = 0; i < n; i++) {
        if (!seen[i]) {
            die("%s: register '%s' missing", c.path, tab[i].name);
        }
    }
    csv_close(&c);
}

typedef struct {
    const char *name;
    int32_t len;
    int64_t lo;
    int64_t hi;
    int64_t *v;
    char *seen;
} table_t;

static void read_tables(const char *dir, table_t *tabs, int ntabs)
{
    csv_t c;
    int t;
    csv_open(&c, dir, "tables.csv");
    if (!csv_next(&c) || c.ncols != 3 || strcmp(c.cols[0], "table") != 0 ||
        strcmp(c.cols[1], "index") != 0 || strcmp(c.cols[2], "value") != 0) {
        die("%s: the first line must be 'table,index,value'", c.path);
    }
    while (csv_next(&c)) {
        int64_t idx;
        int64_t v;
        if (c.ncols != 3) {
            die("%s:%ld: expected 3 columns, got %d", c.path, c.line_no, c.ncols);
        }
        for (t = 0; t < ntabs; t++) {
            if (strcmp(tabs[t].name, c.cols[0]) == 0) {
                break;
            }
        }
        if (t == ntabs) {
            die("%s:%ld: unknown table '%s'", c.path, c.line_no, c.cols[0]);
        }
        idx = parse_i64(&c, c.cols[1]);
        v = parse_i64(&c, c.cols[2]);
        if (idx < 0 || idx >= tabs[t].len) {
            die("%s:%ld: %s index %lld outside 0..%ld", c.path, c.line_no, tabs[t].name,
                (long long)idx, (long)tabs[t].len - 1);
        }
        if (v < tabs[t].lo || v > tabs[t].hi) {
            die("%s:%ld: %s[%lld] = %lld outside its type's range", c.path, c.line_no,
                tabs[t].name, (long long)idx, (long long)v);
        }
        if (tabs[t].seen[idx]) {
            die("%s:%ld: %s[%lld] given twice", c.path, c.line_no, tabs[t].name, (long long)idx);
        }
        tabs[t].seen[idx] = 1;
        tabs[t].v[idx] = v;
    }
    for (t = 0; t < ntabs; t++) {
        int32_t i;
        for (i = 0; i < tabs[t].len; i++) {
            if (!tabs[t].seen[i]) {
                die("%s: %s[%ld] missing (the table needs %ld entries)", c.path, tabs[t].name,
                    (long)i, (long)tabs[t].len);
            }
        }
    }
    csv_close(&c);
}

static void *xcalloc(size_t n, size_t size)
{
    void *p = calloc(n == 0 ? 1 : n, size);
    if (p == NULL) {
        die("out of memory");
    }
    return p;
}

int main(int argc, char **argv)
{
    const char *dir;
    fw_params_t params;
    fw_state_t state;
    fw_tables_t tables;
    int32_t ns;
    int32_t bad;
    int32_t i;
    int t;
    table_t tabs[5];
    int16_t *demod_ref;
    int32_t atan_table[FW_CORDIC_MAX_ITER];
    int32_t sin_table[FW_SIN_TABLE_SIZE];
    int32_t coefs_q31[FW_ATAN2_Q31_NCOEF];
    int16_t coefs_q15[FW_ATAN2_Q15_NCOEF];
    int32_t adc_sin[FW_MAX_SAMPLES];
    int32_t adc_cos[FW_MAX_SAMPLES];
    int trace_col[MAX_COLS]; /* trace column -> state field index */
    int in_i_fb = -1;
    int in_v_cmd = -1;
    int in_sin[FW_MAX_SAMPLES];
    int in_cos[FW_MAX_SAMPLES];
    csv_t in;
    csv_t tr;
    int64_t k;

    if (argc != 2) {
        fprintf(stderr, "usage: %s DIR   (a vector set written by rdc.io.vectors.write_vectors)\n",
                argc > 0 ? argv[0] : "replay");
        return 2;
    }
    dir = argv[1];

    memset(&params, 0, sizeof params);
    memset(&state, 0, sizeof state);
    read_record(dir, "params.csv", &params, fw_params_fields, fw_params_nfields);
    bad = fw_check_params(&params);
    if (bad != 0) {
        const fw_field_t *f = field_at(fw_params_fields, fw_params_nfields, bad - 1);
        die("%s/params.csv: %s = %lld is outside the range the ISR supports", dir, f->name,
            (long long)get_field(&params, f));
    }
    ns = params.n_samples;

    tabs[0].name = "demod_ref";
    tabs[0].len = params.n_phases * ns;
    tabs[0].lo = INT16_MIN;
    tabs[0].hi = INT16_MAX;
    tabs[1].name = "atan_table";
    tabs[1].len = FW_CORDIC_MAX_ITER;
    tabs[1].lo = INT32_MIN;
    tabs[1].hi = INT32_MAX;
    tabs[2].name = "sin_table";
    tabs[2].len = FW_SIN_TABLE_SIZE;
    tabs[2].lo = INT32_MIN;
    tabs[2].hi = INT32_MAX;
    tabs[3].name = "atan2_coefs_q31";
    tabs[3].len = FW_ATAN2_Q31_NCOEF;
    tabs[3].lo = INT32_MIN;
    tabs[3].hi = INT32_MAX;
    tabs[4].name = "atan2_coefs_q15";
    tabs[4].len = FW_ATAN2_Q15_NCOEF;
    tabs[4].lo = INT16_MIN;
    tabs[4].hi = INT16_MAX;
    for (t = 0; t < 5; t++) {
        tabs[t].v = xcalloc((size_t)tabs[t].len, sizeof(int64_t));
        tabs[t].seen = xcalloc((size_t)tabs[t].len, 1);
    }
    read_tables(dir, tabs, 5);
    demod_ref = xcalloc((size_t)tabs[0].len, sizeof(int16_t));
    for (i = 0; i < tabs[0].len; i++) {
        demod_ref[i] = (int16_t)tabs[0].v[i];
    }
    for (i = 0; i < FW_CORDIC_MAX_ITER; i++) {
        atan_table[i] = (int32_t)tabs[1].v[i];
    }
    for (i = 0; i < FW_SIN_TABLE_SIZE; i++) {
        sin_table[i] = (int32_t)tabs[2].v[i];
    }
    for (i = 0; i < FW_ATAN2_Q31_NCOEF; i++) {
        coefs_q31[i] = (int32_t)tabs[3].v[i];
    }
    for (i = 0; i < FW_ATAN2_Q15_NCOEF; i++) {
        coefs_q15[i] = (int16_t)tabs[4].v[i];
    }
    for (t = 0; t < 5; t++) {
        free(tabs[t].v);
        free(tabs[t].seen);
    }
    tables.demod_ref = demod_ref;
    tables.atan_table = atan_table;
    tables.sin_table = sin_table;
    tables.atan2_coefs_q31 = coefs_q31;
    tables.atan2_coefs_q15 = coefs_q15;

    read_record(dir, "state0.csv", &state, fw_state_fields, fw_state_nfields);
    bad = fw_check_state(&state, &params);
    if (bad != 0) {
        const fw_field_t *f = field_at(fw_state_fields, fw_state_nfields, bad - 1);
        die("%s/state0.csv: %s = %lld is outside the range the ISR supports", dir, f->name,
            (long long)get_field(&state, f));
    }

    /* inputs.csv header: isr, i_fb, v_cmd, adc_sin_j, adc_cos_j in any order. */
    csv_open(&in, dir, "inputs.csv");
    if (!csv_next(&in) || strcmp(in.cols[0], "isr") != 0) {
        die("%s: the first column must be 'isr'", in.path);
    }
    for (i = 0; i < ns; i++) {
        in_sin[i] = -1;
        in_cos[i] = -1;
    }
    for (t = 1; t < in.ncols; t++) {
        const char *h = in.cols[t];
        int j;
        if (strcmp(h, "i_fb") == 0) {
            in_i_fb = t;
            continue;
        }
        if (strcmp(h, "v_cmd") == 0) {
            in_v_cmd = t;
            continue;
        }
        for (j = 0; j < ns; j++) {
            char name[32];
            snprintf(name, sizeof name, "adc_sin_%d", j);
            if (strcmp(h, name) == 0) {
                in_sin[j] = t;
                break;
            }
            snprintf(name, sizeof name, "adc_cos_%d", j);
            if (strcmp(h, name) == 0) {
                in_cos[j] = t;
                break;
            }
        }
        if (j == ns) {
            die("%s: unexpected column '%s' (n_samples = %ld)", in.path, h, (long)ns);
        }
    }
    if (in_i_fb < 0 || in_v_cmd < 0) {
        die("%s: columns i_fb and v_cmd are required", in.path);
    }
    for (i = 0; i < ns; i++) {
        if (in_sin[i] < 0 || in_cos[i] < 0) {
            die("%s: columns adc_sin_%ld and adc_cos_%ld are required", in.path, (long)i,
                (long)i);
        }
    }

    /* trace.csv header: isr, then every state register exactly once. */
    csv_open(&tr, dir, "trace.csv");
    if (!csv_next(&tr) || strcmp(tr.cols[0], "isr") != 0) {
        die("%s: the first column must be 'isr'", tr.path);
    }
    {
        char seen[MAX_COLS];
        memset(seen, 0, sizeof seen);
        for (t = 1; t < tr.ncols; t++) {
            int f = find_field(fw_state_fields, fw_state_nfields, tr.cols[t]);
            if (f < 0) {
                die("%s: unknown register column '%s'", tr.path, tr.cols[t]);
            }
            if (seen[f]) {
                die("%s: register column '%s' given twice", tr.path, tr.cols[t]);
            }
            seen[f] = 1;
            trace_col[t] = f;
        }
        for (i = 0; i < fw_state_nfields; i++) {
            if (!seen[i]) {
                die("%s: register column '%s' missing", tr.path, fw_state_fields[i].name);
            }
        }
    }

    k = 0;
    for (;;) {
        int have_in = csv_next(&in);
        int have_tr = csv_next(&tr);
        if (!have_in || !have_tr) {
            if (have_in != have_tr) {
                fprintf(stderr,
                        "replay: %s: inputs.csv and trace.csv differ in length: %s ends after "
                        "%lld ISRs\n",
                        dir, have_in ? "trace.csv" : "inputs.csv", (long long)k);
                free(demod_ref);
                csv_close(&in);
                csv_close(&tr);
                return 1;
            }
            break;
        }
        if (in.ncols != 3 + 2 * ns) {
            die("%s:%ld: expected %ld columns, got %d", in.path, in.line_no, (long)(3 + 2 * ns),
                in.ncols);
        }
        if (tr.ncols != 1 + fw_state_nfields) {
            die("%s:%ld: expected %ld columns, got %d", tr.path, tr.line_no,
                (long)(1 + fw_state_nfields), tr.ncols);
        }
        if (parse_i64(&in, in.cols[0]) != k || parse_i64(&tr, tr.cols[0]) != k) {
            die("%s:%ld / %s:%ld: the isr column must count 0, 1, 2, ... (expected %lld)",
                in.path, in.line_no, tr.path, tr.line_no, (long long)k);
        }
        for (i = 0; i < ns; i++) {
            adc_sin[i] = parse_i32(&in, in.cols[in_sin[i]]);
            adc_cos[i] = parse_i32(&in, in.cols[in_cos[i]]);
        }
        fw_isr(&state, &params, &tables, adc_sin, adc_cos, parse_i32(&in, in.cols[in_i_fb]),
               parse_i64(&in, in.cols[in_v_cmd]));
        for (t = 1; t < tr.ncols; t++) {
            const fw_field_t *f = &fw_state_fields[trace_col[t]];
            int64_t expected = parse_i64(&tr, tr.cols[t]);
            int64_t actual = get_field(&state, f);
            if (expected != actual) {
                fprintf(stderr,
                        "replay: %s: mismatch at ISR %lld, register %s: expected %lld, "
                        "actual %lld\n",
                        dir, (long long)k, f->name, (long long)expected, (long long)actual);
                free(demod_ref);
                csv_close(&in);
                csv_close(&tr);
                return 1;
            }
        }
        k++;
    }
    csv_close(&in);
    csv_close(&tr);
    free(demod_ref);
    printf("replay: %s: %lld ISRs x %ld registers match (rdc_mode %ld, angle_mode %ld, "
           "error_mode %ld, n_samples %ld)\n",
           dir, (long long)k, (long)fw_state_nfields, (long)params.rdc_mode,
           (long)params.angle_mode, (long)params.error_mode, (long)params.n_samples);
    return 0;
}
