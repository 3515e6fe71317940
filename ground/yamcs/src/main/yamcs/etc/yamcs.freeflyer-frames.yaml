# Instance `freeflyer-frames`: the `freeflyer` instance (yamcs.freeflyer.yaml: the same mission
# database, packets, time encoding, verifiers and events) flying the robot over the secured space
# link, `fsw-sim --ground udp:127.0.0.1:10017,127.0.0.1:10018 --space-link frames`: TC transfer
# frames under COP-1 up, TM transfer frames down, SDLS AES-256-GCM on both (docs/spacelink.md
# lays the frames out). Selected with `mvn yamcs:run -Pframes -DsdlsKeyFile=FILE`: FILE holds
# the AES-256 key, the 32 octets themselves, mode 0600, the one fsw-sim --sdls-key-file reads.
# No key is shipped.
services:
  - class: org.yamcs.archive.XtceTmRecorder
  - class: org.yamcs.archive.ParameterRecorder
  - class: org.yamcs.archive.AlarmRecorder
  - class: org.yamcs.archive.EventRecorder
  - class: org.yamcs.archive.ReplayServer
  - class: org.yamcs.archive.CommandHistoryRecorder
  - class: org.yamcs.parameterarchive.ParameterArchive
  - class: org.yamcs.plists.ParameterListService
  - class: org.yamcs.ProcessorCreatorService
    args:
      name: realtime
      type: realtime
  # PUS 5 events into Yamcs's event log, with the flight software's format texts.
  - class: org.yamcs.pus.PusEventDecoder
    args:
      eventIdParameter: /freeflyer/event_id
      eventTemplateFile: mdb/freeflyer-events.json

dataLinks:
  # Telemetry: each TM frame one datagram from fsw-sim (187 octets, spacecraft 0x0F1), the
  # CLCW in its OCF onto the `clcw` stream for COP-1.
  - name: tm_frames
    class: org.yamcs.tctm.ccsds.UdpTmFrameLink
    port: 10017
    frameType: TM
    spacecraftId: 0x0F1
    frameLength: 187
    errorDetection: CRC16
    clcwStream: clcw
    encryption:
      # The downlink's association. The MAC authenticates the whole primary header and the
      # security header (SPI and IV), as fsw's SDLS does: the mask is every bit of those
      # 6 + 14 octets (Yamcs's own default masks all but the VCID and the SPI).
      - spi: 2
        class: org.yamcs.security.sdls.SecurityAssociationAes256Gcm128Factory
        authMask: "FFFFFFFFFFFFFFFFFFFFFFFFFFFFFFFFFFFFFFFF"
        args:
          keyFile: ${freeflyer.sdlsKeyFile}
    virtualChannels:
      # 0 housekeeping, 1 events, verification and the other reports, 7 idle frames.
      - vcId: 0
        ocfPresent: true
        service: PACKET
        maxPacketLength: 2048
        packetPreprocessorClassName: org.yamcs.pus.PusPacketPreprocessor
        packetPreprocessorArgs:
          errorDetection:
            type: CRC-16-CCIIT
          pktTimeOffset: 13
          timeEncoding:
            type: CUC
            implicitPField: 0x2F
            epoch: CUSTOM
            epochUTC: "1970-01-01T00:00:00Z"
            timeIncludesLeapSeconds: true
        stream: tm_realtime
        encryptionSpis: [2]
      - vcId: 1
        ocfPresent: true
        service: PACKET
        maxPacketLength: 2048
        packetPreprocessorClassName: org.yamcs.pus.PusPacketPreprocessor
        packetPreprocessorArgs:
          errorDetection:
            type: CRC-16-CCIIT
          pktTimeOffset: 13
          timeEncoding:
            type: CUC
            implicitPField: 0x2F
            epoch: CUSTOM
            epochUTC: "1970-01-01T00:00:00Z"
            timeIncludesLeapSeconds: true
        stream: tm_realtime
        encryptionSpis: [2]
      - vcId: 7
        ocfPresent: true
        service: PACKET
        maxPacketLength: 2048
        packetPreprocessorClassName: org.yamcs.pus.PusPacketPreprocessor
        packetPreprocessorArgs:
          errorDetection:
            type: CRC-16-CCIIT
          pktTimeOffset: 13
          timeEncoding:
            type: CUC
            implicitPField: 0x2F
            epoch: CUSTOM
            epochUTC: "1970-01-01T00:00:00Z"
            timeIncludesLeapSeconds: true
        stream: tm_realtime
        encryptionSpis: [2]
  # Telecommands: each TC frame one datagram to fsw-sim, no CLTU, FECF CRC-16.
  - name: tc_frames
    class: org.yamcs.tctm.ccsds.UdpTcFrameLink
    host: 127.0.0.1
    port: 10018
    spacecraftId: 0x0F1
    # The robot takes frames of at most 179 octets (the longest telecommand, secured).
    maxFrameLength: 179
    errorDetection: CRC16
    encryption:
      # The uplink's association: the mask covers the 5 + 14 octets of the primary and the
      # security header. The IV is Yamcs's 12-octet counter; starting it at `TC\0\x01` then
      # 1 gives the robot's layout (4-octet fixed field, 8-octet anti-replay number), and
      # Yamcs keeps counting across its restarts (its memento), so an IV never repeats.
      - spi: 1
        class: org.yamcs.security.sdls.SecurityAssociationAes256Gcm128Factory
        authMask: "FFFFFFFFFFFFFFFFFFFFFFFFFFFFFFFFFFFFFF"
        args:
          keyFile: ${freeflyer.sdlsKeyFile}
          initialSeqNum: "544300010000000000000001"
    virtualChannels:
      - vcId: 0
        service: PACKET
        encryptionSpi: 1
        stream: tc_realtime
        commandPostprocessorClassName: org.yamcs.pus.PusCommandPostprocessor
        commandPostprocessorArgs:
          errorDetection:
            type: CRC-16-CCIIT
          timeEncoding:
            implicitPfield: false
            pfield: 0x2F
        # FOP-1 on this channel, the CLCW from the TM frames' OCF. It waits for an
        # initialisation (Links > tc_frames > COP-1, or POST /api/cop1/freeflyer-frames/
        # tc_frames:initialize); a command sent before is refused.
        useCop1: true
        clcwStream: clcw
        initialClcwWait: -1
        # FOP-1's timer T1 (s), transmission limit and window. T1 is Yamcs's default, 3 s, not
        # fsw-sim's 1 s: a busy Yamcs reads the CLCW a second or more late, and a retransmission
        # it seals anew goes over the first one's ciphertext (see docs/spacelink.md).
        cop1T1: 3
        cop1TxLimit: 8
        slidingWindowWidth: 8

mdb:
  # Generated by `fsw-sim dictionary --format xtce` (a test keeps it equal to the tables).
  - type: xtce
    spec: mdb/freeflyer.xml

streamConfig:
  tm:
    - name: tm_realtime
      processor: realtime
      rootContainer: /freeflyer/ccsds
  invalidTm: invalid_tm_stream
  cmdHist: ["cmdhist_realtime", "cmdhist_dump"]
  event: ["events_realtime", "events_dump"]
  param: ["pp_realtime", "sys_param", "proc_param"]
  parameterAlarm: ["alarms_realtime"]
  eventAlarm: ["event_alarms_realtime"]
  tc:
    - name: tc_realtime
      processor: realtime
