<?xml version="1.0" encoding="UTF-8"?>
<fmiBuildDescription fmiVersion="3.0">

  <BuildConfiguration modelIdentifier="dc_motor_fmi3">
    <SourceFileSet language="C99">
      <SourceFile name="dc_motor_fmi3.c"/>
    </SourceFileSet>
  </BuildConfiguration>

</fmiBuildDescription>
