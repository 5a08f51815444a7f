/* The test harness of the generated C library (tests/test_codegen.py builds and runs it).
 *
 * Compiled with the library of one prefix and one controller: -DPREFIX=srcdob
 * -DTAG=src_srcdob (-DHAS_SCHEDULE when it has one, -DSRC_FAMILY for SRC and SRC+SRCDOB,
 * -DOBSERVER for the observer types). Reads a script from stdin, one command per line,
 * numbers as C99 hexadecimal floats (exact), and writes one line per answer to stdout:
 *
 *   row K              init with the tuned row K
 *   sched J            init with the interpolating schedule at J_L = J
 *   design WC WQ J     init with design(omega_C, omega_Q, J_Ln)
 *   switch-row K, switch-sched J, switch-design WC WQ J: switch (bumpless) instead of init
 *   limit L AW         torque_limit = L (inf: none), anti_windup = AW
 *   reset R TM TL T    reset at the samples with torque T
 *   step R TM TL       one step: prints the torque
 *   steps N            N lines "R TM TL" follow: prints the N torques
 *   gains              prints the gain set in use, "name value" per line, then "end"
 *   bin J CUR H        prints select_bin(J, CUR, H)
 *   loop N             closed loop: 16 numbers A (4x4, rows) and 12 numbers B (4x3) follow,
 *                      then N lines "R DM DL"; the plant x[k+1] = A x + B [T; DM; DL] in
 *                      double from x = 0, the controller's torque through the delay line;
 *                      prints N lines "theta_M theta_L T_applied"
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define CAT3(a, b, c) a##_##b##_##c
#define NAME3(a, b, c) CAT3(a, b, c)
#define CAT2(a, b) a##_##b
#define NAME2(a, b) CAT2(a, b)
#define F(x) NAME3(PREFIX, TAG, x)

#include "harness_include.h" /* written by the test: the controller's and the delay's headers */

typedef NAME2(PREFIX, real) real;

static double number(const char *text)
{
    if (strcmp(text, "inf") == 0) {
        return HUGE_VAL;
    }
    return strtod(text, NULL);
}

static int read_numbers(double *out, int count)
{
    char word[128];
    int i;
    for (i = 0; i < count; ++i) {
        if (scanf("%127s", word) != 1) {
            return 0;
        }
        out[i] = number(word);
    }
    return 1;
}

static void print(double x)
{
    printf("%a\n", x);
}

static void gains_of(const char *how, F(gains) *g)
{
    double v[3];
    if (strcmp(how, "row") == 0) {
        read_numbers(v, 1);
        *g = F(rows)[(int)v[0]].gains;
#ifdef HAS_SCHEDULE
    } else if (strcmp(how, "sched") == 0) {
        read_numbers(v, 1);
        F(schedule)((real)v[0], g);
#endif
    } else {
        read_numbers(v, 3);
        F(design)((real)v[0], (real)v[1], (real)v[2], g);
    }
}

static void print_gains(const F(gains) *g)
{
#ifdef SRC_FAMILY
    printf("alpha %a\nbeta %a\ngamma %a\ndelta %a\n", (double)g->alpha, (double)g->beta,
        (double)g->gamma, (double)g->delta);
#elif defined(OBSERVER)
    printf("J %a\n", (double)g->J);
#endif
    printf("kp %a\nki %a\nkd %a\n", (double)g->kp, (double)g->ki, (double)g->kd);
#ifdef OBSERVER
    printf("a %a\nq_gain %a\nw %a\nomega_Q %a\n", (double)g->a, (double)g->q_gain,
        (double)g->w, (double)g->omega_Q);
#endif
    printf("omega_C %a\nJ_L_nominal %a\nend\n", (double)g->omega_C, (double)g->J_L_nominal);
}

static F(inputs) inputs_of(const double *v)
{
    F(inputs) in;
    in.r = (real)v[0];
    in.theta_M = (real)v[1];
    in.theta_L = (real)v[2];
    return in;
}

static void closed_loop(F(state) *s, long samples)
{
    double A[16], B[12], x[4] = {0.0, 0.0, 0.0, 0.0}, next[4], u[3], v[3];
    NAME2(PREFIX, delay) line;
    long k;
    int i, j;
    read_numbers(A, 16);
    read_numbers(B, 12);
    NAME2(PREFIX, delay_init)(&line);
    for (k = 0; k < samples; ++k) {
        F(inputs) in;
        double torque;
        read_numbers(v, 3);
        in.r = (real)v[0];
        in.theta_M = (real)x[0];
        in.theta_L = (real)x[2];
        torque = (double)NAME2(PREFIX, delay_push)(&line, F(step)(s, &in));
        printf("%a %a %a\n", x[0], x[2], torque);
        u[0] = torque;
        u[1] = v[1];
        u[2] = v[2];
        for (i = 0; i < 4; ++i) {
            double acc = 0.0;
            for (j = 0; j < 4; ++j) {
                acc += A[4 * i + j] * x[j];
            }
            for (j = 0; j < 3; ++j) {
                acc += B[3 * i + j] * u[j];
            }
            next[i] = acc;
        }
        for (i = 0; i < 4; ++i) {
            x[i] = next[i];
        }
    }
}

int main(void)
{
    static F(state) s;
    F(gains) g;
    char command[64], how[32];
    double v[4];
    int started = 0;
    while (scanf("%63s", command) == 1) {
        if (strcmp(command, "row") == 0 || strcmp(command, "sched") == 0
            || strcmp(command, "design") == 0) {
            gains_of(command, &g);
            F(init)(&s, &g);
            started = 1;
        } else if (strncmp(command, "switch-", 7) == 0) {
            strcpy(how, command + 7);
            gains_of(how, &g);
            F(switch)(&s, &g);
        } else if (!started) {
            fprintf(stderr, "harness: %s before init\n", command);
            return 2;
        } else if (strcmp(command, "limit") == 0) {
            read_numbers(v, 2);
            s.torque_limit = (real)v[0];
            s.anti_windup = (int)v[1];
        } else if (strcmp(command, "reset") == 0) {
            F(inputs) in;
            read_numbers(v, 4);
            in = inputs_of(v);
            F(reset)(&s, &in, (real)v[3]);
        } else if (strcmp(command, "step") == 0) {
            F(inputs) in;
            read_numbers(v, 3);
            in = inputs_of(v);
            print((double)F(step)(&s, &in));
        } else if (strcmp(command, "steps") == 0) {
            long k, count;
            read_numbers(v, 1);
            count = (long)v[0];
            for (k = 0; k < count; ++k) {
                F(inputs) in;
                read_numbers(v, 3);
                in = inputs_of(v);
                print((double)F(step)(&s, &in));
            }
        } else if (strcmp(command, "gains") == 0) {
            print_gains(&s.gains);
        } else if (strcmp(command, "bin") == 0) {
            read_numbers(v, 3);
            printf("%d\n", F(select_bin)((real)v[0], (int)v[1], (real)v[2]));
        } else if (strcmp(command, "loop") == 0) {
            read_numbers(v, 1);
            closed_loop(&s, (long)v[0]);
        } else {
            fprintf(stderr, "harness: unknown command %s\n", command);
            return 2;
        }
    }
    return 0;
}
