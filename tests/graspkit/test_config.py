"""configclass helpers, the defaults promised by issue A and rejection of nonsense values."""
from __future__ import annotations

import json
import math

import pytest

import graspkit
from graspkit import (
    MISSING,
    AntipodalSamplerCfg,
    ConfigError,
    ConvexCollisionCheckerCfg,
    GraspGeneratorCfg,
    GripperCollisionCfg,
    configclass,
)


@configclass
class _Inner:
    a: int = 1
    b: float = 2.0


@configclass
class _Outer:
    name: str = "outer"
    inner: _Inner = _Inner()
    items: list = [1, 2]


# --- defaults -----------------------------------------------------------------------------------

def test_antipodal_sampler_defaults():
    c = AntipodalSamplerCfg()
    assert c.n_sample == 20000
    assert c.max_angle == pytest.approx(math.pi / 12)
    assert c.max_length == pytest.approx(0.1)
    assert c.min_length == pytest.approx(0.001)


def test_gripper_collision_defaults():
    c = GripperCollisionCfg()
    assert (c.max_open_length, c.finger_length, c.y_thickness, c.x_thickness, c.root_z_width) == pytest.approx(
        (0.1, 0.08, 0.03, 0.01, 0.08)
    )
    assert c.point_sample_dense == pytest.approx(0.01)
    assert c.max_decomposition_hulls == 16
    assert c.open_check_margin == pytest.approx(0.01)


def test_convex_checker_defaults():
    c = ConvexCollisionCheckerCfg()
    assert c.collision_threshold == 0.0
    assert c.n_query_mesh_samples == 4096
    assert c.debug is False


def test_grasp_generator_defaults():
    c = GraspGeneratorCfg()
    assert c.viser_port == 15531
    assert c.use_largest_connected_component is False
    assert c.antipodal_sampler_cfg == AntipodalSamplerCfg()
    assert c.max_deviation_angle == pytest.approx(math.pi / 12)
    assert c.n_deviated_approach_directions == 4
    assert c.n_top_grasps == 50
    assert c.is_filter_ground_collision is True
    assert (c.angle_cost_weight, c.width_cost_weight, c.distance_cost_weight) == pytest.approx((0.2, 0.2, 0.6))


def test_nested_default_is_not_shared():
    a, b = GraspGeneratorCfg(), GraspGeneratorCfg()
    assert a.antipodal_sampler_cfg is not b.antipodal_sampler_cfg
    x, y = _Outer(), _Outer()
    x.items.append(3)
    assert y.items == [1, 2]


# --- copy / replace / to_dict / validate ---------------------------------------------------------

@pytest.mark.parametrize("method", ["copy", "replace"])
def test_copy_and_replace_change_only_the_copy(method):
    base = GraspGeneratorCfg()
    new = getattr(base, method)(n_top_grasps=7, antipodal_sampler_cfg=AntipodalSamplerCfg(n_sample=123))
    assert isinstance(new, GraspGeneratorCfg)
    assert new.n_top_grasps == 7 and new.antipodal_sampler_cfg.n_sample == 123
    assert base.n_top_grasps == 50 and base.antipodal_sampler_cfg.n_sample == 20000
    assert new.viser_port == base.viser_port


def test_copy_is_deep():
    base = GraspGeneratorCfg()
    new = base.copy()
    assert new == base
    assert new.antipodal_sampler_cfg is not base.antipodal_sampler_cfg
    new.antipodal_sampler_cfg.n_sample = 5
    assert base.antipodal_sampler_cfg.n_sample == 20000


def test_copy_rejects_unknown_fields_and_bad_values():
    with pytest.raises(ConfigError, match="no_such_field"):
        AntipodalSamplerCfg().copy(no_such_field=1)
    with pytest.raises(ConfigError):
        AntipodalSamplerCfg().replace(max_angle=15.0)
    with pytest.raises(ConfigError):
        AntipodalSamplerCfg().copy(min_length=0.2)


def test_to_dict_is_recursive_and_json_serialisable():
    d = GraspGeneratorCfg(antipodal_sampler_cfg=AntipodalSamplerCfg(n_sample=321)).to_dict()
    assert type(d) is dict
    assert type(d["antipodal_sampler_cfg"]) is dict
    assert d["antipodal_sampler_cfg"]["n_sample"] == 321
    assert d["antipodal_sampler_cfg"]["max_angle"] == pytest.approx(math.pi / 12)
    assert d["viser_port"] == 15531
    assert json.loads(json.dumps(d)) == d
    o = _Outer().to_dict()
    assert o == {"name": "outer", "inner": {"a": 1, "b": 2.0}, "items": [1, 2]}


def test_validate_lists_missing_fields_recursively():
    assert _Outer().validate() == []
    assert GraspGeneratorCfg().validate() == []
    assert _Inner(a=MISSING).validate() == ["a"]
    cfg = _Outer(name=MISSING, inner=_Inner(b=MISSING))
    assert sorted(cfg.validate()) == ["inner.b", "name"]
    assert sorted(cfg.validate(prefix="cfg")) == ["cfg.inner.b", "cfg.name"]
    assert graspkit.MISSING is __import__("dataclasses").MISSING


@pytest.mark.parametrize("obj", [42, "cfg", {"a": 1}, _Inner])
def test_validate_and_to_dict_reject_non_configs(obj):
    with pytest.raises(TypeError):
        _Inner.validate(obj)
    with pytest.raises(TypeError):
        _Inner.to_dict(obj)


# --- nonsense values ---------------------------------------------------------------------------

@pytest.mark.parametrize(
    "kwargs",
    [
        dict(max_length=-0.1),
        dict(min_length=-0.001),
        dict(min_length=0.05, max_length=0.05),
        dict(min_length=0.2, max_length=0.1),
        dict(max_angle=15),  # degrees
        dict(max_angle=15.0),
        dict(max_angle=0.0),
        dict(max_angle=-0.1),
        dict(n_sample=0),
        dict(n_sample=-5),
        dict(n_sample=2.5),
        dict(n_sample=True),
        dict(max_length=float("nan")),
        dict(max_length=float("inf")),
        dict(seed="zero"),
    ],
)
def test_antipodal_sampler_cfg_rejects(kwargs):
    with pytest.raises(ConfigError) as info:
        AntipodalSamplerCfg(**kwargs)
    assert isinstance(info.value, ValueError)
    assert "AntipodalSamplerCfg" in str(info.value)


def test_degrees_message_hints_at_radians():
    with pytest.raises(ConfigError, match="radians"):
        AntipodalSamplerCfg(max_angle=15)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(max_open_length=-0.1),
        dict(max_open_length=0.0),
        dict(finger_length=-0.08),
        dict(y_thickness=0.0),
        dict(x_thickness=-0.01),
        dict(root_z_width=0.0),
        dict(point_sample_dense=0.0),
        dict(open_check_margin=-0.001),
        dict(max_decomposition_hulls=0),
        dict(max_decomposition_hulls=2.0),
    ],
)
def test_gripper_collision_cfg_rejects(kwargs):
    with pytest.raises(ConfigError):
        GripperCollisionCfg(**kwargs)


def test_gripper_collision_cfg_accepts_zero_margin():
    assert GripperCollisionCfg(open_check_margin=0.0).open_check_margin == 0.0


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(viser_port=0),
        dict(viser_port=70000),
        dict(viser_port="15531"),
        dict(max_deviation_angle=15),
        dict(max_deviation_angle=-0.1),
        dict(nms_angle=0.0),
        dict(n_deviated_approach_directions=-1),
        dict(n_top_grasps=0),
        dict(angle_cost_weight=-0.2),
        dict(angle_cost_weight=0.0, width_cost_weight=0.0, distance_cost_weight=0.0),
        dict(nms_distance=-0.01),
        dict(antipodal_sampler_cfg={"n_sample": 10}),
    ],
)
def test_grasp_generator_cfg_rejects(kwargs):
    with pytest.raises(ConfigError):
        GraspGeneratorCfg(**kwargs)


@pytest.mark.parametrize("kwargs", [dict(n_query_mesh_samples=0), dict(collision_threshold="0")])
def test_convex_checker_cfg_rejects(kwargs):
    with pytest.raises(ValueError):
        ConvexCollisionCheckerCfg(**kwargs)


def test_classes_reject_wrong_cfg_types(box_mesh):
    v, f = box_mesh
    with pytest.raises(TypeError):
        graspkit.AntipodalSampler(GripperCollisionCfg())
    with pytest.raises(TypeError):
        graspkit.GraspGenerator(v, f, cfg=AntipodalSamplerCfg())
    with pytest.raises(TypeError):
        graspkit.GraspGenerator(v, f, gripper_collision_cfg=GraspGeneratorCfg())
