<?xml version="1.0"?>
<!--
  Project dialect: the single source of the wire contract between companion and sitl.
  It is common.xml (copied verbatim from pymavlink 2.4.50, with standard.xml and minimal.xml)
  plus only what the wire needs and that copy lacks, each as upstream MAVLink defines it (same
  fields, so the same CRC_EXTRA): ESC_STATUS (291), which PX4 streams, and PROTOCOL_VERSION
  (300), which QGroundControl asks for at start-up.
  Regenerate bindings with `python -m mavlink_defs.codegen`.
-->
<mavlink>
  <include>common.xml</include>
  <version>3</version>
  <dialect>0</dialect>
  <enums/>
  <messages>
    <message id="291" name="ESC_STATUS">
      <description>ESC information for higher rate streaming (as in upstream common.xml). The SITL reports true rotor speeds here.</description>
      <field type="uint8_t" name="index">Index of the first ESC in this message. minValue = 0, maxValue = 60, increment = 4.</field>
      <field type="uint64_t" name="time_usec" units="us">Timestamp (time since system boot).</field>
      <field type="int32_t[4]" name="rpm" units="rpm">Reported motor RPM from each ESC (negative for reverse rotation).</field>
      <field type="float[4]" name="voltage" units="V">Voltage measured from each ESC.</field>
      <field type="float[4]" name="current" units="A">Current measured from each ESC.</field>
    </message>
    <message id="300" name="PROTOCOL_VERSION">
      <description>Version and capability of protocol version (as in upstream minimal.xml).</description>
      <field type="uint16_t" name="version">Currently active MAVLink version number * 100: v1.0 is 100, v2.0 is 200, etc.</field>
      <field type="uint16_t" name="min_version">Minimum MAVLink version supported</field>
      <field type="uint16_t" name="max_version">Maximum MAVLink version supported (set to the same value as version by default)</field>
      <field type="uint8_t[8]" name="spec_version_hash">The first 8 bytes (not characters printed in hex!) of the git hash.</field>
      <field type="uint8_t[8]" name="library_version_hash">The first 8 bytes (not characters printed in hex!) of the git hash.</field>
    </message>
  </messages>
</mavlink>
