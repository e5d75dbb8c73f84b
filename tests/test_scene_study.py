"""``ember report --preset``: a scene's networks against a finer reference, the error falling with the
substeps, and the recommendation within the tolerance."""

import math

import pytest

from engine import ParticleKind, Pin, Scene, SpringLayer, rope
from engine.app.cli import main
from engine.build.stability import resolve_substeps
from engine.errors import EmberError
from engine.render.looks import Hidden
from engine.report import scene_study


def small_rope() -> Scene:
    """Ten links of a soft rope (k = 2000 N/m, 0.2 kg) swinging from a pin at 24 fps."""
    cord = rope("cord", start=(0.0, 2.0, 0.0), end=(0.8, 1.4, 0.0), segments=10, mass=0.2,
                stretch=SpringLayer(stiffness=2000.0, damping=0.1), pins=(Pin((0,)),), look=Hidden())
    return Scene(name="small_rope", description="", kinds=(ParticleKind("cord", look=Hidden()),), emitters=(),
                 networks=(cord,), capacity=cord.node_count, fps=24.0, substeps=4)


def test_the_error_falls_with_the_substeps_and_the_recommendation_keeps_the_tolerance(tmp_path):
    scene = small_rope()
    runs, reference = scene_study.study(scene, 6, None, log=lambda line: None,
                                        integrators=("symplectic-euler", "velocity-verlet"))
    assert reference == scene_study.REFERENCE_FACTOR * max(r.substeps for r in runs)
    auto = resolve_substeps(scene, "symplectic-euler", "auto").substeps
    for name in ("symplectic-euler", "velocity-verlet"):
        # From the substeps auto chooses on, inside the stability bound, the runs stay finite and converge:
        # the largest error shrinks from there to four times as many substeps (half as many is past the
        # bound, auto's safety factor being 0.8, and may blow up).
        errors = [r.max_error for r in sorted((r for r in runs if r.integrator == name and r.substeps >= auto),
                                              key=lambda r: r.substeps)]
        assert len(errors) == 3 and all(math.isfinite(e) for e in errors), (name, errors)
        assert errors[-1] < errors[0] / 2, (name, errors)
    for r in runs:
        assert r.rms_error <= r.max_error
    tolerance = sorted(r.max_error for r in runs)[len(runs) // 2]  # half the runs are within it
    best = scene_study.recommend(runs, tolerance)
    assert best.max_error <= tolerance
    assert best.ms_per_frame == min(r.ms_per_frame for r in runs if r.max_error <= tolerance)
    assert scene_study.recommend(runs, min(r.max_error for r in runs) / 10) is None  # none is within it
    # The line ends with the render options that choose the recommendation; the files are beside it.
    line = scene_study.write(scene, runs, reference, 6, tolerance, tmp_path, source="my_rope.py")
    assert line.endswith(f"ember render my_rope.py --integrator {best.integrator} --substeps {best.substeps}")
    assert all((tmp_path / f"small_rope.{suffix}").is_file() for suffix in ("csv", "md", "png"))


def test_tolerances_read_as_lengths():
    assert scene_study.parse_tolerance("1mm") == pytest.approx(1e-3)
    assert scene_study.parse_tolerance("0.5 cm") == pytest.approx(5e-3)
    assert scene_study.parse_tolerance("0.002") == pytest.approx(2e-3)
    with pytest.raises(EmberError, match="a length such as 1mm"):
        scene_study.parse_tolerance("fast")
    with pytest.raises(EmberError, match="positive length"):
        scene_study.parse_tolerance("-1mm")


def test_a_scene_without_networks_or_gravitation_is_refused_in_one_line(tmp_path, capsys):
    assert main(["report", "--preset", "fountain", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "fountain has no spring network and no gravitation" in err and err.count("\n") == 1
