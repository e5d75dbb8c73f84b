"""Bad input, from the command line and the Python API: one line per problem, exit code 2, nothing written."""

import math
import subprocess
import sys
import textwrap

import pytest

import engine
from engine import (
    Air,
    Burst,
    Camera,
    Curve,
    Emitter,
    InCone,
    ParticleKind,
    Plane,
    Scene,
    SphereCollider,
    Sprite,
    Uniform,
)
from engine.app.cli import main
from engine.errors import EffectError, EmberError, UnknownParameter
from engine.scene.params import apply_overrides

# (arguments, expected message, exit code). Each fails before Taichi starts.
CLI_BAD_INPUTS = [
    (["render", "fireworks", "--set", "capacity=0"], "--set capacity=0: capacity must be >= 1, got 0", 2),
    (["render", "fireworks", "--set", "fps=0"], "fps must be > 0", 2),
    (["render", "fireworks", "--set", "substeps=0"], "substeps must be >= 1", 2),
    (["render", "fireworks", "--set", "fps=1e9"], "dt = 1 / (fps · substeps) must be at least", 2),
    (["render", "fireworks", "--set", "kinds.spark.mass=-1"], "spark.mass must be > 0, got -1", 2),
    (["render", "fireworks", "--set", "kinds.spark.mass=Uniform(-1, 1)"], "spark.mass must be > 0", 2),
    (["render", "fireworks", "--set", "kinds.spark.mass=nan"], "must be finite, got nan", 2),
    (["render", "fireworks", "--set", "gravity=0,inf,0"], "gravity[1] must be finite, got inf", 2),
    (["render", "fireworks", "--set", "air.wind=nan,0,0"], "air.wind[0] must be finite", 2),
    (["render", "fireworks", "--set", "kinds.spark.size=-0.1"], "spark.size must be >= 0", 2),
    (["render", "fireworks", "--set", "kinds.rocket.lifespan=Uniform(-1, 1)"], "rocket.lifespan must be >= 0", 2),
    (["render", "fireworks", "--set", "emitters.launcher.rate=-5"], "emitter.rate must be >= 0", 2),
    (["render", "fireworks", "--set", "emitters.launcher.rate=1e12"], "emitter.rate must be at most", 2),
    (["render", "fireworks", "--set", "kinds.spark.trails.0.rate=0"], "trail.rate must be > 0", 2),
    (["render", "fireworks", "--set", "kinds.rocket.on_death.0.count=-1"], "spawn.count must be >= 0", 2),
    (["render", "fountain", "--set", "colliders.ground.elasticity=1.5"], "plane.elasticity must be in [0, 1]", 2),
    (["render", "fountain", "--set", "colliders.ground.friction=-0.1"], "plane.friction must be in [0, 1]", 2),
    (["render", "fireworks", "--set", "kinds.ember.look.flash=2"], "Sprite.flash must be in [0, 1]", 2),
    (["render", "fireworks", "--set", "camera.fov=200"], "camera.fov must be below 179", 2),
    (["render", "fireworks", "--set", "kinds.spark.collides='yes'"], "spark.collides must be true or false", 2),
    (["render", "fireworks", "--set", "capacity=1e6"], "capacity must be an integer", 2),
    (["render", "fireworks", "--set", "capcity=5000"], "unknown parameter 'capcity'; did you mean 'capacity'?", 2),
    (["render", "fireworks", "--set", "kinds.rocket.lifspan=1"], "did you mean 'kinds.rocket.lifespan'?", 2),
    (["render", "fireworks", "--set", "emitters.launchr.rate=1"], "did you mean 'emitters.launcher.rate'?", 2),
    (["render", "fireworks", "--set", "capacity"], "--set expects KEY=VALUE", 2),
    (["render", "fireworks", "--set", "capacity=Unifrom(1, 2)"], "unknown spec 'Unifrom'; did you mean 'Uniform'?",
     2),
    (["render", "fireworks", "--set", "kinds.spark.name=x"], "cannot be overridden", 2),
    (["render", "fireworks", "--config", "missing.toml"], "no config file at missing.toml", 2),
    (["render", "fireworks", "--set", "capacity=2000000000", "--arch", "cpu"], "GiB of host memory is available",
     2),
    (["render", "fireworks", "--checkpoint-every", "0"], "checkpoint-every must be at least 1", 2),
    (["render", "fireworks", "--resume", "--overwrite"], "choose one", 2),
    (["render", "fireworks", "--resume", "--out", "nothing_here"], "nothing to resume in nothing_here/", 2),
    (["render", "fireworks", "--threads", "0"], "threads must be at least 1", 2),
    (["render", "fireworks", "--fps", "nan"], "fps must be in (0, 1000]", 2),
    (["show", "fireworks", "--set", "capacity=-1"], "capacity must be >= 1", 2),
]


@pytest.mark.parametrize("args, message, code", CLI_BAD_INPUTS, ids=[" ".join(a[1:]) for a, _, _ in CLI_BAD_INPUTS])
def test_cli_bad_input_table(args, message, code, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(args) == code
    captured = capsys.readouterr()
    assert captured.err.startswith("error: ") and message in captured.err
    assert captured.err.count("\n") == 1, "one line"
    assert "Traceback" not in captured.err and captured.out == ""
    assert list(tmp_path.iterdir()) == [], "nothing written"


def test_every_problem_gets_its_own_line(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code = main(["render", "fireworks", "--frames", "0", "--size", "big", "--set", "capacity=0",
                 "--set", "kinds.spark.mas=1", "--checkpoint-every", "-2"])
    assert code == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 5 and all(line.startswith("error: ") for line in lines)
    assert any("frames must be at least 1" in line for line in lines)
    assert any("size must look like" in line for line in lines)
    assert any("capacity must be >= 1" in line for line in lines)
    assert any("did you mean 'kinds.spark.mass'" in line for line in lines)
    assert list(tmp_path.iterdir()) == []


def test_a_bad_config_file_is_reported_by_name(tmp_path, capsys, monkeypatch):
    (tmp_path / "shot.toml").write_text("[emitters.launcher]\nrate = -3\n[kinds.spark]\nmas = 1\n")
    monkeypatch.chdir(tmp_path)
    assert main(["render", "fireworks", "--config", "shot.toml"]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert lines == ["error: shot.toml emitters.launcher.rate=-3: emitter.rate must be >= 0, got -3",
                     "error: shot.toml: unknown parameter 'kinds.spark.mas'; did you mean 'kinds.spark.mass'?"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shot.toml"]


def test_an_output_folder_with_frames_is_refused_untouched(tmp_path, capsys):
    out = tmp_path / "shots"
    out.mkdir()
    for index in range(3):
        (out / f"frame_{index:04d}.png").write_bytes(b"earlier")
    assert main(["render", "fireworks", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "already holds 3 frames" in err and "--overwrite" in err
    assert sorted(p.read_bytes() for p in out.iterdir()) == [b"earlier"] * 3


# --- the Python API --------------------------------------------------------------


def scene(**changes) -> Scene:
    base = dict(name="s", description="", kinds=(ParticleKind("p"),), emitters=(Emitter("p", rate=10.0),))
    return Scene(**{**base, **changes})


API_BAD_INPUTS = [
    (lambda: scene(capacity=0), "capacity must be >= 1, got 0"),
    (lambda: scene(capacity=2.5), "capacity must be an integer"),
    (lambda: scene(fps=-30.0), "fps must be > 0"),
    (lambda: scene(fps=math.nan), "fps must be finite"),
    (lambda: scene(gravity=(0.0, math.inf, 0.0)), "gravity[1] must be finite"),
    (lambda: scene(seed=2**32), "seed must be <="),
    (lambda: ParticleKind("p", mass=-1.0), "p.mass must be > 0, got -1"),
    (lambda: ParticleKind("p", mass=0.0), "p.mass must be > 0, got 0"),
    (lambda: ParticleKind("p", mass=Uniform(0.0, 1.0)), "p.mass must be > 0"),
    (lambda: ParticleKind("p", mass=math.nan), "must be finite"),
    (lambda: ParticleKind("p", size=Uniform(-1.0, 1.0)), "p.size must be >= 0"),
    (lambda: ParticleKind("p", lifespan=-2.0), "p.lifespan must be >= 0"),
    (lambda: ParticleKind("p", collides="yes"), "p.collides must be true or false"),
    (lambda: ParticleKind("p", lifspan=1.0), "ParticleKind has no parameter 'lifspan'; did you mean 'lifespan'?"),
    (lambda: Emitter("p", rat=10.0), "did you mean 'rate'?"),
    (lambda: ParticleKind("spray", color=(0.7, 0.8)), "spray.color must be three numbers, got 2"),
    (lambda: ParticleKind("drop", look=Sprite(size_over_life=Curve(((0.0, 1.0), (1.0, 0.0))))),
     "drop.look.size_over_life runs over the particle's life, but drop has no lifespan: give it one"),
    (lambda: ParticleKind("drop", look=Sprite(flash=0.2)), "drop.look.flash runs over the particle's life"),
    (lambda: ParticleKind("spray", size=(1.0, 2.0)), "spray.size must be a number, got (1.0, 2.0)"),
    (lambda: ParticleKind("p", intensity=2.0),
     "ParticleKind has no parameter 'intensity'; it belongs to the look: look=Sprite(intensity=...)"),
    (lambda: Emitter("p", rate=-1.0), "emitter.rate must be >= 0"),
    (lambda: Emitter("p", rate=math.inf), "emitter.rate must be finite"),
    (lambda: Emitter("p", bursts=(Burst(0.0, -1),)), "burst.count must be >= 0"),
    (lambda: Plane(elasticity=1.5), "plane.elasticity must be in [0, 1]"),
    (lambda: SphereCollider(friction=2.0), "sphere.friction must be in [0, 1]"),
    (lambda: Plane(elastcity=0.5), "did you mean 'elasticity'?"),
    (lambda: Sprite(intensity=-1.0), "Sprite.intensity must be >= 0"),
    (lambda: Camera(fov=math.inf), "camera.fov must be finite"),
    (lambda: InCone(half_angle=200.0), "at most 180 degrees"),
    (lambda: Uniform(2.0, 1.0), "must not exceed"),
    (lambda: Uniform(0.0, math.nan), "must be finite"),
    (lambda: Air(density=-1.0), "air.density must be >= 0"),
    (lambda: engine.build(scene(), 0, 36), "width must be between 1 and 16384 pixels, got 0"),
    (lambda: engine.build(scene(), 64, 36.5), "height must be an integer number of pixels"),
    (lambda: engine.build(scene(), 64, 36, seed=-1), "seed must be an integer in [0, 2^32)"),
    (lambda: engine.build("fireworks", 64, 36), "build needs a Scene, got str"),
    (lambda: engine.build(scene(capacity=2**31 - 1), 64, 36), "GiB of host memory is available"),
    (lambda: apply_overrides(scene(), {"capcity": 5}), "did you mean 'capacity'?"),
    # An emitter is named as --set names it (emitters.NAME, or its index without a name), with the nearest kind.
    (lambda: scene(emitters=(Emitter("pp", rate=1.0, name="lip"),)),
     "emitters.lip refers to unknown particle kind 'pp'; did you mean 'p'? known: p"),
    (lambda: scene(emitters=(Emitter("p", rate=1.0), Emitter("mist", rate=1.0))),
     "emitters.1 refers to unknown particle kind 'mist'; known: p"),
    (lambda: apply_overrides(scene(), {"emitters.0.rate": "nan"}), "emitter.rate must be finite"),
    (lambda: apply_overrides(scene(), {"kinds.p.mass": -1.0}), "p.mass must be > 0"),
]


@pytest.mark.parametrize("make, message", API_BAD_INPUTS, ids=[m for _, m in API_BAD_INPUTS])
def test_api_bad_input_table(make, message, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(EmberError) as caught:
        make()
    assert message in str(caught.value) and "\n" not in str(caught.value)
    assert list(tmp_path.iterdir()) == [], "nothing written"


def test_nan_and_inf_are_refused_in_every_number_of_every_preset():
    import numpy as np

    from engine.app.discovery import load_scene, preset_names
    from engine.scene.params import Override, names, value_at

    checked = 0
    for preset in preset_names():
        base = load_scene(preset)
        for key in names(base):
            value = value_at(base, key)
            numeric = (isinstance(value, (int, float)) or isinstance(value, np.ndarray) and value.dtype.kind == "f"
                       or isinstance(value, tuple) and value and all(isinstance(v, (int, float)) for v in value))
            if not numeric or isinstance(value, bool) or isinstance(value, tuple) and any(
                    isinstance(v, bool) for v in value):
                continue
            width = len(value) if isinstance(value, tuple) else 1
            for word in ("nan", "inf", "-inf"):
                if key.endswith(".stop") and word == "inf":
                    continue  # an emitter that never stops
                with pytest.raises(EmberError):
                    apply_overrides(base, [Override(key, ",".join([word] * width), "--set")])
                checked += 1
    assert checked > 500


def test_unknown_keywords_are_still_type_errors():
    with pytest.raises(TypeError):
        ParticleKind("p", lifspan=1.0)
    assert issubclass(UnknownParameter, TypeError) and issubclass(UnknownParameter, EmberError)


def test_a_refused_build_leaves_nothing_half_made():
    with pytest.raises(EmberError, match="needs about"):
        engine.build(scene(capacity=2**31 - 1), 64, 36)
    world = engine.build(scene(capacity=16), 16, 9)
    for _ in range(6):
        world.step()
    world.pool.check_invariants()
    assert world.stats()["alive"] > 0


# --- user effect modules ----------------------------------------------------------


def write_effect(directory, body):
    path = directory / "my_effect.py"
    path.write_text(textwrap.dedent(body))
    return path


BROKEN_EFFECTS = [
    ("""
     '''A broken effect.'''
     import engine
     COLOURS = undefined_name
     """, "failed to load: NameError: name 'undefined_name' is not defined", "line 4", "COLOURS = undefined_name"),
    ("""
     '''A broken effect.'''
     def scene(:
     """, "failed to load: SyntaxError", "line 3", "def scene(:"),
    ("""
     '''A broken effect.'''
     from engine import Emitter, ParticleKind, Scene

     def scene():
         spark = ParticleKind("spark", mass=-1.0)
         return Scene(name="mine", description="", kinds=(spark,), emitters=(Emitter("spark", rate=1.0),))
     """, "failed in scene(): EmberError: spark.mass must be > 0, got -1", "line 6, in scene",
     'spark = ParticleKind("spark", mass=-1.0)'),
    ("""
     '''A broken effect.'''
     def scene():
         return 1 / 0
     """, "failed in scene(): ZeroDivisionError: division by zero", "line 4, in scene", "return 1 / 0"),
    # The Scene finds the unknown kind, but the message names the emitter's own line.
    ("""
     '''A broken effect.'''
     from engine import Emitter, ParticleKind, Scene

     def scene():
         mist = ParticleKind("mist")
         lip = Emitter("mists", rate=5.0, name="lip")
         return Scene(name="mine", description="", kinds=(mist,), emitters=(lip,))
     """, "failed in scene(): EmberError: emitters.lip (my_effect.py, line 7) refers to unknown particle kind "
          "'mists'; did you mean 'mist'? known: mist", "line 8, in scene", "return Scene("),
]


@pytest.mark.parametrize("body, message, where, code_line", BROKEN_EFFECTS,
                         ids=["load", "syntax", "spec", "scene", "named line"])
def test_errors_in_a_user_effect_show_its_own_traceback(body, message, where, code_line, tmp_path, capsys,
                                                       monkeypatch):
    path = write_effect(tmp_path, body)
    monkeypatch.chdir(tmp_path)
    assert main(["render", "./my_effect.py", "--arch", "cpu"]) == 2
    err = capsys.readouterr().err
    *trace, last = err.rstrip("\n").splitlines()
    assert last.startswith("error: effect file my_effect.py ") and message in last
    assert where in err and code_line in err, "the user's own line is shown"
    assert "engine/" not in err, "only the user's frames, not the engine's"
    assert "ember_user_effect_my_effect" not in sys.modules, "nothing of the module stays loaded"
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name], "no __pycache__, no frames"


def test_a_user_effect_loads_by_path_and_can_import_beside_it(tmp_path):
    (tmp_path / "palette.py").write_text("HOT = (1.0, 0.5, 0.2)\n")
    write_effect(tmp_path, """
        '''Mine: a fountain of hot sparks.'''
        from dataclasses import dataclass
        from engine import Emitter, ParticleKind, Scene
        from palette import HOT

        @dataclass
        class Settings:
            rate: float = 50.0

        def scene():
            spark = ParticleKind("spark", lifespan=1.0, color=HOT)
            return Scene(name="mine", description=__doc__, kinds=(spark,),
                         emitters=(Emitter("spark", rate=Settings().rate),), capacity=100)
        """)
    from engine.app.discovery import load_scene

    loaded = load_scene(str(tmp_path / "my_effect.py"))
    assert loaded.name == "mine" and loaded.emitters[0].rate == 50.0
    assert str(tmp_path) not in sys.path


def test_a_broken_effect_exits_2_from_the_shell(tmp_path):
    write_effect(tmp_path, "'''Broken.'''\nraise RuntimeError('my own mistake')\n")
    result = subprocess.run([sys.executable, "-m", "engine", "render", "./my_effect.py", "--frames", "1"],
                            cwd=tmp_path, capture_output=True, text=True)
    assert result.returncode == 2
    assert 'File "my_effect.py", line 2, in <module>' in result.stderr
    assert result.stderr.rstrip().endswith("error: effect file my_effect.py failed to load: RuntimeError: my own "
                                           "mistake")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["my_effect.py"]


def test_effect_error_carries_the_traceback(tmp_path):
    from engine.app.discovery import load_scene

    path = write_effect(tmp_path, "'''Broken.'''\ndef scene():\n    raise ValueError('bad')\n")
    with pytest.raises(EffectError) as caught:
        load_scene(str(path))
    assert "raise ValueError('bad')" in caught.value.details
    assert str(caught.value).count("\n") == 0
