"""Per-kind dispatch: run the compiled case of a particle's kind.

A scene's particle kinds differ in compile-time values (their physics, spawn
rules, look), so a kernel holds one inlined branch per kind that has a case
and picks one by the particle's kind index at run time
(:meth:`engine.sim.pool.ParticlePool.kind_of`). :func:`dispatch` writes that
chain once for every stage; the same shape picks a surface pattern by its
look index.
"""

import taichi as ti


def _returns_nothing(default) -> bool:
    return default is None


def _returns_tuple(default) -> bool:
    return isinstance(default, tuple)


@ti.func
def dispatch(index, cases: ti.template(), func: ti.template(), args: ti.template() = (),
             default: ti.template() = None):
    """Run ``func(case, *args)`` for the case whose index equals ``index``; return its result.

    Args:
        index: an i32 value, a kind (or look) index.
        cases: a static sequence of (index, case) pairs with distinct indices;
            a case is any compile-time value ``func`` takes first (a kind's
            compiled physics, its spawn rules, its look).
        func: a ``@ti.func`` ``func(case, *args)``; branches are inlined.
        args: a tuple of further arguments, passed as they stand.
        default: ``None`` where ``func`` returns nothing; else what the call
            returns where no case matches, which gives the result's shape: a
            value, or a tuple of values for a ``func`` that returns a tuple.

    Only the matching branch runs; an index without a case runs nothing.
    """
    if ti.static(_returns_nothing(default)):
        for k, case in ti.static(cases):
            if index == k:
                func(case, *args)
    elif ti.static(_returns_tuple(default)):
        # One variable a value; the tuple itself is a Python value and cannot be assigned to.
        out = [ti.lang.impl.expr_init(d) for d in ti.static(default)]
        for k, case in ti.static(cases):
            if index == k:
                got = func(case, *args)
                for m in ti.static(range(len(default))):
                    out[m] = got[m]
        return out  # a list of the variables: unpacked as a tuple would be
    else:
        out = default
        for k, case in ti.static(cases):
            if index == k:
                out = func(case, *args)
        return out
