<?xml version="1.0" encoding="UTF-8"?>
<!-- can_ecu_fmi3: a virtual ECU as an FMI-LS-BUS 1.0 CAN Network FMU (low-cut: Network Abstraction layer),
     written for hil. One CAN terminal "CanChannel": it sends a heartbeat frame every heartbeat_period
     (id heartbeat_id, its counter in the first two bytes) and answers each request frame (id request_id)
     with a response (id response_id, every byte of the request plus 1). It counts what the bus
     simulation tells it: confirmations, arbitration losses, bus errors, format errors, its last status. It
     configures its arbitration lost behaviour at start (arbitration_lost_behavior). At malformed_at it
     puts an operation no bus simulation can read (a CAN Transmit of 9 bytes) into its Tx buffer.
     See sources/can_ecu_fmi3.c for what it refuses. -->
<fmiModelDescription fmiVersion="3.0" modelName="can_ecu" description="FMI-LS-BUS CAN node: heartbeat and request/response"
    generationTool="hil (fmus/can_ecu)" instantiationToken="{0c6c1f1e-2b7e-4d8a-9a3e-5ad0ecc0a001}"
    variableNamingConvention="structured">
  <CoSimulation modelIdentifier="can_ecu_fmi3" canHandleVariableCommunicationStepSize="true" hasEventMode="true"/>
  <UnitDefinitions><Unit name="s"><BaseUnit s="1"/></Unit></UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="frames sent and received"/>
    <Category name="logStatusError" description="errors: a terminal variable used out of turn"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="0.1" stepSize="1e-3"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" description="time"/>
    <Binary name="CanChannel.Rx_Data" valueReference="1" causality="input" variability="discrete" initial="exact"
        maxSize="2048" clocks="3" mimeType="application/org.fmi-standard.fmi-ls-bus.can; version=&quot;1.0.0&quot;">
      <Start value=""/>
    </Binary>
    <Binary name="CanChannel.Tx_Data" valueReference="2" causality="output" variability="discrete" initial="calculated"
        maxSize="2048" clocks="4" mimeType="application/org.fmi-standard.fmi-ls-bus.can; version=&quot;1.0.0&quot;"/>
    <Clock name="CanChannel.Rx_Clock" valueReference="3" causality="input" intervalVariability="triggered" description="operations for the FMU"/>
    <Clock name="CanChannel.Tx_Clock" valueReference="4" causality="output" intervalVariability="triggered" description="operations from the FMU"/>
    <Int32 name="heartbeat_id" valueReference="10" causality="parameter" variability="fixed" start="768" description="0x300"/>
    <Float64 name="heartbeat_period" valueReference="11" causality="parameter" variability="fixed" start="0.01" unit="s" description="0: no heartbeat"/>
    <Int32 name="request_id" valueReference="12" causality="parameter" variability="fixed" start="784" description="0x310"/>
    <Int32 name="response_id" valueReference="13" causality="parameter" variability="fixed" start="785" description="0x311"/>
    <Float64 name="malformed_at" valueReference="14" causality="parameter" variability="fixed" start="-1" unit="s" description="when to put a malformed operation in the Tx buffer (-1: never)"/>
    <Int32 name="heartbeat_length" valueReference="16" causality="parameter" variability="fixed" start="8" min="1" max="8" description="bytes of the heartbeat frame"/>
    <Int32 name="arbitration_lost_behavior" valueReference="17" causality="parameter" variability="fixed" start="1" min="1" max="2" description="configured at start: 1 buffer and retransmit, 2 discard and notify"/>
    <Int32 name="baudrate" valueReference="15" causality="parameter" variability="fixed" start="500000" description="configured at start (bit/s)"/>
    <Int32 name="sent" valueReference="20" causality="output" variability="discrete" initial="exact" start="0" description="CAN Transmit operations put out"/>
    <Int32 name="received" valueReference="21" causality="output" variability="discrete" initial="exact" start="0" description="CAN Transmit operations received"/>
    <Int32 name="answered" valueReference="22" causality="output" variability="discrete" initial="exact" start="0" description="requests answered"/>
    <Int32 name="confirmed" valueReference="23" causality="output" variability="discrete" initial="exact" start="0" description="Confirm operations received"/>
    <Int32 name="bus_errors" valueReference="24" causality="output" variability="discrete" initial="exact" start="0" description="Bus Error operations received"/>
    <Int32 name="format_errors" valueReference="25" causality="output" variability="discrete" initial="exact" start="0" description="Format Error operations received"/>
    <Int32 name="status" valueReference="26" causality="output" variability="discrete" initial="exact" start="1" description="the last Status: 1 error active, 2 error passive, 3 bus off"/>
    <Int32 name="last_request" valueReference="27" causality="output" variability="discrete" initial="exact" start="-1" description="first byte of the last request (-1: none)"/>
    <Int32 name="arbitration_lost" valueReference="28" causality="output" variability="discrete" initial="exact" start="0" description="Arbitration Lost operations received (frames discarded)"/>
    <Int32 name="last_lost_id" valueReference="29" causality="output" variability="discrete" initial="exact" start="-1" description="id of the last frame that lost arbitration (-1: none)"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2"/>
    <Output valueReference="4"/>
    <Output valueReference="20"/>
    <Output valueReference="21"/>
    <Output valueReference="22"/>
    <Output valueReference="23"/>
    <Output valueReference="24"/>
    <Output valueReference="25"/>
    <Output valueReference="26"/>
    <Output valueReference="27"/>
    <Output valueReference="28"/>
    <Output valueReference="29"/>
    <InitialUnknown valueReference="4"/>
  </ModelStructure>
</fmiModelDescription>
