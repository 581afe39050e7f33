"""Scene files: defaults, overrides, effects switched off, and errors that name the key."""

from __future__ import annotations

import pytest

from compare.scene import SceneError, builtin_scenes, load_scene, resolve


def test_builtin_scenes_resolve_with_the_keys_other_parts_rely_on():
    assert {"default", "quick"} <= set(builtin_scenes())
    scene = load_scene("default")
    # The paper's set-up: hexagonal, LB of 20 small-bubble areas.
    assert scene["foam.kind"] == "hexagonal"
    assert scene["large_bubble.area_ratio"] == 20.0
    for key in (
        "foam.nx",
        "foam.ny",
        "foam.seed",
        "foam.polydispersity",
        "effects.flow.velocity",
        "effects.t1.epsilon",
        "run.duration",
        "run.transient",
        "potts.pixels_per_bubble",
        "potts.temperature",
        "potts.neighbour_order",
        "potts.drive",
    ):
        scene[key]  # noqa: B018  (raises KeyError if absent)


def test_override_changes_one_key_and_the_content_hash():
    base = load_scene("quick")
    faster = load_scene("quick", ["effects.flow.velocity=0.05"])
    assert faster["effects.flow.velocity"] == 0.05
    assert faster["foam.nx"] == base["foam.nx"]
    assert faster.content_hash() != base.content_hash()
    assert load_scene("quick").content_hash() == base.content_hash()


def test_absent_effect_is_absent_and_off_removes_one():
    scene = load_scene(
        "quick", ["effects.t1=off", "effects.flow=off", "run.duration_unit='model_time'"]
    )
    assert not scene.has("effects.t1") and not scene.has("effects.flow")
    assert scene.has("effects.tension")
    # Setting a key of an absent effect switches it on with defaults for the rest.
    on = scene.with_overrides(["effects.t1.epsilon=0.02"])
    assert on["effects.t1.epsilon"] == 0.02 and on["effects.t1.new_length_ratio"] == 1.5


@pytest.mark.parametrize(
    ("override", "named"),
    [
        ("foam.bogus=1", "foam.bogus"),
        ("effects.t1.epsilon=-0.1", "effects.t1.epsilon"),
        ("foam.ny=13", "foam.ny"),
        ("foam.nx=ten", "foam.nx"),
        ("foam.kind='square'", "foam.kind"),
        ("large_bubble.area_ratio=1000", "large_bubble.area_ratio"),
        ("run.transient=10", "run.transient"),
        ("potts.neighbour_order=7", "potts.neighbour_order"),
        ("potts.temperature=-1", "potts.temperature"),
        ("effects.friction.exponent=1.5", "effects.friction.exponent"),
        ("effects.warp.factor=9", "effects.warp"),
    ],
)
def test_bad_values_name_the_key(override, named):
    with pytest.raises(SceneError, match=named.replace(".", r"\.")):
        load_scene("quick", [override])


def test_wrong_type_in_file_is_named(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('[foam]\nnx = "many"\n')
    with pytest.raises(SceneError, match=r"foam\.nx"):
        load_scene(path)


def test_unreadable_and_malformed_files():
    with pytest.raises(SceneError, match="neither a built-in scene"):
        load_scene("/nonexistent/scene.toml")


def test_malformed_toml_is_reported(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[foam\nnx = 3\n")
    with pytest.raises(SceneError, match="not valid TOML"):
        load_scene(path)


def test_resolve_fills_every_model_knob_explicitly():
    scene = resolve({"foam": {"nx": 4, "ny": 4}})
    # Accuracy knobs are explicit keys even when the file is silent, so they can be swept.
    assert scene["vertex.time_step_safety"] > 0
    assert scene["potts.neighbour_order"] == 4
    assert not scene.has("effects.flow")
    assert not scene.has("large_bubble")


def test_flow_length_durations_need_a_flow():
    with pytest.raises(SceneError, match=r"run\.duration_unit"):
        load_scene("quick", ["effects.flow=off"])


def test_flow_length_converts_to_each_models_own_time():
    from compare.api import model_time_scene

    scene = load_scene("quick")
    vertex, per_vertex = model_time_scene(scene, "vertex")
    potts, per_potts = model_time_scene(scene, "potts")
    # One flow length is the time the flow takes to cross one small-bubble size sqrt(A).
    v0 = scene["effects.flow.velocity"]
    assert per_vertex == pytest.approx(scene["foam.bubble_area"] ** 0.5 / v0, rel=1e-12)
    assert per_potts == pytest.approx(scene["potts.pixels_per_bubble"] ** 0.5 / v0, rel=1e-12)
    assert vertex["run.duration"] == pytest.approx(scene["run.duration"] * per_vertex, rel=1e-12)
    assert potts["run.transient"] == pytest.approx(scene["run.transient"] * per_potts, rel=1e-12)
