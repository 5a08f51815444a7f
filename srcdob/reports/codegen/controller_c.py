"""One design's controller in C (``P_T.h``, ``P_T.c``): state, init, reset, step, switch.

Printed from the controller's block description (:func:`srcdob.digital.controller_program`)
by :class:`srcdob.reports.codegen.cprint.Printer`: ``compute()`` is the program's signal
equations in order, ``step()`` its updates (with the torque limit and anti-windup),
``transfer()``/``match()`` the bumpless switch of :class:`srcdob.runtime.DriveController`.
"""

from __future__ import annotations

from collections.abc import Callable

from srcdob.errors import InputError
from srcdob.optimise.tables import GainTable
from srcdob.reports.codegen.common import Names, box, field, program_of, prototype
from srcdob.reports.codegen.cprint import Printer, ascii_text, statement
from srcdob.reports.codegen.designs import Design

__all__ = ["controller_files"]


def controller_files(
    design: Design, table: GainTable, n: Names, provenance: list[str]
) -> dict[str, str]:
    impl, P, M, real = table.implementation, n.P, n.M, n.real
    program = program_of(design, impl)
    for index in range(1, len(design.rows)):
        other = program_of(design, impl, index)
        if (other.states, other.number_names()) != (program.states, program.number_names()):
            raise InputError(
                f"rows[{index}]", design.rows[index].label, "has other blocks than row 0"
            )
    signals = list(program.signal_equations)
    updates = program.updates
    for eq in updates:
        read = {s for s in eq.signals() if s in program.states}
        if read - {eq.target}:
            raise InputError("program", eq.target, "an update reads another state")
    constants = {"n": f"{P}_GEAR_RATIO", "sample_time": f"{P}_SAMPLE_TIME"}

    def number(prefix: str) -> Callable[[str], str]:
        return lambda name: constants.get(name, f"{prefix}{name}")

    def refs(states: str, sig: str) -> dict[str, str]:
        out = {name: f"in->{name}" for name in program.inputs}
        out |= {name: f"{states}{name}" for name in program.states}
        out |= {eq.target: f"{sig}{eq.target}" for eq in signals}
        return out

    G, S, X, IN, SIG = (n.type(t) for t in ("gains", "state", "states", "inputs", "signals"))
    observer = "z" in program.states
    unit_of = {eq.target: ascii_text(eq.unit) for eq in program.equations}
    header = "\n".join(
        [
            *box(
                [
                    f"{n.base}.h -- the {design.controller} controller of srcdob, for the drive.",
                    "",
                    *provenance,
                    "",
                    "One sample: T_M = step(state, {r, theta_M, theta_L}) with r the load-angle",
                    "reference theta_L^ref and theta_M, theta_L the sampled motor and load angles",
                    f"[rad]; the torque [N*m] is to be applied as {n.prefix}_study.h describes.",
                    "The equations are srcdob's block description of the digital controller",
                    "(srcdob.digital.controller_program), in its order: velocities by backward",
                    "difference, integrators by forward Euler, Q exact for a held input, the",
                    f"observer in {impl.observer} form; they are the controller that srcdob's",
                    "margins, tables and simulations analyse. No allocation, recursion or global",
                    "state.",
                    "",
                    "init(state, gains): the analysed initial state, everything 0 (at rest at",
                    "  zero angles), the study's torque limit, anti-windup on.",
                    "reset(state, inputs, torque): start at the present samples instead: no",
                    "  velocity or derivative kick at the first step, the SRC integral 0, the",
                    "  disturbance estimate d_hat = torque (observer types) and the first torque",
                    "  equal to torque [N*m] (e.g. the torque holding the joint); set r to the",
                    "  measured load angle to start without motion. A pending switch is dropped.",
                    "switch(state, gains): new gains from the next step on, bumpless: at that",
                    "  step the new gains give the torque the old ones would have given (the",
                    "  limited torque with anti-windup); the angle memory and the SRC integral",
                    "  I_SRC carry over, e_prev is re-expressed in the new weights (no",
                    "  derivative kick), d_hat keeps its value (z = d_hat + w*p) and the",
                    "  integral I_e takes the rest (solved from T' = T_M - d_hat); from the next",
                    "  sample on the new gains act from there.",
                    "Torque limit (state.torque_limit [N*m]; NO_TORQUE_LIMIT for none): step()",
                    "  returns T_M limited to +/-torque_limit. With state.anti_windup = 1 (the",
                    "  default) the observer is fed the limited torque (v = T_M,applied + w*p) and",
                    "  each integrator (I_SRC with input e_I, I_e with input e_SRC or e_M) holds",
                    "  its value while T_M is beyond the limit and its input would push it further",
                    "  (conditional integration; every integrator raises the torque for a",
                    "  positive input). anti_windup = 0: the states ignore the limit (the linear",
                    "  model inside, as srcdob simulate without --anti-windup).",
                    "state.signals holds the signals of the last step (for logging).",
                ]
            ),
            f"#ifndef {M}_H",
            f"#define {M}_H",
            "",
            f'#include "{n.base}_gains.h"',
            "",
            "/* the samples of one step */",
            "typedef struct {",
            f"    {real} r; /* theta_L^ref, the load-angle reference [rad] */",
            f"    {real} theta_M; /* the sampled motor angle [rad] */",
            f"    {real} theta_L; /* the sampled load angle [rad] */",
            f"}} {IN};",
            "",
            "/* the signals of one step, in the order step() computes them */",
            "typedef struct {",
            *[
                line
                for eq in signals
                for line in field(
                    f"{real} {eq.target}", f"[{unit_of[eq.target]}] {ascii_text(eq.source)}"
                )
            ],
            f"}} {SIG};",
            "",
            "/* the controller's memory x[k] (srcdob ControllerProgram.states) */",
            "typedef struct {",
            *[f"    {real} {name}; /* [{unit_of.get(name, 'rad')}] */" for name in program.states],
            f"}} {X};",
            "",
            "typedef struct {",
            f"    {G} gains; /* in use */",
            f"    {G} next; /* taken over at the next step when switch_pending */",
            "    int switch_pending;",
            f"    {real} torque_limit; /* [N*m], {P}_NO_TORQUE_LIMIT for none */",
            "    int anti_windup; /* 1: anti-windup under the torque limit (default) */",
            f"    {X} x;",
            f"    {IN} previous; /* the samples of the last step */",
            f"    {SIG} signals; /* the signals of the last step */",
            f"}} {S};",
            "",
            *prototype(f"void {n.base}_init", [f"{S} *state", f"const {G} *gains"], ";"),
            *prototype(
                f"void {n.base}_reset",
                [f"{S} *state", f"const {IN} *inputs", f"{real} torque"],
                ";",
            ),
            *prototype(f"{real} {n.base}_step", [f"{S} *state", f"const {IN} *inputs"], ";"),
            *prototype(f"void {n.base}_switch", [f"{S} *state", f"const {G} *gains"], ";"),
            "",
            f"#endif /* {M}_H */",
            "",
        ]
    )
    pr_compute = Printer(program, number("g->"))
    r_compute = refs("x->", "sig->")
    compute = []
    for eq in signals:
        compute += pr_compute.comment(eq)
        rhs = pr_compute.expression(eq, r_compute)
        if eq.kind == "limit":
            rhs = f"anti_windup ? limited({rhs}, torque_limit) : {rhs}"
        compute += statement(f"sig->{eq.target}", rhs)
    pr_step = Printer(program, number("g->"))
    r_step = refs("s->x.", "sig->")
    steps = []
    for eq in updates:
        steps += pr_step.comment(eq)
        rhs = pr_step.expression(eq, r_step)
        if eq.integrates is not None:
            steps += [
                f"    if (!held(s, sig->T_M, sig->{eq.integrates})) {{",
                *statement(f"s->x.{eq.target}", rhs, "        "),
                "    }",
            ]
        else:
            steps += statement(f"s->x.{eq.target}", rhs)
    pr_match = Printer(program, number("g->"))
    r_match = refs("s->x.", "now.")
    match = []
    for kept, solved in program.bumpless:
        match.append("    compute(g, &s->x, in, s->torque_limit, s->anti_windup, &now);")
        if kept == "T_fb":
            target = pr_match.solved(program.equation("T_M"), "T_fb", "torque", r_match)
            match.append(f"    /* the torque continues: T' = T_M - d_hat, {solved} from T' */")
            match.append("    {")
            match.append(f"        const {real} T_fb = {target};")
            r_inner = dict(r_match, T_fb="T_fb")
            expr = pr_match.solved(program.equation(kept), solved, "T_fb", r_inner)
            match += statement(f"s->x.{solved}", expr, "        ")
            match.append("    }")
        else:
            eq_kept = program.equation(kept)
            expr = pr_match.solved(eq_kept, solved, kept, r_match)  # the argument of match()
            why = ascii_text(eq_kept.text)
            match.append(f"    /* {kept} keeps its value: {solved} from {why} */")
            match += statement(f"s->x.{solved}", expr)
    memory = []
    for state, signal in program.memory:
        memory += [
            f"    /* {state}: the previous {signal} re-expressed in the new gains (states 0) */",
            "    compute(&s->next, &zero, &s->previous, s->torque_limit, s->anti_windup, &a);",
            "    compute(&s->gains, &zero, &s->previous, s->torque_limit, s->anti_windup, &b);",
            f"    s->x.{state} = s->x.{state} + (a.{signal} - b.{signal});",
        ]
    prev_inputs = [
        f"    s->x.{name} = in->{name[: -len('_prev')]};"
        for name in program.states
        if name.endswith("_prev") and name[: -len("_prev")] in program.inputs
    ]
    remember = [f"    s->x.{state} = a.{signal};" for state, signal in program.memory]
    zero_states = [f"    x->{name} = {n.R(0.0)};" for name in program.states]
    zero_signals = [f"    sig->{eq.target} = {n.R(0.0)};" for eq in signals]
    d_hat_before = "before.d_hat" if observer else n.R(0.0)
    source = "\n".join(
        [
            *box(
                [
                    f"{n.base}.c -- the {design.controller} controller (see {n.base}.h).",
                    "",
                    *provenance,
                ]
            ),
            f'#include "{n.base}.h"',
            "",
            f"static {real} limited({real} torque, {real} limit)",
            "{",
            "    return torque > limit ? limit : (torque < -limit ? -limit : torque);",
            "}",
            "",
            "/* conditional integration: hold while the limit acts and the input pushes further */",
            f"static int held(const {S} *s, {real} command, {real} rate)",
            "{",
            "    return s->anti_windup",
            f"        && ((command > s->torque_limit && rate > {n.R(0.0)})",
            f"            || (command < -s->torque_limit && rate < {n.R(0.0)}));",
            "}",
            "",
            f"static void zero_states({X} *x)",
            "{",
            *zero_states,
            "}",
            "",
            f"static void zero_signals({SIG} *sig)",
            "{",
            *zero_signals,
            "}",
            "",
            "/* the signals of one sample, from the gains, the memory x[k] and the samples */",
            *prototype(
                "static void compute",
                [
                    f"const {G} *g",
                    f"const {X} *x",
                    f"const {IN} *in",
                    f"{real} torque_limit",
                    "int anti_windup",
                    f"{SIG} *sig",
                ],
            ),
            "{",
            *compute,
            "}",
            "",
            "/* solve the bumpless states so that, with the gains g, d_hat and the torque at this",
            " * sample take the given values */",
            *prototype(
                "static void match",
                [f"const {G} *g", f"{S} *s", f"const {IN} *in", f"{real} torque", f"{real} d_hat"],
            ),
            "{",
            f"    {SIG} now;",
            *([] if observer else ["    (void)d_hat; /* no observer */"]),
            *match,
            "}",
            "",
            "/* the bumpless switch to s->next at this sample */",
            f"static void transfer({S} *s, const {IN} *in)",
            "{",
            f"    {SIG} before, a, b;",
            f"    {X} zero;",
            "    zero_states(&zero);",
            "    /* the old gains at this sample: the torque and d_hat to continue */",
            "    compute(&s->gains, &s->x, in, s->torque_limit, s->anti_windup, &before);",
            *memory,
            f"    match(&s->next, s, in, before.T_M_applied, {d_hat_before});",
            "    s->gains = s->next;",
            "    s->switch_pending = 0;",
            "}",
            "",
            *prototype(f"void {n.base}_init", [f"{S} *s", f"const {G} *gains"]),
            "{",
            "    s->gains = *gains;",
            "    s->next = *gains;",
            "    s->switch_pending = 0;",
            f"    s->torque_limit = {P}_TORQUE_LIMIT;",
            "    s->anti_windup = 1;",
            "    zero_states(&s->x);",
            f"    s->previous.r = {n.R(0.0)};",
            f"    s->previous.theta_M = {n.R(0.0)};",
            f"    s->previous.theta_L = {n.R(0.0)};",
            "    zero_signals(&s->signals);",
            "}",
            "",
            *prototype(f"void {n.base}_reset", [f"{S} *s", f"const {IN} *in", f"{real} torque"]),
            "{",
            f"    {SIG} a;",
            f"    {X} zero;",
            "    zero_states(&zero);",
            "    zero_states(&s->x);",
            "    s->switch_pending = 0;",
            "    s->next = s->gains;",
            *prev_inputs,
            "    s->previous = *in;",
            "    compute(&s->gains, &zero, in, s->torque_limit, s->anti_windup, &a);",
            *remember,
            "    match(&s->gains, s, in, torque, torque);",
            "}",
            "",
            *prototype(f"void {n.base}_switch", [f"{S} *s", f"const {G} *gains"]),
            "{",
            "    s->next = *gains;",
            "    s->switch_pending = 1;",
            "}",
            "",
            *prototype(f"{real} {n.base}_step", [f"{S} *s", f"const {IN} *in"]),
            "{",
            f"    {SIG} *sig = &s->signals;",
            f"    const {G} *g;",
            "    if (s->switch_pending) {",
            "        transfer(s, in);",
            "    }",
            "    g = &s->gains;",
            "    compute(g, &s->x, in, s->torque_limit, s->anti_windup, sig);",
            "    /* the memory at k + 1 (each update reads only its own state) */",
            *steps,
            "    s->previous = *in;",
            "    return limited(sig->T_M, s->torque_limit);",
            "}",
            "",
        ]
    )
    return {f"{n.base}.h": header, f"{n.base}.c": source}
