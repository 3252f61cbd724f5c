<?xml version="1.0"?>
<!--
  Project dialect: the single source of the wire contract between companion and sitl.
  common.xml, standard.xml and minimal.xml are copied verbatim from mavlink/mavlink at
  51a47ee9aed1216532f2eefbfe8d260a2e3cabcc (2026-02-25), the revision PX4 main 02e73e3b pins as
  its mavlink submodule, so a current PX4 sends nothing the companion cannot decode.
  This file adds only what that common.xml lacks. Today that is nothing: ESC_STATUS (291) and
  PROTOCOL_VERSION (300), once added here, are upstream now, and SET_ACTUATOR_CONTROL_TARGET
  (139, the legacy PX4 <= v1.13 actuator profile) is still in upstream common.xml. Should upstream
  drop msg 139, add it back here exactly as it was (same fields, so the same CRC_EXTRA); a test
  (tests/contract/test_dialect_px4.py) fails first.
  Regenerate bindings with `python -m mavlink_defs.codegen`.
-->
<mavlink>
  <include>common.xml</include>
  <version>3</version>
  <dialect>0</dialect>
  <enums/>
  <messages/>
</mavlink>
