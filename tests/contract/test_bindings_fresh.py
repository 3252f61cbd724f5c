"""The generated bindings match the dialect XML (fails when someone edits one without the other)."""

from mavlink_defs import codegen


def test_generated_bindings_are_fresh():
    problems = codegen.check()
    assert not problems, "; ".join(problems) + " — run python -m mavlink_defs.codegen"


def test_dialect_has_the_messages_the_wire_needs():
    from mavlink_defs.mav import mav
    for mid in (139, 82, 331, 291, 76, 77, 0, 1, 245, 148):
        assert mid in mav.mavlink_map, mid
