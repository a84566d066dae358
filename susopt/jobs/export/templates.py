"""The C harness, the build command and the README of an exported controller (text templates)."""

from ...output.names import Glob, shell_command

HARNESS = r"""/* One controller step per row of test_vectors.csv; prints the force per line.
   ./NAME test_vectors.csv [timings.txt]: also writes the wall time of every step (s).

   The whole file is checked before the first step: a header line (column names, none a
   number), then at least one row;
   the header has the N_IN input columns (measurement, road preview), optionally followed
   by the N_U force columns, and every row has as many fields as the header, each a finite
   number (strtod, nothing after it), each line at most MAX_LINE characters, no NUL byte.
   The first bad line is named on stderr in one line (FILE:LINE: problem) and the exit
   code is 2; nothing is printed on stdout then. */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <time.h>
#include "osqp.h"
#include "workspace.h"
#include "controller_fns.h"

#define N_MEAS {n_meas}
#define N_ROAD {n_road_values}
#define N_U {n_u}
#define N_S {n_state}
#define N_E {n_est}
#define N_X {n_var}
#define N_C {n_con}
#define N_IN (N_MEAS + N_ROAD)
#define MAX_LINE (64 * (N_IN + N_U) + 64)

typedef int (*work_t)(casadi_int*, casadi_int*, casadi_int*, casadi_int*);

static casadi_int* iw;
static casadi_real* w;

static void reserve(work_t work, casadi_int* n_iw, casadi_int* n_w) {{  /* work sizes: the largest */
  casadi_int a, r, i, k;
  work(&a, &r, &i, &k);
  if (i > *n_iw) *n_iw = i;
  if (k > *n_w) *n_w = k;
}}

static int bad(const char* path, long line, const char* problem, long column) {{  /* one line, exit code 2 */
  if (column > 0) fprintf(stderr, "%s:%ld: column %ld: %s\n", path, line, column, problem);
  else fprintf(stderr, "%s:%ld: %s\n", path, line, problem);
  return 2;
}}

/* One line into buf without its end of line (\n or \r\n): its length; -1 at the end of
   the file, -2 when longer than MAX_LINE characters, -3 when it holds a NUL byte. */
static long read_line(FILE* fh, char* buf) {{
  long n = 0;
  int ch;
  while ((ch = getc(fh)) != EOF && ch != '\n') {{
    if (ch == '\0') return -3;
    if (n == MAX_LINE) return -2;
    buf[n++] = (char)ch;
  }}
  if (ch == EOF && n == 0) return -1;
  if (n > 0 && buf[n - 1] == '\r') n--;
  buf[n] = '\0';
  return n;
}}

static long fields(const char* line) {{  /* comma-separated fields */
  long n = 1;
  for (; *line; line++) n += *line == ',';
  return n;
}}

static long numeric(const char* line) {{  /* the 1-based column of the first field that is a number, or 0 */
  for (long column = 1; ; column++) {{
    char* end;
    strtod(line, &end);
    if (end != line && (*end == ',' || *end == '\0')) return column;
    line = strchr(line, ',');
    if (!line++) return 0;
  }}
}}

/* The n finite numbers of line into values (the first N_IN kept): 0, or the 1-based
   column of the first field that is not one (*problem says why). */
static long parse_row(char* line, long n, casadi_real* values, const char** problem) {{
  char* p = line;
  for (long i = 0; i < n; i++) {{
    char* end;
    double v = strtod(p, &end);
    if (end == p || *end != (i + 1 < n ? ',' : '\0')) {{ *problem = "not a number"; return i + 1; }}
    if (!isfinite(v)) {{ *problem = "not a finite number"; return i + 1; }}
    if (i < N_IN) values[i] = v;
    p = end + 1;
  }}
  return 0;
}}

/* Every row's inputs (N_IN per row) read and checked from fh; NULL after a one-line
   message (*status 2). */
static casadi_real* read_rows(FILE* fh, const char* path, long* n_rows, int* status) {{
  static char line[MAX_LINE + 1];
  char message[96];
  const char* problem = "";
  casadi_real* rows = NULL;
  long capacity = 0, length, number = 1, n_cols;
  length = read_line(fh, line);
  if (length == -1) {{ *status = bad(path, 1, "empty file: expected a header line", 0); return NULL; }}
  if (length < 0) {{
    *status = bad(path, 1, length == -2 ? "header line too long" : "holds a NUL byte", 0);
    return NULL;
  }}
  n_cols = fields(line);
  if (numeric(line)) {{
    *status = bad(path, 1, "a number where the header (the column names) belongs", numeric(line));
    return NULL;
  }}
  if (n_cols != N_IN && n_cols != N_IN + N_U) {{
    snprintf(message, sizeof(message), "the header has %ld columns, expected %d (inputs) or %d (inputs, force)",
             n_cols, N_IN, N_IN + N_U);
    *status = bad(path, 1, message, 0);
    return NULL;
  }}
  for (*n_rows = 0; (length = read_line(fh, line)) != -1; ++*n_rows) {{
    number++;
    long column = 0;
    if (length == -2) {{
      snprintf(message, sizeof(message), "longer than %d characters", MAX_LINE);
    }} else if (length == -3) {{
      snprintf(message, sizeof(message), "holds a NUL byte");
    }} else if (length == 0) {{
      snprintf(message, sizeof(message), "an empty line");
    }} else if (fields(line) != n_cols) {{
      snprintf(message, sizeof(message), "%ld fields, the header has %ld", fields(line), n_cols);
    }} else {{
      if (*n_rows == capacity) {{
        capacity = capacity ? 2 * capacity : 1024;
        casadi_real* more = realloc(rows, sizeof(casadi_real) * N_IN * capacity + 1);
        if (!more) {{ free(rows); *status = bad(path, number, "out of memory", 0); return NULL; }}
        rows = more;
      }}
      column = parse_row(line, n_cols, rows + N_IN * *n_rows, &problem);
      if (!column) continue;
      snprintf(message, sizeof(message), "%s", problem);
    }}
    free(rows);
    *status = bad(path, number, message, column);
    return NULL;
  }}
  if (ferror(fh)) {{ free(rows); perror(path); *status = 2; return NULL; }}
  if (*n_rows == 0) {{ *status = bad(path, 2, "no rows after the header", 0); return NULL; }}
  return rows;
}}

int main(int argc, char** argv) {{
  if (argc != 2 && argc != 3) {{ fprintf(stderr, "usage: %s test_vectors.csv [timings.txt]\n", argv[0]); return 2; }}
  FILE* fh = fopen(argv[1], "r");
  if (!fh) {{ perror(argv[1]); return 2; }}
  long n_rows = 0;
  int status = 0;
  casadi_real* rows = read_rows(fh, argv[1], &n_rows, &status);
  fclose(fh);
  if (!rows) return status;
  FILE* times = NULL;
  if (argc == 3 && !(times = fopen(argv[2], "w"))) {{ perror(argv[2]); return 2; }}
  casadi_int n_iw = 0, n_w = 0;
  reserve(pre_work, &n_iw, &n_w);
  reserve(post_work, &n_iw, &n_w);
  reserve(shift_work, &n_iw, &n_w);
  iw = malloc(sizeof(casadi_int) * (n_iw + 1));
  w = malloc(sizeof(casadi_real) * (n_w + 1));
  struct timespec t0, t1;
  static casadi_real y[N_MEAS + 1], W[N_ROAD + 1], s[N_S + 1], s_next[N_S + 1], e[N_E + 1];
  static casadi_real l[N_C], u[N_C], force[N_U], xw[N_X], yw[N_C];
  memset(s, 0, sizeof(s));
  for (long step = 0; step < n_rows; step++) {{
    memcpy(y, rows + N_IN * step, sizeof(casadi_real) * N_MEAS);
    memcpy(W, rows + N_IN * step + N_MEAS, sizeof(casadi_real) * N_ROAD);
    clock_gettime(CLOCK_MONOTONIC, &t0);
    const casadi_real* a_pre[3] = {{y, W, s}};
    casadi_real* r_pre[3] = {{l, u, e}};
    pre(a_pre, r_pre, iw, w, 0);
    osqp_update_data_vec(&solver, OSQP_NULL, l, u);
    if (step > 0) osqp_warm_start(&solver, xw, yw);
    osqp_solve(&solver);
    const casadi_real* a_post[3] = {{solver.solution->x, s, e}};
    casadi_real* r_post[2] = {{force, s_next}};
    post(a_post, r_post, iw, w, 0);
    const casadi_real* a_shift[2] = {{solver.solution->x, solver.solution->y}};
    casadi_real* r_shift[2] = {{xw, yw}};
    shift(a_shift, r_shift, iw, w, 0);
    memcpy(s, s_next, sizeof(casadi_real) * N_S);
    clock_gettime(CLOCK_MONOTONIC, &t1);
    if (times) fprintf(times, "%.9g\n", (t1.tv_sec - t0.tv_sec) + 1e-9 * (t1.tv_nsec - t0.tv_nsec));
    for (int i = 0; i < N_U; i++) printf(i ? ",%.17g" : "%.17g", force[i]);
    printf("\n");
  }}
  free(rows);
  if (times) fclose(times);
  return 0;
}}
"""

GCC_FLAGS = ("-std=c99", "-I.", "-Iosqp", "-Iosqp/inc/public", "-Iosqp/inc/private")
"""Flags of every build of the harness besides the optimisation."""

SOURCES = ("main.c", "controller_fns.c", "osqp/workspace.c", Glob("osqp/src/*.c"))
"""The C files of the harness (OSQP's sources by the shell's glob)."""


def gcc_command(name: str, optimisation: tuple[str, ...] = ("-O2",)) -> str:
    """The build command of the executable ``name`` (run in the export folder),
    every argument quoted: optimised and portable (no ``-march=native``, so the
    executable runs on any processor of its platform) with IEEE arithmetic (no
    ``-ffast-math``), so the forces equal Python's. For a target board add its
    processor flags (:data:`TARGET_FLAGS`, named in the README) to
    ``optimisation``; ``benchmarks/bench_mpc.py`` times both builds."""
    return shell_command("gcc", *optimisation, *GCC_FLAGS, *SOURCES, "-lm", "-o", name)


TARGET_FLAGS = {"this machine": "-march=native", "64-bit Arm (e.g. Raspberry Pi 4)": "-mcpu=cortex-a72",
                "Arm Cortex-A53 (Raspberry Pi 3)": "-mcpu=cortex-a53", "x86-64 with AVX2": "-march=x86-64-v3"}
"""Processor flags to add to :func:`gcc_command` for a target (cross-compile with its gcc)."""


README = """# Controller `{name}` in C

MPC sampled every {dt:g} s, horizon {N} samples, delay {delay} samples, exported by
`susopt export`. Dependency-free C99: the OSQP solver with this controller's QP
data (`osqp/`, OSQP code generation) and the controller functions
(`controller_fns.c`: estimator, delay compensation, QP bounds, first move, warm
start; CasADi code generation). `main.c` is a test harness.

Build (in this folder):

    {command}

The build is portable (no `-march=native`): the executable runs on any processor
of this platform. For a target board add its processor flags and use its
compiler, e.g.:

{targets}

Run:

    ./{name} test_vectors.csv

It prints the force (N) of every controller step, one line per row of
`test_vectors.csv` (several actuators: comma-separated, in the order of the
`force` columns). The last column(s) of `test_vectors.csv` hold the force the
Python controller computed from the same inputs; the C forces equal them to
1e-6 relative. `./{name} test_vectors.csv timings.txt` also writes the wall
time of every step (s).

Inputs per step, in the columns of `test_vectors.csv`: the measurement
({sensors}), then {road}.

The harness checks the whole file before the first step; on the first bad line it
prints one line on stderr (`FILE:LINE: problem`), nothing on stdout, and exits
with code 2. It refuses an empty file or one without rows, a first line that is
not a header (a number among the column names), a header that has
neither the {n_in} input columns nor those and the {n_u} force column(s) (a file
of your own may hold the inputs only), a row with another number of fields than
the header, a field that is not a finite number (letters, an empty field, NaN,
inf, anything after the number), and a line longer than {max_line} characters or
holding a NUL byte.

The force computed at step k is applied from step k + {delay} (the computation
delay): in the closed loop (`susopt control`, `trajectories.csv`) it is the held
command `{commands}` at t = (k + {delay}) * {dt:g} s.
"""


ROAD = {True: "the road preview: {n} samples of every disturbance (the road at this and the next samples, "
              "sample-major)",
        False: "no road (the controller holds or predicts it)"}
