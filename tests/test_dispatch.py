"""The per-kind dispatch (:func:`engine.sim.kinds.dispatch`): only the matching case runs, and an
index without a case returns the default, whatever shape the result has."""

import numpy as np
import taichi as ti

from engine.sim.kinds import dispatch


@ti.data_oriented
class Cases:
    """Cases for kind indices 0 and 2 (1 and 3 have none), each a compile-time float."""

    def __init__(self):
        self.cases = ((0, 1.0), (2, 3.0))
        self.written = ti.field(ti.f32, 4)
        self.results = ti.field(ti.f32, (4, 5))

    @ti.func
    def pair(self, case: ti.template(), x: ti.f32, y: ti.f32):
        return ti.math.vec3(x + case, y * case, 1.0), ti.static(int(case)) + 10

    @ti.func
    def scaled(self, case: ti.template(), x: ti.f32) -> ti.f32:
        return x * case

    @ti.func
    def write(self, case: ti.template(), i: ti.i32):
        self.written[i] = case

    @ti.kernel
    def run(self):
        for i in range(4):
            v, n = dispatch(i, self.cases, self.pair, (1.5, 2.0), (ti.math.vec3(-1.0), -1))
            s = dispatch(i, self.cases, self.scaled, (1.5,), -2.0)
            dispatch(i, self.cases, self.write, (i,))
            self.results[i, 0], self.results[i, 1], self.results[i, 2] = v[0], v[1], v[2]
            self.results[i, 3], self.results[i, 4] = ti.f32(n), s


def test_dispatch_runs_the_matching_case_and_returns_the_default_elsewhere():
    cases = Cases()
    cases.written.fill(-3.0)
    cases.run()
    np.testing.assert_array_equal(cases.results.to_numpy(), np.array([
        [2.5, 2.0, 1.0, 11.0, 1.5],     # case 1.0: (x + 1, y * 1, 1), 1 + 10, x * 1
        [-1.0, -1.0, -1.0, -1.0, -2.0],  # no case: the defaults
        [4.5, 6.0, 1.0, 13.0, 4.5],     # case 3.0
        [-1.0, -1.0, -1.0, -1.0, -2.0],
    ], np.float32))
    np.testing.assert_array_equal(cases.written.to_numpy(), [1.0, -3.0, 3.0, -3.0])  # untouched without a case
