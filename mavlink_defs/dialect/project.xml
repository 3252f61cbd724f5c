<?xml version="1.0"?>
<!--
  Project dialect: the single source of the wire contract between companion and sitl.
  It is common.xml (copied verbatim from pymavlink 2.4.50, with standard.xml and minimal.xml)
  plus only what the wire needs and that copy lacks: ESC_STATUS (291), which PX4 streams and
  upstream common.xml defines, but pymavlink 2.4.50's common.xml does not carry.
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
  </messages>
</mavlink>
