"""Schema generation and jsonify over the whole dialect (random values, NaN floats)."""

from __future__ import annotations

import json

import jsonschema
import pytest

from mavlink_defs.mav import mav
from mavlink_defs.recording.jsonify import dumps_message, jsonify, jsonable
from mavlink_defs.recording.schema import field_specs, message_schema
from mavlink_defs.recording.synthetic import all_message_classes, random_message


def test_every_message_type_validates_against_its_schema(rng, packer):
    """Each dialect message, random values incl. NaN/Inf and int extremes, 3 draws each,
    both as constructed (pre-pack) and as parsed from the wire."""
    classes = all_message_classes()
    assert len(classes) > 200  # the whole common.xml + project dialect
    checked = 0
    for cls in classes:
        validator = jsonschema.Draft202012Validator(message_schema(cls))
        validator.check_schema(validator.schema)
        for _ in range(3):
            msg = random_message(cls, rng, nan_fraction=0.3)
            frame = msg.pack(packer)
            parsed = packer.decode(bytearray(frame))
            assert type(parsed) is cls
            for m in (msg, parsed):
                data = json.loads(dumps_message(m))
                validator.validate(data)
                assert data["_sysid"] == 1 and data["_compid"] == 1
                checked += 1
    assert checked == 6 * len(classes)


def test_schema_types():
    s = message_schema("SET_ATTITUDE_TARGET")
    props = s["properties"]
    assert props["q"]["type"] == "array" and props["q"]["minItems"] == props["q"]["maxItems"] == 4
    assert props["q"]["items"]["type"] == ["number", "null"]
    assert props["thrust"]["type"] == ["number", "null"]
    assert (props["target_system"]["minimum"], props["target_system"]["maximum"]) == (0, 255)
    assert (props["time_boot_ms"]["minimum"], props["time_boot_ms"]["maximum"]) == (0, 2**32 - 1)
    assert s["additionalProperties"] is False
    assert set(s["required"]) == {"_sysid", "_compid", *mav.MAVLink_set_attitude_target_message.fieldnames}
    st = message_schema("STATUSTEXT")["properties"]
    assert st["text"]["type"] == "string"
    imu = message_schema(mav.MAVLink_scaled_imu_message)["properties"]
    assert (imu["xacc"]["minimum"], imu["xacc"]["maximum"]) == (-(2**15), 2**15 - 1)


def test_schema_rejects_wrong_values():
    """The schemas are not vacuous: out-of-range ints, NaN-as-string, missing fields fail."""
    v = jsonschema.Draft202012Validator(message_schema("HEARTBEAT"))
    good = {"_sysid": 1, "_compid": 1, "type": 2, "autopilot": 12, "base_mode": 0,
            "custom_mode": 0, "system_status": 4, "mavlink_version": 3}
    v.validate(good)
    for bad in ({**good, "type": 256}, {**good, "custom_mode": -1}, {**good, "extra": 1},
                {k: x for k, x in good.items() if k != "type"}):
        with pytest.raises(jsonschema.ValidationError):
            v.validate(bad)
    va = jsonschema.Draft202012Validator(message_schema("ATTITUDE"))
    with pytest.raises(jsonschema.ValidationError):
        va.validate({"_sysid": 1, "_compid": 1, "time_boot_ms": 0, "roll": "NaN", "pitch": 0.0,
                     "yaw": 0.0, "rollspeed": 0.0, "pitchspeed": 0.0, "yawspeed": 0.0})


def test_field_specs_reconcile_wire_order():
    """array_lengths is in wire order, fieldtypes in XML order: the specs pair them right."""
    specs = {s.name: s for s in field_specs(mav.MAVLink_param_value_message)}
    assert specs["param_id"].kind == "char" and specs["param_id"].array_length == 16
    assert specs["param_type"].array_length == 0 and specs["param_value"].kind == "float"
    specs = {s.name: s for s in field_specs(mav.MAVLink_hil_actuator_controls_message)}
    assert specs["controls"].array_length == 16 and specs["flags"].mav_type == "uint64_t"


def test_jsonify_values(packer):
    m = mav.MAVLink_param_value_message(b"MPC_XY_P", 0.95, 9, 100, 3)
    parsed = packer.decode(bytearray(m.pack(packer)))
    d = jsonify(parsed)
    assert d["param_id"] == "MPC_XY_P" and d["param_index"] == 3
    assert abs(d["param_value"] - 0.95) < 1e-7  # float32 on the wire
    import numpy as np
    t = mav.MAVLink_set_attitude_target_message(np.uint32(5), 1, 1, 0, np.array([1.0, 0.0, np.nan, 0.0]),
                                                0.0, 0.0, 0.0, np.float32(0.5))
    d = jsonify(t)
    assert d["q"] == [1.0, 0.0, None, 0.0] and d["thrust"] == 0.5 and type(d["time_boot_ms"]) is int
    json.dumps(d, allow_nan=False)
    with pytest.raises(TypeError):
        jsonify(object())


def test_jsonable():
    import numpy as np
    assert jsonable({"a": np.array([[1, 2], [3, 4]]), 3: (np.nan, float("inf")), "b": b"x\x00y"}) == \
        {"a": [[1, 2], [3, 4]], "3": [None, None], "b": "x"}
